// The joint state estimator of the control cycle: q, q̇ and q̈ per joint from the encoder reading.
//
// Two kinds (FirmwareConfig::estimator, docs/controller.md "State estimator"):
//   lowpass  the drive's velocity through a first-order low-pass (velocity_filter_hz), q̈ left to
//            the controller (TD-VDC differences the filtered velocity and may low-pass Ĥ);
//   kalman   a steady-state Kalman filter per joint on a constant-acceleration model (white
//            jerk), state x = [q, q̇, q̈] (or constant jerk, x = [q, q̇, q̈, q⃛]), measurement
//            the encoder position. Its gains are fixed at
//            set-up from the encoder (quantisation Δ²/12 plus the configured count noise), the
//            period and a jerk scale per joint from the actuator (kalmanJerkScale_rad_s3), so no
//            cut-off is tuned per scenario.
//
// Real-time contract: update() and reset() are noexcept and allocation-free (fixed-size Eigen).
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include <Eigen/Core>

#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::fw {

enum class EstimatorKind : std::uint8_t { kLowPass, kKalman };
// "lowpass", "kalman" (the configuration's values).
const char* estimatorName(EstimatorKind kind) noexcept;
std::optional<EstimatorKind> estimatorFromName(std::string_view name) noexcept;

// The Kalman filter's motion model: constant acceleration (white jerk; state [q, q̇, q̈]) or
// constant jerk (white snap; state [q, q̇, q̈, q⃛]).
enum class KalmanModel : std::uint8_t { kConstantAcceleration, kConstantJerk };
// "constant_acceleration", "constant_jerk".
const char* kalmanModelName(KalmanModel model) noexcept;
std::optional<KalmanModel> kalmanModelFromName(std::string_view name) noexcept;

struct EstimatorParams {
  EstimatorKind kind = EstimatorKind::kLowPass;
  KalmanModel model = KalmanModel::kConstantAcceleration;
  // kalman: the encoder the drives have. counts/rev > 0 (a Kalman filter needs a measurement
  // noise; an ideal encoder wants lowpass with the filter off).
  std::uint32_t encoder_counts_per_rev = 0;
  double encoder_noise_counts = 0.0;  // RMS, on top of the quantisation
  // Multiplies every joint's jerk scale from the rule (1 = the documented rule).
  double jerk_scale = 1.0;
};

// Throws std::invalid_argument naming the key (estimator.<key>), the value and what is allowed.
void validate(const EstimatorParams& params);

// Measurement variance of one encoder reading [rad²]: Δ²/12 (uniform quantisation) + (n Δ)²,
// Δ = 2π / counts_per_rev.
[[nodiscard]] double encoderVariance_rad2(std::uint32_t counts_per_rev, double noise_counts) noexcept;

// The rule's jerk scale of each joint [rad/s³]: the acceleration the actuator can give the joint,
// τ_max,j / M_jj (the nominal joint-space inertia with the rotor, at the path's start pose), swung
// within 1 / kJerkRate_per_s: j_j = kJerkRate_per_s τ_max,j / M_jj. The rate was set once, in the
// middle of the decade-wide range that works on the coarsest encoder of the robustness family
// (docs/controller.md "State estimator"), not per scenario.
inline constexpr double kJerkRate_per_s = 600.0;
[[nodiscard]] JointVec kalmanJerkScale_rad_s3(const JointMat& mass_kgm2, const RobotModel& model,
                                              double rate_per_s = kJerkRate_per_s);

// The gain on the innovation (reading minus predicted position): [k_q, k_qd 1/s, k_qdd 1/s²,
// k_jerk 1/s³] (the last 0 for the constant-acceleration model).
using KalmanGain = Eigen::Vector4d;
// Steady-state Kalman gain of x = [q, q̇, q̈] with F = exp(A T) (constant acceleration), a white
// jerk of spectral density S = jerk² T (the acceleration moves by ~jerk T per period: Bar-Shalom's
// rule of a process noise of the order of the largest increment), measurement variance r_rad2.
// kConstantJerk: x = [q, q̇, q̈, q⃛] and a white snap of density (rate × jerk)² T, the jerk
// swinging within 1 / rate as the acceleration does. Iterates the Riccati recursion to
// convergence (set-up only). Throws std::invalid_argument for non-positive inputs.
[[nodiscard]] KalmanGain steadyStateKalmanGain(double period_s, double jerk_rad_s3, double r_rad2,
                                               KalmanModel model = KalmanModel::kConstantAcceleration,
                                               double rate_per_s = kJerkRate_per_s);

class JointStateEstimator {
 public:
  // gains: per joint (column j), from steadyStateKalmanGain. period_s: the nominal period (the
  // gains are computed for it).
  JointStateEstimator(double period_s, const Eigen::Matrix<double, 4, kNumJoints>& gains);
  // The documented rule (state_estimator.cpp): gains from the encoder, the period and the jerk scale.
  JointStateEstimator(const EstimatorParams& params, double period_s, const JointVec& jerk_rad_s3);

  // Start at a measured state, at rest in acceleration.
  void reset(const JointVec& q_rad, const JointVec& qd_rad_s) noexcept;
  // One period: predict over period_s, correct with the reading q_meas.
  void update(const JointVec& q_meas_rad) noexcept;

  [[nodiscard]] const JointVec& q() const noexcept { return q_; }
  [[nodiscard]] const JointVec& qd() const noexcept { return qd_; }
  [[nodiscard]] const JointVec& qdd() const noexcept { return qdd_; }
  [[nodiscard]] const JointVec& jerk() const noexcept { return jerk_; }
  [[nodiscard]] const Eigen::Matrix<double, 4, kNumJoints>& gains() const noexcept { return gains_; }

 private:
  double T_;
  Eigen::Matrix<double, 4, kNumJoints> gains_;
  JointVec jerk_ = JointVec::Zero();
  JointVec q_ = JointVec::Zero();
  JointVec qd_ = JointVec::Zero();
  JointVec qdd_ = JointVec::Zero();
};

}  // namespace tdvdc::fw
