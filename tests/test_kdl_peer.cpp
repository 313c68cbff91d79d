// Orocos KDL's ChainIdSolver_RNE as an independent check of our inverse dynamics: KDL builds the
// chain from the model's DH rows and DH-frame inertial data itself (app/src/kdl_peer.hpp), so the
// agreement also covers fw::makeChain's conversion to the body frames and the rotor-inertia term.
#include <gtest/gtest.h>

#include <cstdio>
#include <numbers>
#include <random>

#include "kdl_peer.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

// Worst relative difference ||ours - kdl||_inf / ||kdl||_inf over `states` random states.
double worstRelativeDifference(const fw::RobotModel& model, int states, double tolerance) {
  const fw::Chain chain = fw::makeChain(model);
  bench::KdlInverseDynamics kdl(model);
  std::mt19937_64 rng(515);
  std::uniform_real_distribution<double> uq(-std::numbers::pi, std::numbers::pi), uv(-3.0, 3.0), ua(-20.0, 20.0);
  double worst = 0.0;
  for (int s = 0; s < states; ++s) {
    fw::JointVec q, qd, qdd;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      q[j] = uq(rng);
      qd[j] = uv(rng);
      qdd[j] = ua(rng);
    }
    fw::JointVec ours, theirs;
    fw::inverseDynamics(chain, q, qd, qdd, ours);
    kdl.inverseDynamics(q, qd, qdd, theirs);
    const double rel = (ours - theirs).lpNorm<Eigen::Infinity>() / theirs.lpNorm<Eigen::Infinity>();
    worst = std::max(worst, rel);
    EXPECT_LE(rel, tolerance) << "state " << s << ": ours " << ours.transpose() << " vs KDL " << theirs.transpose();
    if (rel > tolerance) break;
  }
  testing::Test::RecordProperty("worst_relative_difference", std::to_string(worst));
  std::printf("worst relative difference vs KDL over %d states: %.3e\n", states, worst);
  return worst;
}

constexpr double kTolerance = 1e-12;  // measured worst here: ~3e-15

TEST(KdlPeer, InverseDynamicsMatchesOursOnCb3) { worstRelativeDifference(test::cb3Model(), 1000, kTolerance); }

TEST(KdlPeer, InverseDynamicsMatchesOursOnPaperModel) {
  worstRelativeDifference(test::paperModel(), 1000, kTolerance);
}

// Without the rotor inertia (the rigid-body part alone), so that term cannot mask an error there.
TEST(KdlPeer, InverseDynamicsMatchesOursOnCb3RigidBodyOnly) {
  fw::RobotModel model = test::cb3Model();
  for (auto& d : model.drives) d = fw::JointDrive{};
  worstRelativeDifference(model, 1000, kTolerance);
}

// KDL adds joint inertia * qdd: the only difference the rotor inertia makes.
TEST(KdlPeer, RotorInertiaEntersAsImTimesQdd) {
  const fw::RobotModel with = test::cb3Model();
  fw::RobotModel without = with;
  for (auto& d : without.drives) d.rotor_inertia_kgm2 = 0.0;
  bench::KdlInverseDynamics kdl_with(with), kdl_without(without);
  const fw::JointVec q = test::loadedPose();
  fw::JointVec qd, qdd;
  qd << 0.3, -0.2, 0.5, 1.0, -0.7, 0.4;
  qdd << 2.0, -1.0, 3.0, -4.0, 5.0, -6.0;
  fw::JointVec a, b;
  kdl_with.inverseDynamics(q, qd, qdd, a);
  kdl_without.inverseDynamics(q, qd, qdd, b);
  for (int j = 0; j < fw::kNumJoints; ++j) {
    EXPECT_NEAR(a[j] - b[j], with.drives[static_cast<std::size_t>(j)].rotor_inertia_kgm2 * qdd[j], 1e-12) << j;
  }
}

}  // namespace
}  // namespace tdvdc
