// Scenario files (docs/scenarios/*.yaml, format in docs/scenario_format.md): everything one run
// of the case study needs: models, plant realism, disturbance, trajectory, faults, controllers
// and their gains. Loaded and validated completely before any run starts.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "tdvdc/firmware/baselines.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/fault_monitor.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/firmware/task_feasibility.hpp"
#include "tdvdc/firmware/robot_model.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/firmware/trajectory.hpp"
#include "tdvdc/sim_hal/sim_options.hpp"

namespace tdvdc::config {

// The controllers a scenario can list, in the order the reports use.
inline const std::vector<std::string> kControllerNames = {"td_vdc", "smc_pflc", "ctc", "pd_g"};

struct ControllerSet {
  std::optional<fw::TdVdcParams> td_vdc;
  std::optional<fw::SmcPflcParams> smc_pflc;
  std::optional<fw::ComputedTorqueParams> ctc;
  std::optional<fw::PdGravityParams> pd_g;
  [[nodiscard]] std::vector<std::string> names() const;  // the listed ones, in report order
};

struct Scenario {
  std::string name;
  std::string description;
  std::string source_path;
  double period_s = 1e-4;
  double duration_s = 8.0;
  std::string plant_model_path;
  std::string nominal_model_path;
  fw::RobotModel plant_model;
  fw::RobotModel nominal_model;
  sim::SimOptions sim;  // includes the faults and the disturbance
  fw::JointVec initial_offset_rad = fw::JointVec::Zero();
  std::vector<fw::Waypoint> waypoints;
  int path_repeats = 1;  // trajectory.repeat: a closed path run this many times
  fw::Mat3 flange_orientation_W = fw::Mat3::Identity();
  fw::JointVec ik_branch_guess_rad = fw::JointVec::Zero();
  fw::CartesianTaskParams task;
  double lambda_per_s = 20.0;  // shared by every controller (control.md §11)
  // First-order low-pass on the measured joint velocities, applied before every controller and
  // the task alike (0 = off): encoder-differentiated velocity needs it (control.md §16).
  double velocity_filter_hz = 0.0;
  // How the controller learns of a fault: "known_instant" (told when the actuator dies, the
  // paper's assumption) or "monitor" (the fault monitor detects it and the mode machine reacts).
  std::string fault_handling = "known_instant";
  bool detector_d = false;  // the monitor's TDE effectiveness detector (set by `tdvdc fault-matrix`)
  // fault_handling monitor: the detectors' thresholds, the reactions and the feasibility test
  // (sections fault_monitor, reactions, feasibility; period_s is the scenario's).
  fw::MonitorParams monitor;
  fw::ModeParams modes;
  fw::FeasibilityParams feasibility;
  ControllerSet controllers;
};

// The scenario's Cartesian path (its waypoints, repeated path_repeats times).
fw::CubicPath scenarioPath(const Scenario& s);

// Throws ConfigError naming the file, key, value and what is allowed. Model paths are relative
// to the scenario file's directory.
Scenario loadScenario(const std::string& path);
Scenario parseScenario(const std::string& yaml_text, const std::string& source_name,
                       const std::string& base_dir);

}  // namespace tdvdc::config
