#include "tdvdc/firmware/assembly.hpp"

#include "tdvdc/firmware/dynamics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace tdvdc::fw {

const char* controllerName(ControllerKind kind) noexcept {
  switch (kind) {
    case ControllerKind::kTdVdc: return "td_vdc";
    case ControllerKind::kSmcPflc: return "smc_pflc";
    case ControllerKind::kCtc: return "ctc";
    case ControllerKind::kPdG: return "pd_g";
  }
  return "unknown";
}

std::optional<ControllerKind> controllerFromName(std::string_view name) noexcept {
  for (const ControllerKind k : kAllControllers) {
    if (name == controllerName(k)) return k;
  }
  return std::nullopt;
}

bool ControllerGains::has(ControllerKind kind) const noexcept {
  switch (kind) {
    case ControllerKind::kTdVdc: return td_vdc.has_value();
    case ControllerKind::kSmcPflc: return smc_pflc.has_value();
    case ControllerKind::kCtc: return ctc.has_value();
    case ControllerKind::kPdG: return pd_g.has_value();
  }
  return false;
}

std::vector<std::string> ControllerGains::names() const {
  std::vector<std::string> n;
  for (const ControllerKind k : kAllControllers) {
    if (has(k)) n.emplace_back(controllerName(k));
  }
  return n;
}

CubicPath makePath(const TaskPath& p) {
  CubicPath path(p.waypoints);
  path.setRepeats(p.repeats);
  return path;
}

double modelGamma(const FirmwareConfig& config, ControllerKind kind) {
  return kind == ControllerKind::kTdVdc && config.controllers.td_vdc ? config.controllers.td_vdc->gamma : 1.0;
}

std::unique_ptr<Controller> makeController(const FirmwareConfig& config, ControllerKind kind, const ControlModel& model,
                                           bool real_time) {
  const ControllerGains& c = config.controllers;
  if (!c.has(kind)) {
    std::string listed;
    for (const std::string& n : c.names()) listed += (listed.empty() ? "" : ", ") + n;
    throw std::invalid_argument(std::string("firmware: controller '") + controllerName(kind) +
                                "' is not configured; allowed: one the configuration lists (" + listed + ")");
  }
  switch (kind) {
    case ControllerKind::kTdVdc: {
      TdVdcParams p = *c.td_vdc;
      if (p.tde_filter_auto) {
        throw std::invalid_argument(
            "firmware: controllers.td_vdc.tde_filter_hz = auto is not resolved; allowed: a cut-off in Hz, or auto "
            "through FirmwareAssembly (tdeFilterRule_hz)");
      }
      if (real_time) p.verify_theorem1 = false;
      return std::make_unique<TdVdcController>(model, p);
    }
    case ControllerKind::kSmcPflc: return std::make_unique<SmcPflcController>(model, *c.smc_pflc);
    case ControllerKind::kCtc: return std::make_unique<ComputedTorqueController>(model, *c.ctc);
    case ControllerKind::kPdG: return std::make_unique<PdGravityController>(model, *c.pd_g);
  }
  throw std::invalid_argument("firmware: unknown controller kind");
}

double tdeFilterRule_hz(const EstimatorParams& estimator, double period_s, const JointVec& jerk_rad_s3) {
  if (estimator.kind != EstimatorKind::kKalman) {
    throw std::invalid_argument(
        "firmware: controllers.td_vdc.tde_filter_hz = auto needs the Kalman estimator (the rule is a fraction of its "
        "bandwidth); allowed: estimator kalman, or a cut-off in Hz");
  }
  const JointStateEstimator kalman(estimator, period_s, jerk_rad_s3);
  double slowest_hz = std::numeric_limits<double>::infinity();
  for (int j = 0; j < kNumJoints; ++j) {
    const double k_qdd = kalman.gains()(2, j);
    slowest_hz = std::min(slowest_hz, std::cbrt(k_qdd / period_s) / (2.0 * std::numbers::pi));
  }
  // Two limits: the estimator's noise (a fraction of its bandwidth: Ĥ must not pass the q̈ noise
  // the filter lets through) and the loop's delay (the TDE closes a loop through one period and
  // the drive's latency; its low-pass must stay well below the loop rate).
  return std::min(kTdeFilterFraction * slowest_hz, kTdeFilterPeriodFraction / period_s);
}

namespace {

std::size_t records(double seconds, double period_s) {
  return static_cast<std::size_t>(std::llround(seconds / period_s));
}

}  // namespace

FirmwareAssembly::FirmwareAssembly(const FirmwareConfig& config, const TaskPath& path, const AssemblyOptions& options)
    : config_(config), options_(options) {
  const double T = config_.period_s;
  if (!(T > 0.0)) throw std::invalid_argument("firmware: period_s must be > 0");
  if (options_.command_latency_cycles < 0) {
    throw std::invalid_argument("firmware: command_latency_cycles = " + std::to_string(options_.command_latency_cycles) +
                                " is not allowed: expected >= 0 cycles (the bus's declared latency)");
  }
  model_ = std::make_unique<ControlModel>(config_.nominal_model, modelGamma(config_, options_.controller));
  path_ = makePath(path);
  config_.task.period_s = T;
  task_ = std::make_unique<CartesianTask>(*model_, path_, path.flange_orientation_W, path.ik_branch_guess_rad, config_.task);
  // The inertia of the set-up rules (the Kalman jerk, TD-VDC's joint-side gain cap): the nominal
  // model's at the path's start (docs/controller.md).
  JointMat mass_kgm2;
  massMatrix(model_->chain(), task_->startJoints(), mass_kgm2);
  JointVec jerk_rad_s3 = JointVec::Ones();
  if (config_.estimator.kind == EstimatorKind::kKalman) jerk_rad_s3 = kalmanJerkScale_rad_s3(mass_kgm2, config_.nominal_model);
  if (config_.controllers.td_vdc) config_.controllers.td_vdc->kj_cap_Nms_per_rad = kjCapRule_Nms_per_rad(mass_kgm2, T);
  if (config_.controllers.td_vdc && config_.controllers.td_vdc->tde_filter_auto) {
    config_.controllers.td_vdc->tde_filter_hz = tdeFilterRule_hz(config_.estimator, T, jerk_rad_s3);
    config_.controllers.td_vdc->tde_filter_auto = false;  // resolved
  }
  controller_ = makeController(config_, options_.controller, *model_, options_.real_time);

  ControlCycleParams cycle_params;
  cycle_params.period_s = T;
  cycle_params.velocity_filter_hz = config_.velocity_filter_hz;
  cycle_params.estimator = config_.estimator;
  if (config_.estimator.kind == EstimatorKind::kKalman) cycle_params.estimator_jerk_rad_s3 = jerk_rad_s3;
  cycle_params.flight_post_trigger_records = records(config_.flight_recorder.aftermath_s, T);
  cycle_params.holding_model = model_.get();
  if (config_.fault_handling == FaultHandling::kMonitor) {
    MonitorParams& mp = config_.monitor;
    mp.period_s = T;
    mp.torque_feedback_delay_cycles = options_.command_latency_cycles;
    monitor_ = std::make_unique<FaultMonitor>(mp);
  }
  if (config_.fault_handling != FaultHandling::kKnownInstant) {
    // The mode machine and its feasibility check: behind the monitor, or fed by forcePassive
    // (kKnownInstantChecked).
    config_.modes.period_s = T;
    modes_ = std::make_unique<ModeMachine>(config_.modes);
    feasibility_ = std::make_unique<TaskFeasibility>(*model_, *task_, options_.horizon_s, config_.feasibility);
    if (options_.flight_recorder && monitor_ != nullptr) {
      recorder_ = std::make_unique<FlightRecorder>(records(config_.flight_recorder.history_s, T) +
                                                   cycle_params.flight_post_trigger_records);
    }
  }
  JointReferenceSource& reference = options_.reference != nullptr ? *options_.reference : *task_;
  cycle_ = std::make_unique<ControlCycle>(*controller_, reference, monitor_.get(), modes_.get(), feasibility_.get(),
                                          recorder_.get(), cycle_params);
}

}  // namespace tdvdc::fw
