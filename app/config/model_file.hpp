// Loading the robot model (fw::RobotModel) from a YAML model file. The format, units, frames and
// validation rules are documented in docs/model_format.md and at the top of the shipped files in
// docs/models/.
#pragma once

#include <string>

#include "config/config_error.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::config {

// Reads, parses and validates a model file. Throws ConfigError naming the file, the key path, the
// offending value as written and its line when anything is missing, unknown, malformed or not
// physically meaningful.
[[nodiscard]] fw::RobotModel loadRobotModel(const std::string& path);

// The same for a model text already in memory; `source_name` stands in for the file name in
// error messages.
[[nodiscard]] fw::RobotModel parseRobotModel(const std::string& yaml_text,
                                             const std::string& source_name);

}  // namespace tdvdc::config
