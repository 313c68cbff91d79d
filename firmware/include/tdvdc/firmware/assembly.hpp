// The composition root: the one place that builds, from a const FirmwareConfig and the path to
// follow, everything one control loop needs, and wires it. Every program and test gets its loop
// from here (docs/architecture.md has the picture of what owns what):
//
//   FirmwareAssembly
//     ControlModel       the nominal chain and the gamma-scaled chain, built once, shared (const)
//     Controller         TD-VDC or a baseline, with its own workspace
//     CartesianTask      on the shared model, with its own workspace
//     FaultMonitor       (FaultHandling::kMonitor only)
//     ModeMachine, TaskFeasibility   (kMonitor and kKnownInstantChecked)
//     FlightRecorder     (kMonitor and AssemblyOptions::flight_recorder only)
//     ControlCycle       estimate | control | monitor over the parts above
//
// The bus side (hal::ControlLoop: the drives' feedback in, the commands out) is not here: the
// firmware knows no HAL type. Set-up only: the constructor allocates and may throw
// std::invalid_argument; the cycle it builds is the real-time path.
#pragma once

#include <memory>

#include "tdvdc/firmware/control_cycle.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/firmware_config.hpp"

namespace tdvdc::fw {

struct AssemblyOptions {
  ControllerKind controller = ControllerKind::kTdVdc;  // one the configuration lists
  double horizon_s = 0.0;  // how far along the path the feasibility tables reach (> 0 with a mode machine)
  // The cycles between a command and the drive applying it, as the bus declares it
  // (hal::DriveBus::commandLatencyCycles): the fault monitor compares measured torque with the
  // command that many cycles old.
  int command_latency_cycles = 0;
  // The real-time path's setting: TD-VDC applies Theorem 1 by its exact linear correction
  // instead of re-running the verification recursion (TdVdcParams::verify_theorem1).
  bool real_time = false;
  bool flight_recorder = false;
  // The cycle's joint reference; null (the firmware): the Cartesian task on the path. A test of
  // the detectors gives a joint motion that moves every joint; it must outlive the assembly.
  JointReferenceSource* reference = nullptr;
};

class FirmwareAssembly {
 public:
  FirmwareAssembly(const FirmwareConfig& config, const TaskPath& path, const AssemblyOptions& options);
  FirmwareAssembly(const FirmwareAssembly&) = delete;
  FirmwareAssembly& operator=(const FirmwareAssembly&) = delete;

  [[nodiscard]] ControlCycle& cycle() noexcept { return *cycle_; }
  [[nodiscard]] const ControlCycle& cycle() const noexcept { return *cycle_; }
  [[nodiscard]] const FirmwareConfig& config() const noexcept { return config_; }
  [[nodiscard]] const AssemblyOptions& options() const noexcept { return options_; }
  [[nodiscard]] const ControlModel& model() const noexcept { return *model_; }
  [[nodiscard]] const CubicPath& path() const noexcept { return path_; }
  [[nodiscard]] const Controller& controller() const noexcept { return *controller_; }
  [[nodiscard]] const CartesianTask& task() const noexcept { return *task_; }
  [[nodiscard]] const FaultMonitor* monitor() const noexcept { return monitor_.get(); }
  [[nodiscard]] const ModeMachine* modes() const noexcept { return modes_.get(); }
  [[nodiscard]] const TaskFeasibility* feasibility() const noexcept { return feasibility_.get(); }
  [[nodiscard]] FlightRecorder* flightRecorder() noexcept { return recorder_.get(); }
  [[nodiscard]] const FlightRecorder* flightRecorder() const noexcept { return recorder_.get(); }

 private:
  FirmwareConfig config_;
  AssemblyOptions options_;
  std::unique_ptr<ControlModel> model_;
  CubicPath path_;
  std::unique_ptr<Controller> controller_;
  std::unique_ptr<CartesianTask> task_;
  std::unique_ptr<FaultMonitor> monitor_;
  std::unique_ptr<ModeMachine> modes_;
  std::unique_ptr<TaskFeasibility> feasibility_;
  std::unique_ptr<FlightRecorder> recorder_;
  std::unique_ptr<ControlCycle> cycle_;
};

// The controller `kind` with its configured gains on `model` (whose gamma must be TD-VDC's when
// kind is kTdVdc). Throws std::invalid_argument for a controller the configuration does not list.
std::unique_ptr<Controller> makeController(const FirmwareConfig& config, ControllerKind kind, const ControlModel& model,
                                           bool real_time = false);
// The TD-VDC Ĥ cut-off rule (tde_filter_hz: auto): kTdeFilterFraction of the slowest joint's
// bandwidth of the Kalman filter these parameters give at this period, and at most
// kTdeFilterPeriodFraction / period_s.
// Throws std::invalid_argument unless the estimator is kalman.
double tdeFilterRule_hz(const EstimatorParams& estimator, double period_s, const JointVec& jerk_rad_s3);
// The gamma the control model must carry for `kind` (TD-VDC's, 1 for the others).
double modelGamma(const FirmwareConfig& config, ControllerKind kind);

}  // namespace tdvdc::fw
