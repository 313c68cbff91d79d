// The joint-torque controller interface every control law implements (TD-VDC and the
// baselines), so they run on the same task layer, executive and plants.
//
// Real-time contract: reset() and setPassive() are O(1)-ish and, like step(), noexcept and
// allocation-free; parameters are fixed at construction. A controller keeps its own history
// (last applied torque, filters) in preallocated members.
#pragma once

#include <cstdint>

#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::fw {

// Bit j set (j the 0-based index of JointVec and FaultEvent::joint): joint j+1 of the paper.
// Used for the passive (dead-actuator) set and the drive enable / brake sets.
using JointMask = std::uint8_t;
inline constexpr JointMask kNoJoints = 0;
inline constexpr bool inMask(JointMask m, int j) noexcept { return ((m >> j) & 1u) != 0; }
inline constexpr int maskCount(JointMask m) noexcept {
  int n = 0;
  for (int j = 0; j < kNumJoints; ++j) n += inMask(m, j) ? 1 : 0;
  return n;
}

// Desired joint motion. For a passive joint the entries are ignored by every controller.
struct JointReference {
  JointVec q_rad = JointVec::Zero();
  JointVec qd_rad_s = JointVec::Zero();
  JointVec qdd_rad_s2 = JointVec::Zero();
};

struct ControlInput {
  JointVec q_rad = JointVec::Zero();     // measured position
  JointVec qd_rad_s = JointVec::Zero();  // measured velocity
  // The state estimator's acceleration (estimator kalman); qdd_valid false: none, a controller
  // that needs one differentiates qd_rad_s itself.
  JointVec qdd_rad_s2 = JointVec::Zero();
  bool qdd_valid = false;
  JointReference ref;
  double dt_s = 1e-4;  // measured time since the previous step (the TDE delay)
};

struct ControlOutput {
  JointVec tau_Nm = JointVec::Zero();           // command: saturated, 0 at passive joints
  JointVec tau_required_Nm = JointVec::Zero();  // before saturation
  JointMask saturated = kNoJoints;              // joints whose command was clamped
  double passive_required_torque_max_Nm = 0.0;  // max |required torque| at a passive joint
};

class Controller {
 public:
  virtual ~Controller() = default;
  [[nodiscard]] virtual const char* name() const noexcept = 0;
  // Starts from a measured state. tau_applied_Nm is what the arm was receiving (e.g. a
  // previous controller's last command) so the first step is bumpless.
  virtual void reset(const JointVec& q_rad, const JointVec& qd_rad_s, const JointVec& tau_applied_Nm) noexcept = 0;
  // From this step on, the joints in `passive` deliver no torque. O(1); re-seeds the history
  // (the passive joints' required motion starts from their own), so the switch is bumpless.
  virtual void setPassive(JointMask passive, const JointVec& q_rad, const JointVec& qd_rad_s) noexcept = 0;
  [[nodiscard]] virtual JointMask passive() const noexcept = 0;
  // From this step on, the passive joints in `braked` are held at rest by their brakes (a safe
  // stop brakes every joint it cannot drive, and says so once they have had brake_hold_s to
  // bite, docs/modes.md "Brakes"): a law that models the passive joints' free motion (Theorem 1,
  // collocated PFL) must take them as at rest instead. Bits outside passive() are ignored;
  // setPassive() and reset() clear it.
  virtual void setBraked(JointMask braked) noexcept = 0;
  virtual void step(const ControlInput& in, ControlOutput& out) noexcept = 0;

  // What the control cycle needs from a controller that estimates the arm's lumped dynamics by
  // time-delay estimation (TD-VDC); a controller without one keeps the defaults.
  // The estimate H_hat of the last step (the fault monitor's detector d, telemetry); nullptr: none.
  [[nodiscard]] virtual const JointVec* tdeEstimate_Nm() const noexcept { return nullptr; }
  // Overrides the memory of the torque the arm received over the last period: the probe added
  // to the command, or 0 at a joint whose actuator is known to have been dead. No-op without one.
  virtual void setAppliedTorque(const JointVec& /*tau_applied_Nm*/) noexcept {}
};

}  // namespace tdvdc::fw
