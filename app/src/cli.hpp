// Small strict command-line parsing shared by the tdvdc programs: every option is known, every
// value is checked, and a bad one is an error naming the option, the value and what is allowed.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace tdvdc::app {

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses "--key value" pairs and bare "--flag"s from args; `flags` lists the options that take
// no value, `valued` those that take one. Anything else is a UsageError.
class Options {
 public:
  Options(const std::vector<std::string>& args, const std::vector<std::string>& valued,
          const std::vector<std::string>& flags);
  [[nodiscard]] bool has(const std::string& key) const { return values_.count(key) != 0; }
  [[nodiscard]] std::string get(const std::string& key, const std::string& fallback) const;
  [[nodiscard]] double getDouble(const std::string& key, double fallback, double lo, double hi) const;

 private:
  std::map<std::string, std::string> values_;
};

}  // namespace tdvdc::app
