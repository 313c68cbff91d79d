// The mode machine: what the firmware does with a confirmed fault. Fully actuated ->
// underactuated (passive set) -> safe stop -> latched fault -> operator reset. docs/modes.md has
// the state diagram, the table of legal transitions with their triggers, the per-code policy,
// the safe-stop profile and the reset rule; tests/test_mode_machine.cpp checks them transition by
// transition.
//
// Real-time contract: onCycle(), operatorReset(), safeStopReference() and every accessor are
// noexcept, allocation-, lock- and I/O-free and O(events + joints). Status comes out as data
// (ModeDecision). The constructor validates the parameters and may throw std::invalid_argument.
// One thread: the control cycle owns the machine; an operator's reset request must be handed to
// that thread and applied there between two cycles.
//
// Nothing ever recovers by itself: the machine leaves kSafeStop only for kLatched, and leaves
// kLatched or kUnderactuated (towards fewer passive joints) only through operatorReset().
#pragma once

#include <array>
#include <cstdint>

#include "tdvdc/firmware/controller.hpp"
#include "tdvdc/firmware/fault_codes.hpp"
#include "tdvdc/firmware/fault_monitor.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::fw {

// The modes, with every legal transition out of each (anything not listed cannot happen).
// The numbers are stable: they go into the flight recorder (CycleRecord::mode).
enum class Mode : std::uint8_t {
  // All drives enabled, the Cartesian task on all joints. The start-up mode (reset()).
  //   -> kUnderactuated  an actuator fault on joint j, |passive| <= max_passive, task feasible
  //   -> kSafeStop       an unobservable joint, the task infeasible, |passive| > max_passive,
  //                      consecutive overruns, a bus error (any safe-stop code, see faultReaction)
  kFullyActuated = 0,
  // The joints of passive() have dead actuators: zero torque, drives disabled; the task runs on
  // the active joints (TD-VDC's underactuated mode).
  //   -> kUnderactuated  a further actuator fault while |passive| stays <= max_passive and the
  //                      task stays feasible (the passive set grows)
  //   -> kSafeStop       as from kFullyActuated (incl. a further actuator fault that makes
  //                      |passive| > max_passive)
  //   -> kFullyActuated  operatorReset() rejoining every passive joint (never by itself)
  kUnderactuated = 1,
  // Controlled stop (stop category 1 of IEC 60204-1): the active joints follow
  // safeStopReference(), braking from the first cycle, at rest within max_stop_time_s.
  //   -> kLatched        the stop ramp is over and every observable active joint is slower
  //                      than stopped_speed_rad_s
  //   (no reset, no return to a running mode)
  kSafeStop = 2,
  // Stopped and latched: every drive disabled and every holding brake engaged (the brakes hold
  // the arm where it stopped); nothing moves until an operator acts.
  //   -> kFullyActuated  operatorReset() leaving no passive joint
  //   -> kUnderactuated  operatorReset() leaving 1..max_passive passive joints
  //   (never by itself)
  kLatched = 3,
};

// "fully_actuated", "underactuated", "safe_stop", "latched"; "unknown" for other values.
const char* modeName(Mode mode) noexcept;

// What one confirmed fault does (the per-code policy of docs/modes.md).
enum class FaultReaction : std::uint8_t {
  kNone = 0,      // a warning (faultSeverity == kWarning): reported, nothing changes
  kPassive = 1,   // the joint's actuator is dead but its encoder is alive: the joint goes passive
  kSafeStop = 2,  // unobservable state or an infeasible task: controlled safe stop
};
FaultReaction faultReaction(FaultCode code) noexcept;
const char* reactionName(FaultReaction reaction) noexcept;  // "none", "passive", "safe_stop"
// True for the codes after which a joint's state is unknown (its feedback is lost or wrong):
// such a joint is excluded from the "arm stopped" test of the safe stop.
bool makesUnobservable(FaultCode code) noexcept;

// Per joint: what a dead actuator there does (ModeParams::on_actuator_fault).
enum class ActuatorFaultPolicy : std::uint8_t {
  kContinueIfFeasible = 0,  // passive joint, underactuated mode, if the FeasibilityCheck agrees
  kSafeStop = 1,            // always stop (e.g. a joint whose brake must never be left open)
};

// The task-feasibility question the machine asks for a candidate passive set (TaskFeasibility
// answers it in the executive, bound to the current time). Real-time: noexcept, O(1).
class FeasibilityCheck {
 public:
  virtual ~FeasibilityCheck() = default;
  [[nodiscard]] virtual bool feasible(JointMask passive) const noexcept = 0;
};

struct ModeParams {
  // Control period. Braking starts in the cycle the stop is decided, so the braking latency
  // after confirmation is at most one period; must be <= 24 ms.
  double period_s = 1e-4;
  // Minimum deceleration of the safe-stop ramp per joint. The ramp uses, per joint,
  // max(stop_decel_rad_s2[j], |qd_j| / max_stop_time_s), so it always ends within
  // max_stop_time_s; 6 rad/s^2 stops the UR10's base joints from their 2.09 rad/s (120 deg/s) in
  // 0.35 s and the wrists from 3.14 rad/s are stepped up to 3.14 / 0.4 = 7.9 rad/s^2.
  JointVec stop_decel_rad_s2 = JointVec::Constant(6.0);
  // The stop reference reaches zero speed at most this long after the stop begins. Together with
  // the one-period braking latency it must fit the 500 ms "arm stopped" bound:
  // max_stop_time_s + period_s <= 0.5 s. The default leaves ~0.1 s for the tracking lag.
  double max_stop_time_s = 0.4;
  // An active joint slower than this counts as stopped (safe stop -> latched).
  double stopped_speed_rad_s = 0.01;
  // How many passive joints the task can take. One more dead actuator means a safe stop.
  int max_passive = 1;
  // Brake hand-over (CiA 402's brake delay): a joint whose brake is requested stays enabled and
  // holding for this long, the time its spring-applied brake needs to bite, and is disabled only
  // then. Otherwise the arm is unheld between the request and the bite. Must cover the brakes'
  // engage time (UR: braking starts within 24 ms); 0 disables at once. In [0, 0.1] s.
  double brake_hold_s = 0.024;
  std::array<ActuatorFaultPolicy, kNumJoints> on_actuator_fault{};  // all kContinueIfFeasible
};

// Throws std::invalid_argument naming the parameter, the value and the allowed range.
void validate(const ModeParams& params);

// What the executive must do this cycle. Plain data.
struct ModeDecision {
  Mode mode = Mode::kFullyActuated;
  bool mode_changed = false;       // mode differs from the previous cycle's (or a reset's)
  JointMask passive = kNoJoints;        // dead-actuator set (zero torque, drive disabled)
  JointMask enable = kNoJoints;         // drives to keep enabled (every non-passive joint)
  JointMask unobservable = kNoJoints;   // joints whose feedback is lost or wrong
  // Joints whose holding brake must be engaged now: in kSafeStop the passive and unobservable
  // joints (nothing else can stop them), in kLatched every joint. Passive joints of
  // kUnderactuated stay free (the underactuated mode needs them to move).
  JointMask brake = kNoJoints;
  // Joints braking AND still enabled to hold until their brake bites (brake_hold_s after it was
  // requested); a subset of both enable and brake. Passive joints (no working actuator) never hold.
  JointMask holding = kNoJoints;
  // Joints whose brake has been requested for brake_hold_s (the time it is specified to bite
  // within): held at rest by it. A subset of brake.
  JointMask braked = kNoJoints;
  bool safe_stop_started = false;  // the stop begins this cycle: capture q, qd for the ramp
  FaultCode cause = FaultCode::kNone;  // the code that caused the last transition (kNone: reset)
};

class ModeMachine {
 public:
  explicit ModeMachine(const ModeParams& params);  // throws std::invalid_argument on bad params

  // Start-up state: kFullyActuated, nothing passive, no cause. Not a fault recovery (that is
  // operatorReset()); call it once before the first cycle or when the whole system restarts.
  void reset() noexcept;

  [[nodiscard]] Mode mode() const noexcept { return mode_; }
  [[nodiscard]] JointMask passive() const noexcept { return passive_; }
  [[nodiscard]] JointMask unobservable() const noexcept { return unobservable_; }
  [[nodiscard]] FaultCode cause() const noexcept { return cause_; }
  // The joint of cause() (0-based, FaultEvent::joint), -1 for none.
  [[nodiscard]] int causeJoint() const noexcept { return cause_joint_; }
  [[nodiscard]] const ModeParams& params() const noexcept { return params_; }

  // One control cycle: the faults the monitor (and the estimator / executive) confirmed this
  // cycle, the feasibility check for the resulting passive set (asked whenever a joint is
  // passive in a running mode; null = always feasible), and the measured joint velocities.
  // events may be null when count <= 0.
  ModeDecision onCycle(const FaultEvent* events, int count, const FeasibilityCheck* feasibility,
                       const JointVec& qd_rad_s) noexcept;
  ModeDecision onCycle(const MonitorOutput& monitor, const FeasibilityCheck* feasibility, const JointVec& qd_rad_s) noexcept {
    return onCycle(monitor.events.data(), monitor.count, feasibility, qd_rad_s);
  }
  // The same with a fixed answer for whatever passive set results (tests, simple set-ups).
  ModeDecision onCycle(const FaultEvent* events, int count, bool task_feasible, const JointVec& qd_rad_s) noexcept;
  ModeDecision onCycle(const MonitorOutput& monitor, bool task_feasible, const JointVec& qd_rad_s) noexcept {
    return onCycle(monitor.events.data(), monitor.count, task_feasible, qd_rad_s);
  }

  // The operator's explicit reset. Accepted only in kLatched (the arm is at rest) and in
  // kUnderactuated; refused (false, nothing changes) in kFullyActuated and kSafeStop. The joints
  // of `rejoin` that are passive are re-enabled; the mode becomes kFullyActuated if none stays
  // passive, else kUnderactuated. Refused too if that would leave more than max_passive passive
  // joints (from kLatched), or if nothing would change (kUnderactuated with no passive joint in
  // `rejoin`). On success the unobservable set and the stop are cleared, and the next
  // onCycle() enables the re-enabled joints' drives; the executive (ControlCycle::operatorReset)
  // re-seeds the controller (setPassive with the measured q, qd) and the task from the measured
  // state at the start of that cycle, so re-enabling is bumpless. The fault monitor reports each
  // fault once until its own reset(): reset it too.
  bool operatorReset(JointMask rejoin) noexcept;

  // The safe-stop reference. Per active joint j, a constant-deceleration ramp of the velocity
  // from qd_at_stop[j] to zero with a_j = max(stop_decel_rad_s2[j], |qd_at_stop[j]| /
  // max_stop_time_s), i.e. within T_j = |qd_at_stop[j]| / a_j <= max_stop_time_s; q, qd, qdd
  // are consistent (q and qd continuous; qdd is -sign(qd) a_j during the ramp, 0 after), and the
  // position is held afterwards. t_since_stop_s = 0 in the cycle the stop starts (braking from
  // the first cycle); negative or NaN t counts as 0. Passive joints get q_at_stop, 0, 0 (every
  // controller ignores them).
  void safeStopReference(const JointVec& q_at_stop, const JointVec& qd_at_stop, double t_since_stop_s,
                         JointReference& ref) const noexcept;
  // max_j T_j over the active joints (0 if none moves); <= max_stop_time_s.
  [[nodiscard]] double stopDuration_s(const JointVec& qd_at_stop) const noexcept;
  // Since the safe stop began (cycles x period); 0 outside kSafeStop / kLatched.
  [[nodiscard]] double timeSinceStop_s() const noexcept;
  // The velocities captured in the cycle the stop began (the ramp's start).
  [[nodiscard]] const JointVec& stopVelocity() const noexcept { return stop_qd_; }

 private:
  [[nodiscard]] JointMask activeMask() const noexcept;
  void enterSafeStop(FaultCode cause, int joint, const JointVec& qd_rad_s) noexcept;

  ModeParams params_;
  Mode mode_ = Mode::kFullyActuated;
  Mode reported_mode_ = Mode::kFullyActuated;  // the mode the last decision carried
  JointMask passive_ = kNoJoints;
  JointMask unobservable_ = kNoJoints;
  FaultCode cause_ = FaultCode::kNone;
  int cause_joint_ = -1;  // 0-based (FaultEvent::joint), -1 for none
  std::uint64_t stop_cycles_ = 0;
  // Brake hand-over: the joints whose brake was requested in the last decision, and for how many
  // cycles each has been requested.
  JointMask braking_ = kNoJoints;
  std::array<std::uint32_t, kNumJoints> brake_cycles_{};
  std::uint32_t hold_cycles_ = 0;  // ceil(brake_hold_s / period_s)
  double stop_duration_s_ = 0.0;
  JointVec stop_qd_ = JointVec::Zero();
};

}  // namespace tdvdc::fw
