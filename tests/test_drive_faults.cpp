// The drive side's bus-level fault kinds and bus-time mode without sockets (the HIL tests run them
// over vcan: tests/hil/fault_parity.cpp, tests/hil/bus_time_check.cpp): the scenario and run-file
// keys, the in-process refusal of the bus-only kinds, emcy in the simulated drives, the virtual
// wire's arithmetic, a node reset and a lost link on the drive side. docs/socketcan.md.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "config/config_error.hpp"
#include "config/run_file.hpp"
#include "config/scenario_file.hpp"
#include "drives_cmd.hpp"
#include "firmware_loop.hpp"
#include "tdvdc/hal/bus_budget.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using testing::AllOf;
using testing::HasSubstr;
namespace c4 = hal::cia402;

const std::string kDocs = TDVDC_DATA_DIR;
const std::string kRunsDir = kDocs + "/runs";
const std::string kScenariosDir = kDocs + "/scenarios";

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// paper_ur10_j5.yaml with its faults list replaced by `faults` (a YAML flow sequence).
std::string scenarioWithFaults(const std::string& faults) {
  std::string y = readFile(kScenariosDir + "/paper_ur10_j5.yaml");
  const std::size_t a = y.find("faults:\n");
  const std::size_t b = y.find("\n", y.find("  - {joint: 5", a)) + 1;
  return y.replace(a, b - a, "faults: " + faults + "\n");
}

std::string scenarioError(const std::string& faults) {
  try {
    (void)config::parseScenario(scenarioWithFaults(faults), "s.yaml", kScenariosDir);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(BusFaultKinds, ScenarioKeysAreReadAndCheckedAtTheirKey) {
  const config::Scenario s = config::parseScenario(
      scenarioWithFaults("[{joint: 4, kind: emcy, at_s: 0.3, error_code: 0x2310}, {joint: 5, kind: heartbeat_stop, at_s: 0.5}, "
                         "{joint: 6, kind: drive_reset, at_s: 0.6}, {joint: 1, kind: link_down, at_s: 0.7}]"),
      "s.yaml", kScenariosDir);
  ASSERT_EQ(s.experiment.faults.size(), 4u);
  EXPECT_EQ(s.experiment.faults[0].kind, sim::FaultKind::kEmcy);
  EXPECT_EQ(s.experiment.faults[0].error_code, 0x2310);
  EXPECT_EQ(s.experiment.faults[1].kind, sim::FaultKind::kHeartbeatStop);
  EXPECT_EQ(s.experiment.faults[2].kind, sim::FaultKind::kDriveReset);
  EXPECT_EQ(s.experiment.faults[3].kind, sim::FaultKind::kLinkDown);
  EXPECT_THAT(scenarioError("[{joint: 4, kind: emcy, at_s: 0.3}]"), AllOf(HasSubstr("faults[0]"), HasSubstr("error_code")));
  EXPECT_THAT(scenarioError("[{joint: 4, kind: emcy, at_s: 0.3, error_code: 0}]"), AllOf(HasSubstr("faults[0].error_code"), HasSubstr("'0'")));
  EXPECT_THAT(scenarioError("[{joint: 4, kind: emcy, at_s: 0.3, error_code: 0x1FFFF}]"), HasSubstr("0x0001..0xFFFF"));
  EXPECT_EQ(scenarioError("[{joint: 4, kind: emcy, at_s: 0.3, error_code: 8976}]"), "(accepted)");  // decimal 0x2310
  EXPECT_THAT(scenarioError("[{joint: 4, kind: drive_trip, at_s: 0.3, error_code: 0x2310}]"),
              AllOf(HasSubstr("faults[0].error_code"), HasSubstr("only with kind emcy")));
  EXPECT_THAT(scenarioError("[{joint: 4, kind: heartbeat_lost, at_s: 0.3}]"),
              AllOf(HasSubstr("faults[0].kind"), HasSubstr("heartbeat_stop"), HasSubstr("drive_reset")));
  sim::SimOptions o;
  o.faults = {sim::FaultSpec{}};
  o.faults[0].kind = sim::FaultKind::kEmcy;
  EXPECT_THROW(sim::validate(o), std::invalid_argument);  // error_code 0
  o.faults[0].error_code = 0x5530;
  EXPECT_NO_THROW(sim::validate(o));
  o.faults[0].kind = sim::FaultKind::kDriveTrip;
  EXPECT_THROW(sim::validate(o), std::invalid_argument);  // a code on another kind
}

TEST(BusFaultKinds, TheInProcessBackendsRefuseTheBusOnlyKindsNamingTheKeyAndWhatIsAllowed) {
  config::RunConfig c = config::loadRunConfig(kRunsDir + "/paper_ur10_j5_vcan2.yaml");
  for (sim::FaultKind k : {sim::FaultKind::kHeartbeatStop, sim::FaultKind::kLinkDown, sim::FaultKind::kDriveReset}) {
    sim::FaultSpec f;
    f.joint = 4;
    f.kind = k;
    f.at_s = 0.1;
    c.faults = {f};
    EXPECT_TRUE(sim::isBusOnly(k));
    for (config::BusCodec codec : {config::BusCodec::kNone, config::BusCodec::kCia402}) {
      app::LoopOptions lo;
      lo.bus = c.bus;
      lo.bus.backend = config::BusBackend::kSim;
      lo.bus.codec = codec;
      try {
        app::FirmwareLoop loop(c.scenario(), lo);
        ADD_FAILURE() << sim::toString(k) << " accepted in process";
      } catch (const std::invalid_argument& e) {
        EXPECT_THAT(e.what(), AllOf(HasSubstr("faults[0].kind = " + std::string(sim::toString(k))), HasSubstr("only on a CAN bus"),
                                    HasSubstr("expected one of"), HasSubstr("emcy")));
      }
    }
  }
  // The drive server takes them (it is what acts on them), and emcy runs in process.
  for (sim::FaultKind k : {sim::FaultKind::kEmcy, sim::FaultKind::kDriveTrip, sim::FaultKind::kBusOff}) EXPECT_FALSE(sim::isBusOnly(k));
  sim::FaultSpec f;
  f.joint = 4;
  f.kind = sim::FaultKind::kEmcy;
  f.error_code = 0x2310;
  f.at_s = 0.1;
  c.faults = {f};
  app::LoopOptions lo;
  lo.bus = c.bus;
  lo.bus.backend = config::BusBackend::kSim;
  EXPECT_NO_THROW(app::FirmwareLoop(c.scenario(), lo));
}

TEST(BusFaultKinds, EmcyIsADriveTripWithItsOwnCodeInTheSimulatedDrives) {
  sim::SimOptions o = sim::SimOptions::ideal();
  sim::FaultSpec f;
  f.joint = 4;
  f.kind = sim::FaultKind::kEmcy;
  f.error_code = 0x2310;
  f.at_cycle = 5;
  o.faults = {f};
  sim::SimulatedDrives d(test::cb3Model(), o);
  hal::BusFeedback fb;
  d.reset(test::loadedPose(), fw::JointVec::Zero(), fb);
  hal::BusCommands c;
  for (auto& x : c.drive) x.enable = true;
  for (int k = 0; k < 5; ++k) {
    (void)d.cycle(c, fb);
    EXPECT_EQ(fb.drive[3].error_code, 0) << k;
  }
  (void)d.cycle(c, fb);  // cycle 5: the fault
  EXPECT_TRUE(hal::statusword::isFault(fb.drive[3].statusword));
  EXPECT_EQ(fb.drive[3].error_code, 0x2310);
  EXPECT_EQ(fb.drive[2].error_code, 0);
  c.drive[3].fault_reset = true;  // the rising edge clears it, as for drive_trip
  (void)d.cycle(c, fb);
  EXPECT_FALSE(hal::statusword::isFault(fb.drive[3].statusword));
  EXPECT_EQ(fb.drive[3].error_code, 0);
}

// Six drives, the codec's default scaling, interfaces as given.
sim::Cia402DriveConfig sideConfig(std::array<std::uint8_t, 6> itf, std::uint32_t bps, double period_s) {
  sim::Cia402DriveConfig c;
  c.interface = itf;
  for (auto& s : c.scaling) s.rated_torque_mNm = 50000;
  c.bus_time.enabled = bps > 0;
  c.bus_time.period_s = period_s;
  for (auto& b : c.bus_time.bitrate_bps) b = bps;
  return c;
}

TEST(BusTime, TheVirtualWireDeliversWhatFitsTheCycleAndCarriesTheBacklog) {
  sim::SimOptions o = sim::SimOptions::ideal();
  o.period_s = 1e-3;
  sim::SimulatedDrives drives(test::cb3Model(), o);
  drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  // 1 kHz, six drives on one 1 Mbit/s bus. The master's frames of a cycle: 6 RPDO1 (5 bytes, 105
  // bits), SYNC (55), heartbeats amortised (65 bits x (1 + 6) x 1 ms / 100 ms = 4.55): 689.55 us.
  // Then the TPDO1s (6 bytes, 115 bits) by node: 804.55, 919.55 us fit the 1 ms cycle; the third
  // ends at 1034.55 us. So cycle 0 delivers two frames, and the 1065.55 us left over make every
  // later frame late.
  EXPECT_EQ(hal::budget::classicFrameBits(5), 105u);
  EXPECT_EQ(hal::budget::classicFrameBits(6), 115u);
  sim::Cia402DriveSide side(sideConfig({0, 0, 0, 0, 0, 0}, 1'000'000, 1e-3));
  hal::BusFeedback first;
  drives.start(first);
  side.reset(first);
  sim::Cia402DriveSide::Frames out;
  hal::CycleStatus st = hal::CycleStatus::kOk;
  // The first SYNC after reset() is the master's set-up SYNC: no window, all 12 answers, the
  // wire idle after it (the cyclic SYNCs count from 0).
  int n = side.sync(drives, out, st);
  ASSERT_EQ(n, 12);
  EXPECT_EQ(side.backlog_s(0), 0.0);
  n = side.sync(drives, out, st);
  ASSERT_EQ(n, 2);
  EXPECT_EQ(out[0].frame.id, c4::kCobTpdo1Base + 1);
  EXPECT_EQ(out[1].frame.id, c4::kCobTpdo1Base + 2);
  EXPECT_EQ(side.lateFrames(0), 1u);  // its TPDO2
  EXPECT_EQ(side.lateFrames(2), 2u);
  EXPECT_NEAR(side.backlog_s(0), (689.55 + 12 * 115 - 1000) * 1e-6, 1e-9);
  n = side.sync(drives, out, st);
  EXPECT_EQ(n, 0);
  EXPECT_NEAR(side.backlog_s(0), 2 * (689.55 + 12 * 115 - 1000) * 1e-6, 1e-9);  // it grows every cycle

  // Two drives per 1 Mbit/s bus at 1 kHz (72.7 % worst case): nothing is ever late, however long.
  sim::Cia402DriveSide ok(sideConfig({0, 0, 1, 1, 2, 2}, 1'000'000, 1e-3));
  drives.start(first);
  ok.reset(first);
  for (int k = 0; k < 2001; ++k) {  // the set-up SYNC and 2000
    EXPECT_EQ(ok.sync(drives, out, st), 12) << k;
  }
  for (int j = 0; j < 6; ++j) EXPECT_EQ(ok.lateFrames(j), 0u);
  EXPECT_EQ(ok.backlog_s(0), 0.0);

  // Refused: bus time on an interface without a bit rate, or one no controller has.
  sim::Cia402DriveConfig none = sideConfig({0, 0, 0, 1, 1, 1}, 1'000'000, 1e-3);
  none.bus_time.bitrate_bps[1] = 0;
  try {
    sim::Cia402DriveSide bad(none);
    ADD_FAILURE() << "bit rate 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("bus_time: interface 1"), HasSubstr("bit rate 0")));
  }
  sim::Cia402DriveConfig odd = sideConfig({0, 0, 0, 0, 0, 0}, 300'000, 1e-3);
  try {
    sim::Cia402DriveSide bad(odd);
    ADD_FAILURE() << "300 kbit/s accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("300000"), HasSubstr("1000000")));
  }
}

TEST(BusTime, RunFileKeyNeedsBitRatesAndLockstepAndLetsAnInfeasibleBusRunWithAWarning) {
  const auto run = [](const std::string& interfaces, const std::string& extra) {
    std::string d = "[";
    for (int j = 1; j <= 6; ++j) d += (j > 1 ? ", " : "") + std::string("{joint: ") + std::to_string(j) + ", interface: can0, node_id: " + std::to_string(j) + "}";
    return "scenario: ../scenarios/paper_ur10_j5.yaml\nduration_s: 1\nbus:\n  backend: socketcan\n" + extra + "  interfaces: " +
           interfaces + "\n  scaling: {rated_torque_mNm: 50000}\n  drives: " + d + "]\n";
  };
  const auto error = [](const std::string& yaml) -> std::string {
    try {
      (void)config::parseRunConfig(yaml, "run.yaml", kRunsDir);
    } catch (const std::exception& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_THAT(error(run("[{name: can0, bitrate: 0}]", "  bus_time: true\n")),
              AllOf(HasSubstr("run.yaml:"), HasSubstr("bus.bus_time"), HasSubstr("can0 has bitrate 0")));
  EXPECT_THAT(error(run("[{name: can0, bitrate: 1000000}]", "  bus_time: true\n  lockstep: false\n")),
              AllOf(HasSubstr("bus.bus_time"), HasSubstr("lockstep")));
  // Six drives on one 1 Mbit/s bus at 10 kHz: refused without bus_time, a warning with it.
  EXPECT_THAT(error(run("[{name: can0, bitrate: 1000000}]", "")), HasSubstr("> 100 %"));
  const config::RunConfig c = config::parseRunConfig(run("[{name: can0, bitrate: 1000000}]", "  bus_time: true\n"), "run.yaml", kRunsDir);
  EXPECT_TRUE(c.bus.bus_time);
  ASSERT_EQ(c.bus.warnings.size(), 1u);
  EXPECT_THAT(c.bus.warnings[0], AllOf(HasSubstr("infeasible"), HasSubstr("bus_time: true lets it run")));
  const sim::Cia402DriveConfig d = app::cia402DriveConfig(c.bus, c.firmware.period_s);
  EXPECT_TRUE(d.bus_time.enabled);
  EXPECT_EQ(d.bus_time.period_s, 1e-4);
  EXPECT_EQ(d.bus_time.bitrate_bps[0], 1'000'000u);
}

TEST(DriveServerConfig, EachDriveOnItsInterfaceFromTheRunFile) {
  const config::RunConfig c = config::loadRunConfig(kRunsDir + "/paper_ur10_j5_vcan2.yaml");
  const sim::CanDriveServerConfig sc = app::driveServerConfig(c);
  ASSERT_EQ(sc.interfaces.size(), 2u);
  EXPECT_EQ(sc.interfaces[0].name, "vcan0");
  EXPECT_EQ(sc.interfaces[1].name, "vcan1");
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(sc.drives.interface[j], j < 3 ? 0 : 1);
    EXPECT_EQ(sc.drives.nodes[j], j % 3 + 1);  // node-IDs repeat across interfaces
  }
  EXPECT_FALSE(sc.drives.bus_time.enabled);
  EXPECT_TRUE(sc.return_on_nmt_stop);
  // Node 1 twice on one interface is refused by the drive side; on two interfaces it is fine.
  sim::Cia402DriveConfig twice = sc.drives;
  twice.interface[3] = 0;
  EXPECT_THROW(sim::Cia402DriveSide{twice}, std::invalid_argument);
  EXPECT_NO_THROW(sim::Cia402DriveSide{sc.drives});
  // A run file with the in-process backend is not served.
  EXPECT_THROW((void)app::driveServerConfig(config::loadRunConfig(kRunsDir + "/paper_ur10_j5_rt.yaml")), config::ConfigError);
}

TEST(DriveSide, ANodeResetAndALostLinkActOnTheSimulatedDrive) {
  sim::SimOptions o = sim::SimOptions::ideal();
  o.drive_silent_timeout_cycles = 10;
  sim::SimulatedDrives drives(test::cb3Model(), o);
  drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  sim::Cia402DriveSide side(sideConfig({0, 0, 0, 1, 1, 1}, 0, 1e-4));
  hal::BusFeedback first;
  drives.start(first);
  side.reset(first);
  sim::Cia402DriveSide::Frames out;
  hal::CycleStatus st = hal::CycleStatus::kOk;
  // Enable every drive through the handshake (one hop per SYNC), 1 N.m each.
  for (std::uint16_t cw : {std::uint16_t{0x0006}, std::uint16_t{0x0007}, std::uint16_t{0x000F}}) {
    for (int j = 0; j < 6; ++j) {
      c4::Rpdo1 r;
      r.controlword = cw;
      r.target_torque_permille = 20;  // 1 N.m at 50 N.m rated
      side.latchRpdo(j, r);
    }
    (void)side.sync(drives, out, st);
  }
  for (int j = 0; j < 6; ++j) ASSERT_EQ(side.state(j), c4::PowerState::kOperationEnabled) << j;
  // Drive 3 resets: switch on disabled, no torque, its brake engaged (it bites after 10 ms).
  side.resetDrive(3);
  // Drive 5 loses its link: it holds its last RPDO for 10 SYNCs, then torque off and brake.
  side.loseLink(5);
  for (int k = 0; k < 10; ++k) {
    (void)side.sync(drives, out, st);
    EXPECT_NEAR(drives.truth()[5].delivered_torque_Nm, 1.0, 1e-12) << k;
  }
  EXPECT_EQ(side.state(3), c4::PowerState::kSwitchOnDisabled);
  EXPECT_EQ(drives.truth()[3].delivered_torque_Nm, 0.0);
  (void)side.sync(drives, out, st);
  EXPECT_EQ(drives.truth()[5].delivered_torque_Nm, 0.0);
  for (int k = 0; k < 120; ++k) (void)side.sync(drives, out, st);
  EXPECT_TRUE(drives.truth()[3].braked);
  EXPECT_TRUE(drives.truth()[5].braked);
  EXPECT_FALSE(drives.truth()[4].braked);
  EXPECT_NEAR(drives.truth()[4].delivered_torque_Nm, 1.0, 1e-12);
}

TEST(LoopbackBus, ASimulatedBusOffIsBusOffOnEveryJointOnceAsTheMasterReadsTheErrorFrame) {
  sim::SimOptions o = sim::SimOptions::ideal();
  o.transport_delay_cycles = 1;
  sim::FaultSpec f;
  f.kind = sim::FaultKind::kBusOff;
  f.at_cycle = 4;  // the plant's cycle 4 is the bus's cycle 3: start()'s set-up SYNC is plant cycle 0
  o.faults = {f};
  sim::SimulatedDrives drives(test::cb3Model(), o);
  drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  sim::Cia402LoopbackBus bus(drives, sideConfig({0, 0, 0, 1, 1, 1}, 0, 1e-4));
  hal::BusFeedback fb;
  bus.start(fb);
  hal::BusCommands c;
  std::array<fw::FaultEvent, 16> ev{};
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(bus.cycle(c, fb), hal::CycleStatus::kOk) << k;
    EXPECT_EQ(bus.takeEvents(ev.data(), 16), 0);
  }
  EXPECT_EQ(bus.cycle(c, fb), hal::CycleStatus::kPartial);  // cycle 3: no answer, not kBusError
  ASSERT_EQ(bus.takeEvents(ev.data(), 4), 4);                 // capacity short: the rest wait
  ASSERT_EQ(bus.takeEvents(ev.data() + 4, 12), 2);
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(ev[static_cast<std::size_t>(j)].code, fw::FaultCode::kBusOff);
    EXPECT_EQ(ev[static_cast<std::size_t>(j)].joint, j);
    EXPECT_EQ(ev[static_cast<std::size_t>(j)].cycle, 4u);  // the 4th cycle(), as SocketCanBus counts
  }
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(bus.cycle(c, fb), hal::CycleStatus::kPartial);
    EXPECT_EQ(bus.takeEvents(ev.data(), 16), 0) << "once per outage";
  }
}

}  // namespace
}  // namespace tdvdc
