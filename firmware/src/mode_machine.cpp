#include "tdvdc/firmware/mode_machine.hpp"

#include "tdvdc/firmware/param_check.hpp"
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace tdvdc::fw {

namespace {

constexpr JointMask kAllJoints = static_cast<JointMask>((1u << kNumJoints) - 1u);
constexpr double kMaxBrakingLatency_s = 0.024;  // braking must start within 24 ms
constexpr double kMaxArmStop_s = 0.5;           // the arm must be stopped within 500 ms

void require(bool ok, const char* key, double v, const char* allowed) { requireParam("mode machine", ok, key, v, allowed); }

constexpr JointMask bit(int j) noexcept { return static_cast<JointMask>(1u << j); }
constexpr bool validJoint(int j) noexcept { return j >= 0 && j < kNumJoints; }

class FixedAnswer final : public FeasibilityCheck {
 public:
  explicit FixedAnswer(bool answer) : answer_(answer) {}
  [[nodiscard]] bool feasible(JointMask /*passive*/) const noexcept override { return answer_; }

 private:
  bool answer_;
};

}  // namespace

const char* modeName(Mode mode) noexcept {
  switch (mode) {
    case Mode::kFullyActuated: return "fully_actuated";
    case Mode::kUnderactuated: return "underactuated";
    case Mode::kSafeStop: return "safe_stop";
    case Mode::kLatched: return "latched";
  }
  return "unknown";
}

FaultReaction faultReaction(FaultCode code) noexcept {
  if (faultSeverity(code) == Severity::kWarning) return FaultReaction::kNone;
  switch (code) {
    case FaultCode::kDriveReportedFault:
    case FaultCode::kDriveEmcy:
    case FaultCode::kTorqueTrackingResidual:
    case FaultCode::kActuatorIneffective:
    case FaultCode::kDriveNotEnabled:  // the drive refuses to power its actuator; its encoder reports
      return FaultReaction::kPassive;
    default:
      // Every other hard fault (and any hard code added later until it gets its own row): the
      // state is unobservable or the task cannot be held -> stop.
      return FaultReaction::kSafeStop;
  }
}

const char* reactionName(FaultReaction reaction) noexcept {
  switch (reaction) {
    case FaultReaction::kNone: return "none";
    case FaultReaction::kPassive: return "passive";
    case FaultReaction::kSafeStop: return "safe_stop";
  }
  return "unknown";
}

bool makesUnobservable(FaultCode code) noexcept {
  switch (code) {
    case FaultCode::kFeedbackStale:
    case FaultCode::kHeartbeatTimeout:
    case FaultCode::kBootTimeout:
    case FaultCode::kBusError:
    case FaultCode::kBusOff:
    case FaultCode::kLinkDown:
    case FaultCode::kNodeIdConflict:     // two nodes' frames under one ID: neither can be trusted
    case FaultCode::kUnexpectedBootUp:   // the drive restarted: its state and its enable are gone
    case FaultCode::kEncoderFrozen:
    case FaultCode::kEncoderJump:
      return true;
    default:
      return false;
  }
}

void validate(const ModeParams& p) {
  require(p.period_s > 0.0 && p.period_s <= kMaxBrakingLatency_s, "period_s", p.period_s,
          "a period in (0, 0.024] s (braking starts in the first cycle and must start within 24 ms)");
  for (int j = 0; j < kNumJoints; ++j) {
    require(p.stop_decel_rad_s2[j] > 0.0, "stop_decel_rad_s2", p.stop_decel_rad_s2[j],
            "a deceleration > 0 rad/s^2 per joint");
  }
  require(p.max_stop_time_s > 0.0 && p.max_stop_time_s + p.period_s <= kMaxArmStop_s, "max_stop_time_s",
          p.max_stop_time_s,
          "a time in (0, 0.5 s - period_s] (braking latency + ramp must fit the 500 ms stop bound)");
  require(p.stopped_speed_rad_s > 0.0 && p.stopped_speed_rad_s <= 0.1, "stopped_speed_rad_s", p.stopped_speed_rad_s,
          "a speed in (0, 0.1] rad/s");
  require(p.max_passive >= 0 && p.max_passive <= kNumJoints - 1, "max_passive", p.max_passive,
          "an integer in [0, 5] (at least one joint must stay active)");
  require(p.brake_hold_s >= 0.0 && p.brake_hold_s <= 0.1, "brake_hold_s", p.brake_hold_s,
          "a time in [0, 0.1] s (at least the brakes' engage time; UR: within 24 ms)");
}

ModeMachine::ModeMachine(const ModeParams& params) : params_(params) {
  validate(params_);
  hold_cycles_ = static_cast<std::uint32_t>(std::ceil(params_.brake_hold_s / params_.period_s - 1e-9));
  reset();
}

void ModeMachine::reset() noexcept {
  mode_ = Mode::kFullyActuated;
  reported_mode_ = Mode::kFullyActuated;
  passive_ = kNoJoints;
  unobservable_ = kNoJoints;
  cause_ = FaultCode::kNone;
  cause_joint_ = -1;
  stop_cycles_ = 0;
  stop_duration_s_ = 0.0;
  stop_qd_.setZero();
  braking_ = kNoJoints;
  brake_cycles_.fill(0);
}

JointMask ModeMachine::activeMask() const noexcept { return static_cast<JointMask>(~passive_ & kAllJoints); }

double ModeMachine::timeSinceStop_s() const noexcept {
  if (mode_ != Mode::kSafeStop && mode_ != Mode::kLatched) return 0.0;
  return static_cast<double>(stop_cycles_) * params_.period_s;
}

double ModeMachine::stopDuration_s(const JointVec& qd_at_stop) const noexcept {
  double t = 0.0;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive_, j)) continue;
    const double v = std::abs(qd_at_stop[j]);
    if (!std::isfinite(v)) {
      t = std::max(t, params_.max_stop_time_s);
      continue;
    }
    const double a = std::max(params_.stop_decel_rad_s2[j], v / params_.max_stop_time_s);
    t = std::max(t, std::min(v / a, params_.max_stop_time_s));
  }
  return t;
}

void ModeMachine::safeStopReference(const JointVec& q_at_stop, const JointVec& qd_at_stop, double t_since_stop_s,
                                    JointReference& ref) const noexcept {
  const double t = t_since_stop_s > 0.0 ? t_since_stop_s : 0.0;  // also maps NaN to 0
  for (int j = 0; j < kNumJoints; ++j) {
    const double q0 = q_at_stop[j];
    const double v0 = std::isfinite(qd_at_stop[j]) ? qd_at_stop[j] : 0.0;  // unknown speed: hold
    if (inMask(passive_, j) || v0 == 0.0) {
      ref.q_rad[j] = q0;
      ref.qd_rad_s[j] = 0.0;
      ref.qdd_rad_s2[j] = 0.0;
      continue;
    }
    const double speed = std::abs(v0);
    const double a = std::max(params_.stop_decel_rad_s2[j], speed / params_.max_stop_time_s);
    const double sign = v0 > 0.0 ? 1.0 : -1.0;
    const double t_end = speed / a;
    if (t < t_end) {
      ref.q_rad[j] = q0 + v0 * t - 0.5 * sign * a * t * t;
      ref.qd_rad_s[j] = v0 - sign * a * t;
      ref.qdd_rad_s2[j] = -sign * a;
    } else {
      ref.q_rad[j] = q0 + 0.5 * v0 * t_end;  // the stopping distance v0^2 / (2a), signed
      ref.qd_rad_s[j] = 0.0;
      ref.qdd_rad_s2[j] = 0.0;
    }
  }
}

void ModeMachine::enterSafeStop(FaultCode cause, int joint, const JointVec& qd_rad_s) noexcept {
  mode_ = Mode::kSafeStop;
  cause_ = cause;
  cause_joint_ = joint;
  stop_cycles_ = 0;
  stop_qd_ = qd_rad_s;
  stop_duration_s_ = stopDuration_s(qd_rad_s);
}

ModeDecision ModeMachine::onCycle(const FaultEvent* events, int count, bool task_feasible,
                                  const JointVec& qd_rad_s) noexcept {
  const FixedAnswer answer(task_feasible);
  return onCycle(events, count, &answer, qd_rad_s);
}

ModeDecision ModeMachine::onCycle(const FaultEvent* events, int count, const FeasibilityCheck* feasibility,
                                  const JointVec& qd_rad_s) noexcept {
  ModeDecision d;
  const bool was_stopping = mode_ == Mode::kSafeStop || mode_ == Mode::kLatched;
  if (was_stopping) ++stop_cycles_;

  // 1. The events: passive set and unobservable set first, then one mode decision.
  FaultCode stop_cause = FaultCode::kNone;
  int stop_joint = -1;
  FaultCode passive_cause = FaultCode::kNone;
  int passive_joint = -1;
  JointMask newly = kNoJoints;
  if (events == nullptr) count = 0;
  for (int i = 0; i < count; ++i) {
    const FaultEvent& e = events[i];
    const FaultReaction r = faultReaction(e.code);
    const bool joint_ok = validJoint(e.joint);
    if (r == FaultReaction::kNone) continue;
    if (r == FaultReaction::kPassive) {
      if (!joint_ok) {
        // An actuator fault without a (valid) joint: we cannot tell which drive to disable.
        if (stop_cause == FaultCode::kNone) {
          stop_cause = e.code;
          stop_joint = e.joint;
        }
        continue;
      }
      if (inMask(passive_, e.joint)) continue;  // already passive: nothing new
      passive_ = static_cast<JointMask>(passive_ | bit(e.joint));
      newly = static_cast<JointMask>(newly | bit(e.joint));
      if (passive_cause == FaultCode::kNone) {
        passive_cause = e.code;
        passive_joint = e.joint;
      }
      const bool must_stop = maskCount(passive_) > params_.max_passive ||
                             params_.on_actuator_fault[static_cast<std::size_t>(e.joint)] == ActuatorFaultPolicy::kSafeStop;
      if (must_stop && stop_cause == FaultCode::kNone) {
        stop_cause = e.code;
        stop_joint = e.joint;
      }
      continue;
    }
    // FaultReaction::kSafeStop
    if (makesUnobservable(e.code)) {
      unobservable_ = static_cast<JointMask>(unobservable_ | (joint_ok ? bit(e.joint) : kAllJoints));
    }
    if (stop_cause == FaultCode::kNone) {
      stop_cause = e.code;
      stop_joint = e.joint;
    }
  }

  // 2. The mode.
  switch (mode_) {
    case Mode::kFullyActuated:
    case Mode::kUnderactuated:
      if (stop_cause != FaultCode::kNone) {
        enterSafeStop(stop_cause, stop_joint, qd_rad_s);
        d.safe_stop_started = true;
      } else if (feasibility != nullptr && !feasibility->feasible(passive_)) {
        enterSafeStop(FaultCode::kTaskInfeasible, newly != kNoJoints ? passive_joint : -1, qd_rad_s);
        d.safe_stop_started = true;
      } else if (newly != kNoJoints) {
        mode_ = Mode::kUnderactuated;
        cause_ = passive_cause;
        cause_joint_ = passive_joint;
      }
      break;
    case Mode::kSafeStop: {
      if (newly != kNoJoints) stop_duration_s_ = stopDuration_s(stop_qd_);  // fewer joints to stop
      const double t = static_cast<double>(stop_cycles_) * params_.period_s;
      bool stopped = t + 1e-9 >= stop_duration_s_;
      const JointMask observed = static_cast<JointMask>(activeMask() & ~unobservable_);
      for (int j = 0; j < kNumJoints && stopped; ++j) {
        if (inMask(observed, j) && !(std::abs(qd_rad_s[j]) < params_.stopped_speed_rad_s)) stopped = false;
      }
      if (stopped) mode_ = Mode::kLatched;  // the cause stays the fault that started the stop
      break;
    }
    case Mode::kLatched:
      break;
  }

  d.mode = mode_;
  d.mode_changed = mode_ != reported_mode_;
  reported_mode_ = mode_;
  d.passive = passive_;
  d.unobservable = unobservable_;
  switch (mode_) {
    case Mode::kFullyActuated:
    case Mode::kUnderactuated:
      d.enable = activeMask();
      d.brake = kNoJoints;
      break;
    case Mode::kSafeStop:
      d.enable = static_cast<JointMask>(activeMask() & ~unobservable_);
      d.brake = static_cast<JointMask>(passive_ | unobservable_);
      break;
    case Mode::kLatched:
      d.enable = kNoJoints;  // the brakes hold the arm
      d.brake = kAllJoints;
      break;
  }
  // 3. Brake hand-over: a joint whose actuator works keeps holding until its brake has had
  // brake_hold_s to bite, then its drive is disabled.
  for (int j = 0; j < kNumJoints; ++j) {
    auto& n = brake_cycles_[static_cast<std::size_t>(j)];
    n = inMask(d.brake, j) ? (inMask(braking_, j) ? std::min(n + 1, hold_cycles_ + 1) : 0) : 0;
  }
  braking_ = d.brake;
  for (int j = 0; j < kNumJoints; ++j) {
    if (!inMask(d.brake, j)) continue;
    if (brake_cycles_[static_cast<std::size_t>(j)] >= hold_cycles_) {
      d.braked = static_cast<JointMask>(d.braked | bit(j));
    } else if (!inMask(passive_, j)) {
      d.holding = static_cast<JointMask>(d.holding | bit(j));
    }
  }
  d.enable = static_cast<JointMask>(d.enable | d.holding);
  d.cause = cause_;
  return d;
}

bool ModeMachine::operatorReset(JointMask rejoin) noexcept {
  rejoin = static_cast<JointMask>(rejoin & kAllJoints);
  const JointMask rejoined = static_cast<JointMask>(passive_ & rejoin);
  const JointMask remaining = static_cast<JointMask>(passive_ & ~rejoin);
  if (mode_ == Mode::kLatched) {
    if (maskCount(remaining) > params_.max_passive) return false;
  } else if (mode_ == Mode::kUnderactuated) {
    if (rejoined == kNoJoints) return false;
  } else {
    return false;  // kFullyActuated: nothing to reset; kSafeStop: never while stopping
  }
  passive_ = remaining;
  unobservable_ = kNoJoints;
  mode_ = remaining == kNoJoints ? Mode::kFullyActuated : Mode::kUnderactuated;
  cause_ = FaultCode::kNone;
  cause_joint_ = -1;
  stop_cycles_ = 0;
  stop_duration_s_ = 0.0;
  stop_qd_.setZero();
  braking_ = kNoJoints;
  brake_cycles_.fill(0);
  return true;
}

}  // namespace tdvdc::fw
