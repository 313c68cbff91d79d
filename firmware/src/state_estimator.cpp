#include "tdvdc/firmware/state_estimator.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tdvdc::fw {

namespace {

[[noreturn]] void refuse(const char* key, const std::string& value, const char* allowed) {
  throw std::invalid_argument(std::string("estimator.") + key + " = " + value + " is not allowed: expected " + allowed);
}

std::string str(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

}  // namespace

const char* estimatorName(EstimatorKind kind) noexcept {
  switch (kind) {
    case EstimatorKind::kLowPass: return "lowpass";
    case EstimatorKind::kKalman: return "kalman";
  }
  return "?";
}

std::optional<EstimatorKind> estimatorFromName(std::string_view name) noexcept {
  if (name == "lowpass") return EstimatorKind::kLowPass;
  if (name == "kalman") return EstimatorKind::kKalman;
  return std::nullopt;
}

void validate(const EstimatorParams& p) {
  if (p.kind != EstimatorKind::kLowPass && p.kind != EstimatorKind::kKalman) {
    refuse("kind", std::to_string(static_cast<int>(p.kind)), "lowpass or kalman");
  }
  if (p.kind == EstimatorKind::kKalman && p.encoder_counts_per_rev == 0) {
    refuse("encoder_counts_per_rev", "0",
           "counts/rev > 0 with kind kalman (its measurement noise is the encoder's; ideal sensing wants lowpass)");
  }
  if (!std::isfinite(p.encoder_noise_counts) || p.encoder_noise_counts < 0.0 || p.encoder_noise_counts > 1e6) {
    refuse("encoder_noise_counts", str(p.encoder_noise_counts), "a finite RMS in [0, 1e6] counts");
  }
  if (!std::isfinite(p.jerk_scale) || !(p.jerk_scale > 0.0) || p.jerk_scale > 1e6) {
    refuse("jerk_scale", str(p.jerk_scale), "a factor in (0, 1e6] on the documented jerk rule (1 = the rule)");
  }
}

double encoderVariance_rad2(std::uint32_t counts_per_rev, double noise_counts) noexcept {
  if (counts_per_rev == 0) return 0.0;
  const double delta = 2.0 * std::numbers::pi / static_cast<double>(counts_per_rev);
  return delta * delta * (1.0 / 12.0 + noise_counts * noise_counts);
}

JointVec kalmanJerkScale_rad_s3(const JointMat& mass_kgm2, const RobotModel& model, double rate_per_s) {
  JointVec j;
  for (int i = 0; i < kNumJoints; ++i) {
    const double m = mass_kgm2(i, i);
    const double tau_max = model.limits[static_cast<std::size_t>(i)].torque_max_Nm;
    if (!(m > 0.0) || !(tau_max > 0.0) || !(rate_per_s > 0.0)) {
      throw std::invalid_argument("estimator: the jerk rule needs M_jj > 0, torque_max_Nm > 0 and a rate > 0 (joint " +
                                  std::to_string(i + 1) + ")");
    }
    j[i] = rate_per_s * tau_max / m;
  }
  return j;
}

KalmanGain steadyStateKalmanGain(double period_s, double jerk_rad_s3, double r_rad2) {
  if (!(period_s > 0.0) || !(jerk_rad_s3 > 0.0) || !(r_rad2 > 0.0) || !std::isfinite(period_s) ||
      !std::isfinite(jerk_rad_s3) || !std::isfinite(r_rad2)) {
    throw std::invalid_argument("estimator: the Kalman gain needs period_s, jerk and the measurement variance > 0 (got " +
                                str(period_s) + ", " + str(jerk_rad_s3) + ", " + str(r_rad2) + ")");
  }
  // In the scaled state [q, q̇ T, q̈ T²] with everything divided by r, the problem depends on the
  // tracking index Λ = jerk T³ / √r alone: F = [1 1 1/2; 0 1 1; 0 0 1], Q = Λ² [1/20 1/8 1/6;
  // 1/8 1/3 1/2; 1/6 1/2 1] (white jerk of density S = jerk² T over one period), R = 1.
  const double T = period_s;
  const double lambda = jerk_rad_s3 * T * T * T / std::sqrt(r_rad2);
  Eigen::Matrix3d F;
  F << 1.0, 1.0, 0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0;
  Eigen::Matrix3d Q;
  Q << 1.0 / 20, 1.0 / 8, 1.0 / 6, 1.0 / 8, 1.0 / 3, 1.0 / 2, 1.0 / 6, 1.0 / 2, 1.0;
  Q *= lambda * lambda;
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity();  // a vague start: the recursion forgets it
  Eigen::Vector3d k = Eigen::Vector3d::Zero();
  constexpr int kMaxIterations = 10'000'000;
  for (int it = 0; it < kMaxIterations; ++it) {
    const Eigen::Matrix3d Pp = F * P * F.transpose() + Q;
    const Eigen::Vector3d k_new = Pp.col(0) / (Pp(0, 0) + 1.0);
    P = Pp - k_new * Pp.row(0);
    P = 0.5 * (P + P.transpose());
    const bool done = it > 10 && ((k_new - k).cwiseAbs().array() <= 1e-13 * k_new.cwiseAbs().array()).all();
    k = k_new;
    if (done) return KalmanGain(k[0], k[1] / T, k[2] / (T * T));
  }
  throw std::invalid_argument("estimator: the Riccati recursion did not converge (tracking index " + str(lambda) + ")");
}

JointStateEstimator::JointStateEstimator(double period_s, const Eigen::Matrix<double, 3, kNumJoints>& gains)
    : T_(period_s), gains_(gains) {
  if (!(period_s > 0.0)) throw std::invalid_argument("estimator: period_s must be > 0");
  if (!gains.allFinite()) throw std::invalid_argument("estimator: non-finite gains");
}

namespace {

Eigen::Matrix<double, 3, kNumJoints> ruleGains(const EstimatorParams& p, double period_s, const JointVec& jerk_rad_s3) {
  validate(p);
  const double r = encoderVariance_rad2(p.encoder_counts_per_rev, p.encoder_noise_counts);
  Eigen::Matrix<double, 3, kNumJoints> g;
  for (int j = 0; j < kNumJoints; ++j) g.col(j) = steadyStateKalmanGain(period_s, p.jerk_scale * jerk_rad_s3[j], r);
  return g;
}

}  // namespace

JointStateEstimator::JointStateEstimator(const EstimatorParams& params, double period_s, const JointVec& jerk_rad_s3)
    : JointStateEstimator(period_s, ruleGains(params, period_s, jerk_rad_s3)) {}

void JointStateEstimator::reset(const JointVec& q_rad, const JointVec& qd_rad_s) noexcept {
  q_ = q_rad;
  qd_ = qd_rad_s;
  qdd_.setZero();
}

void JointStateEstimator::update(const JointVec& q_meas_rad) noexcept {
  const double T = T_;
  // Predict (constant acceleration over the period), then correct with the innovation.
  const JointVec q_pred = q_ + T * qd_ + (0.5 * T * T) * qdd_;
  const JointVec qd_pred = qd_ + T * qdd_;
  const JointVec e = q_meas_rad - q_pred;
  q_ = q_pred + gains_.row(0).transpose().cwiseProduct(e);
  qd_ = qd_pred + gains_.row(1).transpose().cwiseProduct(e);
  qdd_ += gains_.row(2).transpose().cwiseProduct(e);
}

}  // namespace tdvdc::fw
