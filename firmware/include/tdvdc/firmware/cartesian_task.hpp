// The Cartesian task: turns the desired flange path (CubicPath, fixed orientation) into joint
// references for the controllers, every cycle, allocation-free.
//
// Fully actuated: q_d = IK(p_d(t), R_d) on the branch nearest the previous sample,
// qd_d = J^-1 [v_d; 0], qdd_d = J^-1 ([a_d; 0] - Jdot qd_d).
//
// With passive joints P (actuators dead): only the position can still be held. The active
// joints' reference q_A is integrated by resolved rate on the 3 x n_A position Jacobian at the
// *measured* passive positions (the paper: "the passive joint position is incorporated into the
// inverse kinematics"):
//   qd_A = J_A^+ (v_d + k_p (p_d - p(q_A, q_P)) - J_P qd_P) + (I - J_A^+ J_A) (qd_nom + k_n (q_nom - q_A))
// with J_A^+ a damped pseudo-inverse and the redundancy of the remaining joints resolved by
// holding the original (fully actuated) IK joint path q_nom in the null space; without that
// feed-forward the reference of the joints above the passive one jumps at the fault
// (docs/derivations.md §16). qdd_A is the backward difference of qd_A, optionally low-pass filtered.
#pragma once

#include <stdexcept>
#include <string>

#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/controller.hpp"
#include "tdvdc/firmware/kinematics.hpp"
#include "tdvdc/firmware/reference_source.hpp"
#include "tdvdc/firmware/trajectory.hpp"

namespace tdvdc::fw {

struct CartesianTaskParams {
  double period_s = 1e-4;
  double position_gain_per_s = 50.0;  // k_p: the reference's own position-error feedback
  double null_gain_per_s = 10.0;      // k_n: pull towards the original joint path
  double damping_m = 1e-4;            // damped least squares: (J J^T + mu^2 I)^-1
  double passive_velocity_filter_hz = 0.0;  // low-pass on the measured passive velocities; 0 = off
  double acceleration_filter_hz = 0.0;      // low-pass on qdd_A; 0 = off
  double rejoin_settle_time_s = 1.0;        // startBlend(): the offset decays within ~this time
  // Soft start: > 0, the first reference after reset() starts at the measured state and joins the
  // path within this time (the same blend as a rejoin); 0, it starts on the path and the controller
  // closes the initial error by itself (the paper's convergence phase, Table 2's t_c).
  double start_settle_time_s = 0.0;
};

void validate(const CartesianTaskParams& params);

// The desired flange orientation must be a rotation: |R^T R - I| (Frobenius) <= this, det R > 0.
inline constexpr double kRotationTolerance = 1e-9;
[[nodiscard]] double orthonormalityError(const Mat3& R) noexcept;  // |R^T R - I|, Frobenius
[[nodiscard]] bool isRotationMatrix(const Mat3& R) noexcept;      // the test above, NaN-safe

// Set-up: the path leaves the workspace. Carries the waypoint the path was heading to (0: the
// start itself), the problem (where, and how far the wrist centre is) and the reach of the IK in
// numbers, so that a loader can report them at that waypoint. what() is "task: waypoint <k>:
// <problem>; allowed: points the IK solves with the flange orientation held: <allowed>".
class PathOutOfReach : public std::invalid_argument {
 public:
  PathOutOfReach(int waypoint, const std::string& problem, const std::string& allowed);
  [[nodiscard]] int waypoint() const noexcept { return waypoint_; }
  [[nodiscard]] const std::string& problem() const noexcept { return problem_; }
  [[nodiscard]] const std::string& allowed() const noexcept { return allowed_; }

 private:
  int waypoint_;
  std::string problem_;
  std::string allowed_;
};

class CartesianTask : public JointReferenceSource {
 public:
  // Set-up: throws std::invalid_argument if the model is not UR-like, the parameters are bad or
  // the orientation is not a rotation, and PathOutOfReach (an std::invalid_argument) if the path
  // leaves the workspace (checked by solving the IK along it every 1 ms).
  // `model` (the controllers' model) is shared and must outlive the task and its copies.
  CartesianTask(const ControlModel& model, const CubicPath& path, const Mat3& R_W_flange_desired,
                const JointVec& q_branch_guess_rad, const CartesianTaskParams& params);

  // Back to the start of the path (fully actuated, the IK branch of the guess).
  void reset() noexcept override;

  // The reference for time t. `passive` joints take their measured position and velocity.
  // Returns false (keeping the last reference) if the IK failed this cycle.
  bool update(double t_s, JointMask passive, const JointVec& q_meas_rad, const JointVec& qd_meas_rad_s,
              JointReference& ref) noexcept override;

  // Bumpless rejoin (after an operator reset): from the next update on, the reference starts at
  // this measured state and converges to the task's reference with a critically damped offset
  // (q and qd continuous), settling within rejoin_settle_time_s.
  void startBlend(const JointVec& q_meas_rad, const JointVec& qd_meas_rad_s) noexcept override;
  [[nodiscard]] bool blending() const noexcept { return blending_ || blend_pending_; }
  // No soft start from here on (reset() keeps it off): for a copy that sweeps the path itself at
  // set-up (the feasibility table, the TDE margin's poses), fed no measured state.
  void followPathOnly() noexcept { start_blend_omega_ = 0.0; }

  // The fully actuated IK joint path at the last update (the posture reference).
  [[nodiscard]] const JointReference& nominal() const noexcept { return nominal_; }
  // The desired flange position at the last update.
  [[nodiscard]] const PathSample& desired() const noexcept { return desired_; }
  [[nodiscard]] const Chain& chain() const noexcept { return *chain_; }
  [[nodiscard]] const JointVec& startJoints() const noexcept { return q_start_; }
  [[nodiscard]] double period_s() const noexcept { return params_.period_s; }

 private:
  bool nominalReference(double t_s) noexcept;
  bool compute(double t_s, JointMask passive, const JointVec& q_meas_rad, const JointVec& qd_meas_rad_s,
               JointReference& ref) noexcept;

  const Chain* chain_;  // the model's nominal chain
  UrInverseKinematics ik_;
  CubicPath path_;
  Mat3 R_d_;
  CartesianTaskParams params_;
  JointVec q_start_;
  double alpha_qd_p_ = 1.0;
  double alpha_qdd_ = 1.0;

  // State.
  PathSample desired_;
  JointReference nominal_;
  JointReference ref_;
  JointMask passive_ = kNoJoints;
  bool first_underactuated_ = true;
  JointVec qd_passive_filt_ = JointVec::Zero();
  JointVec qd_ref_prev_ = JointVec::Zero();
  double blend_omega_ = 6.6;        // the rejoin's
  double start_blend_omega_ = 0.0;  // the soft start's, 0: none
  double active_blend_omega_ = 6.6; // the blend under way
  bool first_update_ = true;        // the next update() is the first since reset()
  bool blend_pending_ = false;
  bool blending_ = false;
  JointVec blend_q_ = JointVec::Zero(), blend_qd_ = JointVec::Zero();
  JointVec offset_q_ = JointVec::Zero(), offset_qd_ = JointVec::Zero();
};

}  // namespace tdvdc::fw
