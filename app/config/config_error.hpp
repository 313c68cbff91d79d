// The one exception type of the configuration layer (model files, scenario files). Its message is
// meant for a human: it names the file, the key path, the offending value as written, the line
// when known, and what would have been accepted.
#pragma once

#include <stdexcept>

namespace tdvdc::config {

class ConfigError : public std::runtime_error {
 public:
  using runtime_error::runtime_error;
};

}  // namespace tdvdc::config
