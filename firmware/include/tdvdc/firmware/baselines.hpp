// The baseline joint-torque controllers TD-VDC is compared with. All three run on the controllers'
// nominal model (hats below), use e = q_d - q, and obey the real-time contract of controller.hpp.
//
// SmcPflcController ("smc_pflc"), docs/derivations.md §9 (starting values §11):
//   s = de + lambda e,  v = qdd_d + lambda de + K s + eta sat(s / phi)   (boundary-layer SMC).
//   Fully actuated:   tau = M^(q) v + h^(q, qd),   h^ = inverseDynamics(q, qd, 0) (Coriolis+gravity).
//   Passive set P, active set A: collocated partial feedback linearisation (Spong 1994, §9):
//     tau_A = M~ v_A + h~,  M~ = M_AA - M_AP M_PP^-1 M_PA,  h~ = h_A - M_AP M_PP^-1 h_P,  tau_P = 0,
//   so that on the nominal model qdd_A = v_A and ds_A = -K s_A - eta sat(s_A / phi). The passive
//   joints are not tracked (§9 recommendation, §13.4, §13.10).
// ComputedTorqueController ("ctc"): the same structure with v = qdd_d + Kd de + Kp e, i.e.
//   ddot e + Kd de + Kp e = 0 on the nominal model (collocated PFL with passive joints).
// PdGravityController ("pd_g"): tau = Kp e + Kd de + g^(q) on the active joints, 0 at passive ones.
//
// Friction feed-forward (SMC and CTC, on by default; the TD-VDC controller uses the same term so the
// comparison is fair): on active joints tau += xi_c tanh(qd_r / eps) with xi_c the nominal Coulomb
// friction (model.drives[j].coulomb_friction_Nm) and qd_r the required velocity: qd_d + lambda e for
// SMC, qd_d + (Kp / Kd) e for CTC (the slope of CTC's implicit surface de + (Kp / Kd) e).
//
// Output (all three): tau_required_Nm = the law's torque (0 at passive joints); tau_Nm = that
// clamped to +-limits[j].torque_max_Nm (0 at passive joints; a non-finite required torque gives 0
// and is reported as saturated); saturated = joints whose command differs from the required
// torque; passive_required_torque_max_Nm = 0 (these laws never require torque at a passive joint).
//
// State: only the passive mask. reset() clears it (fully actuated, as TdVdcController::reset does;
// the caller re-applies setPassive), setPassive() replaces it (bits above joint 6 are ignored).
// With every joint passive the output is zero.
#pragma once

#include <array>

#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/controller.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::fw {

struct SmcPflcParams {
  double lambda_per_s = 20.0;               // sliding-surface slope, > 0
  double k_per_s = 40.0;                    // proportional reaching gain, >= 0
  double eta_rad_s2 = 5.0;                  // switching gain, >= 0
  double phi_rad_s = 0.05;                  // boundary layer, > 0
  bool friction_compensation = true;        // nominal Coulomb feed-forward on active joints
  double friction_smoothing_rad_s = 1e-3;   // eps of tanh(qd_r / eps), > 0
};

struct ComputedTorqueParams {
  double kp_per_s2 = 400.0;                 // >= 0
  double kd_per_s = 40.0;                   // > 0 (Kd = 0 is not asymptotically stable)
  bool friction_compensation = true;
  double friction_smoothing_rad_s = 1e-3;   // > 0
};

struct PdGravityParams {
  JointVec kp_Nm_per_rad = JointVec(4000.0, 4000.0, 2000.0, 400.0, 400.0, 50.0);  // each >= 0
  JointVec kd_Nms_per_rad = JointVec(200.0, 200.0, 100.0, 10.0, 10.0, 1.0);       // each >= 0
};

namespace detail {

// What the three baselines share: the nominal chain, limits and friction, the passive mask, and
// the clamping of the required torque into the output.
class BaselineBase : public Controller {
 public:
  void reset(const JointVec& q_rad, const JointVec& qd_rad_s, const JointVec& tau_applied_Nm) noexcept override;
  void setPassive(JointMask passive, const JointVec& q_rad, const JointVec& qd_rad_s) noexcept override;
  [[nodiscard]] JointMask passive() const noexcept override { return passive_; }
  void setBraked(JointMask braked) noexcept override { braked_ = static_cast<JointMask>(braked & passive_); }

 protected:
  // `model` is shared and must outlive the controller.
  explicit BaselineBase(const ControlModel& model);

  // tau_required -> out (zero at passive joints, clamp, mask).
  void finish(const JointVec& tau_required_Nm, ControlOutput& out) const noexcept;
  // Computed torque on the nominal model with the commanded active accelerations v_A (entries of v
  // at passive joints are ignored): M v + h when fully actuated, collocated PFL otherwise. The
  // result is 0 at passive joints.
  void pflTorque(const JointVec& q_rad, const JointVec& qd_rad_s, const JointVec& v_rad_s2,
                 JointVec& tau_Nm) const noexcept;
  // Adds xi_c tanh(qd_r / eps) on the active joints.
  void addFrictionFeedForward(const JointVec& qd_r_rad_s, double eps_rad_s, JointVec& tau_Nm) const noexcept;

  const Chain* chain_;  // the model's nominal chain
  JointVec torque_max_Nm_ = JointVec::Zero();
  JointVec coulomb_Nm_ = JointVec::Zero();
  JointMask passive_ = kNoJoints;
  JointMask braked_ = kNoJoints;  // passive joints held by their brakes: qdd = 0, not solved
};

}  // namespace detail

class SmcPflcController : public detail::BaselineBase {
 public:
  // Throws std::invalid_argument naming the parameter, its value and the allowed range.
  SmcPflcController(const ControlModel& nominal_model, const SmcPflcParams& params);
  [[nodiscard]] const char* name() const noexcept override { return "smc_pflc"; }
  void step(const ControlInput& in, ControlOutput& out) noexcept override;
  [[nodiscard]] const SmcPflcParams& params() const noexcept { return p_; }

 private:
  SmcPflcParams p_;
};

class ComputedTorqueController : public detail::BaselineBase {
 public:
  ComputedTorqueController(const ControlModel& nominal_model, const ComputedTorqueParams& params);
  [[nodiscard]] const char* name() const noexcept override { return "ctc"; }
  void step(const ControlInput& in, ControlOutput& out) noexcept override;
  [[nodiscard]] const ComputedTorqueParams& params() const noexcept { return p_; }

 private:
  ComputedTorqueParams p_;
};

class PdGravityController : public detail::BaselineBase {
 public:
  PdGravityController(const ControlModel& nominal_model, const PdGravityParams& params);
  [[nodiscard]] const char* name() const noexcept override { return "pd_g"; }
  void step(const ControlInput& in, ControlOutput& out) noexcept override;
  [[nodiscard]] const PdGravityParams& params() const noexcept { return p_; }

 private:
  PdGravityParams p_;
};

}  // namespace tdvdc::fw
