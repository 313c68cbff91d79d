#include "tdvdc/firmware/tdvdc.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include <Eigen/Cholesky>

#include "tdvdc/firmware/filters.hpp"

namespace tdvdc::fw {

namespace {

[[noreturn]] void refuse(const char* key, double value, const char* allowed) {
  std::ostringstream os;
  os.precision(17);
  os << "td_vdc parameter " << key << " = " << value << " is not allowed: expected " << allowed;
  throw std::invalid_argument(os.str());
}

void require(bool ok, const char* key, double value, const char* allowed) {
  if (!ok || !std::isfinite(value)) refuse(key, value, allowed);
}

using Bounded = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kNumJoints, kNumJoints>;
using BoundedVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kNumJoints, 1>;

}  // namespace

JointVec kjCapRule_Nms_per_rad(const JointMat& mass_kgm2, double period_s) {
  require(period_s > 0.0, "period_s", period_s, "a period > 0 s");
  JointVec cap;
  for (int j = 0; j < kNumJoints; ++j) {
    const double inertia = mass_kgm2(j, j);
    if (!(inertia > 0.0) || !std::isfinite(inertia)) {
      std::ostringstream os;
      os << "td_vdc: the joint-side gain rule needs the nominal inertia M_jj > 0; joint " << j + 1 << " has " << inertia;
      throw std::invalid_argument(os.str());
    }
    cap[j] = kJointLoopGainMax * inertia / period_s;
  }
  return cap;
}

void validate(const TdVdcParams& p) {
  require(p.period_s > 0.0 && p.period_s <= 0.1, "period_s", p.period_s, "a period in (0, 0.1] s");
  require(p.lambda_per_s > 0.0, "lambda_per_s", p.lambda_per_s, "a gain > 0 1/s");
  require(p.gamma > 0.0 && p.gamma < 2.0, "gamma", p.gamma, "a scale in (0, 2) (the TDE condition)");
  require(p.kv_per_s >= 0.0, "kv_per_s", p.kv_per_s, "a gain >= 0 1/s");
  require(p.kj_Nms_per_rad >= 0.0, "kj_Nms_per_rad", p.kj_Nms_per_rad, "a gain >= 0 N m s/rad");
  for (int j = 0; j < kNumJoints; ++j) {
    const double cap = p.kj_cap_Nms_per_rad[j];
    if (!(cap > 0.0)) {  // +inf (no bound) passes; NaN does not
      std::ostringstream os;
      os.precision(17);
      os << "td_vdc parameter kj_cap_Nms_per_rad (joint " << j + 1 << ") = " << cap
         << " is not allowed: expected a bound > 0 N m s/rad, or +inf (none)";
      throw std::invalid_argument(os.str());
    }
  }
  require(p.friction_smoothing_rad_s > 0.0, "friction_smoothing_rad_s", p.friction_smoothing_rad_s,
          "a velocity > 0 rad/s");
  const double nyquist = 0.5 / p.period_s;
  require(p.tde_filter_hz >= 0.0 && p.tde_filter_hz < nyquist, "tde_filter_hz", p.tde_filter_hz,
          "0 (off) or a cut-off below the Nyquist frequency 0.5 / period_s");
}

TdVdcController::TdVdcController(const ControlModel& model, const TdVdcParams& params)
    : params_(params), scaled_(&model.scaledChain()) {
  validate(params_);
  if (model.gamma() != params_.gamma) {
    refuse("gamma", params_.gamma, "the control model's gamma (the model is scaled once, for this controller)");
  }
  const RobotModel& nominal = model.model();
  for (int j = 0; j < kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    coulomb_Nm_[j] = params_.coulomb_compensation ? nominal.drives[k].coulomb_friction_Nm : 0.0;
    torque_max_Nm_[j] = nominal.limits[k].torque_max_Nm;
    kj_Nms_per_rad_[j] = std::min(params_.kj_Nms_per_rad, params_.kj_cap_Nms_per_rad[j]);
  }
  alpha_tde_ = lowPassGain(params_.tde_filter_hz, params_.period_s);
  reset(JointVec::Zero(), JointVec::Zero(), JointVec::Zero());
}

void TdVdcController::reset(const JointVec& q_rad, const JointVec& qd_rad_s,
                            const JointVec& tau_applied_Nm) noexcept {
  (void)q_rad;
  passive_ = kNoJoints;
  braked_ = kNoJoints;
  first_step_ = true;
  qd_last_ = qd_rad_s;
  qd_prev_ = qd_rad_s;
  qdd_hat_.setZero();
  tau_applied_prev_ = tau_applied_Nm;
  qdr_prev_ = qd_rad_s;
  qdr_passive_ = qd_rad_s;
  H_hat_.setZero();
}

void TdVdcController::setPassive(JointMask passive, const JointVec& q_rad, const JointVec& qd_rad_s) noexcept {
  (void)q_rad;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive, j) && !inMask(passive_, j)) {
      // The required velocity starts from the joint's own (filtered) motion, so the solved
      // qddr_P takes over without a jump. The applied-torque memory is left alone: it holds what
      // was commanded over the last period, which the caller (knowing when the actuator died)
      // corrects with setAppliedTorque() if the actuator delivered nothing then.
      qdr_passive_[j] = first_step_ ? qd_rad_s[j] : qd_last_[j];
    }
  }
  passive_ = passive;
  braked_ = kNoJoints;
}

void TdVdcController::setAppliedTorque(const JointVec& tau_applied_Nm) noexcept { tau_applied_prev_ = tau_applied_Nm; }

double TdVdcController::coulomb(double qdr) const noexcept {
  return std::tanh(qdr / params_.friction_smoothing_rad_s);
}

void TdVdcController::linkPass(const JointVec& q, const JointVec& qd, const JointVec& qdr,
                               const JointVec& qddr, const JointVec* qdd_meas, JointVec& tau_req,
                               JointVec* tau_meas, bool model_terms) const noexcept {
  const Vec3 z = Vec3::UnitZ();
  const double kv = params_.kv_per_s;
  std::array<Mat3, kNumJoints> R;
  std::array<Vec6, kNumJoints> F_req;   // Mbar_i (Ar_i + kv (Vr_i - V_i)), [f; n] at {B_i}
  std::array<Vec6, kNumJoints> F_meas;  // Mbar_i Am_i
  // Spatial motion of the previous body, [linear; angular] in its own frame; the base is fixed
  // and gravity is left to the TDE.
  Vec3 v = Vec3::Zero(), w = Vec3::Zero();    // V
  Vec3 vr = Vec3::Zero(), wr = Vec3::Zero();  // Vr
  Vec3 ar = Vec3::Zero(), alr = Vec3::Zero(); // Ar
  // Model-based mode: G_i enters as an upward acceleration of the base (the same wrench
  // [m g_i; m r x g_i] through M_i).
  if (model_terms) ar = -scaled_->gravity_W_m_s2;
  Vec3 am = Vec3::Zero(), alm = Vec3::Zero(); // Am
  for (int i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const ChainLink& l = scaled_->link[k];
    R[k] = jointRotation(l, q[i]);
    const Mat3 Rt = R[k].transpose();
    const Vec3& p = l.p_parent_m;
    // X^T transport of a spatial motion vector: [R^T (v + w x p); R^T w].
    const Vec3 v_i = Rt * (v + w.cross(p));
    const Vec3 w_i = Rt * w + z * qd[i];
    const Vec3 vr_i = Rt * (vr + wr.cross(p));
    const Vec3 wr_i = Rt * wr + z * qdr[i];
    // Ar_i = X^T Ar_{i-1} - qd_i S6 Vr_i + z qddr_i; the transport term uses the ACTUAL rate.
    Vec3 ar_i = Rt * (ar + alr.cross(p)) - qd[i] * z.cross(vr_i);
    Vec3 alr_i = Rt * alr - qd[i] * z.cross(wr_i) + z * qddr[i];
    Vec6 A;
    A << ar_i + kv * (vr_i - v_i), alr_i + kv * (wr_i - w_i);
    F_req[k].noalias() = l.spatial_inertia_B * A;
    if (model_terms) {
      // Zhu's C_i(omega) Vr_i: [m w x vr - m w x (r x wr);
      //   m r x (w x vr) + w x (Ic wr) + Ic (w x wr) - m r x (w x (r x wr))].
      const Vec3& r = l.com_B_m;
      const double m = l.mass_kg;
      const Mat3& Ic = l.inertia_com_B_kgm2;
      const Vec3 rxwr = r.cross(wr_i);
      F_req[k].head<3>() += m * w_i.cross(vr_i) - m * w_i.cross(rxwr);
      F_req[k].tail<3>() += m * r.cross(w_i.cross(vr_i)) + w_i.cross(Ic * wr_i) + Ic * w_i.cross(wr_i) -
                            m * r.cross(w_i.cross(rxwr));
    }
    if (qdd_meas != nullptr) {
      const Vec3 am_i = Rt * (am + alm.cross(p)) - qd[i] * z.cross(v_i);
      const Vec3 alm_i = Rt * alm - qd[i] * z.cross(w_i) + z * (*qdd_meas)[i];
      Vec6 Am;
      Am << am_i, alm_i;
      F_meas[k].noalias() = l.spatial_inertia_B * Am;
      am = am_i;
      alm = alm_i;
    }
    v = v_i;
    w = w_i;
    vr = vr_i;
    wr = wr_i;
    ar = ar_i;
    alr = alr_i;
  }
  // Tip to base: F_i = F*_i + X_{i+1} F_{i+1}, tau_i = z^T F_i.
  for (int i = kNumJoints - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    if (i + 1 < kNumJoints) {
      const Vec3& pc = scaled_->link[k + 1].p_parent_m;
      addChildWrench(R[k + 1], pc, F_req[k + 1], F_req[k]);
      if (qdd_meas != nullptr) addChildWrench(R[k + 1], pc, F_meas[k + 1], F_meas[k]);
    }
    tau_req[i] = F_req[k][5];
    if (tau_meas != nullptr) (*tau_meas)[i] = F_meas[k][5];
  }
}

void TdVdcController::requiredTorques(const JointVec& q, const JointVec& qd, const JointVec& qdr,
                                      const JointVec& qddr, JointVec& tau_Nm) const noexcept {
  linkPass(q, qd, qdr, qddr, nullptr, tau_Nm, nullptr);
  for (int j = 0; j < kNumJoints; ++j) {
    const double imbar = scaled_->link[static_cast<std::size_t>(j)].rotor_inertia_kgm2;
    tau_Nm[j] += imbar * qddr[j] + kj_Nms_per_rad_[j] * (qdr[j] - qd[j]);
    if (!inMask(passive_, j)) tau_Nm[j] += coulomb_Nm_[j] * coulomb(qdr[j]);
  }
}

void TdVdcController::inertiaColumn(const JointVec& q, int p, JointVec& col) const noexcept {
  // Unit acceleration of joint p alone, at rest: dA_i = 0 (i < p), z (i = p), X_i^T dA_{i-1}
  // (i > p); col = BWD(Mbar_i dA_i) + Imbar_p e_p.
  const Vec3 z = Vec3::UnitZ();
  std::array<Mat3, kNumJoints> R;
  std::array<Vec6, kNumJoints> F;
  for (int i = 1; i < kNumJoints; ++i) {  // R[0] is never needed: nothing transports into the base
    const auto k = static_cast<std::size_t>(i);
    R[k] = jointRotation(scaled_->link[k], q[i]);
  }
  Vec3 a = Vec3::Zero(), al = Vec3::Zero();
  for (int i = p; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const ChainLink& l = scaled_->link[k];
    if (i == p) {
      a.setZero();
      al = z;
    } else {
      const Mat3 Rt = R[k].transpose();
      a = Rt * (a + al.cross(l.p_parent_m));
      al = Rt * al;
    }
    Vec6 A;
    A << a, al;
    F[k].noalias() = l.spatial_inertia_B * A;
  }
  col.setZero();
  for (int i = kNumJoints - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    // Below the passive joint the links contribute nothing; the wrench is only carried on.
    if (i < p) F[k].setZero();
    if (i + 1 < kNumJoints) addChildWrench(R[k + 1], scaled_->link[k + 1].p_parent_m, F[k + 1], F[k]);
    col[i] = F[k][5];
  }
  col[p] += scaled_->link[static_cast<std::size_t>(p)].rotor_inertia_kgm2;
}

void TdVdcController::modelBasedTorques(const JointVec& q, const JointVec& qd, const JointVec& qdr,
                                        const JointVec& qddr, JointVec& tau_Nm) const noexcept {
  linkPass(q, qd, qdr, qddr, nullptr, tau_Nm, nullptr, true);
  for (int j = 0; j < kNumJoints; ++j) {
    tau_Nm[j] += scaled_->link[static_cast<std::size_t>(j)].rotor_inertia_kgm2 * qddr[j];
  }
}

void TdVdcController::step(const ControlInput& in, ControlOutput& out) noexcept {
  const double T = (in.dt_s > 0.0 && std::isfinite(in.dt_s)) ? in.dt_s : params_.period_s;
  // The measured velocity comes filtered (or not) by the control cycle (FirmwareConfig::
  // velocity_filter_hz), the same for every controller and the task.
  qd_last_ = in.qd_rad_s;
  if (first_step_) qd_prev_ = qd_last_;
  // Average acceleration over the last period, paired with the torque applied over it (§6); the
  // state estimator's when the control cycle runs one (docs/controller.md "State estimator").
  if (in.qdd_valid) {
    qdd_hat_ = in.qdd_rad_s2;
  } else {
    qdd_hat_ = (qd_last_ - qd_prev_) / T;
  }
  const JointVec& q = in.q_rad;
  const JointVec& qd = qd_last_;

  JointVec qdr = in.ref.qd_rad_s + params_.lambda_per_s * (in.ref.q_rad - q);
  JointVec qddr = in.ref.qdd_rad_s2 + params_.lambda_per_s * (in.ref.qd_rad_s - qd);
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(braked_, j)) {
      // Held at rest by its brake: the links beyond it are driven for that, not for the free
      // swing Theorem 1 would solve (nor from the reading of a joint that may be unobservable).
      qdr[j] = 0.0;
      qddr[j] = 0.0;
      qdr_passive_[j] = 0.0;
    } else if (inMask(passive_, j)) {
      qdr[j] = qdr_passive_[j];
      qddr[j] = 0.0;  // provisional: solved below (Theorem 1)
    }
  }

  JointVec tau_link, tau_meas_link;
  linkPass(q, qd, qdr, qddr, &qdd_hat_, tau_link, &tau_meas_link);
  JointVec H;
  JointVec tau;
  for (int j = 0; j < kNumJoints; ++j) {
    const bool active = !inMask(passive_, j);
    const double imbar = scaled_->link[static_cast<std::size_t>(j)].rotor_inertia_kgm2;
    const double tau_joint = imbar * qddr[j] + kj_Nms_per_rad_[j] * (qdr[j] - qd[j]) +
                             (active ? coulomb_Nm_[j] * coulomb(qdr[j]) : 0.0);
    // The TDE memory: what the arm received minus the part of it our model explains.
    const double known = tau_meas_link[j] + imbar * qdd_hat_[j] +
                         (active ? coulomb_Nm_[j] * coulomb(qdr_prev_[j]) : 0.0);
    H[j] = tau_applied_prev_[j] - known;
    tau[j] = tau_link[j] + tau_joint;
  }
  if (first_step_) {
    H_hat_ = H;
  } else {
    H_hat_ += alpha_tde_ * (H - H_hat_);
  }
  tau += H_hat_;

  double residual = 0.0;
  const auto free = static_cast<JointMask>(passive_ & ~braked_);
  if (free != kNoJoints) {
    // Theorem 1: choose qddr_P so that the required torque at every free passive joint is zero.
    // d tau / d qddr_p is column p of Mbar(q) + Imbar (the composite inertia of links p..6
    // about the axes): only the passive columns are needed.
    int idx[kNumJoints];
    int n = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      if (inMask(free, j)) idx[n++] = j;
    }
    JointVec cols[kNumJoints];
    for (int a = 0; a < n; ++a) inertiaColumn(q, idx[a], cols[a]);
    Bounded Mpp(n, n);
    BoundedVec rhs(n);
    for (int a = 0; a < n; ++a) {
      rhs[a] = -tau[idx[a]];
      for (int b = 0; b < n; ++b) Mpp(a, b) = cols[b][idx[a]];
    }
    const BoundedVec qddr_P = Mpp.llt().solve(rhs);
    for (int a = 0; a < n; ++a) qddr[idx[a]] = qddr_P[a];
    if (params_.verify_theorem1) {
      // Validation: a full recursion with the solved motion, so the passive rows' residual
      // below is an independent check of Theorem 1 (one more link pass).
      requiredTorques(q, qd, qdr, qddr, tau);
      tau += H_hat_;
    } else {
      // tau is affine in qddr with slope Mbar + Imbar, whose passive columns are cols[]: the
      // solved motion's torques are this correction, exactly up to rounding.
      for (int a = 0; a < n; ++a) tau += cols[a] * qddr_P[a];
    }
    for (int a = 0; a < n; ++a) {
      residual = std::max(residual, std::abs(tau[idx[a]]));
      qdr_passive_[idx[a]] += T * qddr_P[a];
    }
  }

  out.tau_required_Nm = tau;
  out.saturated = kNoJoints;
  for (int j = 0; j < kNumJoints; ++j) {
    double cmd = tau[j];
    if (!std::isfinite(cmd)) cmd = 0.0;  // never forward a NaN to a drive
    if (cmd > torque_max_Nm_[j] || cmd < -torque_max_Nm_[j]) {
      cmd = std::clamp(cmd, -torque_max_Nm_[j], torque_max_Nm_[j]);
      out.saturated = static_cast<JointMask>(out.saturated | (1u << j));
    }
    if (inMask(passive_, j)) cmd = 0.0;
    out.tau_Nm[j] = cmd;
  }
  out.passive_required_torque_max_Nm = residual;

  tau_applied_prev_ = out.tau_Nm;
  qd_prev_ = qd_last_;
  qdr_prev_ = qdr;
  first_step_ = false;
}

}  // namespace tdvdc::fw
