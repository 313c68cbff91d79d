// The firmware's configuration: everything one control loop is built from, as plain data, const
// after start-up. What the arm is asked to do (the Cartesian path, TaskPath) comes beside it, and
// the plant or the drives are the backend's business: firmware/ knows neither files nor a
// simulator. app/config loads it from the firmware sections of a scenario file
// (docs/scenario_format.md) and a run file (docs/run_format.md); FirmwareAssembly builds the
// loop from it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "tdvdc/firmware/baselines.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/executive.hpp"
#include "tdvdc/firmware/fault_monitor.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/firmware/robot_model.hpp"
#include "tdvdc/firmware/state_estimator.hpp"
#include "tdvdc/firmware/task_feasibility.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/firmware/trajectory.hpp"

namespace tdvdc::fw {

enum class ControllerKind : std::uint8_t { kTdVdc, kSmcPflc, kCtc, kPdG };
// In the order the reports use.
inline constexpr ControllerKind kAllControllers[] = {ControllerKind::kTdVdc, ControllerKind::kSmcPflc,
                                                     ControllerKind::kCtc, ControllerKind::kPdG};
// "td_vdc", "smc_pflc", "ctc", "pd_g" (the configuration's keys).
const char* controllerName(ControllerKind kind) noexcept;
// The kind of a name; nullopt for a name that is none of them.
std::optional<ControllerKind> controllerFromName(std::string_view name) noexcept;

// The gains of every controller the configuration lists (at least one).
struct ControllerGains {
  std::optional<TdVdcParams> td_vdc;
  std::optional<SmcPflcParams> smc_pflc;
  std::optional<ComputedTorqueParams> ctc;
  std::optional<PdGravityParams> pd_g;
  [[nodiscard]] bool has(ControllerKind kind) const noexcept;
  [[nodiscard]] std::vector<std::string> names() const;  // the listed ones, in report order
};

// How the firmware learns of a fault.
enum class FaultHandling : std::uint8_t {
  kKnownInstant,  // told when an actuator dies (the paper's assumption; ControlCycle::forcePassive)
  kMonitor,       // the fault monitor detects, the mode machine reacts
  // Told when an actuator dies (as kKnownInstant), but the mode machine reacts as with kMonitor:
  // the feasibility check decides between underactuated and a safe stop (no fault monitor).
  kKnownInstantChecked,
};

// The Cartesian path the task follows: waypoints at a fixed flange orientation, on the IK branch
// nearest the guess, run `repeats` times (a closed path).
struct TaskPath {
  std::vector<Waypoint> waypoints;
  int repeats = 1;
  Mat3 flange_orientation_W = Mat3::Identity();
  JointVec ik_branch_guess_rad = JointVec::Zero();
};
// Throws std::invalid_argument as CubicPath does.
CubicPath makePath(const TaskPath& path);

// The flight recorder keeps history_s before a fault and aftermath_s after it.
struct FlightRecorderParams {
  double history_s = 2.0;
  double aftermath_s = 0.5;
};

// The real-time set-up the executive's thread asks of the OS (applied by hal::applyRtSetup).
struct RtParams {
  bool enforce = true;     // a failed set-up step aborts the start (false: warn and go on)
  int fifo_priority = 80;  // SCHED_FIFO priority; 0: leave the scheduling policy alone
  int cpu = -1;            // CPU affinity; -1: none
  bool lock_memory = true;
};

struct FirmwareConfig {
  double period_s = 1e-4;  // the control period T (every part below runs at it)
  std::string nominal_model_path;
  RobotModel nominal_model;  // the controllers' model of the arm
  double lambda_per_s = 20.0;  // required-velocity gain, shared by every controller
  // First-order low-pass on the measured joint velocities, before every controller and the task
  // (0 = off): encoder-differentiated velocity needs it.
  double velocity_filter_hz = 0.0;
  // How q̇ and q̈ are estimated (state_estimator.hpp): lowpass (the filter above, q̈ by the
  // controller) or kalman (gains from the encoder, the period and the actuator).
  EstimatorParams estimator;
  ControllerGains controllers;
  CartesianTaskParams task;
  FaultHandling fault_handling = FaultHandling::kKnownInstant;
  MonitorParams monitor;  // kMonitor only
  ModeParams modes;
  FeasibilityParams feasibility;
  FlightRecorderParams flight_recorder;
  ExecutiveParams executive;  // the real-time executive (tdvdc run)
  RtParams rt;
};

}  // namespace tdvdc::fw
