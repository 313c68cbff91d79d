// Runs one controller on a scenario in simulated time (the simulated drives, the Cartesian task,
// the controller) and measures what the paper's Table 2 reports, and more.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "config/scenario_file.hpp"
#include "tdvdc/firmware/controller.hpp"

namespace tdvdc::app {

struct RunMetrics {
  std::array<double, 3> rmse_m{};      // whole-run Cartesian RMSe per axis (34)
  double t_c_s = 0.0;                  // 2 % settling time of the start-up transient
  bool converged = false;              // the Cartesian error got below 2 % of its initial value before the fault
  double max_active_err_after_tc_rad = 0.0;     // over [t_c, end]; over the whole run if not converged
  double max_active_err_after_fault_rad = 0.0;  // over [t_fault, end]
  double max_passive_excursion_rad = 0.0;
  std::array<double, 6> peak_torque_Nm{};
  double post_fault_cart_rmse_m = 0.0;
  double post_fault_cart_max_m = 0.0;
  double max_passive_required_torque_Nm = 0.0;  // Theorem-1 residual (TD-VDC), 0 for the others
  // TD-VDC: RMS over the run and the active joints of its q̈ estimate minus the plant's average
  // acceleration over the same period (what the TDE pairs with the applied torque); < 0: none.
  double qdd_estimate_rms_rad_s2 = -1.0;
  bool finite = true;                  // false: diverged (non-finite state or torque, a joint faster
                                       // than 5x its speed limit, or the flange 1 m off the path)
  double diverged_at_s = -1.0;         // < 0: never
  bool within_torque_limits = true;    // no command was ever clamped
  double first_clamp_s = -1.0;         // when a command was first clamped, < 0: never
  int first_clamp_joint = 0;           // 1-based, the lowest clamped joint then; 0 = none
  double wall_s = 0.0;
  double fault_time_s = -1.0;          // first dead-actuator fault, < 0: none
  // With fault_handling: monitor, the first confirmed fault and the mode at the end.
  double detected_at_s = -1.0;         // < 0: nothing detected
  std::string detected_code = "none";
  int detected_joint = 0;              // 1-based, 0 = none
  long detected_cycle = -1;            // the cycle of detected_at_s
  // The monitor's signals on detected_joint in the cycle it was confirmed (the evidence behind a
  // code of b or d; fault_monitor.hpp MonitorOutput): torque residual, d's |H_hat(k) - H_hat(k - W)|,
  // d's probe response ratio and command boost.
  double detected_residual_Nm = 0.0;
  double detected_effectiveness_Nm = 0.0;
  double detected_probe_ratio = 1.0;
  double detected_probe_boost = 1.0;
  std::uint64_t warnings = 0;          // warning events (never a detection) over the run
  std::string final_mode = "fully_actuated";
  std::vector<std::string> flight_files;  // flight-recorder CSVs written (with a flight_dir)
  // Safe stop (monitor only): when it began, why, when the arm was at rest (every joint slower
  // than 0.01 rad/s from then to the end; < 0: never), and how far the flange moved after it began.
  double stop_started_at_s = -1.0;
  std::string stop_cause = "none";
  std::string infeasible_reason = "none";  // for stop_cause task_infeasible: which test failed
  double stopped_at_s = -1.0;
  double max_drift_after_stop_m = 0.0;
  // The same in joint space, from the plant's true positions (not the encoders, which may be the
  // fault): max over joints and time of |q_j(t) - q_j(stop start)| [rad].
  double max_joint_drift_after_stop_rad = 0.0;
  // Detector d's probe, over the run (margins to its thresholds on a fault-free run).
  double min_probe_ratio = 1.0;
  double max_probe_boost = 1.0;
};

// Decimated time series (every `record_every` cycles).
struct RunSeries {
  std::vector<double> t_s;
  std::vector<std::array<double, 3>> p_desired_m, p_actual_m;
  std::vector<std::array<double, 6>> joint_err_rad, q_rad, tau_Nm;
  std::vector<int> passive_mask;  // the passive JointMask per sample: bit j = joint j+1
};

struct RunResult {
  std::string controller;
  RunMetrics metrics;
  RunSeries series;
};

// Throws std::invalid_argument for a controller the scenario does not list. With
// fault_handling monitor and a flight_dir, the flight recorder (FlightRecorderParams) is fed every
// cycle and written to <flight_dir>/flight_<n>.csv by its writer thread on each fault.
RunResult runController(const config::Scenario& scenario, const std::string& controller, int record_every = 10,
                        const std::string& flight_dir = "");

}  // namespace tdvdc::app
