#include "tdvdc/firmware/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

namespace tdvdc::fw {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// Axes and origins of {B_1..B_6} and the flange origin, all in W, by 3x3 algebra: R_i is
// R_{i-1} R_parent_i Rz(q_i), and Rz only mixes the first two columns.
struct ChainFrames {
  std::array<Vec3, kNumJoints> z_W;    // joint axis i (z of {B_i})
  std::array<Vec3, kNumJoints> p_W_m;  // origin of {B_i}, on joint axis i
  Vec3 p_W_flange_m;
};

inline void chainFrames(const Chain& chain, const JointVec& q_rad, ChainFrames& f) noexcept {
  Mat3 R_W_B = Mat3::Identity();
  Vec3 p_W_m = Vec3::Zero();
  for (int i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const ChainLink& l = chain.link[k];
    p_W_m += R_W_B * l.p_parent_m;
    const Mat3 M = R_W_B * l.R_parent;
    const double c = std::cos(q_rad[i]);
    const double s = std::sin(q_rad[i]);
    R_W_B.col(0) = c * M.col(0) + s * M.col(1);
    R_W_B.col(1) = c * M.col(1) - s * M.col(0);
    R_W_B.col(2) = M.col(2);
    f.z_W[k] = M.col(2);
    f.p_W_m[k] = p_W_m;
  }
  f.p_W_flange_m = p_W_m + R_W_B * chain.p_flange_B6_m;
}

inline void jacobianFromFrames(const ChainFrames& f, Jacobian6& J_W) noexcept {
  for (int i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    J_W.block<3, 1>(0, i) = f.z_W[k].cross(f.p_W_flange_m - f.p_W_m[k]);
    J_W.block<3, 1>(3, i) = f.z_W[k];
  }
}

// Forward pass of origin acceleration with qdd = 0: the origin of {B_i} is a point of link i-1,
// and axis i turns with link i-1, so alpha_i = alpha_{i-1} + omega_{i-1} x z_i qd_i.
inline void biasFromFrames(const ChainFrames& f, const JointVec& qd_rad_s, Vec3& a_W_m_s2,
                           Vec3& alpha_W_rad_s2) noexcept {
  Vec3 w = Vec3::Zero();
  Vec3 alpha = Vec3::Zero();
  Vec3 a = Vec3::Zero();
  Vec3 p_prev = Vec3::Zero();
  for (int i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Vec3 r = f.p_W_m[k] - p_prev;
    a += alpha.cross(r) + w.cross(w.cross(r));
    const Vec3 w_joint = f.z_W[k] * qd_rad_s[i];
    alpha += w.cross(w_joint);
    w += w_joint;
    p_prev = f.p_W_m[k];
  }
  const Vec3 r = f.p_W_flange_m - p_prev;
  a_W_m_s2 = a + alpha.cross(r) + w.cross(w.cross(r));
  alpha_W_rad_s2 = alpha;
}

// To (-pi, pi] for |a| < 5*pi (sums of a few atan2 results): no division on the fast path.
inline double wrapNear(double a_rad) noexcept {
  if (a_rad > kPi) a_rad -= kTwoPi;
  if (a_rad > kPi) a_rad -= kTwoPi;
  if (a_rad <= -kPi) a_rad += kTwoPi;
  if (a_rad <= -kPi) a_rad += kTwoPi;
  return a_rad;
}

// To (-pi, pi] for any finite angle (differences to an unwrapped q_near).
inline double wrapAngle(double a_rad) noexcept {
  if (!(std::abs(a_rad) <= 3.0 * kPi)) a_rad -= kTwoPi * std::round(a_rad / kTwoPi);
  return wrapNear(a_rad);
}

// Rounding slack for the reach tests (|d4/rho| <= 1, |c3| <= 1); beyond it the pose is out of
// reach. 1e-10 in c3 is < 1e-10 m of reach on a UR10.
constexpr double kReachTol = 1e-10;

struct UrLengths {
  double d1_m, a2_m, a3_m, d4_m, d5_m, d6_m;
};

// One (shoulder, wrist) pair, index 2*shoulder + wrist: everything but the elbow.
struct WristStage {
  double q1_rad = 0.0, q5_rad = 0.0, q6_rad = 0.0;
  double q234_rad = 0.0;        // q2 + q3 + q4
  double x_m = 0.0, y_m = 0.0;  // origin of DH frame 4 in the arm plane (x1, y1) of DH frame 1
};
constexpr int kNumPairs = 4;

// Derivation (standard DH, see the header for the structure):
//  * z1 = (s1, -c1, 0) is normal to the arm plane; o4, o5 lie at d4 along z1 from it, so the wrist
//    point o5 = p - d6 z6 satisfies z1 . o5 = d4 -> q1.
//  * z1 is y4, whose coordinates in DH frame 6 are (c6 s5, -s6 s5, c5): q5 and q6 from
//    z1 . (x6, y6, z6). Taking c5 from the orientation (not from the position, as in Hawkins'
//    recipe; equal when reachable) keeps q5 well conditioned as s5 -> 0.
//  * z4 = -y5 = -(s6 x6 + c6 y6), and in DH frame 1 z4 = (s234, -c234, 0) -> q2 + q3 + q4.
//  * o4 = o5 - d5 z4 in the arm plane is the planar 2R problem in a2, a3 -> q3, q2.
// The wrist flip (q5, q6, q234) -> (-q5, q6 + pi, q234 + pi) costs no trig.
// False if no shoulder angle reaches the pose (or it is not finite).
bool wristStage(const UrLengths& L, const Eigen::Isometry3d& T_W_flange, double q6_singular_rad,
                std::array<WristStage, kNumPairs>& pairs) noexcept {
  const Mat3 R = T_W_flange.linear();
  const Vec3 p_W_m = T_W_flange.translation();
  if (!R.allFinite() || !p_W_m.allFinite() || !std::isfinite(q6_singular_rad)) return false;
  const Vec3 x6 = R.col(0);
  const Vec3 y6 = R.col(1);
  const Vec3 z6 = R.col(2);

  const Vec3 p5_W_m = p_W_m - L.d6_m * z6;
  // sqrt rather than std::hypot (several times slower): no over/underflow at these scales.
  const double rho_m = std::sqrt(p5_W_m.x() * p5_W_m.x() + p5_W_m.y() * p5_W_m.y());
  // Inside the cylinder of radius |d4| about the base axis no shoulder angle reaches. rho = 0 is
  // reachable only if d4 = 0, with q1 free (shoulder singularity): not handled.
  if (!(rho_m > 0.0)) return false;
  const double sin_beta_raw = L.d4_m / rho_m;
  if (!(std::abs(sin_beta_raw) <= 1.0 + kReachTol)) return false;
  const double sin_beta = std::clamp(sin_beta_raw, -1.0, 1.0);
  const double cos_beta = std::sqrt(1.0 - sin_beta * sin_beta);
  const double cos_psi = p5_W_m.x() / rho_m;
  const double sin_psi = p5_W_m.y() / rho_m;

  for (int shoulder = 0; shoulder < 2; ++shoulder) {
    // q1 = psi + beta or psi + pi - beta, by the angle-sum formulas.
    double c1, s1;
    if (shoulder == 0) {
      c1 = cos_psi * cos_beta - sin_psi * sin_beta;
      s1 = sin_psi * cos_beta + cos_psi * sin_beta;
    } else {
      c1 = -(cos_psi * cos_beta + sin_psi * sin_beta);
      s1 = -(sin_psi * cos_beta - cos_psi * sin_beta);
    }
    const double q1 = wrapNear(std::atan2(s1, c1));
    const Vec3 z1(s1, -c1, 0.0);
    const double x6z1 = x6.dot(z1);  // c6 s5
    const double y6z1 = y6.dot(z1);  // -s6 s5
    const double c5 = z6.dot(z1);
    const double s5_abs = std::sqrt(x6z1 * x6z1 + y6z1 * y6z1);
    const bool singular = s5_abs < UrInverseKinematics::kWristSingularSin;
    double c6, s6, q6;
    if (singular) {
      // Axes 4 and 6 aligned: q6 is the caller's; both wrist branches coincide.
      c6 = std::cos(q6_singular_rad);
      s6 = std::sin(q6_singular_rad);
      q6 = wrapAngle(q6_singular_rad);
    } else {
      c6 = x6z1 / s5_abs;
      s6 = -y6z1 / s5_abs;
      q6 = wrapNear(std::atan2(s6, c6));
    }
    const Vec3 z4 = -(s6 * x6 + c6 * y6);
    // x1 = (c1, s1, 0), y1 = (0, 0, 1).
    const double q234 = std::atan2(c1 * z4.x() + s1 * z4.y(), -z4.z());
    const double q5 = wrapNear(std::atan2(s5_abs, c5));
    for (int wrist = 0; wrist < 2; ++wrist) {
      WristStage& w = pairs[static_cast<std::size_t>(2 * shoulder + wrist)];
      const bool flip = wrist == 1 && !singular;
      const double sign4 = flip ? -1.0 : 1.0;
      w.q1_rad = q1;
      w.q5_rad = wrist == 0 ? q5 : wrapNear(-q5);
      w.q6_rad = flip ? wrapNear(q6 + kPi) : q6;
      w.q234_rad = flip ? wrapNear(q234 + kPi) : q234;
      const Vec3 o4_W_m = p5_W_m - (sign4 * L.d5_m) * z4;
      w.x_m = c1 * o4_W_m.x() + s1 * o4_W_m.y();
      w.y_m = o4_W_m.z() - L.d1_m;
    }
  }
  return true;
}

// Both elbow branches of one pair (q3 = +-acos c3); false if the elbow cannot reach.
bool armStage(const UrLengths& L, const WristStage& w, JointVec& q_elbow0,
              JointVec& q_elbow1) noexcept {
  const double c3_raw = (w.x_m * w.x_m + w.y_m * w.y_m - L.a2_m * L.a2_m - L.a3_m * L.a3_m) /
                        (2.0 * L.a2_m * L.a3_m);
  if (!(std::abs(c3_raw) <= 1.0 + kReachTol)) return false;  // too far or too close
  const double c3 = std::clamp(c3_raw, -1.0, 1.0);
  const double s3 = std::sqrt(1.0 - c3 * c3);
  const double q3 = std::atan2(s3, c3);
  // q2 = atan2(y, x) -+ atan2(a3 s3, a2 + a3 c3) for q3 = +-|q3|.
  const double phi = std::atan2(w.y_m, w.x_m);
  const double gamma = std::atan2(L.a3_m * s3, L.a2_m + L.a3_m * c3);
  const double q2_0 = phi - gamma;
  const double q2_1 = phi + gamma;
  q_elbow0 << w.q1_rad, wrapNear(q2_0), q3, wrapNear(w.q234_rad - q2_0 - q3), w.q5_rad, w.q6_rad;
  q_elbow1 << w.q1_rad, wrapNear(q2_1), wrapNear(-q3), wrapNear(w.q234_rad - q2_1 + q3), w.q5_rad,
      w.q6_rad;
  return true;
}

}  // namespace

void flangeJacobian(const Chain& chain, const JointVec& q_rad, Jacobian6& J_W) noexcept {
  ChainFrames f;
  chainFrames(chain, q_rad, f);
  jacobianFromFrames(f, J_W);
}

Vec3 flangeAccelerationBias(const Chain& chain, const JointVec& q_rad,
                            const JointVec& qd_rad_s) noexcept {
  ChainFrames f;
  chainFrames(chain, q_rad, f);
  Vec3 a, alpha;
  biasFromFrames(f, qd_rad_s, a, alpha);
  return a;
}

Vec6 flangeSpatialAccelerationBias(const Chain& chain, const JointVec& q_rad,
                                   const JointVec& qd_rad_s) noexcept {
  ChainFrames f;
  chainFrames(chain, q_rad, f);
  Vec3 a, alpha;
  biasFromFrames(f, qd_rad_s, a, alpha);
  Vec6 out;
  out << a, alpha;
  return out;
}

void flangeJacobianAndBias(const Chain& chain, const JointVec& q_rad, const JointVec& qd_rad_s,
                           Jacobian6& J_W, Vec6& Jdot_qd_W) noexcept {
  ChainFrames f;
  chainFrames(chain, q_rad, f);
  jacobianFromFrames(f, J_W);
  Vec3 a, alpha;
  biasFromFrames(f, qd_rad_s, a, alpha);
  Jdot_qd_W << a, alpha;
}

// ---------------------------------------------------------------------------------------------
// UR inverse kinematics.

bool UrInverseKinematics::isUrGeometry(const RobotModel& model, std::string* why) {
  constexpr double kTol = 1e-9;
  constexpr double h = kPi / 2.0;
  const std::array<double, kNumJoints> alpha = {h, 0.0, 0.0, h, -h, 0.0};
  const auto fail = [why](int row, const char* field, double value, const char* need) {
    if (why != nullptr) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "DH row %d: %s = %.12g, UR geometry needs %s", row + 1, field,
                    value, need);
      *why = buf;
    }
    return false;
  };
  // Written as !(|x - target| <= tol) so that NaN fails too.
  const auto off = [](double x, double target) { return !(std::abs(x - target) <= kTol); };
  for (int i = 0; i < kNumJoints; ++i) {
    const DhRow& r = model.dh[static_cast<std::size_t>(i)];
    if (off(r.alpha_rad, alpha[static_cast<std::size_t>(i)])) {
      return fail(i, "alpha_rad", r.alpha_rad, "alpha = (pi/2, 0, 0, pi/2, -pi/2, 0)");
    }
    if ((i == 0 || i >= 3) && off(r.a_m, 0.0)) return fail(i, "a_m", r.a_m, "a1 = a4 = a5 = a6 = 0");
    if ((i == 1 || i == 2) && off(r.d_m, 0.0)) return fail(i, "d_m", r.d_m, "d2 = d3 = 0");
    // The elbow solution divides by a2*a3; finiteness keeps NaN out of the solver.
    if ((i == 1 || i == 2) && !(std::abs(r.a_m) > kTol && std::isfinite(r.a_m))) {
      return fail(i, "a_m", r.a_m, "a2, a3 finite and non-zero");
    }
    if (!std::isfinite(r.d_m)) return fail(i, "d_m", r.d_m, "finite d");
  }
  if (why != nullptr) why->clear();
  return true;
}

UrInverseKinematics::UrInverseKinematics(const RobotModel& model)
    : d1_m_(model.dh[0].d_m),
      a2_m_(model.dh[1].a_m),
      a3_m_(model.dh[2].a_m),
      d4_m_(model.dh[3].d_m),
      d5_m_(model.dh[4].d_m),
      d6_m_(model.dh[5].d_m) {
  std::string why;
  if (!isUrGeometry(model, &why)) throw std::invalid_argument("UrInverseKinematics: " + why);
}

int UrInverseKinematics::solveAll(const Eigen::Isometry3d& T_W_flange,
                                  std::array<JointVec, kNumBranches>& solutions,
                                  std::array<bool, kNumBranches>& valid) const noexcept {
  return solveAll(T_W_flange, 0.0, solutions, valid);
}

int UrInverseKinematics::solveAll(const Eigen::Isometry3d& T_W_flange, double q6_singular_rad,
                                  std::array<JointVec, kNumBranches>& solutions,
                                  std::array<bool, kNumBranches>& valid) const noexcept {
  for (std::size_t b = 0; b < kNumBranches; ++b) {
    solutions[b].setZero();
    valid[b] = false;
  }
  const UrLengths L{d1_m_, a2_m_, a3_m_, d4_m_, d5_m_, d6_m_};
  std::array<WristStage, kNumPairs> pairs;
  if (!wristStage(L, T_W_flange, q6_singular_rad, pairs)) return 0;
  int count = 0;
  for (std::size_t k = 0; k < kNumPairs; ++k) {
    if (armStage(L, pairs[k], solutions[2 * k], solutions[2 * k + 1])) {
      valid[2 * k] = valid[2 * k + 1] = true;
      count += 2;
    }
  }
  return count;
}

// Branch and bound: the wrist stage is cheap and its joints (q1, q5, q6) already bound the
// distance from below, so the elbow stage runs only for pairs that can still win, nearest first.
bool UrInverseKinematics::solveNearest(const Eigen::Isometry3d& T_W_flange, const JointVec& q_near_rad,
                                       JointVec& q_out_rad) const noexcept {
  if (!q_near_rad.allFinite()) return false;
  const UrLengths L{d1_m_, a2_m_, a3_m_, d4_m_, d5_m_, d6_m_};
  std::array<WristStage, kNumPairs> pairs;
  if (!wristStage(L, T_W_flange, q_near_rad[5], pairs)) return false;
  std::array<double, kNumPairs> bound{};
  std::array<int, kNumPairs> order{};
  for (int k = 0; k < kNumPairs; ++k) {
    const WristStage& w = pairs[static_cast<std::size_t>(k)];
    const double d1 = wrapAngle(w.q1_rad - q_near_rad[0]);
    const double d5 = wrapAngle(w.q5_rad - q_near_rad[4]);
    const double d6 = wrapAngle(w.q6_rad - q_near_rad[5]);
    const double b = d1 * d1 + d5 * d5 + d6 * d6;
    int pos = k;  // stable insertion sort by bound
    while (pos > 0 && bound[static_cast<std::size_t>(pos - 1)] > b) {
      bound[static_cast<std::size_t>(pos)] = bound[static_cast<std::size_t>(pos - 1)];
      order[static_cast<std::size_t>(pos)] = order[static_cast<std::size_t>(pos - 1)];
      --pos;
    }
    bound[static_cast<std::size_t>(pos)] = b;
    order[static_cast<std::size_t>(pos)] = k;
  }
  bool found = false;
  double best_dist_sq = 0.0;
  JointVec best_dq = JointVec::Zero();
  for (std::size_t r = 0; r < kNumPairs; ++r) {
    if (found && bound[r] >= best_dist_sq) break;
    std::array<JointVec, 2> q;
    if (!armStage(L, pairs[static_cast<std::size_t>(order[r])], q[0], q[1])) continue;
    for (const JointVec& qe : q) {
      JointVec dq;
      for (int j = 0; j < kNumJoints; ++j) dq[j] = wrapAngle(qe[j] - q_near_rad[j]);
      const double dist_sq = dq.squaredNorm();
      if (!found || dist_sq < best_dist_sq) {
        found = true;
        best_dist_sq = dist_sq;
        best_dq = dq;
      }
    }
  }
  if (!found) return false;
  q_out_rad = q_near_rad + best_dq;
  return true;
}

}  // namespace tdvdc::fw
