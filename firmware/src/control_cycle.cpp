#include "tdvdc/firmware/control_cycle.hpp"

#include "tdvdc/firmware/dynamics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "tdvdc/firmware/filters.hpp"

namespace tdvdc::fw {

namespace {
constexpr JointMask kAll = static_cast<JointMask>((1u << kNumJoints) - 1u);
}

ControlCycle::ControlCycle(Controller& controller, JointReferenceSource& task, FaultMonitor* monitor, ModeMachine* modes,
                           const TaskFeasibility* feasibility, FlightRecorder* recorder, const ControlCycleParams& params)
    : controller_(controller),
      task_(task),
      monitor_(monitor),
      modes_(modes),
      recorder_(recorder),
      params_(params) {
  if (monitor != nullptr && modes == nullptr) {
    throw std::invalid_argument("control cycle: a fault monitor needs the mode machine");
  }
  if (!(params.period_s > 0.0)) throw std::invalid_argument("control cycle: period_s must be > 0");
  alpha_v_ = lowPassGain(params.velocity_filter_hz, params.period_s);
  if (params.estimator.kind == EstimatorKind::kKalman) {
    kalman_.emplace(params.estimator, params.period_s, params.estimator_jerk_rad_s3);
  }
  feasibility_.table = feasibility;
}

void ControlCycle::reset(const DriveSamples& first) noexcept {
  cycle_ = 0;
  t_s_ = 0.0;
  dt_s_ = params_.period_s;
  drive_ = first;
  // Start-up is from rest: the brakes held the arm until now. The first velocity sample is not
  // taken as the seed: on an encoder drive it is one difference of noisy counts (0.1-0.2 rad/s
  // at 2^18-2^20 counts, 1e-4 s), which a soft start or the Kalman filter would take as motion,
  // and TD-VDC's q̈ would differentiate (the shoulder at its torque limit 2 ms in).
  for (int j = 0; j < kNumJoints; ++j) q_[j] = first[static_cast<std::size_t>(j)].position_rad;
  qd_.setZero();
  qdd_.setZero();
  if (kalman_) kalman_->reset(q_, qd_);
  task_.reset();
  controller_.reset(q_, qd_, JointVec::Zero());
  if (monitor_ != nullptr) monitor_->reset();
  if (modes_ != nullptr) modes_->reset();
  ref_ = {};
  out_ = {};
  monitor_out_ = {};
  decision_ = {};
  decision_.enable = kAll;
  passive_ = kNoJoints;
  forced_ = kNoJoints;
  stopping_ = false;
  rejoin_pending_ = false;
  fault_reset_pending_ = false;
  first_fault_ = {};
  warnings_ = 0;
  infeasible_reason_ = InfeasibleReason::kNone;
  record_ = {};
  last_tau_Nm_.setZero();
  trusted_qd_rad_s_.setZero();
  predicted_qd_rad_s_.setZero();
  tau_at_change_Nm_.setZero();
  unseen_impulse_Nms_.setZero();
  probe_Nm_.setZero();
  changed_ = kNoJoints;
  held_open_loop_ = kNoJoints;
}

void ControlCycle::forcePassive(JointMask passive) noexcept { forced_ = static_cast<JointMask>(forced_ | passive); }

bool ControlCycle::operatorReset(JointMask rejoin) noexcept {
  if (modes_ == nullptr || !modes_->operatorReset(rejoin)) return false;
  if (monitor_ != nullptr) monitor_->reset();
  stopping_ = false;
  first_fault_ = {};
  warnings_ = 0;
  infeasible_reason_ = InfeasibleReason::kNone;
  rejoin_pending_ = true;
  fault_reset_pending_ = true;
  return true;
}

void ControlCycle::applyPassive(JointMask passive) noexcept {
  passive_ = passive;
  controller_.setPassive(passive_, q_, qd_);
}

void ControlCycle::estimate(const DriveSamples& drive, double t_s, double dt_s) noexcept {
  drive_ = drive;
  t_s_ = t_s;
  dt_s_ = dt_s;
  for (int j = 0; j < kNumJoints; ++j) q_[j] = drive[static_cast<std::size_t>(j)].position_rad;
  if (kalman_ && cycle_ > 0) {
    // The positions stay the encoder's (the task and the monitor judge the reading); q̇ and q̈
    // are the filter's. Cycle 0 keeps reset()'s seed (the drive's velocity).
    kalman_->update(q_);
    qd_ = kalman_->qd();
    qdd_ = kalman_->qdd();
  }
  for (int j = 0; j < kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (!kalman_) {
      const double v = drive[k].velocity_rad_s;
      qd_[j] = qd_[j] + alpha_v_ * (v - qd_[j]);
    }
    // What the encoder said last while it was still moving (a frozen or silent one repeats itself).
    const bool changed = cycle_ == 0 || q_[j] != prev_q_rad_[j];
    if (changed) trusted_qd_rad_s_[j] = qd_[j];
    changed_ = static_cast<JointMask>(changed ? (changed_ | (1u << j)) : (changed_ & ~(1u << j)));
    prev_q_rad_[j] = q_[j];
  }
  if (modes_ == nullptr) {
    if ((forced_ & ~passive_) != 0) applyPassive(static_cast<JointMask>(passive_ | forced_));
  } else if (monitor_ == nullptr) {
    // Known instant, checked: the announced faults are this cycle's events (the mode machine runs
    // once a cycle, here, before the task and the controller, so a safe stop or the
    // underactuated mode starts in the very cycle, as with the unchecked switch).
    int n = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      if (inMask(forced_, j) && !inMask(modes_->passive(), j) && n < kMaxEvents) {
        FaultEvent& e = events_[static_cast<std::size_t>(n++)];
        e = FaultEvent{};
        e.code = FaultCode::kDriveReportedFault;
        e.joint = j;
        e.cycle = cycle_;
        if (first_fault_.code == FaultCode::kNone) first_fault_ = e;
      }
    }
    decide(n, t_s, false);  // as the unchecked switch: the torque of the last period was delivered
  }
  if (rejoin_pending_) {
    // Bumpless re-enable: the controller restarts from the measured state (its TDE from the
    // torque the arm receives now: none where a drive was off) and the task's reference from
    // where the arm is.
    rejoin_pending_ = false;
    passive_ = modes_->passive();
    JointVec applied = out_.tau_Nm;
    for (int j = 0; j < kNumJoints; ++j) {
      if (!inMask(decision_.enable, j)) applied[j] = 0.0;
    }
    controller_.reset(q_, qd_, applied);
    controller_.setPassive(passive_, q_, qd_);
    task_.startBlend(q_, qd_);
  }
  task_.update(t_s, passive_, q_, qd_, ref_);
  if (stopping_) modes_->safeStopReference(q_stop_, qd_stop_, modes_->timeSinceStop_s(), ref_);
}

void ControlCycle::control() noexcept {
  ControlInput in;
  in.q_rad = q_;
  in.qd_rad_s = qd_;
  in.qdd_rad_s2 = qdd_;
  in.qdd_valid = kalman_.has_value() && cycle_ > 0;
  in.ref = ref_;
  in.dt_s = dt_s_;
  controller_.step(in, out_);
  if (monitor_ != nullptr && !stopping_) {
    // The monitor's probe rides on the command; the TDE must know it was applied, or it would
    // estimate it as a disturbance and cancel it one period later.
    monitor_->probeTorques(probe_Nm_);
    for (int j = 0; j < kNumJoints; ++j) {
      if (inMask(passive_, j)) probe_Nm_[j] = 0.0;
    }
    if (!probe_Nm_.isZero(0.0)) {
      out_.tau_Nm += probe_Nm_;
      controller_.setAppliedTorque(out_.tau_Nm);
    }
  } else {
    probe_Nm_.setZero();
  }
}

void ControlCycle::monitor(CycleCommands& cmd, const FaultEvent* extra_events, int extra_count, bool drives_off) noexcept {
  cmd.tau_Nm = out_.tau_Nm;
  cmd.enable = static_cast<JointMask>(~passive_ & kAll);
  cmd.brake = kNoJoints;
  cmd.fault_reset = fault_reset_pending_ ? kAll : kNoJoints;
  fault_reset_pending_ = false;
  int n = 0;
  int hard_events = 0;
  if (monitor_ != nullptr) {
    // Drives switched off by the last decision (a stop, the latch) get no torque and are not
    // judged on their actuators: they are not supposed to deliver anything.
    const auto off = static_cast<JointMask>(~decision_.enable & kAll);
    MonitorInput mi;
    mi.drive = drive_;
    mi.tau_cmd_Nm = out_.tau_Nm;
    for (int j = 0; j < kNumJoints; ++j) {
      if (inMask(off, j)) mi.tau_cmd_Nm[j] = 0.0;
    }
    mi.qd_ref_rad_s = ref_.qd_rad_s;
    mi.passive = static_cast<JointMask>(passive_ | off);
    mi.saturated = out_.saturated;
    if (const JointVec* tde = controller_.tdeEstimate_Nm()) {
      mi.tde_estimate_Nm = *tde;
      mi.tde_valid = true;
    }
    monitor_->update(mi, monitor_out_);
    // The monitor's events and the executive's, in one list for the mode machine.
    for (int i = 0; i < monitor_out_.count && n < kMaxEvents; ++i) events_[static_cast<std::size_t>(n++)] = monitor_out_.events[static_cast<std::size_t>(i)];
    for (int i = 0; extra_events != nullptr && i < extra_count && n < kMaxEvents; ++i) {
      events_[static_cast<std::size_t>(n++)] = extra_events[i];
    }
    // A warning (e.g. a CAN controller's error-passive) is reported, counted and passed on, but it
    // is not "the fault": it must not take the first-fault slot or spend the flight recorder's
    // one freeze, which belong to the hard fault that changes the mode.
    for (int i = 0; i < n; ++i) {
      const FaultEvent& e = events_[static_cast<std::size_t>(i)];
      if (faultSeverity(e.code) == Severity::kHard) {
        ++hard_events;
        if (first_fault_.code == FaultCode::kNone) first_fault_ = e;
      } else {
        ++warnings_;
      }
    }
    decide(n, t_s_, true);
  }
  if (modes_ != nullptr) {
    cmd.enable = decision_.enable;
    cmd.brake = decision_.brake;
  }
  if (drives_off) {
    cmd.enable = kNoJoints;
    cmd.brake = kAll;
  }
  if (modes_ != nullptr && !drives_off) holdUnobservable(cmd);
  for (int j = 0; j < kNumJoints; ++j) {
    if (!inMask(cmd.enable, j)) cmd.tau_Nm[j] = 0.0;  // zero torque where the drive is off, this cycle
    if (inMask(cmd.enable, j) && !inMask(passive_, j)) last_tau_Nm_[j] = cmd.tau_Nm[j];
    if (inMask(changed_, j)) {
      tau_at_change_Nm_[j] = cmd.tau_Nm[j] - (inMask(cmd.enable, j) ? probe_Nm_[j] : 0.0);
      unseen_impulse_Nms_[j] = 0.0;
    } else {
      unseen_impulse_Nms_[j] += (cmd.tau_Nm[j] - tau_at_change_Nm_[j]) * params_.period_s;
    }
  }
  fillRecord(cmd);
  if (recorder_ != nullptr) {
    recorder_->record(record_);
    if (hard_events > 0) recorder_->freeze(params_.flight_post_trigger_records);  // a no-op while one is pending
  }
  ++cycle_;
}

void ControlCycle::decide(int n, double t_s, bool zero_dead_torque) noexcept {
  feasibility_.t_s = t_s;
  feasibility_.last = InfeasibleReason::kNone;
  decision_ = modes_->onCycle(events_.data(), n, &feasibility_, qd_);
  if (decision_.mode_changed && decision_.cause == FaultCode::kTaskInfeasible) infeasible_reason_ = feasibility_.last;
  // The controller's passive set: the dead actuators, and while stopping the drives that are
  // disabled as well (no torque reaches those joints).
  const JointMask dead = stopping_ || decision_.safe_stop_started
                             ? static_cast<JointMask>(decision_.passive | decision_.unobservable)
                             : decision_.passive;
  if (dead != passive_) {
    const JointMask newly = static_cast<JointMask>(dead & ~passive_);
    applyPassive(dead);
    if (newly != kNoJoints && zero_dead_torque) {
      // The dead actuators delivered nothing since they died: the TDE must not count it.
      JointVec applied = out_.tau_Nm;
      for (int j = 0; j < kNumJoints; ++j) {
        if (inMask(dead, j)) applied[j] = 0.0;
      }
      controller_.setAppliedTorque(applied);
    }
  }
  if (decision_.safe_stop_started) {
    stopping_ = true;
    q_stop_ = q_;
    qd_stop_ = qd_;
  }
  // A stop brakes the joints it cannot drive: once their brakes have bitten they are at rest
  // instead of swinging, and the controller must drive the links beyond them accordingly
  // (re-applied every cycle: setPassive clears it).
  if (stopping_) controller_.setBraked(static_cast<JointMask>(decision_.braked & passive_));
}

void ControlCycle::holdUnobservable(CycleCommands& cmd) noexcept {
  const auto held = static_cast<JointMask>(decision_.holding & passive_);
  if (held == kNoJoints) {
    held_open_loop_ = kNoJoints;
    return;
  }
  if (params_.holding_model == nullptr) {
    for (int j = 0; j < kNumJoints; ++j) {
      if (inMask(held, j)) cmd.tau_Nm[j] = last_tau_Nm_[j];
    }
    return;
  }
  const ControlModel& m = *params_.holding_model;
  gravityTorques(m.chain(), q_, gravity_Nm_);
  massMatrix(m.chain(), q_, mass_kgm2_);
  for (int j = 0; j < kNumJoints; ++j) {
    if (!inMask(held, j)) continue;
    if (!inMask(held_open_loop_, j)) {
      // The hand-over starts: the joint's velocity is what its reading said last, plus what the
      // commands since then did to it (a frozen reading makes the controller push on unseen).
      predicted_qd_rad_s_[j] = trusted_qd_rad_s_[j] + (mass_kgm2_(j, j) > 0.0 ? unseen_impulse_Nms_[j] / mass_kgm2_(j, j) : 0.0);
    }
    // Brake at the torque limit (less gravity's share) until the model says the joint is at rest;
    // the last cycle's deceleration is cut to what is left, so the prediction ends at zero.
    const double v = predicted_qd_rad_s_[j];
    const double limit_Nm = m.model().limits[static_cast<std::size_t>(j)].torque_max_Nm;
    const double inertia = mass_kgm2_(j, j);
    double tau = gravity_Nm_[j];
    if (v != 0.0 && inertia > 0.0 && limit_Nm > std::abs(tau)) {
      const double a_max = (limit_Nm - std::abs(tau)) / inertia;
      const double a = std::min(a_max, std::abs(v) / params_.period_s);
      tau -= std::copysign(a * inertia, v);
      predicted_qd_rad_s_[j] = std::abs(v) <= a * params_.period_s ? 0.0 : v - std::copysign(a * params_.period_s, v);
    }
    cmd.tau_Nm[j] = tau;
  }
  held_open_loop_ = held;
}

void ControlCycle::fillRecord(const CycleCommands& cmd) noexcept {
  CycleRecord& r = record_;
  r.cycle = cycle_;
  r.t_s = t_s_;
  r.q_rad = q_;
  r.qd_rad_s = qd_;
  r.q_ref_rad = ref_.q_rad;
  r.tau_cmd_Nm = cmd.tau_Nm;
  for (int j = 0; j < kNumJoints; ++j) r.tau_meas_Nm[j] = drive_[static_cast<std::size_t>(j)].torque_Nm;
  if (const JointVec* tde = controller_.tdeEstimate_Nm()) r.tde_estimate_Nm = *tde;
  r.detector_signal = monitor_out_.torque_residual_Nm.cwiseMax(monitor_out_.effectiveness_Nm);
  r.mode = static_cast<std::uint8_t>(decision_.mode);
  r.passive = passive_;
  r.fault_code = static_cast<std::uint16_t>(first_fault_.code);
  r.fault_joint = static_cast<std::uint8_t>(first_fault_.joint + 1);
}

}  // namespace tdvdc::fw
