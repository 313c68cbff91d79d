// The baseline controllers (SMC-PFLC, computed torque, PD + gravity; docs/derivations.md §9): the laws
// against the firmware's own RNEA/CRBA on an exact model, the collocated-PFL identity with any
// passive set, saturation, parameter checks, closed-loop tracking on the exact model (also after
// joint 5 dies) and zero heap allocations on the real-time path.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "alloc_counter.hpp"
#include "tdvdc/firmware/baselines.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr fw::JointMask kJoint5 = 1u << 4;

fw::JointMask maskOf(std::initializer_list<int> joints_1based) {
  unsigned m = 0;
  for (int j : joints_1based) m |= 1u << (j - 1);
  return static_cast<fw::JointMask>(m);
}

fw::SmcPflcParams smcNoFriction() {
  fw::SmcPflcParams p;
  p.friction_compensation = false;
  return p;
}
fw::ComputedTorqueParams ctcNoFriction() {
  fw::ComputedTorqueParams p;
  p.friction_compensation = false;
  return p;
}

// The exact model's dynamics, written with the firmware's RNEA/CRBA (validated against MuJoCo in
// test_kinematics_dynamics) but solved independently of the controllers: qdd = M^-1 (tau - h).
struct ExactPlant {
  fw::Chain chain;
  explicit ExactPlant(const fw::RobotModel& m) : chain(fw::makeChain(m)) {}
  fw::JointVec forward(const fw::JointVec& q, const fw::JointVec& qd, const fw::JointVec& tau) const {
    fw::JointMat M;
    fw::massMatrix(chain, q, M);
    fw::JointVec h;
    fw::inverseDynamics(chain, q, qd, fw::JointVec::Zero(), h);
    return M.ldlt().solve(tau - h);
  }
};

fw::JointVec uniformVec(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  fw::JointVec v;
  for (int j = 0; j < fw::kNumJoints; ++j) v[j] = u(rng);
  return v;
}

// A random state near a random reference (small errors, so that nothing saturates).
fw::ControlInput randomInput(std::mt19937_64& rng) {
  fw::ControlInput in;
  in.q_rad = uniformVec(rng, -std::numbers::pi, std::numbers::pi);
  in.qd_rad_s = uniformVec(rng, -1.0, 1.0);
  in.ref.q_rad = in.q_rad + uniformVec(rng, -0.01, 0.01);
  in.ref.qd_rad_s = in.qd_rad_s + uniformVec(rng, -0.02, 0.02);
  in.ref.qdd_rad_s2 = uniformVec(rng, -2.0, 2.0);
  return in;
}

fw::JointVec smcV(const fw::SmcPflcParams& p, const fw::ControlInput& in) {
  const fw::JointVec e = in.ref.q_rad - in.q_rad;
  const fw::JointVec ed = in.ref.qd_rad_s - in.qd_rad_s;
  const fw::JointVec s = ed + p.lambda_per_s * e;
  fw::JointVec v;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const double sat = std::max(-1.0, std::min(1.0, s[j] / p.phi_rad_s));
    v[j] = in.ref.qdd_rad_s2[j] + p.lambda_per_s * ed[j] + p.k_per_s * s[j] + p.eta_rad_s2 * sat;
  }
  return v;
}

fw::JointVec ctcV(const fw::ComputedTorqueParams& p, const fw::ControlInput& in) {
  return in.ref.qdd_rad_s2 + p.kd_per_s * (in.ref.qd_rad_s - in.qd_rad_s) + p.kp_per_s2 * (in.ref.q_rad - in.q_rad);
}

double maxAbs(const fw::JointVec& v) { return v.cwiseAbs().maxCoeff(); }

// ---- (a) exact model, zero error: the law is inverse dynamics along the reference ---------------

TEST(Baselines, NamesAndDefaults) {
  const fw::RobotModel m = test::paperModel();
  EXPECT_STREQ(test::SmcPflc(m, {}).name(), "smc_pflc");
  EXPECT_STREQ(test::Ctc(m, {}).name(), "ctc");
  EXPECT_STREQ(test::PdG(m, {}).name(), "pd_g");
  const fw::SmcPflcParams s;
  EXPECT_EQ(s.lambda_per_s, 20.0);
  EXPECT_EQ(s.k_per_s, 40.0);
  EXPECT_EQ(s.eta_rad_s2, 5.0);
  EXPECT_EQ(s.phi_rad_s, 0.05);
  EXPECT_TRUE(s.friction_compensation);
  EXPECT_EQ(s.friction_smoothing_rad_s, 1e-3);
  const fw::ComputedTorqueParams c;
  EXPECT_EQ(c.kp_per_s2, 400.0);
  EXPECT_EQ(c.kd_per_s, 40.0);
  const fw::PdGravityParams pd;
  EXPECT_EQ(pd.kp_Nm_per_rad, fw::JointVec(4000, 4000, 2000, 400, 400, 50));
  EXPECT_EQ(pd.kd_Nms_per_rad, fw::JointVec(200, 200, 100, 10, 10, 1));
}

TEST(Baselines, ZeroErrorOnExactModelIsInverseDynamicsOfTheReference) {
  const fw::RobotModel m = test::paperModel();
  const fw::Chain chain = fw::makeChain(m);
  test::SmcPflc smc(m, smcNoFriction());
  test::Ctc ctc(m, ctcNoFriction());
  std::mt19937_64 rng(7);
  for (int k = 0; k < 200; ++k) {
    fw::ControlInput in;
    in.q_rad = uniformVec(rng, -std::numbers::pi, std::numbers::pi);
    in.qd_rad_s = uniformVec(rng, -1.5, 1.5);
    in.ref.q_rad = in.q_rad;
    in.ref.qd_rad_s = in.qd_rad_s;
    in.ref.qdd_rad_s2 = uniformVec(rng, -3.0, 3.0);
    fw::JointVec expected;
    fw::inverseDynamics(chain, in.ref.q_rad, in.ref.qd_rad_s, in.ref.qdd_rad_s2, expected);
    for (fw::Controller* c : {static_cast<fw::Controller*>(&smc), static_cast<fw::Controller*>(&ctc)}) {
      fw::ControlOutput out;
      c->step(in, out);
      EXPECT_LE(maxAbs(out.tau_required_Nm - expected), 1e-9) << c->name() << " at q = " << in.q_rad.transpose();
      if (out.saturated == fw::kNoJoints) {
        EXPECT_EQ(out.tau_Nm, out.tau_required_Nm);
      }
      EXPECT_EQ(out.passive_required_torque_max_Nm, 0.0);
    }
  }
}

TEST(Baselines, PdGravityAtZeroErrorIsGravity) {
  const fw::RobotModel m = test::paperModel();
  const fw::Chain chain = fw::makeChain(m);
  test::PdG pd(m, {});
  fw::ControlInput in;
  in.q_rad = test::loadedPose();
  in.qd_rad_s = fw::JointVec::Constant(0.3);
  in.ref.q_rad = in.q_rad;
  in.ref.qd_rad_s = in.qd_rad_s;
  in.ref.qdd_rad_s2 = fw::JointVec::Constant(5.0);  // PD + g ignores it
  fw::JointVec g;
  fw::gravityTorques(chain, in.q_rad, g);
  fw::ControlOutput out;
  pd.step(in, out);
  EXPECT_LE(maxAbs(out.tau_required_Nm - g), 1e-12);
  // And the PD part, joint by joint.
  in.ref.q_rad[2] += 0.01;
  in.ref.qd_rad_s[4] -= 0.2;
  pd.step(in, out);
  fw::JointVec expected = g;
  expected[2] += 2000.0 * 0.01;
  expected[4] += 10.0 * -0.2;
  EXPECT_LE(maxAbs(out.tau_required_Nm - expected), 1e-9);
}

TEST(Baselines, FrictionFeedForwardIsNominalCoulombOfTheRequiredVelocity) {
  const fw::RobotModel m = test::paperModel();
  std::mt19937_64 rng(11);
  const fw::ControlInput in = randomInput(rng);
  for (fw::JointMask passive : {fw::kNoJoints, kJoint5}) {
    {
      fw::SmcPflcParams on;
      test::SmcPflc with(m, on);
      test::SmcPflc without(m, smcNoFriction());
      with.setPassive(passive, in.q_rad, in.qd_rad_s);
      without.setPassive(passive, in.q_rad, in.qd_rad_s);
      fw::ControlOutput a, b;
      with.step(in, a);
      without.step(in, b);
      const fw::JointVec qd_r = in.ref.qd_rad_s + on.lambda_per_s * (in.ref.q_rad - in.q_rad);
      for (int j = 0; j < fw::kNumJoints; ++j) {
        const double ff = fw::inMask(passive, j) ? 0.0 : 0.5 * std::tanh(qd_r[j] / 1e-3);
        EXPECT_NEAR(a.tau_required_Nm[j] - b.tau_required_Nm[j], ff, 1e-12) << "smc joint " << j + 1;
      }
    }
    {
      fw::ComputedTorqueParams on;
      on.friction_smoothing_rad_s = 0.05;  // so that tanh is not just a sign
      test::Ctc with(m, on);
      test::Ctc without(m, ctcNoFriction());
      with.setPassive(passive, in.q_rad, in.qd_rad_s);
      without.setPassive(passive, in.q_rad, in.qd_rad_s);
      fw::ControlOutput a, b;
      with.step(in, a);
      without.step(in, b);
      const fw::JointVec qd_r = in.ref.qd_rad_s + (400.0 / 40.0) * (in.ref.q_rad - in.q_rad);
      for (int j = 0; j < fw::kNumJoints; ++j) {
        const double ff = fw::inMask(passive, j) ? 0.0 : 0.5 * std::tanh(qd_r[j] / 0.05);
        EXPECT_NEAR(a.tau_required_Nm[j] - b.tau_required_Nm[j], ff, 1e-12) << "ctc joint " << j + 1;
      }
    }
  }
}

// ---- (b) passive joints: tau_P = 0 and, on the exact model, qdd_A = v_A --------------------------

// The two collocated-PFL laws (no friction feed-forward) on the exact model, and the active
// accelerations each commands for an input.
struct PflLaws {
  fw::RobotModel m = test::paperModel();
  ExactPlant plant{m};
  fw::SmcPflcParams sp = smcNoFriction();
  fw::ComputedTorqueParams cp = ctcNoFriction();
  test::SmcPflc smc{m, sp};
  test::Ctc ctc{m, cp};
  std::array<std::pair<fw::Controller*, fw::JointVec>, 2> cases(const fw::ControlInput& in) {
    return {std::pair<fw::Controller*, fw::JointVec>{&smc, smcV(sp, in)},
            std::pair<fw::Controller*, fw::JointVec>{&ctc, ctcV(cp, in)}};
  }
};

TEST(Baselines, CollocatedPflGivesCommandedActiveAccelerationsForAnyPassiveSet) {
  PflLaws laws;
  const ExactPlant& plant = laws.plant;
  test::SmcPflc& smc = laws.smc;
  test::Ctc& ctc = laws.ctc;
  const std::vector<fw::JointMask> sets = {kJoint5,         maskOf({1}),       maskOf({6}),
                                           maskOf({2, 5}),  maskOf({1, 3, 6}), maskOf({2, 3, 4, 5, 6}),
                                           maskOf({4, 5, 6})};
  std::mt19937_64 rng(3);
  double worst = 0.0;
  for (fw::JointMask P : sets) {
    smc.setPassive(P, fw::JointVec::Zero(), fw::JointVec::Zero());
    ctc.setPassive(P, fw::JointVec::Zero(), fw::JointVec::Zero());
    ASSERT_EQ(smc.passive(), P);
    ASSERT_EQ(ctc.passive(), P);
    for (int k = 0; k < 50; ++k) {
      const fw::ControlInput in = randomInput(rng);
      for (const auto& [c, v] : laws.cases(in)) {
        fw::ControlOutput out;
        c->step(in, out);
        ASSERT_EQ(out.saturated, fw::kNoJoints) << c->name();
        const fw::JointVec qdd = plant.forward(in.q_rad, in.qd_rad_s, out.tau_Nm);
        for (int j = 0; j < fw::kNumJoints; ++j) {
          if (fw::inMask(P, j)) {
            EXPECT_EQ(out.tau_Nm[j], 0.0) << c->name() << " joint " << j + 1;
            EXPECT_EQ(out.tau_required_Nm[j], 0.0) << c->name() << " joint " << j + 1;
          } else {
            EXPECT_NEAR(qdd[j], v[j], 1e-9) << c->name() << " joint " << j + 1 << " passive mask " << int(P);
            worst = std::max(worst, std::abs(qdd[j] - v[j]));
          }
        }
        EXPECT_EQ(out.passive_required_torque_max_Nm, 0.0);
      }
    }
  }
  std::printf("collocated PFL: worst |qdd_A - v_A| = %.3g rad/s^2\n", worst);
}

TEST(Baselines, CollocatedPflWithBrakedJointsGivesTheCommandedAccelerationsOfTheArmTheyHold) {
  // A safe stop brakes the joints it cannot drive: the arm is then the chain with those joints
  // locked (qdd_B = 0, the brake supplying whatever holds them). On that arm, the active joints
  // get v_A exactly; had the law solved the braked joints as free (plain PFL), they would not.
  PflLaws laws;
  const ExactPlant& plant = laws.plant;
  // (passive, braked) pairs: one braked wrist, a braked and a free joint, all passive braked.
  const std::vector<std::pair<fw::JointMask, fw::JointMask>> sets = {
      {maskOf({4}), maskOf({4})}, {maskOf({4, 5}), maskOf({4})}, {maskOf({2, 5, 6}), maskOf({5, 6})},
      {maskOf({4, 5, 6}), maskOf({4, 5, 6})}};
  // The locked arm: qdd_B = 0 and M_UU qdd_U = tau_U - h_U over the unlocked joints U.
  auto locked = [&](const fw::ControlInput& in, const fw::JointVec& tau, fw::JointMask B) {
    fw::JointMat M;
    fw::massMatrix(plant.chain, in.q_rad, M);
    fw::JointVec h;
    fw::inverseDynamics(plant.chain, in.q_rad, in.qd_rad_s, fw::JointVec::Zero(), h);
    std::vector<int> U;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      if (!fw::inMask(B, j)) U.push_back(j);
    }
    Eigen::MatrixXd Muu(U.size(), U.size());
    Eigen::VectorXd r(U.size());
    for (std::size_t a = 0; a < U.size(); ++a) {
      r[static_cast<Eigen::Index>(a)] = tau[U[a]] - h[U[a]];
      for (std::size_t b = 0; b < U.size(); ++b) Muu(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)) = M(U[a], U[b]);
    }
    const Eigen::VectorXd x = Muu.ldlt().solve(r);
    fw::JointVec qdd = fw::JointVec::Zero();
    for (std::size_t a = 0; a < U.size(); ++a) qdd[U[a]] = x[static_cast<Eigen::Index>(a)];
    return qdd;
  };
  std::mt19937_64 rng(5);
  double worst = 0.0, worst_unbraked = 0.0;
  for (const auto& [P, B] : sets) {
    for (int k = 0; k < 30; ++k) {
      const fw::ControlInput in = randomInput(rng);
      for (const auto& [c, v] : laws.cases(in)) {
        for (bool braked : {true, false}) {
          c->setPassive(P, in.q_rad, in.qd_rad_s);
          if (braked) c->setBraked(B);
          fw::ControlOutput out;
          c->step(in, out);
          const fw::JointVec qdd = locked(in, out.tau_Nm, B);
          for (int j = 0; j < fw::kNumJoints; ++j) {
            if (fw::inMask(P, j)) {
              EXPECT_EQ(out.tau_Nm[j], 0.0) << c->name() << " joint " << j + 1;
            } else if (braked) {
              EXPECT_NEAR(qdd[j], v[j], 1e-9) << c->name() << " joint " << j + 1 << " passive " << int(P);
              worst = std::max(worst, std::abs(qdd[j] - v[j]));
            } else {
              worst_unbraked = std::max(worst_unbraked, std::abs(qdd[j] - v[j]));
            }
          }
        }
      }
    }
  }
  std::printf("PFL on the locked arm: worst |qdd_A - v_A| = %.3g rad/s^2 told of the brakes, %.3g not told\n", worst,
              worst_unbraked);
  EXPECT_GT(worst_unbraked, 1e-3);  // the premise: the free-joint solution is wrong on a held arm
}

TEST(Baselines, PassiveJointsGiveZeroAndIgnoreTheirReference) {
  const fw::RobotModel m = test::paperModel();
  test::SmcPflc smc(m, {});
  test::Ctc ctc(m, {});
  test::PdG pd(m, {});
  std::mt19937_64 rng(5);
  fw::ControlInput in = randomInput(rng);
  fw::ControlOutput ref_out[3];
  fw::Controller* cs[3] = {&smc, &ctc, &pd};
  for (int i = 0; i < 3; ++i) {
    cs[i]->setPassive(static_cast<fw::JointMask>(kJoint5 | 0xC0u), in.q_rad, in.qd_rad_s);  // bits above joint 6 are ignored
    EXPECT_EQ(cs[i]->passive(), kJoint5);
    cs[i]->step(in, ref_out[i]);
  }
  // A garbage reference at the passive joint changes nothing.
  in.ref.q_rad[4] = std::numeric_limits<double>::quiet_NaN();
  in.ref.qd_rad_s[4] = 1e6;
  in.ref.qdd_rad_s2[4] = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    fw::ControlOutput out;
    cs[i]->step(in, out);
    EXPECT_EQ(out.tau_Nm, ref_out[i].tau_Nm) << cs[i]->name();
    EXPECT_EQ(out.tau_Nm[4], 0.0);
    EXPECT_EQ(out.saturated & kJoint5, 0);
    // reset starts fully actuated (as TD-VDC's does).
    cs[i]->reset(in.q_rad, in.qd_rad_s, out.tau_Nm);
    EXPECT_EQ(cs[i]->passive(), fw::kNoJoints);
    // All joints passive: nothing is commanded.
    cs[i]->setPassive(0x3F, in.q_rad, in.qd_rad_s);
    cs[i]->step(in, out);
    EXPECT_EQ(out.tau_Nm, fw::JointVec::Zero()) << cs[i]->name();
    EXPECT_EQ(out.tau_required_Nm, fw::JointVec::Zero()) << cs[i]->name();
    EXPECT_EQ(out.saturated, fw::kNoJoints);
    // And back to fully actuated.
    cs[i]->setPassive(fw::kNoJoints, in.q_rad, in.qd_rad_s);
    EXPECT_EQ(cs[i]->passive(), fw::kNoJoints);
  }
}

// ---- (c) saturation ----------------------------------------------------------------------------

TEST(Baselines, SaturationClampsToTorqueLimitsAndReportsTheMask) {
  const fw::RobotModel m = test::paperModel();
  test::SmcPflc smc(m, {});
  test::Ctc ctc(m, {});
  test::PdG pd(m, {});
  int clamped = 0;
  for (fw::Controller* c : {static_cast<fw::Controller*>(&smc), static_cast<fw::Controller*>(&ctc),
                            static_cast<fw::Controller*>(&pd)}) {
    const bool is_pd = c == &pd;
    for (fw::JointMask P : {fw::kNoJoints, kJoint5}) {
      for (int jj = 0; jj < fw::kNumJoints; ++jj) {
        if (fw::inMask(P, jj)) continue;
        for (double sign : {1.0, -1.0}) {
          c->reset(test::homePose(), fw::JointVec::Zero(), fw::JointVec::Zero());
          c->setPassive(P, test::homePose(), fw::JointVec::Zero());
          // Drive joint jj far beyond its limit: a large position error for PD + g, a large
          // reference acceleration for the model-based laws (tau_jj ~ M~_jj qdd_d, M~_jj > 0).
          fw::ControlInput in;
          in.q_rad = test::homePose();
          in.ref.q_rad = in.q_rad;
          if (is_pd) {
            in.ref.q_rad[jj] += sign * 3.0;
          } else {
            in.ref.qdd_rad_s2[jj] = sign * 1e5;
          }
          fw::ControlOutput out;
          c->step(in, out);
          const double lim_jj = m.limits[static_cast<std::size_t>(jj)].torque_max_Nm;
          EXPECT_TRUE(fw::inMask(out.saturated, jj)) << c->name() << " joint " << jj + 1 << " mask " << int(out.saturated);
          EXPECT_EQ(out.tau_Nm[jj], sign * lim_jj) << c->name() << " joint " << jj + 1;
          EXPECT_GT(sign * out.tau_required_Nm[jj], lim_jj) << c->name() << " joint " << jj + 1;
          // Every joint: clamped joints sit on the limit with the required sign, the others pass
          // through unchanged; passive joints are neither commanded nor flagged.
          for (int j = 0; j < fw::kNumJoints; ++j) {
            const double lim = m.limits[static_cast<std::size_t>(j)].torque_max_Nm;
            EXPECT_LE(std::abs(out.tau_Nm[j]), lim);
            if (fw::inMask(out.saturated, j)) {
              ++clamped;
              EXPECT_EQ(std::abs(out.tau_Nm[j]), lim) << c->name() << " joint " << j + 1;
              EXPECT_GT(std::abs(out.tau_required_Nm[j]), lim) << c->name() << " joint " << j + 1;
              EXPECT_EQ(std::copysign(1.0, out.tau_Nm[j]), std::copysign(1.0, out.tau_required_Nm[j]));
            } else {
              EXPECT_EQ(out.tau_Nm[j], out.tau_required_Nm[j]) << c->name() << " joint " << j + 1;
              EXPECT_LE(std::abs(out.tau_required_Nm[j]), lim);
            }
          }
          if (P == kJoint5) {
            EXPECT_EQ(out.tau_Nm[4], 0.0);
            EXPECT_EQ(out.tau_required_Nm[4], 0.0);
            EXPECT_FALSE(fw::inMask(out.saturated, 4));
          }
        }
      }
    }
  }
  EXPECT_GT(clamped, 0);
}

TEST(Baselines, NonFiniteRequiredTorqueCommandsZeroAndIsReported) {
  const fw::RobotModel m = test::paperModel();
  test::PdG pd(m, {});
  fw::ControlInput in;
  in.q_rad = test::homePose();
  in.ref.q_rad = in.q_rad;
  in.ref.q_rad[2] = std::numeric_limits<double>::quiet_NaN();
  fw::ControlOutput out;
  pd.step(in, out);
  EXPECT_EQ(out.tau_Nm[2], 0.0);
  EXPECT_TRUE(fw::inMask(out.saturated, 2));
  EXPECT_TRUE(std::isnan(out.tau_required_Nm[2]));
}

// ---- (d) parameters ----------------------------------------------------------------------------

template <typename Make>
void expectRefused(Make make, const std::string& key, const std::string& value) {
  try {
    make();
    ADD_FAILURE() << "accepted bad " << key << " = " << value;
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(std::string(e.what()), AllOf(HasSubstr(key), HasSubstr(value), HasSubstr("must be")));
  }
}

TEST(Baselines, BadParametersAreRefusedWithTheirName) {
  const fw::RobotModel m = test::paperModel();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  auto smc = [&](auto edit) {
    return [&m, edit] {
      fw::SmcPflcParams p;
      edit(p);
      test::SmcPflc c(m, p);
    };
  };
  expectRefused(smc([](fw::SmcPflcParams& p) { p.lambda_per_s = -1.0; }), "lambda_per_s", "-1");
  expectRefused(smc([](fw::SmcPflcParams& p) { p.lambda_per_s = 0.0; }), "lambda_per_s", "> 0");
  expectRefused(smc([](fw::SmcPflcParams& p) { p.k_per_s = -2.0; }), "k_per_s", "-2");
  expectRefused(smc([&](fw::SmcPflcParams& p) { p.eta_rad_s2 = nan; }), "eta_rad_s2", "nan");
  expectRefused(smc([](fw::SmcPflcParams& p) { p.phi_rad_s = 0.0; }), "phi_rad_s", "0");
  expectRefused(smc([](fw::SmcPflcParams& p) { p.phi_rad_s = -0.05; }), "phi_rad_s", "-0.05");
  expectRefused(smc([&](fw::SmcPflcParams& p) { p.friction_smoothing_rad_s = inf; }), "friction_smoothing_rad_s",
                "inf");

  auto ctc = [&](auto edit) {
    return [&m, edit] {
      fw::ComputedTorqueParams p;
      edit(p);
      test::Ctc c(m, p);
    };
  };
  expectRefused(ctc([](fw::ComputedTorqueParams& p) { p.kp_per_s2 = -400.0; }), "kp_per_s2", "-400");
  expectRefused(ctc([](fw::ComputedTorqueParams& p) { p.kd_per_s = 0.0; }), "kd_per_s", "> 0");
  expectRefused(ctc([&](fw::ComputedTorqueParams& p) { p.kd_per_s = nan; }), "kd_per_s", "nan");
  expectRefused(ctc([](fw::ComputedTorqueParams& p) { p.friction_smoothing_rad_s = 0.0; }),
                "friction_smoothing_rad_s", "0");

  auto pd = [&](auto edit) {
    return [&m, edit] {
      fw::PdGravityParams p;
      edit(p);
      test::PdG c(m, p);
    };
  };
  expectRefused(pd([](fw::PdGravityParams& p) { p.kp_Nm_per_rad[2] = -1.0; }), "kp_Nm_per_rad[2]", "-1");
  expectRefused(pd([&](fw::PdGravityParams& p) { p.kd_Nms_per_rad[5] = nan; }), "kd_Nms_per_rad[5]", "nan");

  // The model's torque limits are checked too.
  fw::RobotModel bad = m;
  bad.limits[3].torque_max_Nm = 0.0;
  expectRefused([&] { test::PdG c(bad, {}); }, "torque_max_Nm", "0");

  // Boundary values that are allowed.
  fw::SmcPflcParams ok;
  ok.k_per_s = 0.0;
  ok.eta_rad_s2 = 0.0;
  EXPECT_NO_THROW(test::SmcPflc(m, ok));
  fw::PdGravityParams zero;
  zero.kp_Nm_per_rad.setZero();
  zero.kd_Nms_per_rad.setZero();
  EXPECT_NO_THROW(test::PdG(m, zero));
}

// ---- (e) closed loop on the exact model --------------------------------------------------------

struct Scenario {
  fw::JointVec q0_rad = test::loadedPose();
  fw::JointVec amplitude_rad = fw::JointVec::Constant(0.02);
  double frequency_hz = 0.5;
  double duration_s = 1.0;
  double t_split_s = 0.5;   // errors are reported separately before and after this time
  bool joint5_dies = false;  // at t_split: the plant's joint 5 delivers no torque from then on
  bool tell_controller = true;  // ... and the controller is told (setPassive)
};

struct LoopResult {
  double max_error_before_rad = 0.0;        // all joints, t < t_split
  double max_active_error_after_rad = 0.0;  // joints other than 5, t >= t_split
  double max_passive_excursion_rad = 0.0;   // |q5 - q5(t_split)| afterwards, for information
  int saturated_steps = 0;
};

// q_d = q0 + A sin(2 pi f t) from q(0) = q_d(0), qd(0) = qd_d(0); explicit Euler at 1e-4 s on
// qdd = M^-1 (tau - h) of the exact model, with the controller's saturated command applied.
LoopResult runLoop(fw::Controller& c, const ExactPlant& plant, const Scenario& sc) {
  constexpr double dt = 1e-4;
  const double w = 2.0 * std::numbers::pi * sc.frequency_hz;
  auto reference = [&](double t) {
    fw::JointReference r;
    r.q_rad = sc.q0_rad + sc.amplitude_rad * std::sin(w * t);
    r.qd_rad_s = sc.amplitude_rad * (w * std::cos(w * t));
    r.qdd_rad_s2 = sc.amplitude_rad * (-w * w * std::sin(w * t));
    return r;
  };
  fw::JointVec q = reference(0.0).q_rad;
  fw::JointVec qd = reference(0.0).qd_rad_s;
  c.reset(q, qd, fw::JointVec::Zero());
  c.setPassive(fw::kNoJoints, q, qd);
  LoopResult res;
  bool after = false;
  double q5_at_split = 0.0;
  const int steps = static_cast<int>(std::lround(sc.duration_s / dt));
  for (int k = 0; k < steps; ++k) {
    const double t = k * dt;
    if (!after && t >= sc.t_split_s) {
      after = true;
      q5_at_split = q[4];
      if (sc.joint5_dies && sc.tell_controller) c.setPassive(kJoint5, q, qd);
    }
    fw::ControlInput in;
    in.q_rad = q;
    in.qd_rad_s = qd;
    in.ref = reference(t);
    in.dt_s = dt;
    fw::ControlOutput out;
    c.step(in, out);
    if (out.saturated != fw::kNoJoints) ++res.saturated_steps;
    fw::JointVec tau = out.tau_Nm;
    if (after && sc.joint5_dies) tau[4] = 0.0;  // the plant: a dead actuator delivers nothing
    const fw::JointVec e = in.ref.q_rad - q;
    if (!after) {
      res.max_error_before_rad = std::max(res.max_error_before_rad, maxAbs(e));
    } else {
      for (int j = 0; j < fw::kNumJoints; ++j) {
        if (j != 4) res.max_active_error_after_rad = std::max(res.max_active_error_after_rad, std::abs(e[j]));
      }
      res.max_passive_excursion_rad = std::max(res.max_passive_excursion_rad, std::abs(q[4] - q5_at_split));
    }
    const fw::JointVec qdd = plant.forward(q, qd, tau);
    q += dt * qd;
    qd += dt * qdd;
  }
  return res;
}

TEST(Baselines, ClosedLoopTracksSmallSinusoidOnExactModel) {
  const fw::RobotModel m = test::paperModel();
  const ExactPlant plant(m);
  test::SmcPflc smc(m, smcNoFriction());  // the exact plant has no friction
  test::Ctc ctc(m, ctcNoFriction());
  test::PdG pd(m, {});
  for (fw::Controller* c : {static_cast<fw::Controller*>(&smc), static_cast<fw::Controller*>(&ctc),
                            static_cast<fw::Controller*>(&pd)}) {
    const LoopResult r = runLoop(*c, plant, Scenario{});
    const double max_e = std::max(r.max_error_before_rad, r.max_active_error_after_rad);
    std::printf("%-8s fully actuated, 0.02 rad at 0.5 Hz: max |e| = %.3g rad\n", c->name(), max_e);
    EXPECT_LT(max_e, 1e-3) << c->name();
    EXPECT_EQ(r.saturated_steps, 0) << c->name();
  }
}

TEST(Baselines, ClosedLoopKeepsActiveJointsWhenJoint5DiesHalfway) {
  const fw::RobotModel m = test::paperModel();
  const ExactPlant plant(m);
  test::SmcPflc smc(m, smcNoFriction());
  test::Ctc ctc(m, ctcNoFriction());
  Scenario sc;
  sc.joint5_dies = true;
  for (fw::Controller* c : {static_cast<fw::Controller*>(&smc), static_cast<fw::Controller*>(&ctc)}) {
    const LoopResult r = runLoop(*c, plant, sc);
    std::printf("%-8s small sinusoid, joint 5 passive from 0.5 s: max |e| before %.3g rad, active after %.3g "
                "rad (q5 moved %.3g rad)\n",
                c->name(), r.max_error_before_rad, r.max_active_error_after_rad, r.max_passive_excursion_rad);
    EXPECT_LT(r.max_error_before_rad, 1e-3) << c->name();
    EXPECT_LT(r.max_active_error_after_rad, 1e-2) << c->name();
    EXPECT_EQ(r.saturated_steps, 0) << c->name();
  }
}

// On the exact model collocated PFL makes the failure invisible to the active joints: their error
// after it is that of the healthy arm on the same trajectory (Euler/ZOH error only). A controller
// that is not told (full-rank law, joint 5's torque simply lost) is clearly worse, which shows that
// the scenario can tell the two apart. docs/derivations.md §11's test trajectory from the home pose, where
// the free wrist 2 is strongly coupled to joint 1 (§10): it moves by a quarter radian here.
TEST(Baselines, ClosedLoopFailureIsInvisibleToActiveJointsOnExactModel) {
  const fw::RobotModel m = test::paperModel();
  const ExactPlant plant(m);
  test::SmcPflc smc(m, smcNoFriction());
  test::Ctc ctc(m, ctcNoFriction());
  Scenario healthy_sc;
  healthy_sc.q0_rad = test::homePose();
  healthy_sc.amplitude_rad = fw::JointVec(0.6, 0.4, 0.5, 0.6, 0.6, 0.6);
  healthy_sc.frequency_hz = 0.25;
  Scenario failed_sc = healthy_sc;
  failed_sc.joint5_dies = true;
  Scenario untold_sc = failed_sc;
  untold_sc.tell_controller = false;
  for (fw::Controller* c : {static_cast<fw::Controller*>(&smc), static_cast<fw::Controller*>(&ctc)}) {
    const LoopResult healthy = runLoop(*c, plant, healthy_sc);
    const LoopResult failed = runLoop(*c, plant, failed_sc);
    const LoopResult untold = runLoop(*c, plant, untold_sc);
    std::printf("%-8s §11 trajectory, active error after 0.5 s: healthy %.3g, joint 5 passive %.3g, not told %.3g "
                "rad (q5 moved %.3g rad)\n",
                c->name(), healthy.max_active_error_after_rad, failed.max_active_error_after_rad,
                untold.max_active_error_after_rad, failed.max_passive_excursion_rad);
    EXPECT_EQ(failed.saturated_steps, 0) << c->name();
    EXPECT_GT(failed.max_passive_excursion_rad, 0.1) << c->name();
    EXPECT_LT(failed.max_active_error_after_rad, 1.1 * healthy.max_active_error_after_rad + 1e-7) << c->name();
    EXPECT_GT(untold.max_active_error_after_rad, 5.0 * healthy.max_active_error_after_rad) << c->name();
  }
}

// ---- (f) no heap allocation on the real-time path ----------------------------------------------

TEST(Baselines, StepResetAndSetPassiveDoNotAllocate) {
  const fw::RobotModel m = test::paperModel();
  test::SmcPflc smc(m, {});
  test::Ctc ctc(m, {});
  test::PdG pd(m, {});
  fw::Controller* cs[3] = {&smc, &ctc, &pd};
  const fw::JointMask modes[] = {fw::kNoJoints, kJoint5, maskOf({2, 5}), maskOf({1, 3, 6}), 0x3F};
  std::mt19937_64 rng(9);
  std::vector<fw::ControlInput> inputs;
  for (int k = 0; k < 64; ++k) inputs.push_back(randomInput(rng));
  fw::ControlOutput out;
  double checksum = 0.0;

  // The counter works.
  {
    test::CountAllocations sanity;
    auto p = std::make_unique<double[]>(16);
    p[3] = 1.0;
    ASSERT_GE(sanity.allocations(), 1);
  }

  long allocations = 0;
  {
    test::CountAllocations count;
#ifdef EIGEN_RUNTIME_NO_MALLOC  // rtcheck preset: Eigen's own heap use (std::malloc) asserts too
    Eigen::internal::set_is_malloc_allowed(false);
#endif
    // 10 000 step() calls, cycling through the controllers; every 300 calls each one is reset and
    // switched to the next passive set.
    for (int k = 0; k < 10000; ++k) {
      const fw::ControlInput& in = inputs[static_cast<std::size_t>(k) % inputs.size()];
      fw::Controller* c = cs[k % 3];
      if (k % 300 < 3) {
        c->reset(in.q_rad, in.qd_rad_s, out.tau_Nm);
        c->setPassive(modes[(k / 300) % 5], in.q_rad, in.qd_rad_s);
      }
      c->step(in, out);
      checksum += out.tau_Nm.sum();
    }
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(true);
#endif
    allocations = count.allocations();
  }
  EXPECT_EQ(allocations, 0) << "heap allocations during 10 000 step() calls";
  EXPECT_TRUE(std::isfinite(checksum));
}

}  // namespace
}  // namespace tdvdc
