// HIL: the SocketCAN master (hal::SocketCanBus) against the simulated CiA 402 drive server
// (sim::CanDriveServer, a thread on its own socket) over a real vcan0, in lockstep; the same
// commands through the in-process "codec: cia402" bus (sim::Cia402LoopbackBus) must give the same
// feedback bit for bit, cycle by cycle (docs/socketcan.md). Run under tests/hil/run_on_vcan.sh.
#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <thread>
#include <vector>

#include "lockstep_fixture.hpp"
#include "socketcan_test_util.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

namespace c4 = hal::cia402;
using test::commandAt;
using test::driveConfig;
using c4::PowerState;

constexpr int kCycles = 2000;

hal::SocketCanConfig masterConfig(const sim::Cia402DriveConfig& d, double boot_timeout_s = 5.0) {
  hal::SocketCanConfig c;
  c.interfaces = {hal::SocketCanInterface{"vcan0", false}};
  for (std::size_t j = 0; j < 6; ++j) {
    c.drives[j].interface = 0;
    c.drives[j].node = d.nodes[j];
    c.drives[j].scaling = d.scaling[j];
  }
  c.period_s = 1e-4;
  // Generous: UML's round trip has a p99 of a few ms under load (docs/hil.md); a timeout here
  // would show as kPartial and fail the test, not hang it.
  c.reply_timeout_s = 0.2;
  c.boot_timeout_s = boot_timeout_s;
  return c;
}

// The realistic drives (encoder quantisation at 2^20 counts, noise, torque steps, one period of
// transport delay: commandLatencyCycles() = 1 on both sides), from the loaded pose.
sim::SimOptions simOptions() {
  sim::SimOptions o = sim::SimOptions::realistic();
  EXPECT_EQ(o.transport_delay_cycles, 1);
  return o;
}

// Everything but sample_age_s (the CAN side's comes from kernel stamps).
::testing::AssertionResult sameFeedback(const hal::BusFeedback& a, const hal::BusFeedback& b) {
  if (a.cycle != b.cycle) return ::testing::AssertionFailure() << "cycle " << a.cycle << " vs " << b.cycle;
  for (std::size_t j = 0; j < 6; ++j) {
    const hal::DriveFeedback& x = a.drive[j];
    const hal::DriveFeedback& y = b.drive[j];
    if (x.position_rad != y.position_rad || x.velocity_rad_s != y.velocity_rad_s || x.torque_Nm != y.torque_Nm ||
        x.torque_valid != y.torque_valid || x.statusword != y.statusword || x.error_code != y.error_code ||
        x.sequence != y.sequence) {
      return ::testing::AssertionFailure()
             << "drive " << j << ": q " << x.position_rad << " vs " << y.position_rad << ", qd " << x.velocity_rad_s
             << " vs " << y.velocity_rad_s << ", tau " << x.torque_Nm << " vs " << y.torque_Nm << ", sw 0x" << std::hex
             << x.statusword << " vs 0x" << y.statusword << std::dec << ", seq " << x.sequence << " vs " << y.sequence;
    }
  }
  return ::testing::AssertionSuccess();
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

class CanLockstep : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = tdvdc_hil::why_no_vcan("vcan0");
    ASSERT_EQ(why, "") << why;
  }
};

TEST_F(CanLockstep, MasterAndDriveServerMatchTheInProcessCodecCycleByCycle) {
  const fw::RobotModel model = test::cb3Model();
  const fw::Chain chain = fw::makeChain(model);
  fw::JointVec g;
  fw::gravityTorques(chain, test::loadedPose(), g);
  const sim::Cia402DriveConfig dcfg = driveConfig();

  // (a) the CAN pair: the server thread on vcan0, the master here.
  sim::SimulatedDrives drives_a(model, simOptions());
  drives_a.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  // With the SYNC counter (0x1019 = 240) on both sides: the server checks it has no gap.
  sim::CanDriveServerConfig scfg{"vcan0", false, dcfg, 0.1};
  scfg.sync_overflow = 240;
  sim::CanDriveServer server(drives_a, scfg);
  std::atomic<bool> stop{false};
  bool served = false;
  std::thread th([&] { served = server.serve(stop); });
  struct Join {
    std::atomic<bool>& s;
    std::thread& t;
    ~Join() {
      s = true;
      if (t.joinable()) t.join();
    }
  } join{stop, th};
  hal::SocketCanConfig mcfg = masterConfig(dcfg);
  mcfg.sync_overflow = 240;
  hal::SocketCanBus bus(mcfg);
  // (b) in process, the same drive side and codec round trip.
  sim::SimulatedDrives drives_b(model, simOptions());
  drives_b.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  sim::Cia402LoopbackBus loop(drives_b, dcfg);
  EXPECT_EQ(bus.commandLatencyCycles(), 1);
  EXPECT_EQ(loop.commandLatencyCycles(), 1);

  hal::BusFeedback fa;
  hal::BusFeedback fb;
  const auto t0 = std::chrono::steady_clock::now();
  bus.start(fa);
  const double start_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  loop.start(fb);
  ASSERT_TRUE(sameFeedback(fa, fb)) << "first feedback";
  for (const auto& d : fa.drive) EXPECT_EQ(c4::powerState(d.statusword), PowerState::kSwitchOnDisabled);

  std::vector<double> rtt_us;
  std::vector<double> age_us;
  rtt_us.reserve(kCycles);
  // Per drive: the statuswords seen and the controlword sent after each.
  std::array<std::vector<PowerState>, 6> seen;
  for (std::size_t j = 0; j < 6; ++j) seen[j].push_back(c4::powerState(fa.drive[j].statusword));
  int enabled_at = -1;
  for (int k = 0; k < kCycles; ++k) {
    const hal::BusCommands cmd = commandAt(k, g);
    std::array<std::uint16_t, 6> sw_before{};
    for (std::size_t j = 0; j < 6; ++j) sw_before[j] = fa.drive[j].statusword;
    const auto c0 = std::chrono::steady_clock::now();
    const hal::CycleStatus sa = bus.cycle(cmd, fa);
    rtt_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - c0).count());
    const hal::CycleStatus sb = loop.cycle(cmd, fb);
    ASSERT_EQ(sa, hal::CycleStatus::kOk) << "cycle " << k << ": " << hal::toString(sa);
    ASSERT_EQ(sb, hal::CycleStatus::kOk) << "cycle " << k;
    ASSERT_TRUE(sameFeedback(fa, fb)) << "cycle " << k;
    for (std::size_t j = 0; j < 6; ++j) {
      // Each hop confirmed: the controlword sent is the one for the state last reported.
      ASSERT_EQ(bus.lastControlword(static_cast<int>(j)), c4::controlwordTowardsEnabled(c4::powerState(sw_before[j])))
          << "cycle " << k << " drive " << j;
      const PowerState s = c4::powerState(fa.drive[j].statusword);
      if (seen[j].empty() || seen[j].back() != s) seen[j].push_back(s);
      age_us.push_back(fa.drive[j].sample_age_s * 1e6);
      EXPECT_GE(fa.drive[j].sample_age_s, 0.0);
    }
    bool all = true;
    for (const auto& d : fa.drive) all = all && c4::powerState(d.statusword) == PowerState::kOperationEnabled;
    if (all && enabled_at < 0) enabled_at = k;
  }
  stop = true;
  th.join();
  EXPECT_TRUE(served);

  const std::vector<PowerState> path{PowerState::kSwitchOnDisabled, PowerState::kReadyToSwitchOn,
                                     PowerState::kSwitchedOn, PowerState::kOperationEnabled};
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(seen[j], path) << "drive " << j << " (master's view)";
    for (PowerState s : {PowerState::kReadyToSwitchOn, PowerState::kSwitchedOn, PowerState::kOperationEnabled}) {
      EXPECT_EQ(server.driveSide().hopsTo(static_cast<int>(j), s), 1u) << "drive " << j << " " << c4::toString(s);
    }
    EXPECT_EQ(server.driveSide().state(static_cast<int>(j)), PowerState::kOperationEnabled);
    EXPECT_EQ(fa.drive[j].sequence, static_cast<std::uint32_t>(kCycles + 1));
  }
  // Hop k: statusword of cycle k shows the state; the drive sides step once per SYNC: start()'s
  // set-up SYNC and one per cycle, on both paths.
  EXPECT_EQ(enabled_at, 2);
  EXPECT_EQ(server.counters().syncs, static_cast<std::uint64_t>(kCycles + 1));
  EXPECT_EQ(server.driveSide().syncs(), static_cast<std::uint64_t>(kCycles + 1));
  EXPECT_EQ(loop.driveSide().syncs(), static_cast<std::uint64_t>(kCycles + 1));
  EXPECT_EQ(drives_a.cycleCount(), static_cast<std::uint64_t>(kCycles + 1));
  EXPECT_EQ(drives_b.cycleCount(), static_cast<std::uint64_t>(kCycles + 1));
  // The counter: 1 with the set-up SYNC, then +1 per cycle, wrapping after 240; no gap.
  EXPECT_EQ(server.counters().sync_counter_errors, 0u);
  EXPECT_EQ(server.counters().last_sync_counter, static_cast<std::uint8_t>((kCycles + 1 - 1) % 240 + 1));
  // The two plants are in the same state, to the bit.
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(drives_a.plant().position()[j], drives_b.plant().position()[j]) << "joint " << j + 1;
    EXPECT_EQ(drives_a.plant().velocity()[j], drives_b.plant().velocity()[j]) << "joint " << j + 1;
  }
  const hal::SocketCanCounters& c = bus.counters(0);
  EXPECT_EQ(c.tx_dropped, 0u);
  EXPECT_EQ(c.rx_late, 0u);
  EXPECT_EQ(c.late_replies, 0u);
  EXPECT_EQ(c.bad_frames, 0u);
  EXPECT_EQ(c.error_frames, 0u);
  EXPECT_EQ(c.unexpected_bootups, 0u);
  EXPECT_EQ(bus.stats().partial_cycles, 0u);
  EXPECT_EQ(server.counters().rpdos, static_cast<std::uint64_t>(6 * kCycles));
  EXPECT_EQ(server.counters().bad_frames, 0u);

  std::printf("[ lockstep ] start() %.3f s; %d cycles; round trip per cycle (6 RPDO + SYNC out, 12 TPDO in): "
              "median %.0f us, p99 %.0f us, max %.0f us; sample age median %.0f us\n",
              start_s, kCycles, percentile(rtt_us, 0.5), percentile(rtt_us, 0.99), percentile(rtt_us, 1.0),
              percentile(age_us, 0.5));
  std::printf("[ lockstep ] master vcan0: sent %llu, received %llu (heartbeats %llu), dropped %llu, late %llu, bad %llu, "
              "error frames %llu; server: received %llu, sent %llu, syncs %llu, master heartbeats %llu\n",
              static_cast<unsigned long long>(c.frames_sent), static_cast<unsigned long long>(c.frames_received),
              static_cast<unsigned long long>(c.heartbeats), static_cast<unsigned long long>(c.tx_dropped),
              static_cast<unsigned long long>(c.rx_late), static_cast<unsigned long long>(c.bad_frames),
              static_cast<unsigned long long>(c.error_frames),
              static_cast<unsigned long long>(server.counters().frames_received),
              static_cast<unsigned long long>(server.counters().frames_sent),
              static_cast<unsigned long long>(server.counters().syncs),
              static_cast<unsigned long long>(server.counters().master_heartbeats));
}

TEST_F(CanLockstep, StartNamesAMissingInterface) {
  hal::SocketCanConfig cfg = masterConfig(driveConfig());
  cfg.interfaces[0].name = "vcan9";
  hal::SocketCanBus bus(cfg);
  hal::BusFeedback fb;
  try {
    bus.start(fb);
    FAIL() << "start() on vcan9 succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("vcan9"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no such interface"), std::string::npos) << e.what();
  }
}

TEST_F(CanLockstep, StartNamesTheDrivesThatNeverBootWithinTheBootTimeout) {
  hal::SocketCanBus bus(masterConfig(driveConfig(), 0.2));
  hal::BusFeedback fb;
  try {
    bus.start(fb);
    FAIL() << "start() without drives succeeded";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("boot-up"), std::string::npos) << m;
    EXPECT_NE(m.find("node 1 on vcan0"), std::string::npos) << m;
    EXPECT_NE(m.find("node 6 on vcan0"), std::string::npos) << m;
  }
}

TEST_F(CanLockstep, StartNamesADriveThatDoesNotAnswerTheSetUpSync) {
  // Real drives send synchronous TPDOs only after a SYNC: start()'s first feedback is the answer
  // to its set-up SYNC, waited for reply_timeout_s. Drive 2's answer is held 5 s here.
  const sim::Cia402DriveConfig dcfg = driveConfig();
  sim::SimOptions o = sim::SimOptions::ideal();
  o.transport_delay_cycles = 1;
  sim::SimulatedDrives drives(test::cb3Model(), o);
  sim::CanDriveServerConfig scfg{"vcan0", false, dcfg, 0.1};
  scfg.reply_delays = {sim::CanReplyDelay{2, 0, 5.0}};
  sim::CanDriveServer server(drives, scfg);
  std::atomic<bool> stop{false};
  std::thread th([&] { (void)server.serve(stop); });
  hal::SocketCanConfig cfg = masterConfig(dcfg);
  cfg.reply_timeout_s = 0.2;
  try {
    hal::SocketCanBus bus(cfg);
    hal::BusFeedback fb;
    bus.start(fb);
    ADD_FAILURE() << "start() without drive 2's answer to the set-up SYNC";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("set-up SYNC"), std::string::npos) << m;
    EXPECT_NE(m.find("node 3 on vcan0"), std::string::npos) << m;
    EXPECT_EQ(m.find("node 1 on vcan0"), std::string::npos) << m;
  }
  stop = true;
  th.join();
  EXPECT_EQ(server.counters().syncs, 1u) << "the set-up SYNC only";
}

TEST_F(CanLockstep, AnInjectedBusOffErrorFrameRaisesBusOffAndASilentDriveGivesPartial) {
  const fw::RobotModel model = test::cb3Model();
  const sim::Cia402DriveConfig dcfg = driveConfig();
  sim::SimOptions o = sim::SimOptions::ideal();
  o.transport_delay_cycles = 1;
  sim::FaultSpec silent;
  silent.joint = 3;
  silent.kind = sim::FaultKind::kDriveSilent;
  silent.at_cycle = 6;  // plant cycle 6 = the master's cycle 5 (plant cycle 0: the set-up SYNC)
  o.faults = {silent};
  sim::SimulatedDrives drives(model, o);
  sim::CanDriveServer server(drives, sim::CanDriveServerConfig{"vcan0", false, dcfg, 0.1});
  std::atomic<bool> stop{false};
  std::thread th([&] { (void)server.serve(stop); });
  hal::SocketCanConfig cfg = masterConfig(dcfg);
  cfg.reply_timeout_s = 0.02;
  hal::SocketCanBus bus(cfg);
  hal::BusFeedback fb;
  bus.start(fb);
  hal::BusCommands cmd;
  for (int k = 0; k < 5; ++k) EXPECT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk) << k;
  const std::uint32_t seq3 = fb.drive[2].sequence;
  const std::uint32_t seq1 = fb.drive[0].sequence;
  EXPECT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kPartial);
  EXPECT_EQ(fb.drive[2].sequence, seq3);      // joint 3 stays silent: no new sample
  EXPECT_EQ(fb.drive[0].sequence, seq1 + 1);  // the others answered
  EXPECT_GT(fb.drive[2].sample_age_s, 0.0);

  std::string why;
  tdvdc_hil::Fd inj = tdvdc_hil::open_raw("vcan0", why);
  ASSERT_TRUE(inj.ok()) << why;
  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  err.len = CAN_ERR_DLC;
  ASSERT_EQ(::write(inj.get(), &err, sizeof err), static_cast<ssize_t>(sizeof err));
  // Bus-off is the interface's fault event (bus_off on its six joints), not kBusError: the master
  // does not wait for a bus-off interface's drives, so the cycle is partial.
  fw::FaultEvent ev[8];
  EXPECT_EQ(bus.takeEvents(ev, 8), 0);
  EXPECT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kPartial);
  EXPECT_EQ(bus.counters(0).bus_off, 1u);
  EXPECT_EQ(bus.counters(0).error_frames, 1u);
  ASSERT_EQ(bus.takeEvents(ev, 8), 6);
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(ev[j].code, fw::FaultCode::kBusOff);
    EXPECT_EQ(ev[j].joint, j);
  }
  stop = true;
  th.join();
}

}  // namespace
}  // namespace tdvdc
