// One control cycle of the firmware, between the bus read and the bus write:
//   estimate  measured velocity filter, the Cartesian task's joint reference (or the safe-stop
//             ramp), the passive set;
//   control   the controller's step;
//   monitor   the fault monitor, the mode machine (with the task-feasibility check bound to
//             this cycle's time) and the reaction, in the same cycle: zero torque, disable and
//             (per mode) brake at the faulted drives, the controller's passive set and TDE
//             memory re-seeded, the safe-stop ramp captured; the flight recorder fed (and frozen
//             on a fault); the cycle's record (CycleRecord, for the flight recorder and
//             telemetry) filled, here and nowhere else.
// The stages are separate calls so that the executive can time each; step() runs all three.
// The bus side (read: DriveSample per joint; write: CycleCommands) stays with the caller, so
// firmware/ needs no HAL type.
//
// Real-time contract: every method but the constructor is noexcept, allocation-, lock- and
// I/O-free. Everything it uses is owned by the caller and set up before the first cycle.
#pragma once

#include <array>
#include <optional>

#include "tdvdc/firmware/reference_source.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/controller.hpp"
#include "tdvdc/firmware/fault_monitor.hpp"
#include "tdvdc/firmware/flight_recorder.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/firmware/state_estimator.hpp"
#include "tdvdc/firmware/task_feasibility.hpp"

namespace tdvdc::fw {

struct ControlCycleParams {
  double period_s = 1e-4;
  double velocity_filter_hz = 0.0;  // first-order low-pass on measured velocity (0 = off), lowpass only
  // The joint state estimator (state_estimator.hpp). kalman: q̇ and q̈ from the encoder positions
  // by the Kalman filter (velocity_filter_hz unused), q̈ passed to the controller.
  EstimatorParams estimator;
  JointVec estimator_jerk_rad_s3 = JointVec::Ones();  // kalman: the rule's jerk scale per joint
  // Records the flight recorder keeps after the fault that froze it (the aftermath).
  std::size_t flight_post_trigger_records = 5000;
  // The brake hand-over of a joint the controller no longer drives (an unobservable joint in a
  // safe stop, ModeDecision::holding), open loop since its reading cannot be trusted: from this
  // model, a deceleration at the joint's torque limit from its last trusted velocity until the
  // model predicts rest, then gravity at the last measured pose (docs/modes.md, "Brake
  // hand-over"). Null: the joint holds the last torque commanded to it.
  const ControlModel* holding_model = nullptr;
};

// What goes to the drives this cycle.
struct CycleCommands {
  JointVec tau_Nm = JointVec::Zero();
  JointMask enable = kNoJoints;
  JointMask brake = kNoJoints;
  // Set in the one cycle after an accepted operator reset: the drives see a rising edge of their
  // fault-reset bit (CiA 402 controlword bit 7), which clears a latched drive fault.
  JointMask fault_reset = kNoJoints;
};

using DriveSamples = std::array<DriveSample, kNumJoints>;

class ControlCycle {
 public:
  // monitor and modes: both, neither (nothing is detected; faults can only be announced with
  // forcePassive, the paper's known-instant switch), or modes alone (known instant, checked: an
  // announced fault goes to the mode machine, whose feasibility check decides between
  // underactuated and a safe stop, in the cycle it is announced). feasibility and recorder are
  // optional. Throws std::invalid_argument for a monitor without modes.
  ControlCycle(Controller& controller, JointReferenceSource& task, FaultMonitor* monitor, ModeMachine* modes,
               const TaskFeasibility* feasibility, FlightRecorder* recorder, const ControlCycleParams& params);

  // Start from the first sample: every controller, filter and machine back to start-up.
  void reset(const DriveSamples& first) noexcept;
  // The paper's known-instant switch: these joints' actuators are dead from the next cycle on
  // (with modes alone: reported to the mode machine then, as a drive-reported fault).
  void forcePassive(JointMask passive) noexcept;
  // The operator's explicit reset (ModeMachine::operatorReset: accepted in latched and
  // underactuated only). On success, from the next cycle: the `rejoin` joints are re-enabled,
  // brakes released, the stop is over, the monitor starts afresh, and the task's reference
  // starts at the measured state and converges to the path (CartesianTask::startBlend), so the
  // re-enable is bumpless. Call between two cycles, on the cycle's thread.
  bool operatorReset(JointMask rejoin) noexcept;

  void estimate(const DriveSamples& drive, double t_s, double dt_s) noexcept;
  void control() noexcept;
  // extra_events: faults found outside the monitor this cycle (the bus's, the executive's
  // overruns). drives_off: the watchdog has tripped: every drive gets zero torque, disable and
  // brake, whatever the mode machine decided (recovery is an operator's restart).
  void monitor(CycleCommands& out, const FaultEvent* extra_events = nullptr, int extra_count = 0,
               bool drives_off = false) noexcept;
  void step(const DriveSamples& drive, double t_s, double dt_s, CycleCommands& out) noexcept {
    estimate(drive, t_s, dt_s);
    control();
    monitor(out);
  }

  [[nodiscard]] const JointVec& q() const noexcept { return q_; }
  [[nodiscard]] const JointVec& qd() const noexcept { return qd_; }
  // The estimator's acceleration (kalman; zero with lowpass, which leaves q̈ to the controller).
  [[nodiscard]] const JointVec& qdd() const noexcept { return qdd_; }
  [[nodiscard]] EstimatorKind estimatorKind() const noexcept { return params_.estimator.kind; }
  [[nodiscard]] const JointReference& reference() const noexcept { return ref_; }
  [[nodiscard]] const ControlOutput& controlOutput() const noexcept { return out_; }
  [[nodiscard]] const MonitorOutput& monitorOutput() const noexcept { return monitor_out_; }
  [[nodiscard]] const ModeDecision& decision() const noexcept { return decision_; }
  [[nodiscard]] JointMask passive() const noexcept { return passive_; }
  [[nodiscard]] Mode mode() const noexcept { return decision_.mode; }
  [[nodiscard]] bool stopping() const noexcept { return stopping_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycle_; }
  // The first hard fault confirmed (by the monitor, the executive or the bus), kNone if none yet.
  // Warnings (Severity::kWarning) never take this slot nor freeze the flight recorder.
  [[nodiscard]] const FaultEvent& firstFault() const noexcept { return first_fault_; }
  // Warning events seen since the last reset (counted, passed to the mode machine, which ignores them).
  [[nodiscard]] std::uint64_t warnings() const noexcept { return warnings_; }
  [[nodiscard]] InfeasibleReason infeasibleReason() const noexcept { return infeasible_reason_; }
  // The last cycle's record (after monitor()): what the flight recorder got, for telemetry.
  [[nodiscard]] const CycleRecord& record() const noexcept { return record_; }

 private:
  class BoundFeasibility final : public FeasibilityCheck {
   public:
    const TaskFeasibility* table = nullptr;
    double t_s = 0.0;
    mutable InfeasibleReason last = InfeasibleReason::kNone;
    [[nodiscard]] bool feasible(JointMask passive) const noexcept override {
      return table == nullptr || table->feasible(passive, t_s, &last);
    }
  };

  void applyPassive(JointMask passive) noexcept;
  // The mode machine on this cycle's first n events_ (feasibility at t_s), and its decision_
  // carried out: the controller's passive set (the TDE told that newly dead actuators delivered
  // nothing when `zero_dead_torque`), the safe-stop capture.
  void decide(int n, double t_s, bool zero_dead_torque) noexcept;
  void fillRecord(const CycleCommands& cmd) noexcept;

  Controller& controller_;
  JointReferenceSource& task_;  // the Cartesian task (or a test's joint motion)
  FaultMonitor* monitor_;
  ModeMachine* modes_;
  FlightRecorder* recorder_;
  ControlCycleParams params_;
  double alpha_v_ = 1.0;
  BoundFeasibility feasibility_;

  // State.
  std::uint64_t cycle_ = 0;
  double t_s_ = 0.0;
  double dt_s_ = 1e-4;
  DriveSamples drive_{};
  JointVec q_ = JointVec::Zero();
  JointVec qd_ = JointVec::Zero();
  JointVec qdd_ = JointVec::Zero();
  std::optional<JointStateEstimator> kalman_;  // estimator kalman only
  JointReference ref_;
  ControlOutput out_;
  MonitorOutput monitor_out_;
  ModeDecision decision_;
  JointMask passive_ = kNoJoints;
  JointMask forced_ = kNoJoints;
  bool stopping_ = false;
  bool rejoin_pending_ = false;
  bool fault_reset_pending_ = false;
  std::uint64_t warnings_ = 0;
  // Brake hand-over (holdUnobservable): the last torque each joint's drive was commanded while
  // driven; each joint's velocity at its last sample whose position changed (what a frozen or
  // silent encoder said last); the model's predicted velocity of a joint held open loop.
  JointVec last_tau_Nm_ = JointVec::Zero();
  JointVec trusted_qd_rad_s_ = JointVec::Zero();
  JointVec prev_q_rad_ = JointVec::Zero();
  JointVec predicted_qd_rad_s_ = JointVec::Zero();
  // Since each joint's reading last changed: the torque commanded then, and the integral of the
  // commands' departure from it [N m s] (what the drive did to the joint while nobody saw it).
  JointVec tau_at_change_Nm_ = JointVec::Zero();
  JointVec unseen_impulse_Nms_ = JointVec::Zero();
  // This cycle's probe torque (in the command): the reference torque at a change excludes it, as the
  // probe was accelerating the joint then; with it, a frozen reading's run would integrate the
  // probe's value at that instant as if it were a departure (a 4 N m wrist-3 probe: ~5 rad/s).
  JointVec probe_Nm_ = JointVec::Zero();
  JointMask changed_ = kNoJoints;  // joints whose reading changed in this cycle's sample
  JointMask held_open_loop_ = kNoJoints;
  JointVec gravity_Nm_ = JointVec::Zero();  // workspace
  JointMat mass_kgm2_ = JointMat::Zero();    // workspace
  void holdUnobservable(CycleCommands& cmd) noexcept;
  JointVec q_stop_ = JointVec::Zero();
  JointVec qd_stop_ = JointVec::Zero();
  FaultEvent first_fault_;
  InfeasibleReason infeasible_reason_ = InfeasibleReason::kNone;
  CycleRecord record_;
  // The monitor's events plus those from outside: up to two per joint from the bus, and the
  // executive's.
  static constexpr int kMaxEvents = MonitorOutput::kMaxEvents + 2 * kNumJoints + 2;
  std::array<FaultEvent, kMaxEvents> events_{};
};

}  // namespace tdvdc::fw
