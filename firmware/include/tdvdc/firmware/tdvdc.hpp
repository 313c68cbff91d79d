// TD-VDC: virtual decomposition control whose rigid-link models are replaced by time-delay
// estimation (Faqihi et al. 2021; Cheikh et al. 2026), in the joint-level realisation
// "variant J" of docs/derivations.md §7, with the underactuated mode of the paper's Theorem 1 (§8).
//
// Per control period T (docs/derivations.md §7.1):
//   qdr = qd_d + L (q_d - q),  qddr = qdd_d + L (qd_d - qd)            required joint motion (2)
//   V_i, Vr_i, Ar_i, Am_i by the base-to-tip recursions of §3 (3)       Am uses qdd_hat = dqd / T
//   F*_r,i = Mbar_i Ar_i + K_i (Vr_i - V_i),  K_i = kv Mbar_i            link required net force (13)
//   tau_link = BWD(F*_r)                                                 tip-to-base recursion (6)/(7)
//   tau_joint = Imbar qddr + kj (qdr - qd) + xi_c tanh(qdr / eps)        joint subsystem (8)
//   H_hat = tau_applied(t - T) - BWD(Mbar_i Am_i) - Imbar qdd_hat - xi_c tanh(qdr(t - T) / eps)
//   tau = tau_link + tau_joint + H_hat                                   (9), TDE (14)/(17)/(18)
// with Mbar_i = gamma M_i(nominal), the full 6x6 spatial inertia (a diagonal one breaks the TDE
// condition on the UR10, §6), and gravity, Coriolis, friction and model error all lumped in H.
// The Coulomb term's value of the previous cycle is taken out of the TDE memory, so the term adds
// only what the delayed estimate cannot know: the jump of friction when a joint reverses.
//
// Passive joints P (Theorem 1, §8): their required torque must be zero, since a dead actuator
// delivers nothing. Every required torque is affine in qddr_P, tau = tau|0 + Mbar(q) E_P qddr_P, so
// qddr_P = -Mbar_PP^-1 tau_P|0 is solved in closed form (Mbar's passive columns by a recursion on
// the gamma-scaled model);
// the torques are then recomputed with that qddr_P, and the passive rows' residual is reported.
// qdr_P is integrated from the passive joints' measured velocity at the switch. The result is a
// model-free collocated partial feedback linearisation (the Schur complement of §8).
#pragma once

#include <cstdint>
#include <limits>

#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/controller.hpp"

namespace tdvdc::fw {

struct TdVdcParams {
  double period_s = 1e-4;       // nominal control period (filters); the TDE uses the measured dt
  double lambda_per_s = 20.0;   // required-velocity gain L (same as the baselines' surface slope)
  double gamma = 1.0;           // Mbar_i = gamma M_i(nominal), in (0, 2)
  double kv_per_s = 40.0;       // K_i = kv Mbar_i
  double kj_Nms_per_rad = 0.0;  // joint-side velocity gain (each joint's at most its cap below)
  // Per joint, the bound on kj from the joint-side loop's stability (kjCapRule_Nms_per_rad, set
  // by the assembly from the nominal inertia and the period; docs/controller.md "The joint-side
  // gain"); +inf: no bound. Joint j is driven with min(kj_Nms_per_rad, kj_cap_Nms_per_rad[j]).
  JointVec kj_cap_Nms_per_rad = JointVec::Constant(std::numeric_limits<double>::infinity());
  bool coulomb_compensation = true;        // the paper's xi_c sign(qdr) term of (8)
  double friction_smoothing_rad_s = 1e-3;  // sign(x) ~ tanh(x / eps)
  double tde_filter_hz = 0.0;       // first-order low-pass on H_hat; 0 = off
  // tde_filter_hz from the rule (kTdeFilterFraction of the slowest joint's Kalman bandwidth, set
  // by the assembly from the configured encoder and period; docs/controller.md). Needs kalman.
  bool tde_filter_auto = false;
  // Underactuated: after solving Theorem 1, recompute the torques by a full recursion (an
  // independent check, reported as ControlOutput::passive_required_torque_max_Nm) instead of the
  // exact linear correction (one link pass less). On in the simulated studies, off in `tdvdc run`.
  bool verify_theorem1 = true;
};

// The Ĥ cut-off rule (docs/controller.md "The Ĥ cut-off rule"), two limits, both measured on the
// robustness family: this fraction of the slowest joint's Kalman bandwidth (k_q̈ / T)^(1/3) / 2π
// (the q̈ noise the filter passes), ...
inline constexpr double kTdeFilterFraction = 0.75;
// ... and at most this fraction of the loop rate, cut-off × period (the TDE's loop delay).
inline constexpr double kTdeFilterPeriodFraction = 0.03;

// The joint-side gain rule (docs/controller.md "The joint-side gain"): k_j (qdr - qd) alone is a
// velocity loop on the joint's inertia J_j with a gain per period a = k_j T / J_j, closed through
// one period and the drive's latency; it stays damped for a <= this bound (measured on the
// robustness family; the loop with three periods of delay oscillates from a = 0.445).
inline constexpr double kJointLoopGainMax = 0.3;
// kJointLoopGainMax J_j / T per joint, J_j = mass_kgm2(j, j) (the nominal M(q) + I_m at the path's
// start). Throws std::invalid_argument for a period <= 0 or a diagonal entry <= 0.
JointVec kjCapRule_Nms_per_rad(const JointMat& mass_kgm2, double period_s);

// Throws std::invalid_argument naming the parameter, its value and the allowed range.
void validate(const TdVdcParams& params);

class TdVdcController : public Controller {
 public:
  // `model` is the controllers' model, shared (its gamma-scaled chain, Coulomb friction and
  // torque limits are used) and outliving the controller; its gamma must be params.gamma. Throws
  // std::invalid_argument on bad parameters.
  TdVdcController(const ControlModel& model, const TdVdcParams& params);

  [[nodiscard]] const char* name() const noexcept override { return "td_vdc"; }
  void reset(const JointVec& q_rad, const JointVec& qd_rad_s, const JointVec& tau_applied_Nm) noexcept override;
  void setPassive(JointMask passive, const JointVec& q_rad, const JointVec& qd_rad_s) noexcept override;
  [[nodiscard]] JointMask passive() const noexcept override { return passive_; }
  void setBraked(JointMask braked) noexcept override { braked_ = static_cast<JointMask>(braked & passive_); }
  void step(const ControlInput& in, ControlOutput& out) noexcept override;

  [[nodiscard]] const TdVdcParams& params() const noexcept { return params_; }
  // Overrides the TDE's memory of the torque the arm received over the last period, e.g. with
  // the drives' measured torque, or 0 at a joint whose actuator is known to have been dead.
  void setAppliedTorque(const JointVec& tau_applied_Nm) noexcept override;
  [[nodiscard]] const JointVec* tdeEstimate_Nm() const noexcept override { return &H_hat_; }
  // Diagnostics of the last step (data for the fault monitor and logs).
  [[nodiscard]] const JointVec& requiredVelocity_rad_s() const noexcept { return qdr_prev_; }
  [[nodiscard]] const JointVec& accelerationEstimate_rad_s2() const noexcept { return qdd_hat_; }
  // The joint-side gain each joint is driven with: min(kj_Nms_per_rad, kj_cap_Nms_per_rad[j]).
  [[nodiscard]] const JointVec& jointGains_Nms_per_rad() const noexcept { return kj_Nms_per_rad_; }

  // Required joint torques (link side + joint side, without the TDE term) for the given motion:
  // the map qddr -> tau is affine with slope Mbar(q) + Imbar. Exposed for the Theorem-1 tests.
  void requiredTorques(const JointVec& q, const JointVec& qd, const JointVec& qdr, const JointVec& qddr,
                       JointVec& tau_Nm) const noexcept;
  // The same link recursion with the rigid-body model terms a model-based VDC would use instead
  // of the TDE (docs/derivations.md §2, §4): F*_r,i = Mbar_i Ar_i + C_i(omega_i) Vr_i + G_i + K_i (Vr_i - V_i)
  // (Zhu's skew-symmetric C_i), plus Imbar qddr. With gamma = 1 and qdr = qd, qddr = qdd it is the
  // inverse dynamics of the nominal model: the cross-check of the recursion against MuJoCo.
  void modelBasedTorques(const JointVec& q, const JointVec& qd, const JointVec& qdr, const JointVec& qddr,
                         JointVec& tau_Nm) const noexcept;

 private:
  // Link part: BWD(Mbar_i (Ar_i + kv (Vr_i - V_i)))  and  BWD(Mbar_i Am_i).
  void linkPass(const JointVec& q, const JointVec& qd, const JointVec& qdr, const JointVec& qddr,
                const JointVec* qdd_meas, JointVec& tau_req, JointVec* tau_meas,
                bool model_terms = false) const noexcept;
  [[nodiscard]] double coulomb(double qdr) const noexcept;
  // Column p of Mbar(q) + Imbar, by one recursion over links p..6 (cheaper than a full CRBA).
  void inertiaColumn(const JointVec& q, int p, JointVec& col) const noexcept;

  TdVdcParams params_;
  const Chain* scaled_;  // the model's gamma-scaled chain (Mbar_i, Imbar)
  JointVec coulomb_Nm_;
  JointVec torque_max_Nm_;
  JointVec kj_Nms_per_rad_;  // per joint, capped
  double alpha_tde_ = 1.0;  // first-order filter gain (1 = no filtering)

  // History (preallocated, re-seeded by reset / setPassive).
  JointMask passive_ = kNoJoints;
  JointMask braked_ = kNoJoints;  // passive joints held by their brakes: at rest, not solved
  bool first_step_ = true;
  JointVec qd_last_ = JointVec::Zero();  // the measured velocity of the last step
  JointVec qd_prev_ = JointVec::Zero();
  JointVec qdd_hat_ = JointVec::Zero();
  JointVec tau_applied_prev_ = JointVec::Zero();
  JointVec qdr_prev_ = JointVec::Zero();
  JointVec qdr_passive_ = JointVec::Zero();  // integrated required velocity of passive joints
  JointVec H_hat_ = JointVec::Zero();
};

}  // namespace tdvdc::fw
