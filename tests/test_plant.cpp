// The MuJoCo plant on its own: energy conservation of the integrator with friction and inputs
// off, and the generated model's contents.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "tdvdc/sim_hal/plant.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

struct DriftResult {
  double e0_J = 0.0;
  double max_drift_J = 0.0;
  double kinetic_scale_J = 0.0;
};

// Free motion from a loaded pose with every joint moving, 10 s at h = 1e-4 s.
DriftResult energyDrift(sim::Integrator integrator, double timestep_s = 1e-4) {
  sim::MjcfOptions o;
  o.timestep_s = timestep_s;
  o.integrator = integrator;
  o.energy = true;
  sim::MujocoPlant plant(test::cb3Model(), o);
  fw::JointVec qd0;
  qd0 << 0.5, -0.5, 1.0, -1.0, 1.5, 2.0;
  plant.reset(test::loadedPose(), qd0);
  DriftResult r;
  r.e0_J = plant.totalEnergy_J();
  const fw::JointVec zero = fw::JointVec::Zero();
  const auto steps = static_cast<long>(std::llround(10.0 / timestep_s));
  for (long k = 0; k < steps; ++k) {
    plant.step(zero);
    r.max_drift_J = std::max(r.max_drift_J, std::abs(plant.totalEnergy_J() - r.e0_J));
  }
  EXPECT_TRUE(plant.finite());
  return r;
}

// RK4's local error is O((w h)^5) per step for the fastest mode w of the motion; over N steps
// a non-symplectic method's energy error grows at most like N (w h)^5 E. Here the wrist whirls
// at up to ~20 rad/s: w h = 2e-3, (w h)^5 = 3.2e-14, N = 1e5, E ~ 100 J -> ~3e-7 J, plus
// rounding (1e5 steps x 1e-16 x 100 J = 1e-9 J). The bound 1e-6 J (1e-8 of E0) is three times
// that estimate; measured here: ~8e-8 J. A model defect (a missing armature in M, a bad
// inertia) or a non-conservative force would break it by orders of magnitude.
TEST(Plant, Rk4EnergyDriftOverTenSecondsIsBounded) {
  const DriftResult r = energyDrift(sim::Integrator::kRk4);
  RecordProperty("rk4_max_drift_J", std::to_string(r.max_drift_J));
  std::printf("RK4 max |E - E0| over 10 s: %.3e J (E0 = %.3f J)\n", r.max_drift_J, r.e0_J);
  EXPECT_LE(r.max_drift_J, 1e-6) << "E0 = " << r.e0_J << " J";
}

// MuJoCo's Euler is semi-implicit (symplectic) Euler: its energy error does not drift, it stays
// within O(h) of E0 (a nearby modified energy is conserved). So: bounded by 0.5 J (0.5 % of
// E0) at h = 1e-4, and shrinking at least linearly with h (measured: about quadratically).
TEST(Plant, EulerEnergyErrorIsFirstOrderAndBounded) {
  const DriftResult coarse = energyDrift(sim::Integrator::kEuler, 1e-4);
  const DriftResult fine = energyDrift(sim::Integrator::kEuler, 5e-5);
  std::printf("Euler max |E - E0| over 10 s: %.3e J at h = 1e-4, %.3e J at h = 5e-5\n", coarse.max_drift_J,
              fine.max_drift_J);
  EXPECT_LE(coarse.max_drift_J, 0.5);
  const double order = std::log2(coarse.max_drift_J / fine.max_drift_J);
  EXPECT_GT(order, 0.8) << "at least first-order convergence expected";
}

TEST(Plant, GeneratedModelCarriesTheModelFileData) {
  const sim::MujocoPlant plant(test::cb3Model(), sim::MjcfOptions{});
  const std::string& xml = plant.mjcf();
  EXPECT_NE(xml.find("armature=\"0.042009999999999999\""), std::string::npos) << xml;
  EXPECT_NE(xml.find("mass=\"12.699999999999999\""), std::string::npos);
  EXPECT_EQ(xml.find("<geom"), std::string::npos) << "no geometry: the plant has no contacts";
}

TEST(Plant, ZeroOrderHoldTorqueMovesAFreeJointAsExpected) {
  // With gravity cancelled by g(q), a torque step on joint 6 alone accelerates it at
  // tau / M66 to first order.
  sim::MujocoPlant plant(test::cb3Model(), sim::MjcfOptions{});
  plant.reset(test::homePose(), fw::JointVec::Zero());
  fw::JointMat M;
  plant.massMatrix(test::homePose(), M);
  fw::JointVec g;
  plant.inverseDynamics(test::homePose(), fw::JointVec::Zero(), fw::JointVec::Zero(), g);
  fw::JointVec tau = g;
  tau[5] += 0.01;
  plant.step(tau);
  const fw::JointVec expected_qdd = M.ldlt().solve(tau - g);
  EXPECT_NEAR(plant.velocity()[5] / plant.timestep_s(), expected_qdd[5], 1e-6 * std::abs(expected_qdd[5]));
}

}  // namespace
}  // namespace tdvdc

namespace tdvdc {
namespace {

TEST(Plant, CoulombFrictionStopsASpinningJointAndHoldsBelowBreakaway) {
  sim::MjcfOptions o;
  o.integrator = sim::Integrator::kEuler;
  o.joint_friction = true;
  sim::MujocoPlant plant(test::cb3Model(), o);  // 0.5 N m Coulomb on every joint
  fw::JointVec qd0 = fw::JointVec::Zero();
  qd0[5] = 2.0;
  plant.reset(test::homePose(), qd0);
  fw::JointVec g;
  plant.inverseDynamics(test::homePose(), fw::JointVec::Zero(), fw::JointVec::Zero(), g);
  fw::JointMat M;
  plant.massMatrix(test::homePose(), M);
  plant.step(g);
  // Sliding: the friction torque is the Coulomb level, to within the velocity lost in a step.
  EXPECT_NEAR(plant.frictionTorque()[5], -0.5, 0.5 * 0.05);
  // Against 0.5 N m, joint 6 stops within about qd0 M66 / 0.5 (3.4 ms); allow 3x for coupling.
  const double stop_s = 2.0 * M(5, 5) / 0.5;
  const int stop_steps = static_cast<int>(3.0 * stop_s / plant.timestep_s());
  for (int k = 0; k < stop_steps; ++k) plant.step(g);
  EXPECT_LT(std::abs(plant.velocity()[5]), 1e-3) << "still moving after " << 3.0 * stop_s << " s";
  // At rest, no chatter; a torque below break-away (0.4 < 0.5 N m) only creeps, at about
  // 0.4 / (xi / v_s) = 8e-4 rad/s.
  fw::JointVec tau = g;
  tau[5] += 0.4;
  double max_speed = 0.0;
  for (int k = 0; k < 5000; ++k) {
    plant.step(tau);
    max_speed = std::max(max_speed, std::abs(plant.velocity()[5]));
  }
  EXPECT_LT(max_speed, 2e-3);
  // Above break-away (0.7 N m) it accelerates away.
  tau[5] = g[5] + 0.7;
  for (int k = 0; k < 5000; ++k) plant.step(tau);
  EXPECT_GT(plant.velocity()[5], 0.1);
  EXPECT_TRUE(plant.finite());
}

TEST(Plant, FrictionWithRk4IsRefused) {
  sim::MjcfOptions o;
  o.joint_friction = true;
  o.integrator = sim::Integrator::kRk4;
  EXPECT_THROW(sim::MujocoPlant(test::cb3Model(), o), std::invalid_argument);
}

}  // namespace
}  // namespace tdvdc
