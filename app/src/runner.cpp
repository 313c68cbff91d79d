#include "runner.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "firmware_loop.hpp"
#include "flight_recorder_writer.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace tdvdc::app {

namespace {

bool isDead(sim::FaultKind k) {
  return k == sim::FaultKind::kActuatorDeadReported || k == sim::FaultKind::kActuatorDeadSilent;
}

// When the faults happen, and what the controller is told of them. known_instant: the controller
// learns of a dead actuator at the instant it dies (docs/derivations.md §13.5; other fault kinds
// are not acted on). monitor: the fault monitor detects, the mode machine reacts (underactuated,
// or a safe stop) after the feasibility check. known_instant_checked: told at the instant, and
// the mode machine reacts as with monitor.
struct FaultSchedule {
  std::vector<std::pair<long, int>> switches;  // (cycle, 0-based joint), known_instant only
  double first_fault_s = -1.0;                 // < 0: none
};

FaultSchedule scheduleFaults(const config::Scenario& s, bool use_monitor) {
  FaultSchedule f;
  const double T = s.firmware.period_s;
  for (const sim::FaultSpec& spec : s.experiment.faults) {
    const long c = spec.at_cycle >= 0 ? static_cast<long>(spec.at_cycle) : static_cast<long>(std::ceil(spec.at_s / T - 1e-9));
    if (!isDead(spec.kind) && !use_monitor) continue;
    if (!use_monitor) f.switches.emplace_back(c, spec.joint - 1);
    if (f.first_fault_s < 0.0 || static_cast<double>(c) * T < f.first_fault_s) f.first_fault_s = static_cast<double>(c) * T;
  }
  return f;
}

// The figures of one run, taken cycle by cycle against the plant's ground truth (the state at the
// cycle's time, before the bus exchange integrates the period), then summarised.
class RunMeter {
 public:
  RunMeter(const config::Scenario& s, FirmwareLoop& fl, bool use_modes, long steps, long fault_cycle, int record_every,
           RunResult& result)
      : s_(s),
        fl_(fl),
        drives_(*fl.simulated()),
        use_modes_(use_modes),
        fault_cycle_(fault_cycle),
        record_every_(record_every),
        plant_chain_(fw::makeChain(s.plant.model)),
        m_(result.metrics),
        ser_(result.series) {
    cart_err_norm_.assign(static_cast<std::size_t>(steps), 0.0);
    active_err_.assign(static_cast<std::size_t>(steps), 0.0);
    max_speed_.assign(static_cast<std::size_t>(steps), 0.0);
    ser_.t_s.reserve(static_cast<std::size_t>(steps / record_every + 1));
  }

  // After the firmware's cycle k (time t), before the exchange.
  void afterCompute(long k, double t);
  // After the exchange: false when the run diverged (it stops there).
  bool afterExchange(long k, double t);
  // The summary over the n cycles run.
  void finish(long n);
  [[nodiscard]] fw::JointMask passive() const noexcept { return passive_; }
  [[nodiscard]] long stopCycle() const noexcept { return stop_cycle_; }

 private:
  void noteModes(long k, double t);
  void record(double t, const fw::Vec3& p_true, const fw::JointVec& q_true);

  const config::Scenario& s_;
  FirmwareLoop& fl_;
  const sim::SimulatedDrives& drives_;
  const bool use_modes_;  // a mode machine decides (monitor, known_instant_checked)
  const long fault_cycle_;
  const int record_every_;
  const fw::Chain plant_chain_;
  RunMetrics& m_;
  RunSeries& ser_;
  std::vector<double> cart_err_norm_, active_err_;
  std::vector<double> max_speed_;  // max_j |qd_true,j| after the cycle
  std::array<double, 3> sum_sq_{};
  double post_sq_ = 0.0;
  long post_n_ = 0;
  fw::JointVec q_at_fault_ = fw::JointVec::Zero();  // each joint's position when it became passive
  fw::JointMask passive_ = fw::kNoJoints;
  long stop_cycle_ = -1;
  fw::Vec3 p_at_stop_ = fw::Vec3::Zero();
  fw::JointVec q_at_stop_ = fw::JointVec::Zero();
  fw::Vec3 e_cart_ = fw::Vec3::Zero();
  fw::JointVec qd_true_prev_ = fw::JointVec::Zero();
  double qdd_sq_ = 0.0;
  long qdd_n_ = 0;
};

void RunMeter::noteModes(long k, double t) {
  const fw::ControlCycle& cycle = fl_.firmware().cycle();
  const fw::FaultEvent& first = cycle.firstFault();
  if (first.code != fw::FaultCode::kNone && m_.detected_at_s < 0.0) {
    m_.detected_at_s = t;
    m_.detected_code = fw::faultName(first.code);
    m_.detected_joint = first.joint + 1;
    m_.detected_cycle = k;
    if (first.joint >= 0 && first.joint < fw::kNumJoints) {
      const fw::MonitorOutput& mo = cycle.monitorOutput();
      m_.detected_residual_Nm = mo.torque_residual_Nm[first.joint];
      m_.detected_effectiveness_Nm = mo.effectiveness_Nm[first.joint];
      m_.detected_probe_ratio = mo.probe_ratio[first.joint];
      m_.detected_probe_boost = mo.probe_boost[first.joint];
    }
  }
  m_.warnings = cycle.warnings();
  m_.final_mode = fw::modeName(cycle.mode());
  m_.min_probe_ratio = std::min(m_.min_probe_ratio, cycle.monitorOutput().probe_ratio.minCoeff());
  m_.max_probe_boost = std::max(m_.max_probe_boost, cycle.monitorOutput().probe_boost.maxCoeff());
  if (cycle.decision().safe_stop_started) {
    stop_cycle_ = k;
    m_.stop_started_at_s = t;
    m_.stop_cause = fw::faultName(cycle.decision().cause);
    if (cycle.decision().cause == fw::FaultCode::kTaskInfeasible) m_.infeasible_reason = fw::reasonName(cycle.infeasibleReason());
  }
}

void RunMeter::afterCompute(long k, double t) {
  const fw::ControlCycle& cycle = fl_.firmware().cycle();
  const fw::CartesianTask& task = fl_.firmware().task();
  const fw::JointReference& ref = cycle.reference();
  const fw::ControlOutput& out = cycle.controlOutput();
  const fw::CycleCommands& commands = fl_.loop().commands();
  const fw::JointVec q_true = drives_.plant().position();  // at time t: the exchange integrates next
  const fw::JointMask newly = static_cast<fw::JointMask>(cycle.passive() & ~passive_);
  passive_ = cycle.passive();
  for (int j = 0; j < fw::kNumJoints; ++j) {
    if (fw::inMask(newly, j)) q_at_fault_[j] = q_true[j];
  }
  if (use_modes_) noteModes(k, t);

  const fw::Vec3 p_true = fw::flangePose(plant_chain_, q_true).translation();
  if (k == stop_cycle_) {
    p_at_stop_ = p_true;
    q_at_stop_ = q_true;
  }
  e_cart_ = task.desired().p_W_m - p_true;
  for (int a = 0; a < 3; ++a) sum_sq_[static_cast<std::size_t>(a)] += e_cart_[a] * e_cart_[a];
  cart_err_norm_[static_cast<std::size_t>(k)] = e_cart_.norm();
  if (stop_cycle_ >= 0) m_.max_drift_after_stop_m = std::max(m_.max_drift_after_stop_m, (p_true - p_at_stop_).norm());
  if (stop_cycle_ >= 0) {
    m_.max_joint_drift_after_stop_rad =
        std::max(m_.max_joint_drift_after_stop_rad, (q_true - q_at_stop_).cwiseAbs().maxCoeff());
  }
  double worst = 0.0;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    if (fw::inMask(passive_, j)) {
      m_.max_passive_excursion_rad = std::max(m_.max_passive_excursion_rad, std::abs(q_true[j] - q_at_fault_[j]));
    } else {
      worst = std::max(worst, std::abs(ref.q_rad[j] - q_true[j]));
    }
    m_.peak_torque_Nm[static_cast<std::size_t>(j)] =
        std::max(m_.peak_torque_Nm[static_cast<std::size_t>(j)], std::abs(commands.tau_Nm[j]));
  }
  active_err_[static_cast<std::size_t>(k)] = worst;
  if (k >= fault_cycle_ && stop_cycle_ < 0) {
    // Tracking after the fault (a stopped arm is judged by its stop, not against the path).
    m_.max_active_err_after_fault_rad = std::max(m_.max_active_err_after_fault_rad, worst);
    post_sq_ += e_cart_.squaredNorm();
    ++post_n_;
    m_.post_fault_cart_max_m = std::max(m_.post_fault_cart_max_m, e_cart_.norm());
  }
  // Only a clamp that reaches a drive counts: once a stop has switched a drive off (latched) the
  // controller's command to it is not delivered, clamped or not.
  const auto clamped = static_cast<fw::JointMask>(out.saturated & commands.enable);
  if (clamped != fw::kNoJoints && m_.within_torque_limits) {
    m_.within_torque_limits = false;
    m_.first_clamp_s = t;
    for (int j = fw::kNumJoints - 1; j >= 0; --j) {
      if (fw::inMask(clamped, j)) m_.first_clamp_joint = j + 1;
    }
  }
  m_.max_passive_required_torque_Nm = std::max(m_.max_passive_required_torque_Nm, out.passive_required_torque_max_Nm);
  if (k % record_every_ == 0) record(t, p_true, q_true);
  // The TDE's acceleration against the plant's over the period that ended now.
  const fw::JointVec qd_true = drives_.plant().velocity();
  if (const auto* td = dynamic_cast<const fw::TdVdcController*>(&fl_.firmware().controller()); td != nullptr && k > 0) {
    const fw::JointVec qdd_true = (qd_true - qd_true_prev_) / s_.firmware.period_s;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      if (fw::inMask(passive_, j)) continue;
      const double e = td->accelerationEstimate_rad_s2()[j] - qdd_true[j];
      qdd_sq_ += e * e;
      ++qdd_n_;
    }
  }
  qd_true_prev_ = qd_true;
}

void RunMeter::record(double t, const fw::Vec3& p_true, const fw::JointVec& q_true) {
  const fw::CartesianTask& task = fl_.firmware().task();
  const fw::JointReference& ref = fl_.firmware().cycle().reference();
  const fw::CycleCommands& commands = fl_.loop().commands();
  ser_.t_s.push_back(t);
  ser_.p_desired_m.push_back({task.desired().p_W_m.x(), task.desired().p_W_m.y(), task.desired().p_W_m.z()});
  ser_.p_actual_m.push_back({p_true.x(), p_true.y(), p_true.z()});
  std::array<double, 6> e{}, qa{}, tau{};
  for (int j = 0; j < 6; ++j) {
    // A passive joint's error is against its original (fully actuated) path: how far the zero
    // dynamics take it; the task's reference for it is just its measured position.
    const double q_ref = fw::inMask(passive_, j) ? task.nominal().q_rad[j] : ref.q_rad[j];
    e[static_cast<std::size_t>(j)] = q_ref - q_true[j];
    qa[static_cast<std::size_t>(j)] = q_true[j];
    tau[static_cast<std::size_t>(j)] = commands.tau_Nm[j];
  }
  ser_.joint_err_rad.push_back(e);
  ser_.q_rad.push_back(qa);
  ser_.tau_Nm.push_back(tau);
  ser_.passive_mask.push_back(passive_);
}

bool RunMeter::afterExchange(long k, double t) {
  // Diverged: the state blew up, or a joint runs away at more than 5x its speed limit (a real
  // arm would have tripped its protective stop long before), or the flange is 1 m off its
  // path (off its stop position once stopping).
  const double off_m = stop_cycle_ >= 0 ? m_.max_drift_after_stop_m : e_cart_.norm();
  bool runaway = off_m > 1.0;
  const fw::JointVec qd_true = drives_.plant().velocity();
  max_speed_[static_cast<std::size_t>(k)] = qd_true.cwiseAbs().maxCoeff();
  for (int j = 0; j < fw::kNumJoints; ++j) {
    runaway = runaway || std::abs(qd_true[j]) > 5.0 * s_.plant.model.limits[static_cast<std::size_t>(j)].velocity_max_rad_s;
  }
  const fw::ControlOutput& out = fl_.firmware().cycle().controlOutput();
  if (!drives_.plant().finite() || !out.tau_required_Nm.allFinite() || runaway) {
    m_.finite = false;
    m_.diverged_at_s = t + s_.firmware.period_s;  // the state that gave it away is the one at the end of this period
    return false;
  }
  return true;
}

void RunMeter::finish(long n) {
  const double T = s_.firmware.period_s;
  // known_instant has no mode machine: its mode follows from the passive set.
  if (!use_modes_) m_.final_mode = fw::modeName(passive_ == fw::kNoJoints ? fw::Mode::kFullyActuated : fw::Mode::kUnderactuated);
  for (int a = 0; a < 3; ++a) m_.rmse_m[static_cast<std::size_t>(a)] = std::sqrt(sum_sq_[static_cast<std::size_t>(a)] / std::max(1L, n));
  if (qdd_n_ > 0) m_.qdd_estimate_rms_rad_s2 = std::sqrt(qdd_sq_ / static_cast<double>(qdd_n_));
  m_.post_fault_cart_rmse_m = post_n_ > 0 ? std::sqrt(post_sq_ / static_cast<double>(post_n_)) : 0.0;
  // No post-fault window (no fault, a fault after the end, or a divergence before it): nothing
  // to score (NaN: null in results.json), rather than a 0 that reads as perfect.
  const bool diverged_before_fault = !m_.finite && n <= fault_cycle_;
  // A safe stop from the fault's own cycle (known_instant_checked: the task infeasible with the
  // dead joint) leaves no tracking after the fault either.
  if (fault_cycle_ >= n || (post_n_ == 0 && stop_cycle_ >= 0)) {
    m_.post_fault_cart_rmse_m = std::numeric_limits<double>::quiet_NaN();
    m_.post_fault_cart_max_m = std::numeric_limits<double>::quiet_NaN();
    m_.max_active_err_after_fault_rad = std::numeric_limits<double>::quiet_NaN();
  }
  // t_c: the first instant after which |e| stays below 2 % of |e(0)| until the fault. A run
  // that starts on the path has t_c = 0; one that never settles is judged over the whole run.
  const long window = std::min(n, fault_cycle_);
  const double e0 = n > 0 ? cart_err_norm_[0] : 0.0;
  long last_above = -1;
  if (e0 > 1e-12) {
    for (long i = 0; i < window; ++i) {
      if (cart_err_norm_[static_cast<std::size_t>(i)] > 0.02 * e0) last_above = i;
    }
  }
  // A run that diverged before the fault (or without one) never settled, whatever its error was.
  m_.converged = !diverged_before_fault && (last_above + 1 < window || e0 <= 1e-12);
  // Not settled: t_c_s is the end of the window it was judged over (the fault, or the divergence).
  m_.t_c_s = static_cast<double>(m_.converged ? last_above + 1 : window) * T;
  const long tc_cycle = m_.converged ? last_above + 1 : 0;
  for (long i = tc_cycle; i < n; ++i) {
    m_.max_active_err_after_tc_rad = std::max(m_.max_active_err_after_tc_rad, active_err_[static_cast<std::size_t>(i)]);
  }
  // The arm is at rest from the first cycle after which every joint stays slower than
  // kRestSpeed until the end of the run.
  if (stop_cycle_ >= 0 && m_.finite) {
    constexpr double kRestSpeed_rad_s = 0.01;
    long rest = n;
    for (long i = n - 1; i >= stop_cycle_ && max_speed_[static_cast<std::size_t>(i)] < kRestSpeed_rad_s; --i) rest = i;
    if (rest < n) m_.stopped_at_s = static_cast<double>(rest + 1) * T;
  }
}

}  // namespace

RunResult runController(const config::Scenario& s, const std::string& name, int record_every, const std::string& flight_dir) {
  RunResult result;
  result.controller = name;
  const auto wall0 = std::chrono::steady_clock::now();
  const bool use_monitor = s.firmware.fault_handling == fw::FaultHandling::kMonitor;
  const bool use_modes = s.firmware.fault_handling != fw::FaultHandling::kKnownInstant;
  LoopOptions lo;
  lo.controller = controllerKind(s, name);
  lo.flight_recorder = use_monitor && !flight_dir.empty();
  FirmwareLoop fl(s, lo);
  std::unique_ptr<FlightRecorderWriter> writer;
  if (fw::FlightRecorder* recorder = fl.firmware().flightRecorder()) {
    writer = std::make_unique<FlightRecorderWriter>(*recorder, flight_dir);
  }

  const double T = s.firmware.period_s;
  const auto steps = static_cast<long>(std::llround(s.experiment.duration_s / T));
  const FaultSchedule faults = scheduleFaults(s, use_monitor);
  result.metrics.fault_time_s = faults.first_fault_s;
  const long fault_cycle = faults.first_fault_s < 0.0 ? steps : static_cast<long>(std::llround(faults.first_fault_s / T));
  RunMeter meter(s, fl, use_modes, steps, fault_cycle, record_every, result);
  long k = 0;
  for (; k < steps; ++k) {
    const double t = static_cast<double>(k) * T;
    for (const auto& [c, joint] : faults.switches) {
      if (c == k) fl.cycle().forcePassive(static_cast<fw::JointMask>(1u << joint));
    }
    fl.loop().compute(t, T);
    meter.afterCompute(k, t);
    fl.loop().write();
    if (!meter.afterExchange(k, t)) {
      ++k;
      break;
    }
  }
  meter.finish(k);
  if (writer) {
    // A fault in the last aftermath_s of the run leaves its freeze pending: complete it with the
    // aftermath recorded so far; stop() still writes a recorder frozen by then.
    fl.firmware().flightRecorder()->completePendingFreeze();
    writer->stop();
    if (!writer->lastError().empty()) throw std::runtime_error("flight recorder: " + writer->lastError());
    for (const auto& f : writer->files()) result.metrics.flight_files.push_back(f.string());
  }
  result.metrics.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

}  // namespace tdvdc::app
