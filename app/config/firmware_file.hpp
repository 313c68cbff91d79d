// The firmware's configuration (fw::FirmwareConfig) and the path it is given (fw::TaskPath), read
// from the firmware sections of a scenario file (docs/scenario_format.md): period_s,
// models.nominal, lambda_per_s, velocity_filter_hz, task, fault_handling, fault_monitor,
// reactions, feasibility, controllers; and trajectory. No simulator here: this library
// (tdvdc_config) links the firmware and yaml-cpp only, so a controller box loads its
// configuration without MuJoCo. The plant and experiment sections are the scenario loader's
// (scenario_file.hpp, with the simulated drives).
#pragma once

#include <cstdint>
#include <string>

#include "config/yaml_checked.hpp"
#include "tdvdc/firmware/firmware_config.hpp"

namespace tdvdc::config {

// The top-level keys of a scenario file that belong to the firmware (read here), and those that
// belong to the plant and the experiment (read by the scenario loader).
extern const std::vector<std::string> kFirmwareKeys;
extern const std::vector<std::string> kScenarioOnlyKeys;

// Reads the firmware sections of `root` (a scenario file's top-level map; other keys are left to
// the caller, who checks them). Model paths are relative to base_dir. Throws ConfigError naming
// the file, line, key, value and what is allowed.
// Whose firmware sections they are. A scenario's may hold models.plant (the simulation's); read
// with its plant (kScenarioWithPlant), estimator kalman may leave its encoder keys out (the caller
// fills them from the simulated plant), read alone (kScenarioAlone) it must state them. A device
// file's (kDevice): models holds nominal only, the encoder is stated, and fault_handling, if given,
// is monitor (a box always diagnoses).
enum class FirmwareSource : std::uint8_t { kScenarioWithPlant, kScenarioAlone, kDevice };
fw::FirmwareConfig readFirmwareSections(const YamlField& root, const std::string& base_dir, FirmwareSource source);

// The trajectory section (a map with flange_orientation_W, ik_branch_guess_rad, waypoints,
// repeat), checked against the firmware: every waypoint reachable on one IK branch of the
// nominal model with the flange orientation held (reported at the waypoint's p_m).
fw::TaskPath readTaskPath(const YamlField& trajectory, const fw::FirmwareConfig& firmware);

// The firmware configuration of a scenario file alone: its firmware sections checked as the
// scenario loader checks them, the plant and experiment sections accepted unread.
fw::FirmwareConfig loadFirmwareConfig(const std::string& path);

// Reads a joint vector (6 numbers in range).
fw::JointVec readJointVec(const YamlField& f, const NumberRange& range);
// A model file named at `f`, `path` resolved: one that cannot be opened is reported at f, what
// is wrong inside it at the model file's own line.
fw::RobotModel loadModelAt(const YamlField& f, const std::string& path);
// `f`'s string as a path relative to base_dir (absolute ones as they are).
std::string resolvePath(const YamlField& f, const std::string& base_dir);

// Runs a set-up check that throws std::invalid_argument and reports it at `f`.
template <typename F>
void check(const YamlField& f, F&& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& e) {
    fail(f, e.what(), "");
  }
}

}  // namespace tdvdc::config
