#include "tdvdc/firmware/param_check.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace tdvdc::fw {

void requireParam(const char* what, bool ok, const char* key, double value, const char* allowed) {
  if (ok && std::isfinite(value)) return;
  std::ostringstream os;
  os << what << " parameter " << key << " = " << value << " is not allowed: expected " << allowed;
  throw std::invalid_argument(os.str());
}

}  // namespace tdvdc::fw
