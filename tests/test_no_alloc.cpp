// The real-time path allocates nothing after initialisation: every controller's step in every
// mode, and the Cartesian task, counted at the malloc level (alloc_counter.cpp).
#include <gtest/gtest.h>

#include <memory>

#include <Eigen/Core>

#include "alloc_counter.hpp"
#include "tdvdc/firmware/baselines.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "firmware_loop.hpp"
#include "loop_fixture.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

TEST(AllocCounter, SeesAnAllocation) {
  // The counter itself must work, or the zero counts below would mean nothing.
  test::CountAllocations c;
  auto p = std::make_unique<double[]>(16);
  p[3] = 1.0;
  EXPECT_GE(c.allocations(), 1);
}

// Steps a controller 10 000 times, switching passive sets on the way, and returns the count.
long allocationsOfSteps(fw::Controller& ctl) {
  fw::ControlInput in;
  in.q_rad = test::loadedPose();
  in.ref.q_rad = in.q_rad + fw::JointVec::Constant(0.01);
  fw::ControlOutput out;
  ctl.reset(in.q_rad, in.qd_rad_s, fw::JointVec::Zero());
  ctl.step(in, out);  // first step outside the count (nothing should allocate there either)
  test::CountAllocations count;
  [[maybe_unused]] const test::EigenNoMalloc guard;
  for (int k = 0; k < 10000; ++k) {
    if (k == 2500) ctl.setPassive(1u << 4, in.q_rad, in.qd_rad_s);
    if (k == 5000) ctl.setPassive((1u << 4) | (1u << 5), in.q_rad, in.qd_rad_s);
    if (k == 6000) ctl.setBraked(1u << 4);  // a safe stop's brake on one of them
    if (k == 7500) ctl.setPassive(fw::kNoJoints, in.q_rad, in.qd_rad_s);
    in.qd_rad_s[0] = 1e-3 * k;
    ctl.step(in, out);
  }
  return count.allocations();
}

TEST(NoAllocation, TdVdcStepInEveryMode) {
  fw::TdVdcParams p;
  p.tde_filter_hz = 100;
  test::TdVdc c(test::paperModel(), p);
  EXPECT_EQ(allocationsOfSteps(c), 0);
}

TEST(NoAllocation, BaselineStepsInEveryMode) {
  const fw::RobotModel m = test::paperModel();
  test::SmcPflc smc(m, fw::SmcPflcParams{});
  test::Ctc ctc(m, fw::ComputedTorqueParams{});
  test::PdG pd(m, fw::PdGravityParams{});
  EXPECT_EQ(allocationsOfSteps(smc), 0);
  EXPECT_EQ(allocationsOfSteps(ctc), 0);
  EXPECT_EQ(allocationsOfSteps(pd), 0);
}

TEST(NoAllocation, CartesianTaskInBothModes) {
  const fw::RobotModel m = test::paperModel();
  const std::vector<fw::Waypoint> wps = {{fw::Vec3(-0.898, -0.164, 0.492), fw::Vec3::Zero(), 0.0},
                                         {fw::Vec3(-0.898, -0.164, 0.292), fw::Vec3::Zero(), 1.5}};
  fw::Mat3 R;
  R << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  test::Task task(m, fw::CubicPath(wps), R, test::homePose(), fw::CartesianTaskParams{});
  fw::JointReference ref;
  fw::JointVec q = task.startJoints(), qd = fw::JointVec::Zero();
  task.update(0.0, fw::kNoJoints, q, qd, ref);
  test::CountAllocations count;
  [[maybe_unused]] const test::EigenNoMalloc guard;
  for (int k = 0; k < 10000; ++k) {
    const fw::JointMask passive = k < 5000 ? fw::kNoJoints : fw::JointMask{1u << 4};
    ASSERT_TRUE(task.update(1e-4 * k, passive, q, qd, ref));
    q = ref.q_rad;
  }
  EXPECT_EQ(count.allocations(), 0);
}

TEST(NoAllocation, SimulatedDrivesCycleWithAllRealismAndFaults) {
  // The in-process simulated drives will run on the real-time thread of `tdvdc run` (the
  // executive), so their cycle must not allocate either (MuJoCo works in its preallocated arena).
  sim::SimOptions o = sim::SimOptions::realistic();
  o.disturbance = sim::Disturbance::kPaperEq33;
  for (sim::FaultKind kind : {sim::FaultKind::kActuatorDeadReported, sim::FaultKind::kDriveSilent,
                              sim::FaultKind::kEncoderFrozen, sim::FaultKind::kTorqueCapped}) {
    sim::FaultSpec f;
    f.kind = kind;
    f.joint = 3 + static_cast<int>(o.faults.size());
    f.at_cycle = 1000 * static_cast<std::int64_t>(o.faults.size() + 1);
    f.frictionless = kind == sim::FaultKind::kActuatorDeadReported;
    o.faults.push_back(f);
  }
  sim::SimulatedDrives drives(test::cb3Model(), o);
  hal::BusFeedback fb;
  drives.reset(test::loadedPose(), fw::JointVec::Zero(), fb);
  hal::BusCommands cmd;
  for (auto& d : cmd.drive) d = {1.0, true, false};
  drives.cycle(cmd, fb);
  test::CountAllocations count;
  for (int k = 0; k < 10000; ++k) drives.cycle(cmd, fb);
  EXPECT_EQ(count.allocations(), 0);
}

TEST(NoAllocation, ControlCycleThroughDetectionSwitchSafeStopAndLatch) {
  // The whole firmware cycle (task, TD-VDC, every detector with d's probe, the mode machine, the
  // feasibility lookup, the flight recorder) across fully actuated -> underactuated (joint 5) ->
  // safe stop (joint 6 too) -> latched, with the brakes acting in the simulated drives.
  // Set-up (allocating) outside the counted scope.
  auto loop = std::make_unique<test::LoopFixture>();
  bool saw[4] = {false, false, false, false};
  test::CountAllocations count;
  {
    [[maybe_unused]] const test::EigenNoMalloc guard;
    for (long k = 0; k < 25000; ++k) {
      loop->step();
      saw[static_cast<int>(loop->mode())] = true;
    }
  }
  EXPECT_EQ(count.allocations(), 0);
  EXPECT_EQ(count.frees(), 0);
  EXPECT_TRUE(saw[0] && saw[1] && saw[2] && saw[3]) << "every mode visited";
  EXPECT_TRUE(loop->recorder().frozen());
}


TEST(NoAllocation, KnownInstantCheckedThroughSwitchSafeStopAndLatch) {
  // fault_handling: known_instant_checked: the announced dead actuators go to the mode machine in
  // the cycle's estimate stage; joint 5 (feasible: underactuated), then joint 6 (a second passive
  // joint: safe stop, then latched).
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  s.firmware.fault_handling = fw::FaultHandling::kKnownInstantChecked;
  s.experiment.faults.clear();
  app::FirmwareLoop fl(s, app::LoopOptions{});
  const double T = s.firmware.period_s;
  bool saw[4] = {false, false, false, false};
  fl.loop().compute(0.0, T);  // the first cycle outside the count
  fl.loop().write();
  test::CountAllocations count;
  {
    [[maybe_unused]] const test::EigenNoMalloc guard;
    for (long k = 1; k < 25000; ++k) {
      if (k == 5000) fl.cycle().forcePassive(1u << 4);
      if (k == 15000) fl.cycle().forcePassive(1u << 5);
      fl.loop().compute(static_cast<double>(k) * T, T);
      fl.loop().write();
      saw[static_cast<int>(fl.cycle().mode())] = true;
    }
  }
  EXPECT_EQ(count.allocations(), 0);
  EXPECT_EQ(count.frees(), 0);
  EXPECT_TRUE(saw[0] && saw[1] && saw[2] && saw[3]) << "every mode visited";
}

}  // namespace
}  // namespace tdvdc
