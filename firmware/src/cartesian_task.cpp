#include "tdvdc/firmware/cartesian_task.hpp"

#include "tdvdc/firmware/param_check.hpp"
#include "tdvdc/firmware/filters.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

#include <Eigen/LU>

namespace tdvdc::fw {

namespace {

void require(bool ok, const char* key, double v, const char* allowed) { requireParam("task", ok, key, v, allowed); }

Eigen::Isometry3d pose(const Vec3& p, const Mat3& R) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = p;
  return T;
}

// Set-up messages only.
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

std::string vec(const Vec3& v) { return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]"; }

std::string matrix(const Mat3& R) {
  std::string out = "[";
  for (int r = 0; r < 3; ++r) out += (r == 0 ? "" : ", ") + vec(R.row(r).transpose());
  return out + "]";
}

// The IK's two reach tests (kinematics.cpp), in numbers: the wrist centre p5 = p - d6 z_flange
// must lie at least |d4| from the base axis, and the elbow (|a2|, |a3|) must span the distance
// from the shoulder to the wrist in the arm plane, which |d5| makes longer or shorter depending
// on the orientation. The distance here is the one in the arm plane (offset |d4| from the axis).
std::string wristCentre(const RobotModel& m, const Vec3& p_W_m, const Mat3& R) {
  const Vec3 p5 = p_W_m - m.dh[5].d_m * R.col(2);
  const double rho = std::hypot(p5.x(), p5.y());
  const double h = p5.z() - m.dh[0].d_m;
  const double d4 = m.dh[3].d_m;
  const double dist = std::sqrt(std::max(0.0, rho * rho - d4 * d4 + h * h));
  return "its wrist centre (p - d6 z_flange) is " + num(dist) + " m from the shoulder and " + num(rho) +
         " m from the base axis";
}

std::string reachAllowed(const RobotModel& m) {
  const double a2 = std::abs(m.dh[1].a_m), a3 = std::abs(m.dh[2].a_m);
  return "the wrist centre at least |d4| = " +
         num(std::abs(m.dh[3].d_m)) + " m from the base axis and " + num(std::abs(a2 - a3)) + " to " + num(a2 + a3) +
         " m (||a2| - |a3|| to |a2| + |a3|) from the shoulder, give or take |d5| = " + num(std::abs(m.dh[4].d_m)) +
         " m by the orientation";
}

}  // namespace

PathOutOfReach::PathOutOfReach(int waypoint, const std::string& problem, const std::string& allowed)
    : std::invalid_argument("task: waypoint " + std::to_string(waypoint) + ": " + problem +
                            "; allowed: points the IK solves with the flange orientation held: " + allowed),
      waypoint_(waypoint),
      problem_(problem),
      allowed_(allowed) {}

double orthonormalityError(const Mat3& R) noexcept { return (R.transpose() * R - Mat3::Identity()).norm(); }

bool isRotationMatrix(const Mat3& R) noexcept {
  return R.allFinite() && orthonormalityError(R) <= kRotationTolerance && R.determinant() > 0.0;
}

void validate(const CartesianTaskParams& p) {
  require(p.period_s > 0.0 && p.period_s <= 0.1, "period_s", p.period_s, "a period in (0, 0.1] s");
  require(p.position_gain_per_s >= 0.0, "position_gain_per_s", p.position_gain_per_s, "a gain >= 0 1/s");
  require(p.null_gain_per_s >= 0.0, "null_gain_per_s", p.null_gain_per_s, "a gain >= 0 1/s");
  require(p.rejoin_settle_time_s >= 0.05 && p.rejoin_settle_time_s <= 60.0, "rejoin_settle_time_s", p.rejoin_settle_time_s,
          "a time in [0.05, 60] s");
  require(p.start_settle_time_s == 0.0 || (p.start_settle_time_s >= 0.05 && p.start_settle_time_s <= 60.0),
          "start_settle_time_s", p.start_settle_time_s, "0 (off: start on the path) or a time in [0.05, 60] s");
  require(p.damping_m >= 0.0 && p.damping_m < 0.1, "damping_m", p.damping_m, "a damping in [0, 0.1) m");
  const double nyquist = 0.5 / p.period_s;
  require(p.passive_velocity_filter_hz >= 0.0 && p.passive_velocity_filter_hz < nyquist,
          "passive_velocity_filter_hz", p.passive_velocity_filter_hz, "0 (off) or below 0.5 / period_s");
  require(p.acceleration_filter_hz >= 0.0 && p.acceleration_filter_hz < nyquist, "acceleration_filter_hz",
          p.acceleration_filter_hz, "0 (off) or below 0.5 / period_s");
}

CartesianTask::CartesianTask(const ControlModel& model, const CubicPath& path, const Mat3& R_W_flange_desired,
                             const JointVec& q_branch_guess_rad, const CartesianTaskParams& params)
    : chain_(&model.chain()), ik_(model.model()), path_(path), R_d_(R_W_flange_desired), params_(params) {
  validate(params_);
  if (!isRotationMatrix(R_d_)) {
    throw std::invalid_argument("task: the desired flange orientation " + matrix(R_d_) +
                                " is not a rotation matrix (|R^T R - I| = " + num(orthonormalityError(R_d_)) +
                                ", det = " + num(R_d_.determinant()) + "); allowed: orthonormal with det +1, to |R^T R - I| <= " +
                                num(kRotationTolerance) + " (Frobenius)");
  }
  alpha_qd_p_ = lowPassGain(params_.passive_velocity_filter_hz, params_.period_s);
  alpha_qdd_ = lowPassGain(params_.acceleration_filter_hz, params_.period_s);
  blend_omega_ = 6.6 / params_.rejoin_settle_time_s;  // critically damped: 99.9 % gone by then
  start_blend_omega_ = params_.start_settle_time_s > 0.0 ? 6.6 / params_.start_settle_time_s : 0.0;
  // The whole path must be reachable on one continuous IK branch.
  JointVec q = q_branch_guess_rad;
  if (!ik_.solveNearest(pose(path_.waypoint(0).p_W_m, R_d_), q, q)) {
    throw PathOutOfReach(0, "out of reach at p = " + vec(path_.waypoint(0).p_W_m) + " m: " +
                                wristCentre(model.model(), path_.waypoint(0).p_W_m, R_d_),
                         reachAllowed(model.model()));
  }
  q_start_ = q;
  const double dt = 1e-3;
  // A repeated path is closed and at rest at its ends, so its repeats revisit the first cycle's
  // points: walking one cycle is the same test (and 100000 repeats do not cost 1e5 walks).
  const double check_end_s = path_.waypoint(path_.size() - 1).t_s;
  for (double t = path_.startTime(); t <= check_end_s + 0.5 * dt; t += dt) {
    const PathSample s = path_.sample(t);
    JointVec q_next;
    if (!ik_.solveNearest(pose(s.p_W_m, R_d_), q, q_next)) {
      // The waypoint the path is heading to (0-based, as in the path's list; t is in the first cycle).
      int k = 1;
      while (k < path_.size() - 1 && t > path_.waypoint(k).t_s) ++k;
      char at[48];
      std::snprintf(at, sizeof at, "%.6g", t);
      throw PathOutOfReach(k, std::string("the path leaves the workspace on the way to it, at t = ") + at + " s, p = " +
                                  vec(s.p_W_m) + " m: " + wristCentre(model.model(), s.p_W_m, R_d_),
                           reachAllowed(model.model()));
    }
    q = q_next;
  }
  reset();
}

void CartesianTask::reset() noexcept {
  nominal_ = JointReference{};
  nominal_.q_rad = q_start_;
  desired_ = path_.sample(path_.startTime());
  ref_ = nominal_;
  passive_ = kNoJoints;
  first_underactuated_ = true;
  qd_passive_filt_.setZero();
  qd_ref_prev_.setZero();
  blend_pending_ = false;
  blending_ = false;
  first_update_ = true;
  active_blend_omega_ = blend_omega_;
  offset_q_.setZero();
  offset_qd_.setZero();
}

bool CartesianTask::nominalReference(double t_s) noexcept {
  desired_ = path_.sample(t_s);
  JointVec q;
  if (!ik_.solveNearest(pose(desired_.p_W_m, R_d_), nominal_.q_rad, q)) return false;
  Jacobian6 J;
  flangeJacobian(*chain_, q, J);
  const Eigen::PartialPivLU<Mat6> J_lu(J);
  Vec6 xd, xdd;
  xd << desired_.v_W_m_s, Vec3::Zero();  // the orientation is held
  const JointVec qd = J_lu.solve(xd);
  const Vec6 bias = flangeSpatialAccelerationBias(*chain_, q, qd);
  xdd << desired_.a_W_m_s2, Vec3::Zero();
  nominal_.q_rad = q;
  nominal_.qd_rad_s = qd;
  nominal_.qdd_rad_s2 = J_lu.solve(xdd - bias);
  return nominal_.q_rad.allFinite() && nominal_.qd_rad_s.allFinite() && nominal_.qdd_rad_s2.allFinite();
}

void CartesianTask::startBlend(const JointVec& q_meas_rad, const JointVec& qd_meas_rad_s) noexcept {
  active_blend_omega_ = blend_omega_;
  blend_pending_ = true;
  blend_q_ = q_meas_rad;
  blend_qd_ = qd_meas_rad_s;
}

bool CartesianTask::update(double t_s, JointMask passive, const JointVec& q_meas_rad,
                           const JointVec& qd_meas_rad_s, JointReference& ref) noexcept {
  const bool ok = compute(t_s, passive, q_meas_rad, qd_meas_rad_s, ref);
  if (first_update_) {
    first_update_ = false;
    if (start_blend_omega_ > 0.0 && !blend_pending_) {
      // Soft start: the arm is wherever it was switched on; a step from there to the path would
      // ask for k_v times the initial error at once (hundreds of N m on the shoulder).
      startBlend(q_meas_rad, qd_meas_rad_s);
      active_blend_omega_ = start_blend_omega_;
    }
  }
  if (blend_pending_) {
    // The offset from the measured state to the task's reference, decaying from here on: the
    // reference starts exactly where the arm is and how it moves.
    blend_pending_ = false;
    blending_ = true;
    offset_q_ = blend_q_ - ref.q_rad;
    offset_qd_ = blend_qd_ - ref.qd_rad_s;
    for (int j = 0; j < kNumJoints; ++j) {
      if (inMask(passive, j)) offset_q_[j] = offset_qd_[j] = 0.0;  // a passive joint's reference is itself
    }
  }
  if (blending_) {
    // Critically damped decay at omega: continuous q, qd; settles in ~6.6 / omega.
    const double w = active_blend_omega_;
    const JointVec offset_qdd = -2.0 * w * offset_qd_ - w * w * offset_q_;
    ref.q_rad += offset_q_;
    ref.qd_rad_s += offset_qd_;
    ref.qdd_rad_s2 += offset_qdd;
    offset_qd_ += params_.period_s * offset_qdd;
    offset_q_ += params_.period_s * offset_qd_;
    if (offset_q_.cwiseAbs().maxCoeff() < 1e-9 && offset_qd_.cwiseAbs().maxCoeff() < 1e-9) blending_ = false;
  }
  return ok;
}

bool CartesianTask::compute(double t_s, JointMask passive, const JointVec& q_meas_rad,
                            const JointVec& qd_meas_rad_s, JointReference& ref) noexcept {
  const bool ok = nominalReference(t_s);
  if (passive == kNoJoints) {
    passive_ = kNoJoints;
    first_underactuated_ = true;
    if (ok) ref_ = nominal_;
    ref = ref_;
    return ok;
  }
  bool seed_acceleration = false;
  if (passive != passive_ || first_underactuated_) {
    // Switch: the active joints' reference continues from the fully actuated one at this very
    // instant (not the previous sample's, which would stall it by qd T and kick the
    // acceleration), and this first step's acceleration is the nominal one.
    if (first_underactuated_ && ok) {
      ref_.q_rad = nominal_.q_rad;
      ref_.qdd_rad_s2 = nominal_.qdd_rad_s2;
      seed_acceleration = true;
    }
    qd_passive_filt_ = qd_meas_rad_s;
    first_underactuated_ = false;
    passive_ = passive;
  }
  qd_passive_filt_ += alpha_qd_p_ * (qd_meas_rad_s - qd_passive_filt_);

  JointVec q_full = ref_.q_rad;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive, j)) q_full[j] = q_meas_rad[j];
  }
  Jacobian6 J;
  flangeJacobian(*chain_, q_full, J);
  Eigen::Matrix<double, 3, kNumJoints> J_A = J.topRows<3>();
  Vec3 Jp_qdp = Vec3::Zero();
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive, j)) {
      Jp_qdp += J_A.col(j) * qd_passive_filt_[j];
      J_A.col(j).setZero();
    }
  }
  const Vec3 p = flangePose(*chain_, q_full).translation();
  const Vec3 xd = desired_.v_W_m_s + params_.position_gain_per_s * (desired_.p_W_m - p) - Jp_qdp;
  const Mat3 A = J_A * J_A.transpose() + params_.damping_m * params_.damping_m * Mat3::Identity();
  const Eigen::Matrix<double, kNumJoints, 3> J_pinv = J_A.transpose() * A.inverse();
  JointMat N = JointMat::Identity() - J_pinv * J_A;
  const JointVec posture = (ok ? nominal_.qd_rad_s : JointVec::Zero()) +
                           params_.null_gain_per_s * (nominal_.q_rad - ref_.q_rad);
  JointVec qd_ref = J_pinv * xd + N * posture;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive, j)) qd_ref[j] = qd_meas_rad_s[j];
  }
  if (seed_acceleration) qd_ref_prev_ = qd_ref - params_.period_s * nominal_.qdd_rad_s2;
  const JointVec qdd_raw = (qd_ref - qd_ref_prev_) / params_.period_s;
  ref_.qdd_rad_s2 += alpha_qdd_ * (qdd_raw - ref_.qdd_rad_s2);
  ref_.qd_rad_s = qd_ref;
  qd_ref_prev_ = qd_ref;
  ref = ref_;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive, j)) ref.q_rad[j] = q_meas_rad[j];
  }
  // Integrate the active joints' reference for the next cycle.
  for (int j = 0; j < kNumJoints; ++j) {
    ref_.q_rad[j] = inMask(passive, j) ? q_meas_rad[j] : ref_.q_rad[j] + params_.period_s * qd_ref[j];
  }
  return ref_.q_rad.allFinite();
}

}  // namespace tdvdc::fw
