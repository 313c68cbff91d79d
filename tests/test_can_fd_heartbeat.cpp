// Without sockets (the HIL tests run the same over vcan: tests/hil/test_master_heartbeat.cpp and
// hil_run_over_vcan_fd): the drives' consumer of the master's heartbeat and their fault reaction
// (issue 11: "the firmware produces and the drives consume, and on timeout they brake"), the
// run file's sync_overflow key and what it changes in the bus budget and the bus-time model, and
// the CAN FD aggregate layout through the in-process codec bus. docs/socketcan.md.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "config/config_error.hpp"
#include "config/run_file.hpp"
#include "drives_cmd.hpp"
#include "firmware_loop.hpp"
#include "tdvdc/hal/bus_budget.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using testing::HasSubstr;
namespace c4 = hal::cia402;

const std::string kRunsDir = std::string(TDVDC_DATA_DIR) + "/runs";
const std::string kDevicesDir = std::string(TDVDC_DATA_DIR) + "/devices";

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The shipped run file `run` (its plant and experiment) with its device file's text replaced by
// `device_text`, parsed as `source` (messages name it).
config::RunConfig runWithDevice(const std::string& run, const std::string& device_text, const std::string& source,
                                const config::DeviceLoadOptions& options = {}) {
  config::RunConfig c = config::loadRunConfig(kRunsDir + "/" + run + ".yaml", options);
  static_cast<config::DeviceConfig&>(c) = config::parseDeviceConfig(device_text, source, kDevicesDir, options);
  return c;
}

sim::Cia402DriveConfig sixDrives() {
  sim::Cia402DriveConfig c;
  for (auto& s : c.scaling) {
    s.rated_torque_mNm = 50000;
    s.counts_per_rev = 1u << 24;
  }
  return c;
}

// ---- the consumer ------------------------------------------------------------------------------

TEST(HeartbeatConsumer, ArmedByTheFirstHeartbeatExpiresOncePerSilenceAndIsReArmedByTheNext) {
  sim::HeartbeatConsumer c(300);  // consumer time 300 (ns here: any one clock)
  EXPECT_FALSE(c.expired(1'000'000)) << "not armed before the first heartbeat";
  c.heard(1000);
  EXPECT_TRUE(c.armed());
  EXPECT_FALSE(c.expired(1300)) << "exactly the consumer time is not yet a timeout";
  EXPECT_TRUE(c.expired(1301));
  EXPECT_EQ(c.ageAtExpiry_ns(), 301);
  EXPECT_FALSE(c.expired(5000)) << "once per silence";
  c.heard(6000);
  EXPECT_FALSE(c.expired(6200));
  EXPECT_TRUE(c.expired(6400));
  c.heard(7000);
  c.disarm();  // NMT reset communication: waits for the next heartbeat
  EXPECT_FALSE(c.expired(9000));
  sim::HeartbeatConsumer off(0);  // consumer time 0: not consumed (CiA 301)
  off.heard(0);
  EXPECT_FALSE(off.expired(1'000'000'000));
}

// ---- the fault reaction on the drive side --------------------------------------------------------

struct Side {
  sim::SimulatedDrives drives;
  sim::Cia402DriveSide side;
  sim::Cia402DriveSide::Frames out{};
  hal::CycleStatus st = hal::CycleStatus::kOk;
  explicit Side(const sim::Cia402DriveConfig& c) : drives(test::cb3Model(), sim::SimOptions::ideal()), side(c) {
    drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
    hal::BusFeedback first;
    drives.start(first);
    side.reset(first);
  }
  int sync(std::uint16_t cw, std::int16_t permille = 20) {
    for (int j = 0; j < 6; ++j) {
      c4::Rpdo1 r;
      r.controlword = cw;
      r.target_torque_permille = permille;
      side.latchRpdo(j, r);
    }
    return side.sync(drives, out, st);
  }
  // The statusword drive j sent in this SYNC's TPDO1 (-1: none).
  int statusword(int n, int j) const {
    for (int q = 0; q < n; ++q) {
      const c4::CanFrame& f = out[static_cast<std::size_t>(q)].frame;
      c4::Tpdo1 t;
      if (c4::decodeTpdo1(f, static_cast<std::uint8_t>(j + 1), t) == c4::DecodeStatus::kOk) return t.statusword;
    }
    return -1;
  }
  // The EMCY error code drive j sent in this SYNC (-1: none).
  int emcy(int n, int j) const {
    for (int q = 0; q < n; ++q) {
      c4::Emcy e;
      if (c4::decodeEmcy(out[static_cast<std::size_t>(q)].frame, static_cast<std::uint8_t>(j + 1), e) == c4::DecodeStatus::kOk) {
        return e.error_code;
      }
    }
    return -1;
  }
};

TEST(MasterHeartbeatLost, TheDrivesBrakeInFaultUntilAFaultResetEdgeAndSayItWithEmcy8130) {
  Side s(sixDrives());
  for (std::uint16_t cw : {std::uint16_t{0x0006}, std::uint16_t{0x0007}, std::uint16_t{0x000F}}) (void)s.sync(cw);
  for (int j = 0; j < 6; ++j) ASSERT_EQ(s.side.state(j), c4::PowerState::kOperationEnabled) << j;
  for (int k = 0; k < 20; ++k) (void)s.sync(0x000F);
  EXPECT_NEAR(s.drives.truth()[2].delivered_torque_Nm, 1.0, 1e-12);

  // The consumer expired: the EMCY goes out at once, once.
  for (int j = 0; j < 6; ++j) {
    c4::CanFrame emcy;
    ASSERT_TRUE(s.side.masterHeartbeatLost(j, emcy)) << j;
    c4::Emcy e;
    ASSERT_EQ(c4::decodeEmcy(emcy, static_cast<std::uint8_t>(j + 1), e), c4::DecodeStatus::kOk);
    EXPECT_EQ(e.error_code, sim::kEmcyHeartbeatLost);
    EXPECT_EQ(e.error_code, 0x8130);
    EXPECT_FALSE(s.side.masterHeartbeatLost(j, emcy)) << "latched: not twice";
  }
  // The next SYNC: Fault, disabled, no torque, the brake applied, though the RPDO still says
  // enable operation with 1 N.m; no second EMCY.
  int n = s.sync(0x000F);
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(s.side.state(j), c4::PowerState::kFault) << j;
    EXPECT_EQ(s.statusword(n, j), 0x0008) << j;
    EXPECT_EQ(s.emcy(n, j), -1) << j;
    const hal::DriveCommand& c = s.side.lastCommands().drive[static_cast<std::size_t>(j)];
    EXPECT_FALSE(c.enable);
    EXPECT_TRUE(c.brake);
    EXPECT_EQ(c.torque_Nm, 0.0);
    EXPECT_EQ(s.drives.truth()[static_cast<std::size_t>(j)].delivered_torque_Nm, 0.0) << j;
  }
  // It stays so: 200 SYNCs of enable commands (and of controlword 0) do not leave the fault; the
  // brake bites.
  for (int k = 0; k < 200; ++k) n = s.sync(k % 2 == 0 ? 0x000F : 0x0000);
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(s.statusword(n, j), 0x0008) << j;
    EXPECT_TRUE(s.drives.truth()[static_cast<std::size_t>(j)].braked) << j;
  }
  // A fault-reset edge (bit 7 0 -> 1; the last controlword was 0): switch on disabled, EMCY 0000.
  n = s.sync(0x0080);
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(s.side.state(j), c4::PowerState::kSwitchOnDisabled) << j;
    EXPECT_EQ(s.statusword(n, j), 0x0040) << j;
    EXPECT_EQ(s.emcy(n, j), 0x0000) << j;
    EXPECT_FALSE(s.side.heartbeatFault(j));
  }
  // Holding bit 7 is no new edge; then the handshake enables again.
  (void)s.sync(0x0080);
  for (std::uint16_t cw : {std::uint16_t{0x0006}, std::uint16_t{0x0007}, std::uint16_t{0x000F}}) (void)s.sync(cw);
  for (int j = 0; j < 6; ++j) EXPECT_EQ(s.side.state(j), c4::PowerState::kOperationEnabled) << j;
  EXPECT_FALSE(s.side.lastCommands().drive[0].brake);
}

TEST(MasterHeartbeatLost, AResetEdgeBeforeTheTimeoutDoesNotClearIt) {
  // The edge must come after the fault: bit 7 already high when the consumer expires is no edge.
  Side s(sixDrives());
  (void)s.sync(0x0080);
  c4::CanFrame emcy;
  ASSERT_TRUE(s.side.masterHeartbeatLost(0, emcy));
  (void)s.sync(0x0080);
  EXPECT_EQ(s.side.state(0), c4::PowerState::kFault);
  (void)s.sync(0x0000);
  (void)s.sync(0x0080);
  EXPECT_EQ(s.side.state(0), c4::PowerState::kSwitchOnDisabled);
}

TEST(MasterHeartbeatLost, TdvdcDrivesConsumesTheMastersHeartbeatWithTheRunFilesConsumerTime) {
  const config::RunConfig c = config::loadRunConfig(kRunsDir + "/paper_ur10_j5_vcan.yaml");
  const sim::CanDriveServerConfig sc = app::driveServerConfig(c);
  EXPECT_EQ(sc.master_heartbeat_timeout_s, 2.0);  // consumer_timeout_s: the same both ways
  EXPECT_EQ(sc.master_node, 0x7F);
  std::string y = readFile(kDevicesDir + "/paper_ur10_j5_vcan.yaml");
  const std::string hb = "consumer_timeout_s: 2.0}";
  ASSERT_NE(y.find(hb), std::string::npos);
  std::string own = y;
  own.replace(own.find(hb), hb.size(), "consumer_timeout_s: 2.0, drive_consumer_timeout_s: 0.25}");
  EXPECT_EQ(app::driveServerConfig(runWithDevice("paper_ur10_j5_vcan", own, "own.yaml")).master_heartbeat_timeout_s, 0.25);
  std::string bad = y;
  bad.replace(bad.find(hb), hb.size(), "consumer_timeout_s: 2.0, drive_consumer_timeout_s: 0.1}");
  try {
    (void)runWithDevice("paper_ur10_j5_vcan", bad, "bad.yaml");
    FAIL() << "accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("drive_consumer_timeout_s"));
    EXPECT_THAT(e.what(), HasSubstr("master_period_s"));
  }
}

// ---- sync_overflow ----------------------------------------------------------------------------

std::string withKey(const std::string& key_line) {
  std::string y = readFile(kDevicesDir + "/paper_ur10_j5_vcan.yaml");
  const std::string at = "  layout: classic\n";
  y.replace(y.find(at), at.size(), at + key_line);
  return y;
}

TEST(SyncOverflow, RunFileKeyTakesZeroOrTwoTo240AndReachesTheMasterTheDrivesAndTheBudget) {
  for (int v : {0, 2, 17, 240}) {
    const config::RunConfig c = runWithDevice("paper_ur10_j5_vcan", withKey("  sync_overflow: " + std::to_string(v) + "\n"), "s.yaml");
    EXPECT_EQ(c.bus.sync_overflow, v);
    EXPECT_EQ(app::socketCanConfig(c.bus, 1e-4).sync_overflow, v);
    EXPECT_EQ(app::driveServerConfig(c).sync_overflow, v);
    EXPECT_EQ(app::cia402DriveConfig(c.bus, 1e-4).bus_time.sync_counter, v != 0);
    ASSERT_EQ(config::budgetInputs(c).size(), 1u);
    EXPECT_EQ(config::budgetInputs(c)[0].sync_counter, v != 0);
    EXPECT_NO_THROW(hal::SocketCanBus{app::socketCanConfig(c.bus, 1e-4)});
  }
  for (const char* v : {"1", "241", "255", "-1", "256", "2.5", "yes"}) {
    try {
      (void)runWithDevice("paper_ur10_j5_vcan", withKey(std::string("  sync_overflow: ") + v + "\n"), "s.yaml");
      ADD_FAILURE() << v << " accepted";
    } catch (const config::ConfigError& e) {
      EXPECT_THAT(e.what(), HasSubstr("bus.sync_overflow")) << v;
      EXPECT_THAT(e.what(), HasSubstr("s.yaml")) << v;
    }
  }
  // The message says what is allowed.
  try {
    (void)runWithDevice("paper_ur10_j5_vcan", withKey("  sync_overflow: 1\n"), "s.yaml");
  } catch (const config::ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("[2, 240]"));
    EXPECT_THAT(e.what(), HasSubstr("0 (SYNC without the counter)"));
  }
}

TEST(SyncOverflow, TheCounterByteAddsTenBitsPerCycleToTheBudgetAndTheVirtualWire) {
  hal::budget::InterfaceBudgetInput in;
  in.name = "can0";
  in.nominal_bps = 1'000'000;
  in.drive_nodes = {1, 2, 3};
  in.period_s = 1e-3;
  const hal::budget::BudgetRow plain = hal::budget::budgetFor(in);
  in.sync_counter = true;
  const hal::budget::BudgetRow counted = hal::budget::budgetFor(in);
  // SYNC 55 bits (DLC 0) -> 65 bits (DLC 1): 10 bits, 10 us at 1 Mbit/s, per cycle.
  EXPECT_NEAR(counted.bits_per_cycle - plain.bits_per_cycle, 10.0, 1e-9);
  EXPECT_NEAR(counted.bus_time_s - plain.bus_time_s, 10e-6, 1e-12);
  EXPECT_NEAR(counted.load - plain.load, 0.01, 1e-9);
  // FD layout (1 / 8 Mbit/s): the SYNC is a classic frame at the nominal rate there too.
  in.kind = hal::budget::BusKind::kFd;
  in.data_bps = 8'000'000;
  in.layout = c4::BusLayout::kFdAggregate;
  in.sync_counter = false;
  const hal::budget::BudgetRow fd_plain = hal::budget::budgetFor(in);
  in.sync_counter = true;
  EXPECT_NEAR(hal::budget::budgetFor(in).bus_time_s - fd_plain.bus_time_s, 10e-6, 1e-12);

  // The bus-time model's wire: the same 10 us more per cycle, so the backlog of an over-subscribed
  // 1 kHz bus grows by exactly that.
  auto backlog = [](bool counter) {
    sim::SimOptions o = sim::SimOptions::ideal();
    o.period_s = 1e-3;
    sim::SimulatedDrives drives(test::cb3Model(), o);
    drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
    sim::Cia402DriveConfig c = sixDrives();
    c.bus_time.enabled = true;
    c.bus_time.period_s = 1e-3;
    c.bus_time.sync_counter = counter;
    c.bus_time.bitrate_bps.fill(1'000'000);
    sim::Cia402DriveSide side(c);
    hal::BusFeedback first;
    drives.start(first);
    side.reset(first);
    sim::Cia402DriveSide::Frames out;
    hal::CycleStatus st;
    (void)side.sync(drives, out, st);  // the set-up SYNC: no window
    (void)side.sync(drives, out, st);  // cycle 0
    return side.backlog_s(0);
  };
  EXPECT_GT(backlog(false), 0.0);
  EXPECT_NEAR(backlog(true) - backlog(false), 10e-6, 1e-12);
}

// ---- the CAN FD aggregate layout in process ------------------------------------------------------

TEST(FdAggregate, RunFileKeyIsAcceptedOnFdInterfacesAndRefusedOnClassicOnesOrWithBusTime) {
  const config::RunConfig c = config::loadRunConfig(kRunsDir + "/paper_ur10_j5_vcan_fd.yaml");
  EXPECT_EQ(c.bus.layout, c4::BusLayout::kFdAggregate);
  EXPECT_EQ(c.bus.sync_overflow, 240);
  EXPECT_EQ(app::socketCanConfig(c.bus, 1e-4).layout, c4::BusLayout::kFdAggregate);
  EXPECT_EQ(app::driveServerConfig(c).drives.layout, c4::BusLayout::kFdAggregate);
  EXPECT_TRUE(app::driveServerConfig(c).interfaces[0].fd);
  std::string y = readFile(kDevicesDir + "/paper_ur10_j5_vcan_fd.yaml");
  std::string classic = y;
  classic.replace(classic.find("fd: true"), 8, "fd: false");
  try {
    (void)runWithDevice("paper_ur10_j5_vcan_fd", classic, "c.yaml");
    ADD_FAILURE() << "accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("bus.layout"));
    EXPECT_THAT(e.what(), HasSubstr("vcan0 has fd: false"));
  }
  // The master refuses it too (its own configuration, not only the run file's).
  hal::SocketCanConfig sc = app::socketCanConfig(c.bus, 1e-4);
  sc.interfaces[0].fd = false;
  EXPECT_THROW(hal::SocketCanBus{sc}, std::invalid_argument);
  sim::Cia402DriveConfig dc = app::cia402DriveConfig(c.bus, 1e-4);
  dc.bus_time.enabled = true;
  dc.bus_time.bitrate_bps.fill(1'000'000);
  EXPECT_THROW(sim::Cia402DriveSide{dc}, std::invalid_argument);
}

TEST(FdAggregate, FdVelocityIsThePositionDifferenceOverTheSyncsBetween) {
  c4::DriveScaling s;
  s.counts_per_rev = 1u << 24;
  const c4::DriveScale sc(s);
  const double lsb = 2.0 * 3.14159265358979323846 / (1u << 24);
  EXPECT_DOUBLE_EQ(c4::fdVelocityRadS(sc, 100, 110, 1, 1e-4), 10 * lsb / 1e-4);
  EXPECT_DOUBLE_EQ(c4::fdVelocityRadS(sc, 100, 110, 2, 1e-4), 10 * lsb / 2e-4);
  EXPECT_EQ(c4::fdVelocityRadS(sc, 100, 110, 0, 1e-4), 0.0);
  // No overflow across the int32 range.
  EXPECT_GT(c4::fdVelocityRadS(sc, -2'000'000'000, 2'000'000'000, 1, 1e-4), 0.0);
}

// The FD layout in process (Cia402LoopbackBus) against the classic one on the same plant and the
// same fixed commands: the wire carries the same statusword, position and torque, so every one of
// them is identical cycle by cycle; the velocity is the master's rebuild from the positions.
TEST(FdAggregate, TheInProcessCodecBusGivesTheClassicValuesAndTheVelocityFromThePositions) {
  auto run = [](c4::BusLayout layout, std::vector<hal::BusFeedback>& log) {
    sim::SimOptions o = sim::SimOptions::ideal();
    o.transport_delay_cycles = 1;
    sim::SimulatedDrives drives(test::cb3Model(), o);
    drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
    sim::Cia402DriveConfig c = sixDrives();
    c.interface = {0, 0, 0, 1, 1, 1};  // two interfaces: one FD command and one feedback each
    c.layout = layout;
    sim::Cia402LoopbackBus bus(drives, c);
    hal::BusFeedback fb;
    bus.start(fb);
    log.push_back(fb);
    hal::BusCommands cmd;
    for (int k = 0; k < 300; ++k) {
      for (int j = 0; j < 6; ++j) {
        cmd.drive[static_cast<std::size_t>(j)].enable = true;
        cmd.drive[static_cast<std::size_t>(j)].torque_Nm = j == 1 ? 30.0 : 2.0;
      }
      EXPECT_EQ(bus.cycle(cmd, fb), hal::CycleStatus::kOk) << k;
      log.push_back(fb);
    }
  };
  std::vector<hal::BusFeedback> classic;
  std::vector<hal::BusFeedback> fd;
  run(c4::BusLayout::kClassic, classic);
  run(c4::BusLayout::kFdAggregate, fd);
  ASSERT_EQ(classic.size(), fd.size());
  const double T = 1e-4;
  int moving = 0;
  for (std::size_t k = 0; k < fd.size(); ++k) {
    for (std::size_t j = 0; j < 6; ++j) {
      const hal::DriveFeedback& a = classic[k].drive[j];
      const hal::DriveFeedback& b = fd[k].drive[j];
      ASSERT_EQ(a.position_rad, b.position_rad) << k << " " << j;
      ASSERT_EQ(a.torque_Nm, b.torque_Nm) << k << " " << j;
      ASSERT_EQ(a.statusword, b.statusword) << k << " " << j;
      ASSERT_EQ(a.sequence, b.sequence) << k << " " << j;
      if (k == 0) {
        EXPECT_EQ(b.velocity_rad_s, 0.0);
      } else {
        EXPECT_NEAR(b.velocity_rad_s, (b.position_rad - fd[k - 1].drive[j].position_rad) / T, 1e-6) << k << " " << j;
        moving += b.velocity_rad_s != 0.0 ? 1 : 0;
      }
    }
  }
  EXPECT_GT(moving, 100) << "the arm moves: the rebuilt velocity is not trivially 0";
  EXPECT_EQ(fd.back().drive[1].statusword & 0x006F, 0x0027) << "enabled through the FD command";
}

TEST(FdAggregate, TheBudgetOfTheFdLayoutIsTwoFdFramesAndTheSync) {
  std::string y = readFile(kDevicesDir + "/paper_ur10_j5_vcan_fd.yaml");
  y.replace(y.find("bitrate: 0, fd: true"), 20, "bitrate: 1000000, data_bitrate: 8000000, fd: true");
  const config::RunConfig c = runWithDevice("paper_ur10_j5_vcan_fd", y, "fd.yaml", config::RunLoadOptions{false});
  const std::vector<hal::budget::InterfaceBudgetInput> in = config::budgetInputs(c);
  ASSERT_EQ(in.size(), 1u);
  const hal::budget::BudgetRow r = hal::budget::budgetFor(in[0]);
  // SYNC with the counter 65 bits; FD command 32 B: 32 + 40 + 320 = 392 bits; FD feedback 48 B:
  // 32 + 40 + 480 = 552 bits; heartbeats (65 bits) x 7 x 1e-4 / 0.1 amortised.
  const double sync_s = 65e-6;
  const double cmd_s = 32e-6 + 360.0 / 8e6;
  const double fb_s = 32e-6 + 520.0 / 8e6;
  const double hb_s = 7 * 65e-6 * 1e-4 / 0.1;
  EXPECT_NEAR(r.bus_time_s, sync_s + cmd_s + fb_s + hb_s, 1e-12);
  EXPECT_EQ(r.verdict, hal::budget::Verdict::kInfeasible) << "10 kHz: " << r.load;
  EXPECT_GT(r.max_rate_hz, 4000.0);
  EXPECT_LT(r.max_rate_hz, 10000.0);
}

}  // namespace
}  // namespace tdvdc
