// The simulated drives: each injected fault kind shows in the drives' outputs exactly as
// specified (sim_options.hpp), the realism options do what they say, and bad options are refused.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using testing::HasSubstr;

constexpr int kJ5 = 4;  // joint 5, 0-based
constexpr std::int64_t kFaultCycle = 1000;
constexpr std::size_t kFj = 4;

// Holds the loaded pose with exact gravity compensation + PD, logging what the drives report.
struct HoldRun {
  std::vector<hal::BusFeedback> fb;         // feedback after each cycle (index k = after cycle k)
  std::vector<hal::BusCommands> cmd;        // command sent in cycle k
  std::vector<std::array<double, 6>> delivered;
  std::vector<hal::CycleStatus> status;
  fw::JointVec q_final;
  fw::JointVec q_hold;
};

HoldRun hold(sim::SimOptions o, int cycles, fw::JointVec q_hold = test::loadedPose()) {
  const fw::RobotModel model = test::cb3Model();
  const fw::Chain chain = fw::makeChain(model);
  sim::SimulatedDrives drives(model, o);
  HoldRun r;
  r.q_hold = q_hold;
  hal::BusFeedback fb;
  drives.reset(q_hold, fw::JointVec::Zero(), fb);
  const double kp[6] = {4000, 4000, 2000, 400, 400, 50};
  const double kd[6] = {200, 200, 100, 10, 10, 1};
  for (int k = 0; k < cycles; ++k) {
    fw::JointVec q;
    for (int j = 0; j < 6; ++j) q[j] = fb.drive[static_cast<std::size_t>(j)].position_rad;
    fw::JointVec g;
    fw::gravityTorques(chain, q, g);
    hal::BusCommands c;
    for (std::size_t j = 0; j < 6; ++j) {
      const int i = static_cast<int>(j);
      c.drive[j] = {g[i] + kp[j] * (q_hold[i] - fb.drive[j].position_rad) - kd[j] * fb.drive[j].velocity_rad_s,
                    true, false};
    }
    r.status.push_back(drives.cycle(c, fb));
    r.cmd.push_back(c);
    r.fb.push_back(fb);
    std::array<double, 6> d{};
    for (std::size_t j = 0; j < 6; ++j) d[j] = drives.truth()[j].delivered_torque_Nm;
    r.delivered.push_back(d);
  }
  r.q_final = drives.plant().position();
  return r;
}

sim::SimOptions withFault(sim::FaultKind kind, int joint = 5) {
  sim::SimOptions o = sim::SimOptions::ideal();
  sim::FaultSpec f;
  f.joint = joint;
  f.kind = kind;
  f.at_cycle = kFaultCycle;
  f.torque_fraction = 0.3;
  o.faults.push_back(f);
  return o;
}

TEST(SimDrives, HealthyDrivesHoldThePoseAndReportOperationEnabled) {
  const HoldRun r = hold(sim::SimOptions::ideal(), 2000);
  EXPECT_LE((r.q_final - r.q_hold).lpNorm<Eigen::Infinity>(), 1e-6);
  for (const auto& d : r.fb.back().drive) {
    EXPECT_TRUE(hal::statusword::isOperationEnabled(d.statusword));
    EXPECT_EQ(d.error_code, hal::emcy::kNoError);
    EXPECT_EQ(d.sequence, 2001u);  // the reset sample + one per cycle
    EXPECT_EQ(d.sample_age_s, 0.0);
  }
}

TEST(SimDrives, ActuatorDeadReportedDeliversNothingAndReportsFault) {
  const HoldRun r = hold(withFault(sim::FaultKind::kActuatorDeadReported), 3000);
  const std::size_t before = kFaultCycle - 1, at = kFaultCycle;
  EXPECT_NE(r.delivered[before][kFj], 0.0);
  EXPECT_TRUE(hal::statusword::isOperationEnabled(r.fb[before].drive[kFj].statusword));
  for (std::size_t k = at; k < r.fb.size(); ++k) {
    ASSERT_EQ(r.delivered[k][kFj], 0.0) << "cycle " << k;
    ASSERT_TRUE(hal::statusword::isFault(r.fb[k].drive[kFj].statusword));
    ASSERT_EQ(r.fb[k].drive[kFj].error_code, hal::emcy::kMotorCommutation);
    ASSERT_EQ(r.fb[k].drive[kFj].torque_Nm, 0.0);
    ASSERT_EQ(r.fb[k].drive[kFj].sequence, r.fb[k - 1].drive[kFj].sequence + 1) << "encoder keeps reporting";
  }
  // Gravity loads joint 5 at this pose: with its actuator dead it swings away from the hold.
  EXPECT_GT(std::abs(r.q_final[kJ5] - r.q_hold[kJ5]), 1e-2);
  EXPECT_NEAR(r.fb.back().drive[kFj].position_rad, r.q_final[kJ5], 1e-15);
}

TEST(SimDrives, ActuatorDeadSilentDeliversNothingButLooksHealthy) {
  const HoldRun r = hold(withFault(sim::FaultKind::kActuatorDeadSilent), 3000);
  for (std::size_t k = kFaultCycle; k < r.fb.size(); ++k) {
    ASSERT_EQ(r.delivered[k][kFj], 0.0);
    ASSERT_TRUE(hal::statusword::isOperationEnabled(r.fb[k].drive[kFj].statusword));
    ASSERT_EQ(r.fb[k].drive[kFj].error_code, hal::emcy::kNoError);
    // The current loop still believes it produces the command (within the drive's limit).
    ASSERT_NEAR(r.fb[k].drive[kFj].torque_Nm, std::clamp(r.cmd[k].drive[kFj].torque_Nm, -56.0, 56.0), 1e-12);
  }
  EXPECT_GT(std::abs(r.q_final[kJ5] - r.q_hold[kJ5]), 1e-2);
}

TEST(SimDrives, DriveSilentStopsFeedbackAndTimesOut) {
  sim::SimOptions o = withFault(sim::FaultKind::kDriveSilent);
  o.drive_silent_timeout_cycles = 10;
  const HoldRun r = hold(o, 1100);
  const hal::DriveFeedback last_good = r.fb[kFaultCycle - 1].drive[kFj];
  for (std::size_t k = kFaultCycle; k < r.fb.size(); ++k) {
    const hal::DriveFeedback& d = r.fb[k].drive[kFj];
    ASSERT_EQ(d.sequence, last_good.sequence) << "no new sample from a silent drive";
    ASSERT_EQ(d.position_rad, last_good.position_rad);
    ASSERT_NEAR(d.sample_age_s, static_cast<double>(k - kFaultCycle + 1) * o.period_s, 1e-12);
    ASSERT_EQ(r.status[k], hal::CycleStatus::kPartial);
    ASSERT_EQ(r.fb[k].drive[0].sequence, r.fb[k - 1].drive[0].sequence + 1) << "other drives stay fresh";
  }
  // It holds the last command it received for its timeout, then drops to zero torque.
  for (std::size_t k = kFaultCycle; k < kFaultCycle + 10; ++k) {
    EXPECT_EQ(r.delivered[k][kFj], r.cmd[kFaultCycle - 1].drive[kFj].torque_Nm);
  }
  for (std::size_t k = kFaultCycle + 10; k < r.fb.size(); ++k) EXPECT_EQ(r.delivered[k][kFj], 0.0);
  EXPECT_EQ(r.status[kFaultCycle - 1], hal::CycleStatus::kOk);
}

TEST(SimDrives, EncoderFrozenKeepsPositionWhileActuatorWorks) {
  const HoldRun r = hold(withFault(sim::FaultKind::kEncoderFrozen), 1500);
  const double frozen = r.fb[kFaultCycle - 1].drive[kFj].position_rad;
  for (std::size_t k = kFaultCycle; k < r.fb.size(); ++k) {
    const hal::DriveFeedback& d = r.fb[k].drive[kFj];
    ASSERT_EQ(d.position_rad, frozen);
    ASSERT_EQ(d.velocity_rad_s, 0.0);
    ASSERT_EQ(d.sequence, r.fb[k - 1].drive[kFj].sequence + 1) << "samples keep arriving, stale inside";
    ASSERT_EQ(r.delivered[k][kFj], r.cmd[k].drive[kFj].torque_Nm) << "actuator still delivers";
  }
}

TEST(SimDrives, TorqueCappedDeliversAFractionAndMeasuresIt) {
  const HoldRun r = hold(withFault(sim::FaultKind::kTorqueCapped), 1500);
  for (std::size_t k = kFaultCycle; k < r.fb.size(); ++k) {
    ASSERT_NEAR(r.delivered[k][kFj], 0.3 * r.cmd[k].drive[kFj].torque_Nm, 1e-12);
    ASSERT_NEAR(r.fb[k].drive[kFj].torque_Nm, r.delivered[k][kFj], 1e-15);
  }
  EXPECT_NEAR(r.delivered[kFaultCycle - 1][kFj], r.cmd[kFaultCycle - 1].drive[kFj].torque_Nm, 1e-12);
}

TEST(SimDrives, SeveralFaultsOnSeveralJoints) {
  sim::SimOptions o = withFault(sim::FaultKind::kActuatorDeadReported, 5);
  sim::FaultSpec second;
  second.joint = 6;
  second.kind = sim::FaultKind::kActuatorDeadSilent;
  second.at_s = 0.15;  // by time: cycle 1500
  o.faults.push_back(second);
  const HoldRun r = hold(o, 2000);
  EXPECT_NE(r.delivered[1499][5], 0.0);
  EXPECT_EQ(r.delivered[1500][5], 0.0);
  EXPECT_EQ(r.delivered[1500][4], 0.0);
  EXPECT_TRUE(hal::statusword::isFault(r.fb[1999].drive[4].statusword));
  EXPECT_FALSE(hal::statusword::isFault(r.fb[1999].drive[5].statusword));
}

TEST(SimDrives, FaultScheduledByTimeStartsAtTheRightCycle) {
  sim::SimOptions o = sim::SimOptions::ideal();
  sim::FaultSpec f;
  f.joint = 5;
  f.kind = sim::FaultKind::kActuatorDeadSilent;
  f.at_s = 0.1;
  o.faults.push_back(f);
  const HoldRun r = hold(o, 1100);
  EXPECT_NE(r.delivered[999][kFj], 0.0);
  EXPECT_EQ(r.delivered[1000][kFj], 0.0);
}

TEST(SimDrives, DisabledDriveDeliversNothingAndDeadReportedSurvivesReset) {
  const fw::RobotModel model = test::cb3Model();
  sim::SimulatedDrives drives(model, withFault(sim::FaultKind::kActuatorDeadReported));
  hal::BusFeedback fb;
  drives.reset(test::homePose(), fw::JointVec::Zero(), fb);
  hal::BusCommands c;
  for (auto& d : c.drive) d = {1.0, false, false};
  drives.cycle(c, fb);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(drives.truth()[j].delivered_torque_Nm, 0.0);
    EXPECT_EQ(fb.drive[j].statusword, hal::statusword::kStateSwitchOnDisabled);
  }
  for (int k = 1; k < 1100; ++k) drives.cycle(c, fb);
  c.drive[kFj].fault_reset = true;
  c.drive[kFj].enable = true;
  drives.cycle(c, fb);
  EXPECT_TRUE(hal::statusword::isFault(fb.drive[kFj].statusword)) << "a dead power stage faults again";
}

TEST(SimDrives, FrictionlessDeadJointLosesItsFriction) {
  // Joint 6 has almost no gravity load: with Coulomb friction a dead joint 6 stays put under
  // the small coupling torques, without it the joint drifts.
  auto excursion = [](bool frictionless) {
    sim::SimOptions o = withFault(sim::FaultKind::kActuatorDeadSilent, 6);
    o.joint_friction = true;
    o.integrator = sim::Integrator::kEuler;
    o.disturbance = sim::Disturbance::kPaperEq33;
    o.faults[0].frictionless = frictionless;
    fw::JointVec q = test::loadedPose();
    q[3] = 0.3;  // tilt the flange so gravity pulls joint 6 around its axis a little
    q[4] = 1.0;
    const HoldRun r = hold(o, 4000, q);
    return std::abs(r.q_final[5] - r.q_hold[5]);
  };
  const double with_friction = excursion(false), without = excursion(true);
  EXPECT_GT(without, 10.0 * with_friction + 1e-6) << with_friction << " vs " << without;
}

TEST(SimDrives, TransportDelayAppliesEachCommandOnePeriodLate) {
  sim::SimOptions o = sim::SimOptions::ideal();
  o.transport_delay_cycles = 1;
  const HoldRun r = hold(o, 50);
  EXPECT_EQ(r.delivered[0][0], 0.0) << "nothing received yet";
  for (std::size_t k = 1; k < 50; ++k) ASSERT_EQ(r.delivered[k][1], r.cmd[k - 1].drive[1].torque_Nm);
}

TEST(SimDrives, EncoderAndTorqueQuantization) {
  sim::SimOptions o = sim::SimOptions::ideal();
  o.encoder_counts_per_rev = 1u << 20;
  o.encoder_noise_counts = 0.5;
  o.velocity_from_encoder = true;
  o.torque_quantum_Nm = 0.01;
  const HoldRun r = hold(o, 500);
  const double count = 2.0 * std::numbers::pi / (1u << 20);
  for (std::size_t k = 0; k < r.fb.size(); ++k) {
    for (std::size_t j = 0; j < 6; ++j) {
      const double counts = r.fb[k].drive[j].position_rad / count;
      ASSERT_NEAR(counts, std::round(counts), 1e-6);
      const double steps = r.delivered[k][j] / 0.01;
      ASSERT_NEAR(steps, std::round(steps), 1e-9);
      if (k > 0) {
        ASSERT_NEAR(r.fb[k].drive[j].velocity_rad_s,
                    (r.fb[k].drive[j].position_rad - r.fb[k - 1].drive[j].position_rad) / o.period_s, 1e-9);
      }
    }
  }
  const HoldRun again = hold(o, 500);
  EXPECT_EQ(again.fb.back().drive[2].position_rad, r.fb.back().drive[2].position_rad) << "seeded: repeatable";
}

TEST(SimDrives, FirstSampleReportsTheInitialVelocity) {
  sim::SimOptions o = sim::SimOptions::ideal();
  o.velocity_from_encoder = true;
  sim::SimulatedDrives drives(test::cb3Model(), o);
  fw::JointVec qd0;
  qd0 << 0.5, -0.4, 0.3, -0.2, 0.1, 1.0;
  hal::BusFeedback fb;
  drives.reset(test::homePose(), qd0, fb);
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(fb.drive[static_cast<std::size_t>(j)].velocity_rad_s, qd0[j], 1e-9);
}

TEST(SimDrives, NoTorqueFeedbackWhenTheDrivesHaveNone) {
  sim::SimOptions o = sim::SimOptions::ideal();
  o.torque_feedback = false;
  const HoldRun r = hold(o, 10);
  for (const auto& d : r.fb.back().drive) EXPECT_FALSE(d.torque_valid);
}

TEST(SimDrives, PaperDisturbanceIsEquation33) {
  const double t = 0.37;
  const fw::JointVec d = sim::disturbanceTorque(sim::Disturbance::kPaperEq33, t);
  EXPECT_DOUBLE_EQ(d[0], std::exp(-5 * t) * std::sin(2 * t));
  EXPECT_DOUBLE_EQ(d[1], std::cos(2 * t));
  EXPECT_DOUBLE_EQ(d[2], std::cos(2 * t));
  EXPECT_EQ(d.tail<3>().norm(), 0.0);
  EXPECT_EQ(sim::disturbanceTorque(sim::Disturbance::kNone, t).norm(), 0.0);
}

std::string refusal(const sim::SimOptions& o) {
  try {
    sim::SimulatedDrives drives(test::cb3Model(), o);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "accepted";
}

TEST(SimDrives, FaultOnAJointThatDoesNotExistIsRefused) {
  for (int joint : {0, 7, -1}) {
    sim::SimOptions o = withFault(sim::FaultKind::kActuatorDeadReported, joint);
    const std::string msg = refusal(o);
    EXPECT_THAT(msg, HasSubstr("faults[0].joint"));
    EXPECT_THAT(msg, HasSubstr(std::to_string(joint)));
    EXPECT_THAT(msg, HasSubstr("1..6"));
  }
}

TEST(SimDrives, BadOptionsAreRefusedWithKeyAndValue) {
  sim::SimOptions o = withFault(sim::FaultKind::kTorqueCapped);
  o.faults[0].torque_fraction = 1.5;
  EXPECT_THAT(refusal(o), HasSubstr("faults[0].torque_fraction = 1.5"));
  o = sim::SimOptions::ideal();
  o.period_s = std::nan("");
  EXPECT_THAT(refusal(o), HasSubstr("period_s = nan"));
  o = sim::SimOptions::ideal();
  o.substeps = 0;
  EXPECT_THAT(refusal(o), HasSubstr("substeps = 0"));
  o = withFault(sim::FaultKind::kEncoderFrozen);
  o.faults[0].frictionless = true;
  EXPECT_THAT(refusal(o), HasSubstr("faults[0].frictionless"));
  o = sim::SimOptions::ideal();
  o.joint_friction = true;  // with RK4
  EXPECT_THAT(refusal(o), HasSubstr("integrator = rk4"));
  o = sim::SimOptions::ideal();
  o.payload.mass_kg = 1.0;  // with a zero inertia tensor
  EXPECT_THAT(refusal(o), HasSubstr("payload.inertia_kgm2"));
  o = sim::SimOptions::ideal();
  o.brake_engage_delay_s = 0.03;  // UR: braking starts within 24 ms
  EXPECT_THAT(refusal(o), HasSubstr("brake_engage_delay_s = 0.03"));
}

// ---- holding brakes ----------------------------------------------------------------------------

// Every drive disabled from the loaded pose; `brake` joints braked. Returns the plant positions
// and the cycle at which each joint's brake bit (truth) came on.
struct BrakeRun {
  fw::JointVec q_after_1s;
  fw::JointVec qd_after_1s;
  std::array<long, 6> bit_cycle{-1, -1, -1, -1, -1, -1};
};

BrakeRun dropWithBrakes(sim::SimOptions o, fw::JointMask brake) {
  sim::SimulatedDrives drives(test::cb3Model(), o);
  hal::BusFeedback fb;
  drives.reset(test::loadedPose(), fw::JointVec::Zero(), fb);
  BrakeRun r;
  hal::BusCommands c;
  for (std::size_t j = 0; j < 6; ++j) c.drive[j] = {0.0, false, false, fw::inMask(brake, static_cast<int>(j))};
  for (long k = 0; k < 10000; ++k) {
    drives.cycle(c, fb);
    for (std::size_t j = 0; j < 6; ++j) {
      if (drives.truth()[j].braked && r.bit_cycle[j] < 0) r.bit_cycle[j] = k;
    }
  }
  r.q_after_1s = drives.plant().position();
  r.qd_after_1s = drives.plant().velocity();
  return r;
}

TEST(SimDrives, BrakesHoldADisabledArmAndUnbrakedJointsFall) {
  for (sim::SimOptions o : {sim::SimOptions::ideal(), sim::SimOptions::realistic()}) {
    SCOPED_TRACE(sim::toString(o.integrator));
    const BrakeRun free = dropWithBrakes(o, fw::kNoJoints);
    EXPECT_GT(std::abs(free.q_after_1s[1] - test::loadedPose()[1]), 0.5) << "the unbraked shoulder falls";
    const BrakeRun held = dropWithBrakes(o, 0x3F);
    const auto delay = static_cast<long>(std::llround(o.brake_engage_delay_s / o.period_s));
    for (int j = 0; j < 6; ++j) {
      EXPECT_EQ(held.bit_cycle[static_cast<std::size_t>(j)], delay + o.transport_delay_cycles)
          << "the brake bites after its engage delay (and the command's transport delay)";
      // What it moved in the 10 ms before the brake bit, and no more.
      EXPECT_LT(std::abs(held.q_after_1s[j] - test::loadedPose()[j]), 0.02) << j;
      EXPECT_LT(std::abs(held.qd_after_1s[j]), 1e-3) << j;
    }
  }
}

TEST(SimDrives, SilentDriveBrakesItselfAfterItsLinkTimeout) {
  sim::SimOptions o = withFault(sim::FaultKind::kDriveSilent, 2);
  sim::SimulatedDrives drives(test::cb3Model(), o);
  hal::BusFeedback fb;
  drives.reset(test::loadedPose(), fw::JointVec::Zero(), fb);
  hal::BusCommands c;
  const fw::Chain chain = fw::makeChain(test::cb3Model());
  fw::JointVec g;
  fw::gravityTorques(chain, test::loadedPose(), g);
  for (std::size_t j = 0; j < 6; ++j) c.drive[j] = {g[static_cast<int>(j)], true, false, false};
  long braked_at = -1;
  for (long k = 0; k < kFaultCycle + 2000; ++k) {
    drives.cycle(c, fb);
    if (braked_at < 0 && drives.truth()[1].braked) braked_at = k;
  }
  const long expected = kFaultCycle + o.drive_silent_timeout_cycles + std::llround(o.brake_engage_delay_s / o.period_s);
  EXPECT_NEAR(static_cast<double>(braked_at), static_cast<double>(expected), 2.0);
  EXPECT_LT(std::abs(drives.plant().velocity()[1]), 1e-3);
}

}  // namespace
}  // namespace tdvdc
