// Scenario files (docs/scenarios/*.yaml, format in docs/scenario_format.md): one run of the case
// study, in three parts:
//   firmware    fw::FirmwareConfig: models.nominal, gains, task, monitor, reactions, feasibility
//               (firmware_file.hpp reads it, without the simulator)
//   plant       the simulated arm and drives: models.plant, plant (realism), disturbance
//   experiment  what is run: the path (trajectory), the duration, where the arm starts
//               (initial_offset_rad) and the faults injected
// Loaded and validated completely before any run starts.
#pragma once

#include <string>
#include <vector>

#include "tdvdc/firmware/firmware_config.hpp"
#include "tdvdc/firmware/robot_model.hpp"
#include "tdvdc/sim_hal/sim_options.hpp"

namespace tdvdc::config {

// The controllers a scenario can list, in the order the reports use.
inline const std::vector<std::string> kControllerNames = {"td_vdc", "smc_pflc", "ctc", "pd_g"};

struct PlantConfig {
  std::string preset;  // plant.preset as written: ideal or realistic (the other keys override it)
  std::string model_path;
  fw::RobotModel model;
  sim::SimOptions sim;  // realism, payload, disturbance; no faults (the experiment's)
};

struct Experiment {
  fw::TaskPath path;
  double duration_s = 8.0;
  fw::JointVec initial_offset_rad = fw::JointVec::Zero();  // off the path's first IK solution
  std::vector<sim::FaultSpec> faults;                     // injected into the simulated drives
};

struct Scenario {
  std::string name;
  std::string description;
  std::string source_path;
  fw::FirmwareConfig firmware;
  PlantConfig plant;
  Experiment experiment;
  // The simulated drives' options: the plant's, with the experiment's faults.
  [[nodiscard]] sim::SimOptions simOptions() const;
  // estimator kalman without its own encoder keys: configured for the plant's encoder, and kept
  // so when a caller changes it (the robustness family draws it per member).
  bool estimator_encoder_from_plant = false;
  void syncEstimatorEncoder();
};

// Throws ConfigError naming the file, key, value and what is allowed. Model paths are relative
// to the scenario file's directory.
Scenario loadScenario(const std::string& path);
Scenario parseScenario(const std::string& yaml_text, const std::string& source_name,
                       const std::string& base_dir);

}  // namespace tdvdc::config
