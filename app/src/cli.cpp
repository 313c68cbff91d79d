#include "cli.hpp"

#include <algorithm>
#include <cmath>

namespace tdvdc::app {

Options::Options(const std::vector<std::string>& args, const std::vector<std::string>& valued,
                 const std::vector<std::string>& flags) {
  auto known = [](const std::vector<std::string>& list, const std::string& k) {
    return std::find(list.begin(), list.end(), k) != list.end();
  };
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (known(flags, a)) {
      values_[a].assign(1, '1');  // not = "1": GCC 12 -Wrestrict false positive (bug 105329)
    } else if (known(valued, a)) {
      if (i + 1 >= args.size()) throw UsageError("option " + a + " needs a value");
      values_[a] = args[++i];
    } else {
      std::string allowed;
      // append() rather than operator+ chains: GCC 12 warns falsely on those (bug 105329).
      for (const auto& k : valued) allowed.append(" ").append(k).append(" <value>");
      for (const auto& k : flags) allowed.append(" ").append(k);
      throw UsageError("unknown argument '" + a + "'; allowed:" + allowed);
    }
  }
}

std::string Options::get(const std::string& key, const std::string& fallback) const {
  const auto it = values_.find(key);
  return it == values_.end() ? fallback : it->second;
}

double Options::getDouble(const std::string& key, double fallback, double lo, double hi) const {
  const auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(it->second, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != it->second.size() || !std::isfinite(v) || v < lo || v > hi) {
    throw UsageError("option " + key + " = '" + it->second + "': expected a number in [" +
                     std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  return v;
}

}  // namespace tdvdc::app
