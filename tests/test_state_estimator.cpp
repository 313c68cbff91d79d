// The Kalman state estimator (firmware/state_estimator.hpp, docs/controller.md "State
// estimator"): exact on constant acceleration, its noise on quantised readings as its own
// covariance predicts, the gain rule, no allocation in the assembled loop, bad keys refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <numbers>
#include <random>
#include <string>

#include <Eigen/Dense>

#include "alloc_counter.hpp"
#include "config/config_error.hpp"
#include "config/run_file.hpp"
#include "config/scenario_file.hpp"
#include "loop_fixture.hpp"
#include "host_run.hpp"
#include "tdvdc/firmware/assembly.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/firmware/state_estimator.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/hal/sim_clock.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using Gains = Eigen::Matrix<double, 4, fw::kNumJoints>;

Gains sameGains(const fw::KalmanGain& k) {
  Gains g;
  for (int j = 0; j < fw::kNumJoints; ++j) g.col(j) = k;
  return g;
}

double quantise(double q, double delta) { return delta * std::floor(q / delta); }

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

TEST(StateEstimator, EncoderVarianceIsQuantisationPlusNoise) {
  const double delta = 2.0 * std::numbers::pi / 262144.0;
  EXPECT_DOUBLE_EQ(fw::encoderVariance_rad2(262144, 0.0), delta * delta / 12.0);
  EXPECT_DOUBLE_EQ(fw::encoderVariance_rad2(262144, 1.0), delta * delta * (1.0 / 12.0 + 1.0));
  EXPECT_EQ(fw::encoderVariance_rad2(0, 1.0), 0.0);
}

TEST(StateEstimator, GainIsTheRiccatiFixedPointAndDependsOnTheTrackingIndexOnly) {
  const double T = 1e-4, jerk = 2e3, r = fw::encoderVariance_rad2(1u << 18, 1.0);
  const fw::KalmanGain k = fw::steadyStateKalmanGain(T, jerk, r);
  ASSERT_TRUE(k.allFinite());
  EXPECT_GT(k[0], 0.0);
  EXPECT_LT(k[0], 1.0);
  EXPECT_GT(k[1], 0.0);
  EXPECT_GT(k[2], 0.0);
  // The fixed point in physical units: P- = F P F' + Q, K = P- H' / (H P- H' + r), P = (I - K H) P-.
  Eigen::Matrix3d F;
  F << 1, T, T * T / 2, 0, 1, T, 0, 0, 1;
  const double S = jerk * jerk * T;
  Eigen::Matrix3d Q;
  Q << std::pow(T, 5) / 20, std::pow(T, 4) / 8, std::pow(T, 3) / 6, std::pow(T, 4) / 8, std::pow(T, 3) / 3, T * T / 2,
      std::pow(T, 3) / 6, T * T / 2, T;
  Q *= S;
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity() * r;
  for (int i = 0; i < 200000; ++i) {
    const Eigen::Matrix3d Pp = F * P * F.transpose() + Q;
    const Eigen::Vector3d kk = Pp.col(0) / (Pp(0, 0) + r);
    P = Pp - kk * Pp.row(0);
  }
  const Eigen::Matrix3d Pp = F * P * F.transpose() + Q;
  const Eigen::Vector3d k_ref = Pp.col(0) / (Pp(0, 0) + r);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(k[i], k_ref[i], 1e-6 * std::abs(k_ref[i])) << i;
  // Λ = jerk T³ / √r: twice the jerk and four times the variance give the same gain.
  const fw::KalmanGain k2 = fw::steadyStateKalmanGain(T, 2 * jerk, 4 * r);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(k2[i], k[i], 1e-9 * std::abs(k[i]));
  // More noise: a slower filter.
  const fw::KalmanGain k_noisy = fw::steadyStateKalmanGain(T, jerk, 100 * r);
  EXPECT_LT(k_noisy[0], k[0]);
  EXPECT_LT(k_noisy[2], k[2]);
  EXPECT_THROW((void)fw::steadyStateKalmanGain(T, 0.0, r), std::invalid_argument);
  EXPECT_THROW((void)fw::steadyStateKalmanGain(T, jerk, 0.0), std::invalid_argument);
}

TEST(StateEstimator, JerkRuleIsTheActuatorsAccelerationTimesTheRate) {
  const fw::RobotModel m = test::paperModel();
  const fw::ControlModel cm(m);
  fw::JointMat M;
  fw::massMatrix(cm.chain(), test::homePose(), M);
  const fw::JointVec j = fw::kalmanJerkScale_rad_s3(M, m);
  EXPECT_EQ(fw::kJerkRate_per_s, 600.0);
  for (int i = 0; i < fw::kNumJoints; ++i) {
    EXPECT_DOUBLE_EQ(j[i], 600.0 * m.limits[static_cast<std::size_t>(i)].torque_max_Nm / M(i, i)) << i;
  }
  // Joint 1 (330 N m on the arm's largest inertia) gets the smallest jerk, the wrist the largest.
  EXPECT_LT(j[0], j[5]);
  EXPECT_THROW((void)fw::kalmanJerkScale_rad_s3(M, m, 0.0), std::invalid_argument);
}

TEST(StateEstimator, ExactOnConstantAccelerationInSteadyState) {
  const double T = 1e-4;
  const fw::KalmanGain k = fw::steadyStateKalmanGain(T, 1e3, fw::encoderVariance_rad2(1u << 20, 0.5));
  fw::JointStateEstimator est(T, sameGains(k));
  fw::JointVec q0, v0, a;
  q0 << 0.1, -1.0, 1.2, -0.4, 0.3, 2.0;
  v0 << 0.2, -0.1, 0.05, 0.3, -0.2, 0.0;
  a << 1.0, -2.0, 0.5, 3.0, -0.7, 10.0;
  est.reset(q0, v0);  // wrong acceleration (0) at the start: it must be forgotten
  const int n = 40000;
  for (int i = 1; i <= n; ++i) {
    const double t = i * T;
    est.update(q0 + v0 * t + 0.5 * a * t * t);
  }
  const double t = n * T;
  EXPECT_LT((est.q() - (q0 + v0 * t + 0.5 * a * t * t)).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((est.qd() - (v0 + a * t)).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_LT((est.qdd() - a).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(StateEstimator, ConstantJerkModelIsExactOnACubicAndTheOtherLags) {
  // A cubic (constant jerk): the constant-jerk filter converges on it; the constant-acceleration
  // one keeps a lag on q̈ (its steady-state bias under a jerk), which is what the jerk model buys.
  const double T = 1e-4;
  const double r = fw::encoderVariance_rad2(1u << 20, 0.5);
  fw::JointStateEstimator cj(T, sameGains(fw::steadyStateKalmanGain(T, 1e3, r, fw::KalmanModel::kConstantJerk)));
  fw::JointStateEstimator ca(T, sameGains(fw::steadyStateKalmanGain(T, 1e3, r)));
  fw::JointVec jerk;
  jerk << 5.0, -3.0, 1.0, 20.0, -8.0, 2.0;
  cj.reset(fw::JointVec::Zero(), fw::JointVec::Zero());
  ca.reset(fw::JointVec::Zero(), fw::JointVec::Zero());
  const int n = 60000;
  for (int i = 1; i <= n; ++i) {
    const double t = i * T;
    const fw::JointVec q = jerk * (t * t * t / 6.0);
    cj.update(q);
    ca.update(q);
  }
  const double t = n * T;
  EXPECT_LT((cj.qdd() - jerk * t).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((cj.jerk() - jerk).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_GT((ca.qdd() - jerk * t).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(StateEstimator, NoiseOnQuantisedNoisyReadingsIsWhatItsCovariancePredicts) {
  // 2^18 counts with 1 count of noise (the coarse case), constant velocity: the
  // acceleration estimate's RMS matches the steady-state filter's response to white
  // measurement noise of variance Δ²/12 + σ², within 25 %, and is bounded by it.
  const double T = 1e-4;
  const std::uint32_t counts = 1u << 18;
  const double delta = 2.0 * std::numbers::pi / counts;
  const double r = fw::encoderVariance_rad2(counts, 1.0);
  const fw::KalmanGain k = fw::steadyStateKalmanGain(T, 2e3, r);
  // Predicted: x = A x + K v, A = (I - K H) F: X = A X A' + K r K'.
  Eigen::Matrix3d F;
  F << 1, T, T * T / 2, 0, 1, T, 0, 0, 1;
  const Eigen::RowVector3d H(1, 0, 0);
  const Eigen::Vector3d k3 = k.head<3>();
  ASSERT_EQ(k[3], 0.0);  // constant acceleration: no jerk state
  const Eigen::Matrix3d A = (Eigen::Matrix3d::Identity() - k3 * H) * F;
  Eigen::Matrix3d X = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 200000; ++i) X = A * X * A.transpose() + k3 * r * k3.transpose();
  const double predicted_qdd = std::sqrt(X(2, 2));
  const double predicted_qd = std::sqrt(X(1, 1));

  fw::JointStateEstimator est(T, sameGains(k));
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, delta);
  fw::JointVec v;
  v << 0.3, -0.2, 0.5, 1.0, -0.8, 0.05;
  est.reset(fw::JointVec::Zero(), v);
  double sq_a = 0.0, sq_v = 0.0;
  long m = 0;
  for (int i = 1; i <= 200000; ++i) {
    const double t = i * T;
    fw::JointVec z;
    for (int j = 0; j < fw::kNumJoints; ++j) z[j] = quantise(v[j] * t + 0.01, delta) + noise(rng);
    est.update(z);
    if (i > 20000) {
      sq_a += est.qdd().squaredNorm();
      sq_v += (est.qd() - v).squaredNorm();
      m += fw::kNumJoints;
    }
  }
  const double rms_a = std::sqrt(sq_a / static_cast<double>(m));
  const double rms_v = std::sqrt(sq_v / static_cast<double>(m));
  EXPECT_GT(rms_a, 0.75 * predicted_qdd);
  EXPECT_LT(rms_a, 1.25 * predicted_qdd);
  EXPECT_LT(rms_v, 1.25 * predicted_qd);
  // For scale: the double difference of the same readings, what the lowpass path starts from.
  const double double_difference_rms = std::sqrt(6.0 * r) / (T * T);
  EXPECT_LT(rms_a, 1e-3 * double_difference_rms);
}

TEST(StateEstimator, BadParametersAreRefusedNamingKeyValueAndAllowed) {
  fw::EstimatorParams p;
  p.kind = fw::EstimatorKind::kKalman;
  try {
    fw::validate(p);
    FAIL() << "counts 0 accepted";
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("estimator.encoder_counts_per_rev = 0"), std::string::npos) << w;
    EXPECT_NE(w.find("lowpass"), std::string::npos) << w;
  }
  p.encoder_counts_per_rev = 1u << 18;
  p.jerk_scale = -1.0;
  try {
    fw::validate(p);
    FAIL() << "jerk_scale -1 accepted";
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("estimator.jerk_scale = -1"), std::string::npos) << w;
    EXPECT_NE(w.find("(0, 1e6]"), std::string::npos) << w;
  }
  EXPECT_EQ(fw::estimatorFromName("kalman"), fw::EstimatorKind::kKalman);
  EXPECT_EQ(fw::estimatorFromName("lowpass"), fw::EstimatorKind::kLowPass);
  EXPECT_FALSE(fw::estimatorFromName("kalmn").has_value());
}

std::string scenarioText(const std::string& file, const std::string& extra) {
  std::string text = readFile(test::kDataDir + "/scenarios/" + file);
  for (std::size_t p; (p = text.find("../models/")) != std::string::npos;) text.replace(p, 10, test::kDataDir + "/models/");
  return text + "\n" + extra + "\n";
}

std::string loadError(const std::string& file, const std::string& extra) {
  try {
    (void)config::parseScenario(scenarioText(file, extra), "s.yaml", test::kDataDir + "/scenarios");
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(StateEstimator, ScenarioKeyDefaultsToLowpassAndTakesThePlantsEncoder) {
  const config::Scenario base = config::parseScenario(scenarioText("paper_ur10_j5_realistic_detect.yaml", ""), "s.yaml", ".");
  EXPECT_EQ(base.firmware.estimator.kind, fw::EstimatorKind::kLowPass);
  const config::Scenario k = config::parseScenario(scenarioText("paper_ur10_j5_realistic_detect.yaml", "estimator: kalman"), "s.yaml", ".");
  EXPECT_EQ(k.firmware.estimator.kind, fw::EstimatorKind::kKalman);
  EXPECT_EQ(k.firmware.estimator.encoder_counts_per_rev, 1u << 20);
  EXPECT_EQ(k.firmware.estimator.encoder_noise_counts, 0.5);
  const config::Scenario own = config::parseScenario(
      scenarioText("paper_ur10_j5_realistic_detect.yaml",
                   "estimator: {kind: kalman, encoder_counts_per_rev: 262144, encoder_noise_counts: 1, jerk_scale: 2}"),
      "s.yaml", ".");
  EXPECT_EQ(own.firmware.estimator.encoder_counts_per_rev, 262144u);
  EXPECT_EQ(own.firmware.estimator.jerk_scale, 2.0);
}

TEST(StateEstimator, BadScenarioKeysAreRefusedAtTheirKey) {
  std::string w = loadError("paper_ur10_j5_realistic_detect.yaml", "estimator: kalmn");
  EXPECT_NE(w.find("estimator"), std::string::npos) << w;
  EXPECT_NE(w.find("kalmn"), std::string::npos) << w;
  EXPECT_NE(w.find("lowpass"), std::string::npos) << w;
  w = loadError("paper_ur10_j5_realistic_detect.yaml", "estimator: {kind: kalman, jerk_scale: 0}");
  EXPECT_NE(w.find("estimator.jerk_scale"), std::string::npos) << w;
  EXPECT_NE(w.find("'0'"), std::string::npos) << w;
  w = loadError("paper_ur10_j5_realistic_detect.yaml", "estimator: {kind: kalman, cutoff_hz: 3}");
  EXPECT_NE(w.find("cutoff_hz"), std::string::npos) << w;
  // An ideal plant encoder gives a Kalman filter no measurement noise to work from.
  w = loadError("paper_ur10_j5.yaml", "estimator: kalman");
  EXPECT_NE(w.find("estimator"), std::string::npos) << w;
  EXPECT_NE(w.find("encoder_counts_per_rev"), std::string::npos) << w;
}

TEST(StateEstimator, AssembledLoopWithKalmanAllocatesNothing) {
  // The fixture's loop (tests/loop_fixture.hpp: every detector, joint 5 then 6 dead) on the
  // realistic sensing of paper_ur10_j5_realistic_detect, with the Kalman estimator for its encoder.
  config::RunConfig c = test::LoopFixture::runConfig("paper_ur10_j5_realistic_detect.yaml");
  c.firmware.estimator.kind = fw::EstimatorKind::kKalman;
  c.firmware.estimator.encoder_counts_per_rev = c.plant.sim.encoder_counts_per_rev;
  c.firmware.estimator.encoder_noise_counts = c.plant.sim.encoder_noise_counts;
  hal::SimClock clock;
  auto run = std::make_unique<app::HostRtRun>(c, clock, app::RtRunOptions{});
  run->startBus();
  ASSERT_EQ(run->rtCycle().control().estimatorKind(), fw::EstimatorKind::kKalman);
  bool saw_underactuated = false;
  long first_fault_cycle = -1;
  test::CountAllocations count;
  for (long k = 0; k < 20000; ++k) {
    run->executive().runOnce();
    saw_underactuated = saw_underactuated || run->rtCycle().control().mode() == fw::Mode::kUnderactuated;
    if (first_fault_cycle < 0 && run->rtCycle().control().firstFault().code != fw::FaultCode::kNone) first_fault_cycle = k;
  }
  EXPECT_EQ(count.allocations(), 0);
  EXPECT_EQ(count.frees(), 0);
  EXPECT_TRUE(saw_underactuated) << "first fault " << fw::faultName(run->rtCycle().control().firstFault().code) << " on joint "
                                 << run->rtCycle().control().firstFault().joint + 1 << " at cycle " << first_fault_cycle;
  EXPECT_TRUE(run->rtCycle().control().qdd().allFinite());
}

}  // namespace
}  // namespace tdvdc

namespace tdvdc {
namespace {

// The Ĥ cut-off rule (docs/controller.md "The Ĥ cut-off rule"): the smaller of a fraction of the
// slowest joint's Kalman bandwidth and a fraction of the loop rate.
double slowestBandwidth_hz(const fw::EstimatorParams& e, double T, const fw::JointVec& jerk) {
  double slowest = 1e300;
  const double r = fw::encoderVariance_rad2(e.encoder_counts_per_rev, e.encoder_noise_counts);
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const fw::KalmanGain k = fw::steadyStateKalmanGain(T, jerk[j], r);
    slowest = std::min(slowest, std::cbrt(k[2] / T) / (2.0 * std::numbers::pi));
  }
  return slowest;
}

TEST(TdeFilterRule, FollowsTheEncoderAndThePeriod) {
  fw::JointVec jerk;  // the jerk rule's scales on the Table 1 nominal at the paper's start pose
  jerk << 7.6e4, 2.5e4, 4.0e4, 1.1e6, 2.3e6, 3.3e7;
  fw::EstimatorParams fine;
  fine.kind = fw::EstimatorKind::kKalman;
  fine.encoder_counts_per_rev = 1u << 20;
  fine.encoder_noise_counts = 0.5;
  fw::EstimatorParams coarse = fine;
  coarse.encoder_counts_per_rev = 1u << 18;
  coarse.encoder_noise_counts = 1.0;
  const double fine_10k = fw::tdeFilterRule_hz(fine, 1e-4, jerk);
  const double coarse_10k = fw::tdeFilterRule_hz(coarse, 1e-4, jerk);
  const double fine_1k = fw::tdeFilterRule_hz(fine, 1e-3, jerk);
  std::printf("tde_filter_hz auto: 2^20 at 10 kHz %.1f Hz, 2^18 at 10 kHz %.1f Hz, 2^20 at 1 kHz %.1f Hz\n", fine_10k,
              coarse_10k, fine_1k);
  // At 10 kHz the estimator's noise limit binds, and a coarser encoder lowers it.
  EXPECT_NEAR(fine_10k, fw::kTdeFilterFraction * slowestBandwidth_hz(fine, 1e-4, jerk), 1e-9);
  EXPECT_NEAR(coarse_10k, fw::kTdeFilterFraction * slowestBandwidth_hz(coarse, 1e-4, jerk), 1e-9);
  EXPECT_LT(coarse_10k, 0.7 * fine_10k);
  EXPECT_LT(fine_10k, fw::kTdeFilterPeriodFraction / 1e-4);
  // At 1 kHz the loop delay binds: 30 Hz.
  EXPECT_DOUBLE_EQ(fine_1k, fw::kTdeFilterPeriodFraction / 1e-3);
  // The rule is the Kalman filter's: with the low-pass chain it is refused, saying so.
  fw::EstimatorParams lowpass;
  try {
    (void)fw::tdeFilterRule_hz(lowpass, 1e-4, jerk);
    ADD_FAILURE() << "auto accepted without the Kalman estimator";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("kalman"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("tde_filter_hz"), std::string::npos) << e.what();
  }
}

TEST(TdeFilterRule, AutoInAScenarioIsResolvedByTheAssemblyForItsEncoder) {
  const config::Scenario s = config::parseScenario(
      scenarioText("paper_ur10_j5_realistic.yaml", ""), "s.yaml", ".");
  ASSERT_TRUE(s.firmware.controllers.td_vdc->tde_filter_auto);
  fw::AssemblyOptions o;
  o.horizon_s = 2.0;
  const fw::FirmwareAssembly a(s.firmware, s.experiment.path, o);
  const auto& td = dynamic_cast<const fw::TdVdcController&>(a.controller());
  EXPECT_FALSE(td.params().tde_filter_auto);
  EXPECT_GT(td.params().tde_filter_hz, 100.0);
  EXPECT_LT(td.params().tde_filter_hz, 300.0);
  std::printf("paper_ur10_j5_realistic: tde_filter_hz auto = %.1f Hz\n", td.params().tde_filter_hz);
  // A misspelt value is refused at its key.
  std::string text = scenarioText("paper_ur10_j5_realistic.yaml", "");
  text.replace(text.find("tde_filter_hz: auto"), 19, "tde_filter_hz: autp");
  try {
    (void)config::parseScenario(text, "s.yaml", ".");
    ADD_FAILURE() << "tde_filter_hz: autp accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("tde_filter_hz"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tdvdc
