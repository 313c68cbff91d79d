// HIL: the drives consume the master's heartbeat (issue 11: "the firmware produces and the drives
// consume, and on timeout they brake"). hal::SocketCanBus against sim::CanDriveServer (a thread on
// its own socket) over vcan0, lockstep. The master stalls (its loop sleeps: no SYNC, no heartbeat),
// or keeps cycling without its heartbeat; the drives take their fault reaction (EMCY 0x8130, Fault,
// disabled, braked) and stay so until a fault reset. Asserted in cycles and frames: which SYNC the
// fault reaction is in, what the TPDOs say, that the braked joints stand still; never how long
// anything took (the consumer itself is a wall-clock timer, as on a drive). And the CAN FD
// aggregate layout's bad traffic: malformed FD feedback frames injected between cycles are counted
// and never published. docs/socketcan.md.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

#include <linux/can.h>
#include <sys/socket.h>
#include <unistd.h>

#include "lockstep_fixture.hpp"
#include "socketcan_test_util.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

namespace c4 = hal::cia402;
using test::driveConfig;

constexpr double kConsumer_s = 0.5;  // the drives' 0x1016 for the master's heartbeat (producer 0.1 s)

hal::SocketCanConfig masterConfig(const sim::Cia402DriveConfig& d) {
  hal::SocketCanConfig c;
  c.interfaces = {hal::SocketCanInterface{"vcan0", false}};
  for (std::size_t j = 0; j < 6; ++j) {
    c.drives[j].node = d.nodes[j];
    c.drives[j].scaling = d.scaling[j];
  }
  c.reply_timeout_s = 0.2;
  c.boot_timeout_s = 5.0;
  c.heartbeat_period_s = 0.1;
  c.heartbeat_timeout_s = 5.0;  // the master's own consumer: not what this test is about
  c.sync_overflow = 240;
  return c;
}

sim::CanDriveServerConfig serverConfig(const sim::Cia402DriveConfig& d) {
  sim::CanDriveServerConfig s{"vcan0", false, d, 0.1};
  s.master_heartbeat_timeout_s = kConsumer_s;
  s.sync_overflow = 240;
  return s;
}

bool inState(const hal::DriveFeedback& d, c4::PowerState s) { return c4::powerState(d.statusword) == s; }

class MasterHeartbeat : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = tdvdc_hil::why_no_vcan("vcan0");
    ASSERT_EQ(why, "") << why;
  }
};

TEST_F(MasterHeartbeat, AStalledMasterIsBrakedByTheDrivesAtTheFirstSyncAfterTheSilenceUntilAFaultReset) {
  const sim::Cia402DriveConfig dcfg = driveConfig();
  sim::SimOptions o = sim::SimOptions::ideal();
  o.transport_delay_cycles = 1;
  sim::SimulatedDrives drives(test::cb3Model(), o);
  drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  sim::CanDriveServer server(drives, serverConfig(dcfg));
  std::atomic<bool> stop{false};
  std::thread th([&] { (void)server.serve(stop); });

  hal::SocketCanBus bus(masterConfig(dcfg));
  hal::BusFeedback fb;
  bus.start(fb);
  hal::BusCommands cmd;
  for (auto& d : cmd.drive) d.enable = true;  // torque 0: the arm sags under gravity, enabled
  constexpr int kBefore = 100;
  for (int k = 0; k < kBefore; ++k) ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk) << k;
  for (int j = 0; j < 6; ++j) {
    ASSERT_TRUE(inState(fb.drive[static_cast<std::size_t>(j)], c4::PowerState::kOperationEnabled)) << j;
    ASSERT_EQ(fb.drive[static_cast<std::size_t>(j)].error_code, 0) << j;
  }

  // The master's loop stalls for three consumer times: no SYNC, no heartbeat. The drives' consumer
  // runs on the server thread's clock, so the stall lasts until their EMCYs are on the bus (all six:
  // the kernel hands a frame to every socket in the same pass, so the master has them queued then),
  // not for a guessed time only.
  std::string why;
  tdvdc_hil::Fd emcy = tdvdc_hil::open_raw("vcan0", why, {false, true});
  ASSERT_TRUE(emcy.ok()) << why;
  std::this_thread::sleep_for(std::chrono::duration<double>(3 * kConsumer_s));
  {
    std::array<bool, 6> seen{};
    int n_seen = 0;
    constexpr double kArrival_s = 10.0;  // generous: what is waited for, never what is asserted
    const std::int64_t until = tdvdc_hil::now_ns(CLOCK_MONOTONIC) + static_cast<std::int64_t>(kArrival_s * 1e9);
    while (n_seen < 6) {
      ASSERT_LT(tdvdc_hil::now_ns(CLOCK_MONOTONIC), until)
          << "only " << n_seen << " of the six drives' EMCY 8130 (master heartbeat lost) came within " << kArrival_s
          << " s of silence";
      if (!tdvdc_hil::wait_readable(emcy.get(), 100)) continue;
      can_frame in{};
      while (::recv(emcy.get(), &in, sizeof in, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof in)) {
        const canid_t id = in.can_id & CAN_SFF_MASK;
        const std::uint16_t code = static_cast<std::uint16_t>(in.data[0] | (in.data[1] << 8));
        for (std::size_t j = 0; j < 6; ++j) {
          if ((in.can_id & CAN_EFF_FLAG) == 0 && id == c4::kCobEmcyBase + dcfg.nodes[j] && in.len >= 2 &&
              code == sim::kEmcyHeartbeatLost && !seen[j]) {
            seen[j] = true;
            ++n_seen;
          }
        }
      }
    }
  }

  // The first cycle after the silence: the EMCY came before this SYNC's TPDO1, and the TPDO1 says
  // Fault: the fault reaction is in force at the first SYNC, not one SYNC of torque later.
  ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk);
  for (int j = 0; j < 6; ++j) {
    const hal::DriveFeedback& d = fb.drive[static_cast<std::size_t>(j)];
    EXPECT_EQ(d.statusword, 0x0008) << j;
    EXPECT_EQ(d.error_code, sim::kEmcyHeartbeatLost) << j;
  }
  // Enable is still commanded (and the master's heartbeat is back): the drives stay in Fault, the
  // brake bites (10 ms = 100 cycles) and holds.
  constexpr int kFault = 300;
  hal::BusFeedback prev = fb;
  double last_motion_rad = 0.0;
  for (int k = 0; k < kFault; ++k) {
    ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk) << k;
    for (int j = 0; j < 6; ++j) {
      const auto q = static_cast<std::size_t>(j);
      ASSERT_EQ(fb.drive[q].statusword, 0x0008) << "cycle " << k << " drive " << j;
      ASSERT_EQ(fb.drive[q].error_code, sim::kEmcyHeartbeatLost);
      if (k >= kFault - 50) last_motion_rad = std::max(last_motion_rad, std::abs(fb.drive[q].position_rad - prev.drive[q].position_rad));
    }
    prev = fb;
  }
  std::printf("largest joint motion per cycle over the last 50 braked cycles: %.3g rad\n", last_motion_rad);
  EXPECT_LT(last_motion_rad, 1e-5) << "the braked joints stand still";

  // A fault reset: the edge takes every drive to switch on disabled (EMCY 0000), then the enable
  // handshake runs again.
  for (auto& d : cmd.drive) d.fault_reset = true;
  int cleared_at = -1;
  for (int k = 0; k < 10 && cleared_at < 0; ++k) {
    ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk);
    bool all = true;
    for (const auto& d : fb.drive) all = all && !hal::statusword::isFault(d.statusword) && d.error_code == 0;
    if (all) cleared_at = k;
  }
  ASSERT_GE(cleared_at, 0) << "the fault reset did not clear the drives";
  for (auto& d : cmd.drive) d.fault_reset = false;
  bool enabled = false;
  for (int k = 0; k < 10 && !enabled; ++k) {
    ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk);
    enabled = true;
    for (const auto& d : fb.drive) enabled = enabled && inState(d, c4::PowerState::kOperationEnabled);
  }
  EXPECT_TRUE(enabled) << "enabled again after the reset";

  stop = true;
  th.join();
  const sim::CanDriveServerCounters& c = server.counters();
  EXPECT_EQ(c.master_heartbeat_timeouts, 1u);
  EXPECT_EQ(c.heartbeat_fault_reactions, 6u);
  // It expired during the stall: after the set-up SYNC and the kBefore cycles' SYNCs, before the next.
  EXPECT_EQ(c.syncs_at_master_heartbeat_timeout, 1u + kBefore);
  EXPECT_EQ(c.sync_counter_errors, 0u);
  EXPECT_EQ(c.syncs, bus.stats().cycles + 1);
  std::printf("master heartbeat age at the drives' timeout %.3f s (consumer %.3f s, producer 0.1 s); the fault "
              "reset cleared the drives %d cycle(s) after it was asked for\n",
              static_cast<double>(c.master_heartbeat_age_at_timeout_ns) * 1e-9, kConsumer_s, cleared_at + 1);
  EXPECT_GT(c.master_heartbeat_age_at_timeout_ns, static_cast<std::int64_t>(kConsumer_s * 1e9));
}

TEST_F(MasterHeartbeat, AMasterThatCyclesWithoutItsHeartbeatIsBrakedTooAllDrivesInOneSync) {
  const sim::Cia402DriveConfig dcfg = driveConfig();
  sim::SimOptions o = sim::SimOptions::ideal();
  o.transport_delay_cycles = 1;
  sim::SimulatedDrives drives(test::cb3Model(), o);
  drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  sim::CanDriveServer server(drives, serverConfig(dcfg));
  std::atomic<bool> stop{false};
  std::thread th([&] { (void)server.serve(stop); });
  hal::SocketCanConfig mc = masterConfig(dcfg);
  mc.heartbeat_period_s = 1000.0;  // start()'s two heartbeats, then none: SYNCs and RPDOs go on
  hal::SocketCanBus bus(mc);
  hal::BusFeedback fb;
  bus.start(fb);
  hal::BusCommands cmd;
  for (auto& d : cmd.drive) d.enable = true;
  // Bounded in cycles, not in time: ends at the first cycle whose feedback shows the fault. The
  // drives' consumer expires on their clock, between two SYNCs: its EMCY may reach the master one
  // cycle before the answer whose statusword has the fault bit, never earlier, never another code.
  int fault_at = -1;
  int emcy_at = -1;
  for (int k = 0; k < 200000 && fault_at < 0; ++k) {
    ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk) << k;
    int faulted = 0;
    for (const auto& d : fb.drive) faulted += hal::statusword::isFault(d.statusword) ? 1 : 0;
    for (const auto& d : fb.drive) {
      if (d.error_code == 0) continue;
      ASSERT_EQ(d.error_code, sim::kEmcyHeartbeatLost) << k;
      if (emcy_at < 0) emcy_at = k;
    }
    if (faulted > 0) {
      fault_at = k;
      EXPECT_EQ(faulted, 6) << "one consumer per interface: every drive in the same SYNC";
      for (const auto& d : fb.drive) EXPECT_EQ(d.error_code, sim::kEmcyHeartbeatLost);
    }
  }
  ASSERT_GE(fault_at, 0) << "no fault reaction in 200000 cycles without the master's heartbeat";
  EXPECT_GE(emcy_at, fault_at - 1) << "the EMCY came " << fault_at - emcy_at << " cycles before the fault bit";
  for (int k = 0; k < 50; ++k) {
    ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk);
    for (const auto& d : fb.drive) ASSERT_EQ(d.statusword, 0x0008) << "latched, cycle " << k;
  }
  stop = true;
  th.join();
  EXPECT_EQ(server.counters().master_heartbeat_timeouts, 1u);
  EXPECT_EQ(server.counters().heartbeat_fault_reactions, 6u);
  // Expired after the SYNC of cycle fault_at - 1 (the fault in cycle fault_at's answer), or, when
  // the EMCY came a cycle early, after that of fault_at - 2.
  const std::uint64_t at = server.counters().syncs_at_master_heartbeat_timeout;
  EXPECT_TRUE(at == static_cast<std::uint64_t>(fault_at) + 1 || (emcy_at == fault_at - 1 && at == static_cast<std::uint64_t>(fault_at)))
      << "expired with " << at << " SYNCs served; the fault bit in cycle " << fault_at << ", the EMCY in cycle " << emcy_at;
  std::printf("without the master's heartbeat the drives braked in cycle %d (heartbeat age %.3f s at the timeout, consumer %.3f s)\n",
              fault_at, static_cast<double>(server.counters().master_heartbeat_age_at_timeout_ns) * 1e-9, kConsumer_s);
}

TEST_F(MasterHeartbeat, FdLayoutMalformedFeedbackIsCountedAndNeverPublished) {
  sim::Cia402DriveConfig dcfg = driveConfig();
  dcfg.layout = c4::BusLayout::kFdAggregate;
  sim::SimOptions o = sim::SimOptions::ideal();
  o.transport_delay_cycles = 1;
  sim::SimulatedDrives drives(test::cb3Model(), o);
  drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  sim::CanDriveServerConfig sc{"vcan0", true, dcfg, 0.1};
  sc.sync_overflow = 240;
  sim::CanDriveServer server(drives, sc);
  std::atomic<bool> stop{false};
  std::thread th([&] { (void)server.serve(stop); });
  hal::SocketCanConfig mc = masterConfig(dcfg);
  mc.interfaces[0].fd = true;
  mc.layout = c4::BusLayout::kFdAggregate;
  hal::SocketCanBus bus(mc);
  hal::BusFeedback fb;
  bus.start(fb);
  hal::BusCommands cmd;
  for (auto& d : cmd.drive) d.enable = true;
  for (int k = 0; k < 20; ++k) ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk) << k;
  for (const auto& d : fb.drive) ASSERT_TRUE(inState(d, c4::PowerState::kOperationEnabled));
  const hal::SocketCanCounters before = bus.counters(0);

  std::string why;
  tdvdc_hil::Fd inj = tdvdc_hil::open_raw("vcan0", why);
  ASSERT_TRUE(inj.ok()) << why;
  const auto sendFd = [&](std::uint32_t id, std::uint8_t len, std::uint16_t statusword) {
    canfd_frame f{};
    f.can_id = id;
    f.len = len;
    f.flags = CANFD_BRS;
    for (std::size_t a = 0; a + 1 < len; a += 8) {
      f.data[a] = static_cast<std::uint8_t>(statusword & 0xFF);
      f.data[a + 1] = static_cast<std::uint8_t>(statusword >> 8);
    }
    return ::write(inj.get(), &f, sizeof f) == static_cast<ssize_t>(sizeof f);
  };
  // 181##1 with 12 bytes (wrong length), 181##1 48 bytes whose axes say 0x0001 (no CiA 402
  // state), a classic 181# (the classic TPDO1: not this layout's frame), 182##1 (not the producer:
  // the kernel's filter drops it), each between two cycles: the sample published each time is the
  // drives' own (operation enabled), the cycle kOk.
  int n_injected = 0;
  for (int round = 0; round < 4; ++round) {
    bool sent = false;
    if (round == 0) sent = sendFd(0x181, 12, 0x0037);
    if (round == 1) sent = sendFd(0x181, 48, 0x0001);
    if (round == 2) {
      can_frame f{};
      f.can_id = 0x181;
      f.len = 6;
      f.data[0] = 0x37;
      sent = ::write(inj.get(), &f, sizeof f) == static_cast<ssize_t>(sizeof f);
    }
    if (round == 3) sent = sendFd(0x182, 48, 0x0001);
    ASSERT_TRUE(sent) << round;
    n_injected += round < 3 ? 1 : 0;
    for (int k = 0; k < 5; ++k) {
      ASSERT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk) << round << " " << k;
      for (const auto& d : fb.drive) ASSERT_TRUE(inState(d, c4::PowerState::kOperationEnabled)) << round;
    }
  }
  const hal::SocketCanCounters& after = bus.counters(0);
  EXPECT_EQ(after.bad_frames - before.bad_frames, static_cast<std::uint64_t>(n_injected));
  EXPECT_EQ(after.wrong_dlc - before.wrong_dlc, 1u);
  EXPECT_EQ(after.out_of_range - before.out_of_range, 1u);
  EXPECT_EQ(after.duplicate_tpdos + after.conflicting_tpdos + after.withheld_samples, 0u);
  EXPECT_EQ(after.rx_late + after.late_replies, 0u);
  stop = true;
  th.join();
  EXPECT_EQ(server.counters().sync_counter_errors, 0u);
  EXPECT_EQ(server.counters().bad_frames, 0u);
  std::printf("FD layout: %d malformed frames injected, %llu counted bad (%llu wrong length, %llu out of range), 0 published\n",
              n_injected, static_cast<unsigned long long>(after.bad_frames - before.bad_frames),
              static_cast<unsigned long long>(after.wrong_dlc - before.wrong_dlc),
              static_cast<unsigned long long>(after.out_of_range - before.out_of_range));
}

}  // namespace
}  // namespace tdvdc
