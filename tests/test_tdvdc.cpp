// TD-VDC: the link recursion against MuJoCo's inverse dynamics, Theorem 1 in every underactuated
// cycle, closed-loop tracking on the simulated drives (fully actuated, then with joint 5 dead),
// bumpless switching, and bad parameters.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/sim_hal/plant.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using testing::HasSubstr;

TEST(TdVdc, LinkRecursionWithExactModelReproducesMujocoInverseDynamics) {
  // gamma = 1 and Vr = V (qdr = qd, qddr = qdd): the VDC recursion with the rigid-body terms is
  // the inverse dynamics of the model.
  for (const fw::RobotModel& model : {test::cb3Model(), test::paperModel()}) {
    fw::TdVdcParams p;
    p.gamma = 1.0;
    const test::TdVdc c(model, p);
    const sim::MujocoPlant plant(model, sim::MjcfOptions{});
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> uq(-std::numbers::pi, std::numbers::pi), uv(-3, 3), ua(-20, 20);
    double worst = 0.0;
    for (int s = 0; s < 1000; ++s) {
      fw::JointVec q, qd, qdd;
      for (int j = 0; j < 6; ++j) {
        q[j] = uq(rng);
        qd[j] = uv(rng);
        qdd[j] = ua(rng);
      }
      fw::JointVec ours, mj;
      c.modelBasedTorques(q, qd, qd, qdd, ours);
      plant.inverseDynamics(q, qd, qdd, mj);
      const double rel = (ours - mj).lpNorm<Eigen::Infinity>() / mj.lpNorm<Eigen::Infinity>();
      worst = std::max(worst, rel);
      ASSERT_LE(rel, 1e-9) << model.name << " state " << s;
    }
    std::printf("%s: worst relative error of the VDC recursion vs mj_inverse: %.2e\n", model.name.c_str(), worst);
  }
}

TEST(TdVdc, RequiredTorqueIsAffineInRequiredAccelerationWithSlopeMbar) {
  // The basis of the closed-form Theorem-1 solution: d tau_r / d qddr = gamma (M(q) + I_m).
  const fw::RobotModel model = test::paperModel();
  fw::TdVdcParams p;
  p.gamma = 0.7;
  p.coulomb_compensation = false;
  const test::TdVdc c(model, p);
  fw::Chain chain = fw::makeChain(model);
  fw::JointVec q = test::loadedPose(), qd, qdr, qddr;
  qd << 0.1, -0.2, 0.3, 0.4, -0.5, 0.6;
  qdr = qd * 1.1;
  qddr << 1, 2, 3, 4, 5, 6;
  fw::JointVec t0, t1;
  c.requiredTorques(q, qd, qdr, qddr, t0);
  fw::JointMat M;
  fw::massMatrix(chain, q, M);
  for (int j = 0; j < 6; ++j) {
    c.requiredTorques(q, qd, qdr, qddr + fw::JointVec::Unit(j), t1);
    EXPECT_LE((t1 - t0 - 0.7 * M.col(j)).norm(), 1e-10 * M.norm()) << "column " << j;
  }
}

// Joint-space tracking of docs/derivations.md §14: home pose + A sin(2 pi 0.25 t), on the plant = the
// nominal model (exact), ideal sensing; joint 5 dead (and known) from t_fail.
struct TrackResult {
  double rms_before = 0.0, rms_after = 0.0;  // worst active joint, RMS [rad]
  double max_theorem1_residual_Nm = 0.0;
  double max_passive_command_Nm = 0.0;
  double max_jump_at_switch_Nm = 0.0;
  bool finite = true;
};

TrackResult track(const fw::TdVdcParams& params, double t_fail, double t_end, fw::JointMask passive_mask) {
  const fw::RobotModel model = test::paperModel();
  sim::SimOptions o = sim::SimOptions::ideal();
  for (int j = 0; j < 6; ++j) {
    if (fw::inMask(passive_mask, j)) {
      sim::FaultSpec f;
      f.joint = j + 1;
      f.kind = sim::FaultKind::kActuatorDeadReported;
      f.at_s = t_fail;
      o.faults.push_back(f);
    }
  }
  sim::SimulatedDrives drives(model, o);
  test::TdVdc ctl(model, params);
  const fw::JointVec q0 = test::homePose();
  fw::JointVec A;
  A << 0.6, 0.4, 0.5, 0.6, 0.6, 0.6;
  const double w = 2 * std::numbers::pi * 0.25;
  auto ref = [&](double t) {
    fw::JointReference r;
    r.q_rad = q0 + A * std::sin(w * t);
    r.qd_rad_s = A * w * std::cos(w * t);
    r.qdd_rad_s2 = -A * w * w * std::sin(w * t);
    return r;
  };
  hal::BusFeedback fb;
  const fw::JointReference r0 = ref(0.0);
  drives.reset(r0.q_rad, r0.qd_rad_s, fb);
  ctl.reset(r0.q_rad, r0.qd_rad_s, fw::JointVec::Zero());
  TrackResult res;
  std::array<double, 6> sq_before{}, sq_after{};
  long n_before = 0, n_after = 0;
  const double T = o.period_s;
  const auto steps = static_cast<long>(std::llround(t_end / T));
  const auto fail_step = static_cast<long>(std::llround(t_fail / T));
  fw::ControlOutput out;
  fw::JointVec last_tau = fw::JointVec::Zero();
  hal::BusCommands cmd;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * T;
    if (k == fail_step) {
      fw::JointVec q, qd;
      for (int j = 0; j < 6; ++j) {
        q[j] = fb.drive[static_cast<std::size_t>(j)].position_rad;
        qd[j] = fb.drive[static_cast<std::size_t>(j)].velocity_rad_s;
      }
      ctl.setPassive(passive_mask, q, qd);  // known failure instant (docs/derivations.md §13.5)
    }
    fw::ControlInput in;
    for (int j = 0; j < 6; ++j) {
      in.q_rad[j] = fb.drive[static_cast<std::size_t>(j)].position_rad;
      in.qd_rad_s[j] = fb.drive[static_cast<std::size_t>(j)].velocity_rad_s;
    }
    in.ref = ref(t);
    in.dt_s = T;
    ctl.step(in, out);
    if (k == fail_step) {
      for (int j = 0; j < 6; ++j) {
        if (!fw::inMask(passive_mask, j)) {
          res.max_jump_at_switch_Nm = std::max(res.max_jump_at_switch_Nm, std::abs(out.tau_Nm[j] - last_tau[j]));
        }
      }
    }
    last_tau = out.tau_Nm;
    if (k >= fail_step) {
      res.max_theorem1_residual_Nm = std::max(res.max_theorem1_residual_Nm, out.passive_required_torque_max_Nm);
      for (int j = 0; j < 6; ++j) {
        if (fw::inMask(passive_mask, j)) res.max_passive_command_Nm = std::max(res.max_passive_command_Nm, std::abs(out.tau_Nm[j]));
      }
    }
    const fw::JointVec e = in.ref.q_rad - in.q_rad;
    for (std::size_t j = 0; j < 6; ++j) {
      if (k < fail_step) {
        sq_before[j] += e[static_cast<int>(j)] * e[static_cast<int>(j)];
      } else {
        sq_after[j] += e[static_cast<int>(j)] * e[static_cast<int>(j)];
      }
    }
    (k < fail_step ? n_before : n_after)++;
    for (std::size_t j = 0; j < 6; ++j) cmd.drive[j] = {out.tau_Nm[static_cast<int>(j)], true, false};
    drives.cycle(cmd, fb);
    if (!drives.plant().finite()) {
      res.finite = false;
      return res;
    }
  }
  for (int j = 0; j < 6; ++j) {
    if (n_before > 0) res.rms_before = std::max(res.rms_before, std::sqrt(sq_before[static_cast<std::size_t>(j)] / n_before));
    if (n_after > 0 && !fw::inMask(passive_mask, j)) {
      res.rms_after = std::max(res.rms_after, std::sqrt(sq_after[static_cast<std::size_t>(j)] / n_after));
    }
  }
  return res;
}

fw::TdVdcParams exactParams() {
  fw::TdVdcParams p;
  p.coulomb_compensation = false;  // the ideal plant has no friction
  return p;
}

TEST(TdVdc, LinearTheorem1CorrectionEqualsTheVerifyingRecursion) {
  // The real-time path corrects the torques linearly after solving Theorem 1; the studies
  // recompute them by a full recursion. Same state, same steps: the same torques.
  const fw::RobotModel model = test::paperModel();
  fw::TdVdcParams slow;
  slow.gamma = 1.2;
  slow.kj_Nms_per_rad = 0.5;
  fw::TdVdcParams fast = slow;
  fast.verify_theorem1 = false;
  test::TdVdc a(model, slow), b(model, fast);
  const fw::JointVec q = test::loadedPose();
  fw::JointVec qd;
  qd << 0.1, -0.2, 0.3, 0.4, -0.5, 0.6;
  for (fw::JointMask passive : {fw::JointMask{1u << 4}, fw::JointMask{(1u << 1) | (1u << 5)}}) {
    a.reset(q, qd, fw::JointVec::Constant(1.0));
    b.reset(q, qd, fw::JointVec::Constant(1.0));
    a.setPassive(passive, q, qd);
    b.setPassive(passive, q, qd);
    fw::ControlInput in;
    in.q_rad = q;
    in.qd_rad_s = qd;
    in.ref.q_rad = q + fw::JointVec::Constant(0.01);
    in.ref.qd_rad_s = qd;
    in.ref.qdd_rad_s2 = fw::JointVec::Constant(0.3);
    fw::ControlOutput oa, ob;
    for (int k = 0; k < 5; ++k) {
      a.step(in, oa);
      b.step(in, ob);
      EXPECT_LE((oa.tau_required_Nm - ob.tau_required_Nm).cwiseAbs().maxCoeff(), 1e-9) << int(passive) << " step " << k;
      EXPECT_LE(ob.passive_required_torque_max_Nm, 1e-9);
      in.q_rad += 1e-4 * in.qd_rad_s;
    }
  }
}

TEST(TdVdc, TracksFullyActuatedThenWithJoint5Passive) {
  const TrackResult r = track(exactParams(), 2.0, 4.0, 1u << 4);
  std::printf("RMS active-joint error: before %.2e rad, after %.2e rad; Theorem-1 residual %.2e N m; "
              "torque jump at the switch %.3f N m\n",
              r.rms_before, r.rms_after, r.max_theorem1_residual_Nm, r.max_jump_at_switch_Nm);
  ASSERT_TRUE(r.finite);
  // docs/derivations.md §14 prototype: 7e-7 .. 1.2e-5 rad before, 1.2e-6 .. 3.4e-5 after.
  EXPECT_LE(r.rms_before, 5e-5);
  EXPECT_LE(r.rms_after, 2e-4);
  EXPECT_LE(r.max_theorem1_residual_Nm, 1e-9);
  EXPECT_EQ(r.max_passive_command_Nm, 0.0);
  // Bumpless (issue: the estimator history is re-seeded at the switch): the active joints'
  // commands move by less than 0.1 N m in the switch cycle (measured 0.007 N m).
  EXPECT_LE(r.max_jump_at_switch_Nm, 0.1);
}

TEST(TdVdc, AnyPassiveSetTwoJoints) {
  const TrackResult r = track(exactParams(), 1.0, 2.5, (1u << 4) | (1u << 5));
  std::printf("joints 5+6 passive: RMS active-joint error after %.2e rad, Theorem-1 residual %.2e N m, "
              "torque jump at the switch %.3f N m\n",
              r.rms_after, r.max_theorem1_residual_Nm, r.max_jump_at_switch_Nm);
  ASSERT_TRUE(r.finite);
  EXPECT_LE(r.max_theorem1_residual_Nm, 1e-9);
  EXPECT_LE(r.rms_after, 1e-3);
  EXPECT_LE(r.max_jump_at_switch_Nm, 0.1);  // bumpless for a two-joint passive set too
}

TEST(TdVdc, BadParametersAreRefusedWithKeyAndRange) {
  auto refusal = [](fw::TdVdcParams p) -> std::string {
    try {
      test::TdVdc c(test::paperModel(), p);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "accepted";
  };
  fw::TdVdcParams p;
  p.gamma = 2.0;
  EXPECT_THAT(refusal(p), HasSubstr("gamma = 2 is not allowed: expected a scale in (0, 2)"));
  p = {};
  p.gamma = 0.0;
  EXPECT_THAT(refusal(p), HasSubstr("gamma = 0"));
  p = {};
  p.kv_per_s = -1.0;
  EXPECT_THAT(refusal(p), HasSubstr("kv_per_s = -1"));
  p = {};
  p.lambda_per_s = std::nan("");
  EXPECT_THAT(refusal(p), HasSubstr("lambda_per_s = nan"));
  p = {};
  p.tde_filter_hz = 6000.0;
  EXPECT_THAT(refusal(p), HasSubstr("tde_filter_hz = 6000"));
}

TEST(TdVdc, TheJointSideGainIsCappedPerJointByTheLoopGainRule) {
  // k_j (qdr - qd) on a joint of inertia J, closed through the period and the drive's latency, is
  // a loop with gain a = k_j T / J per period: the rule keeps a <= kJointLoopGainMax per joint, so
  // one scalar k_j serves the shoulder (J ~ 8 kg m^2) and the last wrist (J ~ 1e-3 kg m^2).
  const fw::RobotModel model = test::paperModel();
  const fw::Chain chain = fw::makeChain(model);
  fw::JointMat M;
  fw::massMatrix(chain, test::loadedPose(), M);
  for (double T : {1e-3, 1e-4}) {
    const fw::JointVec cap = fw::kjCapRule_Nms_per_rad(M, T);
    for (int j = 0; j < fw::kNumJoints; ++j) EXPECT_DOUBLE_EQ(cap[j], fw::kJointLoopGainMax * M(j, j) / T) << j;
    fw::TdVdcParams p;
    p.period_s = T;
    p.kj_Nms_per_rad = 4.0;
    p.kj_cap_Nms_per_rad = cap;
    const test::TdVdc c(model, p);
    for (int j = 0; j < fw::kNumJoints; ++j) EXPECT_DOUBLE_EQ(c.jointGains_Nms_per_rad()[j], std::min(4.0, cap[j])) << j;
  }
  // At 1 kHz the last wrist joint is held to 0.3 J / T (about 0.3 N m s/rad), the others keep 4.
  const fw::JointVec cap_1k = fw::kjCapRule_Nms_per_rad(M, 1e-3);
  EXPECT_LT(cap_1k[5], 1.0);
  EXPECT_GT(cap_1k.head<5>().minCoeff(), 4.0);
  // Without a rule (the default), k_j is every joint's.
  const test::TdVdc plain(model, [] {
    fw::TdVdcParams p;
    p.kj_Nms_per_rad = 4.0;
    return p;
  }());
  EXPECT_EQ(plain.jointGains_Nms_per_rad(), fw::JointVec::Constant(4.0));

  auto refusal = [&](const fw::JointVec& caps) -> std::string {
    fw::TdVdcParams p;
    p.kj_cap_Nms_per_rad = caps;
    try {
      test::TdVdc c(model, p);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "accepted";
  };
  fw::JointVec caps = fw::JointVec::Constant(1.0);
  caps[2] = 0.0;
  EXPECT_THAT(refusal(caps), HasSubstr("kj_cap_Nms_per_rad (joint 3) = 0 is not allowed"));
  caps[2] = std::nan("");
  EXPECT_THAT(refusal(caps), HasSubstr("kj_cap_Nms_per_rad (joint 3) = nan"));
  EXPECT_THROW(fw::kjCapRule_Nms_per_rad(M, 0.0), std::invalid_argument);
  fw::JointMat singular = M;
  singular(4, 4) = 0.0;
  try {
    (void)fw::kjCapRule_Nms_per_rad(singular, 1e-3);
    ADD_FAILURE() << "a zero inertia was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("joint 5 has 0"));
  }
}

TEST(TdVdc, ABrakedPassiveJointIsTakenAtRestNotSolvedAsAFreeSwing) {
  // A safe stop brakes the joints it cannot drive. Theorem 1 would solve such a joint's motion as
  // a free swing under gravity and integrate it into its required velocity, which then drives the
  // links beyond it against a joint that is in fact held. Told of the brake, TD-VDC must drive the
  // other joints exactly as if the braked joint were an active one held at rest: the same link
  // recursion with q̇_r = q̈_r = 0 there (its own TDE memory only enters its own, unused, torque).
  // The TDE's memory says the wrist was receiving its gravity torque when it died (as in the cycle
  // of the fault), so Theorem 1 has a fall to solve.
  const fw::RobotModel model = test::paperModel();
  fw::TdVdcParams p;
  p.gamma = 1.0;
  p.kj_Nms_per_rad = 0.5;
  p.tde_filter_hz = 50.0;
  const fw::JointVec q = test::loadedPose();
  const fw::JointVec qd = fw::JointVec::Zero();
  fw::JointVec gravity_Nm;
  fw::gravityTorques(fw::makeChain(model), q, gravity_Nm);
  constexpr int kWrist1 = 3;
  constexpr fw::JointMask kDead = 1u << kWrist1;
  fw::ControlInput in;
  in.q_rad = q;
  in.qd_rad_s = qd;
  in.ref.q_rad = q;
  in.ref.q_rad[1] += 0.01;  // something for the active joints to do
  test::TdVdc held(model, p), braked(model, p), free(model, p);
  for (test::TdVdc* c : {&held, &braked, &free}) c->reset(q, qd, gravity_Nm);
  braked.setPassive(kDead, q, qd);
  braked.setBraked(kDead | (1u << 1));  // bits outside the passive set (joint 2) are ignored
  free.setPassive(kDead, q, qd);
  double worst_braked = 0.0, worst_free = 0.0;
  fw::ControlOutput oh, ob, of;
  for (int k = 0; k < 200; ++k) {  // the arm at rest for 20 ms
    held.step(in, oh);
    braked.step(in, ob);
    free.step(in, of);
    held.setAppliedTorque(ob.tau_Nm);  // the torque the arm received: 0 at the dead joint
    for (int j = 0; j < fw::kNumJoints; ++j) {
      if (j == kWrist1) continue;
      worst_braked = std::max(worst_braked, std::abs(ob.tau_Nm[j] - oh.tau_Nm[j]));
      worst_free = std::max(worst_free, std::abs(of.tau_Nm[j] - oh.tau_Nm[j]));
    }
    ASSERT_EQ(ob.tau_Nm[kWrist1], 0.0);
  }
  std::printf("wrist 1 dead at rest for 20 ms: active torques against the held arm's, %.3g N m braked, %.3g N m "
              "free (Theorem 1); the free joint's required velocity %.3g rad/s\n",
              worst_braked, worst_free, free.requiredVelocity_rad_s()[kWrist1]);
  EXPECT_LE(worst_braked, 1e-9);
  EXPECT_GT(worst_free, 1e-3);  // the premise: the free swing drives the others differently
  EXPECT_EQ(braked.requiredVelocity_rad_s()[kWrist1], 0.0);
  EXPECT_GT(std::abs(free.requiredVelocity_rad_s()[kWrist1]), 1e-3);
  // setPassive clears the brake set: the next passive set starts free.
  test::TdVdc c(model, p);
  c.reset(q, qd, gravity_Nm);
  c.setPassive(kDead, q, qd);
  c.setBraked(kDead);
  c.setPassive(kDead, q, qd);
  fw::ControlOutput out;
  for (int k = 0; k < 200; ++k) c.step(in, out);
  EXPECT_GT(std::abs(c.requiredVelocity_rad_s()[kWrist1]), 1e-3);
}

}  // namespace
}  // namespace tdvdc

namespace tdvdc {
namespace {

// Convergence from an offset, exact model, from rest. With the joint-level TDE the loop is
//   Mbar(q) ds/dt + sum_i J_i^T Mbar_i Jdot_i s = -kv Mbar(q) s,
// the coupling term appearing because VDC's required accelerations Ar_i carry Jdot qdr where the
// actual ones carry Jdot qd (TD-VDC has no C_i Vr_i term to complete it to a skew C(q, qd) s).
// So e(t) follows the designed e0 (kv e^-lt - l e^-kv t) / (kv - l) on the heavy joints and is
// slower on the light, strongly coupled wrist; the joint-side gain kj of eq. (8) speeds the
// wrist back up (it adds kj / Mbar_jj to its rate).
struct Convergence {
  fw::JointVec e_02, e_05;
};

Convergence convergeFromOffset(double kj) {
  const fw::RobotModel model = test::paperModel();
  sim::SimulatedDrives drives(model, sim::SimOptions::ideal());
  fw::TdVdcParams p;
  p.coulomb_compensation = false;
  p.kj_Nms_per_rad = kj;
  test::TdVdc ctl(model, p);
  fw::JointVec q_ref;
  q_ref << 0.0, -1.2006, 1.4005, -1.7707, -1.5708, 0.0;
  hal::BusFeedback fb;
  drives.reset(q_ref + fw::JointVec::Constant(0.02), fw::JointVec::Zero(), fb);
  ctl.reset(q_ref + fw::JointVec::Constant(0.02), fw::JointVec::Zero(), fw::JointVec::Zero());
  fw::ControlOutput out;
  hal::BusCommands cmd;
  Convergence c;
  for (int k = 1; k <= 5000; ++k) {
    fw::ControlInput in;
    for (int j = 0; j < 6; ++j) {
      in.q_rad[j] = fb.drive[static_cast<std::size_t>(j)].position_rad;
      in.qd_rad_s[j] = fb.drive[static_cast<std::size_t>(j)].velocity_rad_s;
    }
    in.ref.q_rad = q_ref;
    ctl.step(in, out);
    for (std::size_t j = 0; j < 6; ++j) cmd.drive[j] = {out.tau_Nm[static_cast<int>(j)], true, false};
    drives.cycle(cmd, fb);
    if (k == 2000) c.e_02 = q_ref - drives.plant().position();
  }
  c.e_05 = q_ref - drives.plant().position();
  return c;
}

TEST(TdVdc, ConvergesFromAnOffsetAtTheDesignedRateOnTheHeavyJoints) {
  const fw::TdVdcParams p;
  const double l = p.lambda_per_s, kv = p.kv_per_s, t = 0.2;
  const double designed = -0.02 * (kv * std::exp(-l * t) - l * std::exp(-kv * t)) / (kv - l);
  const Convergence c = convergeFromOffset(0.0);
  const Convergence fast = convergeFromOffset(0.5);
  std::printf("e(0.2 s) kj = 0:   %.2e %.2e %.2e %.2e %.2e %.2e rad (designed %.2e)\n", c.e_02[0], c.e_02[1], c.e_02[2],
              c.e_02[3], c.e_02[4], c.e_02[5], designed);
  std::printf("e(0.2 s) kj = 0.5: %.2e %.2e %.2e %.2e %.2e %.2e rad\n", fast.e_02[0], fast.e_02[1], fast.e_02[2],
              fast.e_02[3], fast.e_02[4], fast.e_02[5]);
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(c.e_02[j], designed, 0.35 * std::abs(designed)) << "joint " << j + 1;
  for (int j = 3; j < 6; ++j) {
    EXPECT_LT(std::abs(c.e_02[j]), 4.0 * std::abs(designed)) << "joint " << j + 1;
    EXPECT_LT(std::abs(fast.e_02[j]), 0.6 * std::abs(c.e_02[j])) << "kj speeds up joint " << j + 1;
  }
  EXPECT_LT(c.e_05.lpNorm<Eigen::Infinity>(), 5e-5);
}

}  // namespace
}  // namespace tdvdc
