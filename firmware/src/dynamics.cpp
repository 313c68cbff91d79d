#include "tdvdc/firmware/dynamics.hpp"

#include "tdvdc/firmware/spatial.hpp"

namespace tdvdc::fw {

void inverseDynamics(const Chain& chain, const JointVec& q_rad, const JointVec& qd_rad_s,
                     const JointVec& qdd_rad_s2, JointVec& tau_Nm) noexcept {
  const Vec3 z = Vec3::UnitZ();
  std::array<Mat3, kNumJoints> R;  // R_{B_{i-1} B_i}
  std::array<Vec3, kNumJoints> f;  // net force carried from link i towards the base, in {B_i}
  std::array<Vec3, kNumJoints> n;  // net moment about the origin of {B_i}
  // Base: at rest, accelerating upwards at -g so that gravity needs no term of its own.
  Vec3 w = Vec3::Zero(), v = Vec3::Zero(), wd = Vec3::Zero();
  Vec3 vd = -chain.gravity_W_m_s2;
  for (int i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const ChainLink& l = chain.link[k];
    R[k] = jointRotation(l, q_rad[i]);
    const Mat3 Rt = R[k].transpose();
    // V_i = X_i^T V_{i-1} + z qd_i;  Vd_i = X_i^T Vd_{i-1} - qd_i S6 V_i + z qdd_i  (§3).
    const Vec3 v_i = Rt * (v + w.cross(l.p_parent_m));
    const Vec3 w_i = Rt * w + z * qd_rad_s[i];
    Vec3 vd_i = Rt * (vd + wd.cross(l.p_parent_m));
    Vec3 wd_i = Rt * wd;
    vd_i -= qd_rad_s[i] * z.cross(v_i);
    wd_i -= qd_rad_s[i] * z.cross(w_i);
    wd_i += z * qdd_rad_s2[i];
    // Net wrench M V_dot + C V about the origin of {B_i}, written through the COM acceleration.
    const Vec3& r = l.com_B_m;
    const Vec3 a_com = vd_i + w_i.cross(v_i) + wd_i.cross(r) + w_i.cross(w_i.cross(r));
    f[k] = l.mass_kg * a_com;
    n[k] = r.cross(f[k]) + l.inertia_com_B_kgm2 * wd_i + w_i.cross(l.inertia_com_B_kgm2 * w_i);
    v = v_i;
    w = w_i;
    vd = vd_i;
    wd = wd_i;
  }
  // Tip to base: F_i = F*_i + X_{i+1} F_{i+1}; tau_i = z^T F_i (+ joint side).
  for (int i = kNumJoints - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    if (i + 1 < kNumJoints) addChildWrench(R[k + 1], chain.link[k + 1].p_parent_m, f[k + 1], n[k + 1], f[k], n[k]);
    tau_Nm[i] = n[k].z() + chain.link[k].rotor_inertia_kgm2 * qdd_rad_s2[i];
  }
}

void gravityTorques(const Chain& chain, const JointVec& q_rad, JointVec& tau_Nm) noexcept {
  inverseDynamics(chain, q_rad, JointVec::Zero(), JointVec::Zero(), tau_Nm);
}

void massMatrix(const Chain& chain, const JointVec& q_rad, JointMat& M_kgm2) noexcept {
  std::array<Mat6, kNumJoints> X;  // ^{B_{i-1}}U_{B_i}
  std::array<Mat6, kNumJoints> Ic;
  for (int i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const ChainLink& l = chain.link[k];
    X[k] = forceTransform(jointRotation(l, q_rad[i]), l.p_parent_m);
    Ic[k] = l.spatial_inertia_B;
  }
  for (int i = kNumJoints - 1; i > 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    Ic[k - 1].noalias() += X[k] * Ic[k] * X[k].transpose();
  }
  M_kgm2.setZero();
  for (int i = kNumJoints - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    Vec6 F = Ic[k].col(5);  // wrench at {B_i} for a unit acceleration of joint i (z = e_6)
    M_kgm2(i, i) = F[5] + chain.link[k].rotor_inertia_kgm2;
    for (int j = i; j > 0; --j) {
      F = X[static_cast<std::size_t>(j)] * F;
      M_kgm2(j - 1, i) = F[5];
      M_kgm2(i, j - 1) = F[5];
    }
  }
}

}  // namespace tdvdc::fw
