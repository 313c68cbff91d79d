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

const char* kalmanModelName(KalmanModel model) noexcept {
  switch (model) {
    case KalmanModel::kConstantAcceleration: return "constant_acceleration";
    case KalmanModel::kConstantJerk: return "constant_jerk";
  }
  return "?";
}

std::optional<KalmanModel> kalmanModelFromName(std::string_view name) noexcept {
  if (name == "constant_acceleration") return KalmanModel::kConstantAcceleration;
  if (name == "constant_jerk") return KalmanModel::kConstantJerk;
  return std::nullopt;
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

namespace {

// The steady-state gain of an N-state integrator chain (the last state a random walk) in the
// scaled state [x0, x1 T, ..., x_{N-1} T^{N-1}], everything divided by r: F_ij = 1/(j-i)!, and a
// white N-th derivative of density S over one period gives Q_ij = Λ² / ((N-1-i)! (N-1-j)! (2N-1-i-j)),
// Λ = scale T^N / √r.
template <int N>
Eigen::Matrix<double, N, 1> scaledGain(double lambda) {
  using Mat = Eigen::Matrix<double, N, N>;
  using Vec = Eigen::Matrix<double, N, 1>;
  auto fact = [](int n) {
    double f = 1.0;
    for (int i = 2; i <= n; ++i) f *= i;
    return f;
  };
  Mat F = Mat::Zero();
  Mat Q;
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      if (j >= i) F(i, j) = 1.0 / fact(j - i);
      Q(i, j) = lambda * lambda / (fact(N - 1 - i) * fact(N - 1 - j) * (2 * N - 1 - i - j));
    }
  }
  Mat P = Mat::Identity();  // a vague start: the recursion forgets it
  Vec k = Vec::Zero();
  constexpr int kMaxIterations = 10'000'000;
  for (int it = 0; it < kMaxIterations; ++it) {
    const Mat Pp = F * P * F.transpose() + Q;
    const Vec k_new = Pp.col(0) / (Pp(0, 0) + 1.0);
    P = Pp - k_new * Pp.row(0);
    P = 0.5 * (P + P.transpose());
    const bool done = it > 10 && ((k_new - k).cwiseAbs().array() <= 1e-13 * k_new.cwiseAbs().array()).all();
    k = k_new;
    if (done) return k;
  }
  throw std::invalid_argument("estimator: the Riccati recursion did not converge (tracking index " + str(lambda) + ")");
}

}  // namespace

KalmanGain steadyStateKalmanGain(double period_s, double jerk_rad_s3, double r_rad2, KalmanModel model, double rate_per_s) {
  if (!(period_s > 0.0) || !(jerk_rad_s3 > 0.0) || !(r_rad2 > 0.0) || !(rate_per_s > 0.0) || !std::isfinite(period_s) ||
      !std::isfinite(jerk_rad_s3) || !std::isfinite(r_rad2) || !std::isfinite(rate_per_s)) {
    throw std::invalid_argument("estimator: the Kalman gain needs period_s, jerk, rate and the measurement variance > 0 (got " +
                                str(period_s) + ", " + str(jerk_rad_s3) + ", " + str(rate_per_s) + ", " + str(r_rad2) + ")");
  }
  const double T = period_s;
  if (model == KalmanModel::kConstantAcceleration) {
    const Eigen::Vector3d k = scaledGain<3>(jerk_rad_s3 * T * T * T / std::sqrt(r_rad2));
    return KalmanGain(k[0], k[1] / T, k[2] / (T * T), 0.0);
  }
  const Eigen::Vector4d k = scaledGain<4>(rate_per_s * jerk_rad_s3 * T * T * T * T / std::sqrt(r_rad2));
  return KalmanGain(k[0], k[1] / T, k[2] / (T * T), k[3] / (T * T * T));
}

JointStateEstimator::JointStateEstimator(double period_s, const Eigen::Matrix<double, 4, kNumJoints>& gains)
    : T_(period_s), gains_(gains) {
  if (!(period_s > 0.0)) throw std::invalid_argument("estimator: period_s must be > 0");
  if (!gains.allFinite()) throw std::invalid_argument("estimator: non-finite gains");
}

namespace {

Eigen::Matrix<double, 4, kNumJoints> ruleGains(const EstimatorParams& p, double period_s, const JointVec& jerk_rad_s3) {
  validate(p);
  const double r = encoderVariance_rad2(p.encoder_counts_per_rev, p.encoder_noise_counts);
  Eigen::Matrix<double, 4, kNumJoints> g;
  for (int j = 0; j < kNumJoints; ++j) g.col(j) = steadyStateKalmanGain(period_s, p.jerk_scale * jerk_rad_s3[j], r, p.model);
  return g;
}

}  // namespace

JointStateEstimator::JointStateEstimator(const EstimatorParams& params, double period_s, const JointVec& jerk_rad_s3)
    : JointStateEstimator(period_s, ruleGains(params, period_s, jerk_rad_s3)) {}

void JointStateEstimator::reset(const JointVec& q_rad, const JointVec& qd_rad_s) noexcept {
  q_ = q_rad;
  qd_ = qd_rad_s;
  qdd_.setZero();
  jerk_.setZero();
}

void JointStateEstimator::update(const JointVec& q_meas_rad) noexcept {
  const double T = T_;
  // Predict over the period (the jerk state stays 0 with the constant-acceleration model, whose
  // jerk gain is 0), then correct with the innovation.
  const JointVec q_pred = q_ + T * qd_ + (0.5 * T * T) * qdd_ + (T * T * T / 6.0) * jerk_;
  const JointVec qd_pred = qd_ + T * qdd_ + (0.5 * T * T) * jerk_;
  const JointVec qdd_pred = qdd_ + T * jerk_;
  const JointVec e = q_meas_rad - q_pred;
  q_ = q_pred + gains_.row(0).transpose().cwiseProduct(e);
  qd_ = qd_pred + gains_.row(1).transpose().cwiseProduct(e);
  qdd_ = qdd_pred + gains_.row(2).transpose().cwiseProduct(e);
  jerk_ += gains_.row(3).transpose().cwiseProduct(e);
}

}  // namespace tdvdc::fw
