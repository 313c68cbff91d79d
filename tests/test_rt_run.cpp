// The real-time run mode (app/device/rt_cycle.hpp, app/device/rt_run.hpp, app/config/run_file.hpp):
// run files refused and accepted, determinism in simulated time, no allocation over >= 100 000
// cycles through every mode with telemetry on, the reaction to K consecutive overruns at the exact
// cycle, and the watchdog's trip obeyed by the write stage. The wall-clock 10 s run is a ctest of
// the tdvdc binary (tests/CMakeLists.txt: rt_run_paper_ur10_j5_wall_clock).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <Eigen/Core>

#include "alloc_counter.hpp"
#include "config/config_error.hpp"
#include "config/run_file.hpp"
#include "firmware_loop.hpp"
#include "host_run.hpp"
#include "telemetry_log.hpp"
#include "test_support.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/hal/sim_clock.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace tdvdc {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

const std::string kRunsDir = std::string(TDVDC_DATA_DIR) + "/runs";
const std::string kPaperRun = kRunsDir + "/paper_ur10_j5_rt.yaml";

struct TempDir : test::ScopedTempDir {
  TempDir() : ScopedTempDir("tdvdc_rt_run_test_") {}
};

std::string readAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// The example run file, its outputs moved into `dir`.
config::RunConfig paperRun(const TempDir& dir) {
  config::RunConfig c = config::loadRunConfig(kPaperRun);
  c.telemetry.csv_path = dir.file("telemetry.csv");
  c.telemetry.tdlog_path = dir.file("telemetry.tdlog");
  c.telemetry.progress_s = 0.0;
  c.flight_recorder_dir = dir.file("flight");
  return c;
}

std::string runErrorOf(const std::string& yaml) {
  try {
    (void)config::parseRunConfig(yaml, "run.yaml", kRunsDir);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

// ---- run files -------------------------------------------------------------------------------

TEST(RunFile, ExampleLoadsWithItsValues) {
  const config::RunConfig c = config::loadRunConfig(kPaperRun);
  EXPECT_EQ(c.scenario_name, "paper_ur10_j5");
  EXPECT_EQ(c.duration_s, 10.0);
  EXPECT_EQ(c.controller, fw::ControllerKind::kTdVdc);
  EXPECT_EQ(c.firmware.executive.period_s, 1e-4);
  EXPECT_EQ(c.firmware.executive.overrun_fault_cycles, 10);
  EXPECT_FALSE(c.firmware.rt.enforce);
  EXPECT_EQ(c.firmware.rt.fifo_priority, 80);
  EXPECT_EQ(c.firmware.rt.cpu, -1);
  EXPECT_TRUE(c.firmware.rt.lock_memory);
  EXPECT_TRUE(c.telemetry.csv_path.empty());
  EXPECT_EQ(c.telemetry.tdlog_path, "out/paper_ur10_j5_rt/telemetry.tdlog");
}

TEST(RunFile, MinimalFileTakesTheDefaults) {
  const config::RunConfig c =
      config::parseRunConfig("scenario: ../scenarios/paper_ur10_j5.yaml\nduration_s: 1\n", "run.yaml", kRunsDir);
  EXPECT_EQ(c.controller, fw::ControllerKind::kTdVdc);
  EXPECT_EQ(c.firmware.executive.period_s, c.firmware.period_s);
  EXPECT_EQ(c.firmware.executive.overrun_fault_cycles, 10);
  EXPECT_EQ(c.firmware.executive.watchdog_periods, 10);
  EXPECT_TRUE(c.firmware.rt.enforce);  // production default
  EXPECT_TRUE(c.telemetry.tdlog_path.empty());
  EXPECT_TRUE(c.flight_recorder_dir.empty());
}

TEST(RunFile, RefusesBadInputNamingFileLineKeyValueAndRange) {
  const std::string head = "scenario: ../scenarios/paper_ur10_j5.yaml\nduration_s: 1\n";
  EXPECT_THAT(runErrorOf(head + "telemetery: {}\n"), AllOf(HasSubstr("run.yaml:3:"), HasSubstr("telemetery")));
  EXPECT_THAT(runErrorOf(head + "rt: {mode: fast}\n"),
              AllOf(HasSubstr("run.yaml:3:"), HasSubstr("rt.mode"), HasSubstr("'fast'"), HasSubstr("enforce, permissive")));
  EXPECT_THAT(runErrorOf(head + "rt: {fifo_priority: 100}\n"),
              AllOf(HasSubstr("rt.fifo_priority"), HasSubstr("'100'"), HasSubstr("[0, 99]")));
  EXPECT_THAT(runErrorOf(head + "rt: {cpu: 0.5}\n"), AllOf(HasSubstr("rt.cpu"), HasSubstr("not an integer")));
  EXPECT_THAT(runErrorOf(head + "executive: {period_s: 1.0e-3}\n"),
              AllOf(HasSubstr("executive.period_s"), HasSubstr("'1.0e-3'"), HasSubstr("1e-04")));
  EXPECT_THAT(runErrorOf(head + "executive: {watchdog_periods: 1}\n"),
              AllOf(HasSubstr("executive.watchdog_periods"), HasSubstr("[2, 1e+06]")));
  EXPECT_THAT(runErrorOf(head + "executive: {overrun_fault_cycles: 0}\n"), HasSubstr("executive.overrun_fault_cycles"));
  EXPECT_THAT(runErrorOf(head + "controller: lqr\n"), AllOf(HasSubstr("controller"), HasSubstr("'lqr'")));
  EXPECT_THAT(runErrorOf(head + "telemetry: {progress_s: -1}\n"), HasSubstr("telemetry.progress_s"));
  EXPECT_THAT(runErrorOf(head + "telemetry: {csv: a.log, tdlog: a.log}\n"), HasSubstr("the same file"));
  EXPECT_THAT(runErrorOf(head + "rt: {lock_memory: yes}\n"), HasSubstr("rt.lock_memory"));
  EXPECT_THAT(runErrorOf("scenario: ../scenarios/paper_ur10_j5.yaml\nduration_s: 0\n"),
              AllOf(HasSubstr("run.yaml:2:"), HasSubstr("duration_s"), HasSubstr("'0'")));
  EXPECT_THAT(runErrorOf("duration_s: 1\n"), HasSubstr("scenario"));
  EXPECT_THAT(runErrorOf("scenario: nowhere.yaml\nduration_s: 1\n"),
              AllOf(HasSubstr("run.yaml:1:"), HasSubstr("nowhere.yaml")));
}

// ---- the bus section -------------------------------------------------------------------------

// A socketcan bus section: `interfaces` and `drives` as given (YAML flow), shared scaling.
std::string busRun(const std::string& interfaces, const std::string& drives, const std::string& extra = "",
                   const std::string& scenario = "paper_ur10_j5") {
  return "scenario: ../scenarios/" + scenario + ".yaml\nduration_s: 1\nbus:\n  backend: socketcan\n" + extra +
         "  interfaces: " + interfaces + "\n  scaling: {rated_torque_mNm: 50000}\n  drives: " + drives + "\n";
}
std::string sixOn(const std::string& itf) {
  std::string d = "[";
  for (int j = 1; j <= 6; ++j) d += (j > 1 ? ", " : "") + std::string("{joint: ") + std::to_string(j) + ", interface: " + itf + ", node_id: " + std::to_string(j) + "}";
  return d + "]";
}

TEST(RunFileBus, VcanExampleLoadsWithItsValues) {
  const config::RunConfig c = config::loadRunConfig(std::string(kRunsDir) + "/paper_ur10_j5_vcan.yaml");
  EXPECT_EQ(c.bus.backend, config::BusBackend::kSocketCan);
  EXPECT_EQ(c.bus.codec, config::BusCodec::kCia402);
  EXPECT_TRUE(c.bus.lockstep);
  EXPECT_EQ(c.bus.reply_timeout_s, 0.2);
  ASSERT_EQ(c.bus.interfaces.size(), 1u);
  EXPECT_EQ(c.bus.interfaces[0].name, "vcan0");
  EXPECT_EQ(c.bus.interfaces[0].bitrate, 0u);
  for (int j = 0; j < 6; ++j) {
    const config::BusDriveConfig& d = c.bus.drives[static_cast<std::size_t>(j)];
    EXPECT_EQ(d.node_id, j + 1);
    EXPECT_EQ(d.interface, 0);
    EXPECT_EQ(d.scaling.counts_per_rev, 1u << 24);
    EXPECT_EQ(d.scaling.rated_torque_mNm, j < 3 ? 50000u : 10000u);  // the drive's key over the section's
    EXPECT_EQ(d.scaling.max_torque_permille, j < 3 ? 7000 : 6000);
  }
  EXPECT_TRUE(c.bus.warnings.empty());  // vcan: n/a
  const hal::SocketCanConfig sc = app::socketCanConfig(c.bus, 1e-4);
  EXPECT_EQ(sc.interfaces[0].name, "vcan0");
  EXPECT_EQ(sc.drives[4].node, 5);
  EXPECT_EQ(sc.reply_timeout_s, 0.2);
}

TEST(RunFileBus, DefaultIsTheSimulatedDrivesWithoutCodec) {
  const config::RunConfig c = config::parseRunConfig("scenario: ../scenarios/paper_ur10_j5.yaml\nduration_s: 1\n", "run.yaml", kRunsDir);
  EXPECT_EQ(c.bus.backend, config::BusBackend::kSim);
  EXPECT_EQ(c.bus.codec, config::BusCodec::kNone);
  EXPECT_FALSE(c.bus.has_drives);
}

TEST(RunFileBus, RefusesBadBusesAtTheirKey) {
  const std::string v = "[{name: can0, bitrate: 0}]";  // vcan: no bit timing, never over budget
  EXPECT_EQ(runErrorOf(busRun(v, sixOn("can0"))), "(accepted)");
  // duplicate node-ID on one interface
  std::string d = sixOn("can0");
  d.replace(d.find("node_id: 2"), 10, "node_id: 1");
  EXPECT_THAT(runErrorOf(busRun(v, d)), AllOf(HasSubstr("run.yaml:"), HasSubstr("bus.drives[1].node_id"), HasSubstr("already joint 1")));
  // a joint twice / a joint not mapped
  std::string twice = sixOn("can0");
  twice.replace(twice.find("joint: 6"), 8, "joint: 5");
  EXPECT_THAT(runErrorOf(busRun(v, twice)), AllOf(HasSubstr("bus.drives[5].joint"), HasSubstr("each joint 1..6 exactly once")));
  EXPECT_THAT(runErrorOf(busRun(v, "[{joint: 1, interface: can0, node_id: 1}]")), AllOf(HasSubstr("bus.drives"), HasSubstr("joint 2 is not mapped")));
  EXPECT_THAT(runErrorOf(busRun(v, "[{joint: 7, interface: can0, node_id: 1}]")), AllOf(HasSubstr("bus.drives[0].joint"), HasSubstr("'7'")));
  // an undeclared interface
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can1"))), AllOf(HasSubstr("bus.drives[0].interface"), HasSubstr("'can1'"), HasSubstr("one of can0")));
  // a bit rate no controller has
  EXPECT_THAT(runErrorOf(busRun("[{name: can0, bitrate: 300000}]", sixOn("can0"))),
              AllOf(HasSubstr("bus.interfaces[0].bitrate"), HasSubstr("'300000'"), HasSubstr("1000000")));
  // over budget: six drives on one classic 1 Mbit/s interface at 10 kHz (~210 %)
  EXPECT_THAT(runErrorOf(busRun("[{name: can0, bitrate: 1000000}]", sixOn("can0"))),
              AllOf(HasSubstr("bus.interfaces[0]"), HasSubstr("> 100 %")));
  // the FD layout on a classic interface
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can0"), "  layout: fd_aggregate\n")), AllOf(HasSubstr("bus.layout"), HasSubstr("can0 has fd: false")));
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can0"), "  bus_time: true\n")), AllOf(HasSubstr("bus.bus_time"), HasSubstr("bitrate 0")));
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can0"), "  codec: none\n")), AllOf(HasSubstr("bus.codec"), HasSubstr("always CiA 402")));
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can0"), "  warn_load: 1.5\n")), HasSubstr("bus.warn_load"));
  EXPECT_THAT(runErrorOf("scenario: ../scenarios/paper_ur10_j5.yaml\nduration_s: 1\nbus: {backend: socketcan}\n"),
              AllOf(HasSubstr("bus.backend"), HasSubstr("without bus.interfaces")));
  EXPECT_THAT(runErrorOf("scenario: ../scenarios/paper_ur10_j5.yaml\nduration_s: 1\nbus: {codec: cia402}\n"),
              AllOf(HasSubstr("bus.codec"), HasSubstr("without bus.drives")));
  EXPECT_THAT(runErrorOf(busRun(v, "[{joint: 1, interface: can0, node_id: 1, scaling: {counts_per_rev: 0}}]")),
              HasSubstr("bus.drives[0].scaling.counts_per_rev"));
}

TEST(RunFileBus, LoadAboveTheWarnThresholdIsAWarningAndTheBudgetCanBeComputedWithoutRefusal) {
  // Six drives on one classic 1 Mbit/s interface at 10 kHz: over 100 %, refused by `run`, a table and
  // exit 1 from `tdvdc budget`. At 1 kHz, two drives on each of three interfaces: ~72.5 % > 70 %.
  const std::string over = busRun("[{name: can0, bitrate: 1000000}]", sixOn("can0"));
  config::RunLoadOptions lo;
  lo.refuse_over_budget = false;
  const config::RunConfig c = config::parseRunConfig(over, "run.yaml", kRunsDir, lo);
  EXPECT_EQ(hal::budget::runBudget(config::budgetInputs(c), c.bus.warn_load, stdout), 1);
  const std::string three = "[{name: can0, bitrate: 1000000}, {name: can1, bitrate: 1000000}, {name: can2, bitrate: 1000000}]";
  const std::string pairs = "[{joint: 1, interface: can0, node_id: 1}, {joint: 2, interface: can0, node_id: 2}, "
                            "{joint: 3, interface: can1, node_id: 1}, {joint: 4, interface: can1, node_id: 2}, "
                            "{joint: 5, interface: can2, node_id: 1}, {joint: 6, interface: can2, node_id: 2}]";
  const config::RunConfig w = config::parseRunConfig(busRun(three, pairs, "", "paper_ur10_j5_1khz"), "run.yaml", kRunsDir);
  ASSERT_EQ(w.bus.warnings.size(), 3u);
  EXPECT_THAT(w.bus.warnings[0], AllOf(HasSubstr("warning"), HasSubstr("can0"), HasSubstr("bus.warn_load 70 %")));
  const config::RunConfig quiet = config::parseRunConfig(busRun(three, pairs, "  warn_load: 0.8\n", "paper_ur10_j5_1khz"), "run.yaml", kRunsDir);
  EXPECT_TRUE(quiet.bus.warnings.empty());
}

TEST(FirmwareLoopBus, CodecCia402IsTheLoopbackBusAroundTheSimulatedDrivesStartingWhereTheFirmwareStarts) {
  const config::RunConfig c = config::loadRunConfig(std::string(kRunsDir) + "/paper_ur10_j5_vcan.yaml");
  app::LoopOptions lo;
  lo.bus = c.bus;
  lo.bus.backend = config::BusBackend::kSim;
  app::FirmwareLoop loop(c.scenario(), lo);
  EXPECT_NE(dynamic_cast<sim::Cia402LoopbackBus*>(&loop.bus()), nullptr);
  ASSERT_NE(loop.simulated(), nullptr);
  EXPECT_EQ(loop.bus().commandLatencyCycles(), 1);  // transport_delay_cycles 1 behind CiA 402
  EXPECT_EQ(loop.simulated()->initialPosition(), app::simulatedStartPosition(c.scenario(), c.controller));
  EXPECT_EQ(loop.simulated()->initialPosition(), loop.firmware().task().startJoints() + c.initial_offset_rad);
  lo.bus.codec = config::BusCodec::kNone;
  app::FirmwareLoop raw(c.scenario(), lo);
  EXPECT_NE(dynamic_cast<sim::SimulatedDrives*>(&raw.bus()), nullptr);
  EXPECT_EQ(raw.bus().commandLatencyCycles(), c.scenario().simOptions().transport_delay_cycles);
}

TEST(FirmwareLoopBus, SocketCanBackendNamesTheMissingInterfaceAtStart) {
  // This kernel may have no CAN at all ("this kernel has no CAN") or no such interface: either
  // way a set-up error naming the interface, at start, not at load.
  config::RunConfig c = config::parseRunConfig(busRun("[{name: vcan9}]", sixOn("vcan9")), "run.yaml", kRunsDir);
  app::LoopOptions lo;
  lo.bus = c.bus;
  try {
    app::FirmwareLoop loop(c.scenario(), lo);
    FAIL() << "started";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("vcan9"));
  }
}

// ---- simulated time --------------------------------------------------------------------------

TEST(RtRunSimulated, SameScenarioTwiceGivesBitwiseIdenticalLogs) {
  // 2.5 s: fully actuated, joint 5's actuator dies at 2 s, underactuated.
  constexpr std::uint64_t kCycles = 25000;
  TempDir a, b;
  const app::RtRunSummary ra = app::runSimulated(paperRun(a), kCycles);
  const app::RtRunSummary rb = app::runSimulated(paperRun(b), kCycles);
  ASSERT_EQ(ra.telemetry_written, kCycles);
  ASSERT_EQ(rb.telemetry_written, kCycles);
  EXPECT_EQ(ra.telemetry_dropped, 0u);
  EXPECT_EQ(ra.final_mode, "underactuated");
  ASSERT_GE(ra.faults.size(), 1u);
  EXPECT_EQ(ra.faults[0].event.code, fw::FaultCode::kDriveReportedFault);
  EXPECT_EQ(ra.faults[0].event.joint, 4);
  const std::string csv_a = readAll(a.file("telemetry.csv")), csv_b = readAll(b.file("telemetry.csv"));
  const std::string log_a = readAll(a.file("telemetry.tdlog")), log_b = readAll(b.file("telemetry.tdlog"));
  ASSERT_GT(csv_a.size(), 1000u);
  EXPECT_TRUE(csv_a == csv_b) << "CSV logs differ";
  EXPECT_EQ(log_a.size(), app::tdlogHeader(kCycles).size() + kCycles * app::tdlogRecordBytes());
  EXPECT_TRUE(log_a == log_b) << "tdlog logs differ";
  // The flight recordings of the joint-5 fault, too.
  EXPECT_EQ(readAll(a.file("flight/flight_1.csv")), readAll(b.file("flight/flight_1.csv")));
}

TEST(RtRunSimulated, NoAllocationOverEveryModeWithTelemetryOn) {
  // Fully actuated -> joint 5 dead at 2 s (underactuated) -> joint 6 dead at 5 s (two passive
  // joints: safe stop) -> latched, 110 000 cycles, telemetry and flight recorder on. The logger
  // and writer threads allocate; the counter is per thread, so only this (the cycle's) thread
  // counts.
  TempDir dir;
  config::RunConfig c = paperRun(dir);
  c.duration_s = 11.0;
  sim::FaultSpec j6;
  j6.joint = 6;
  j6.kind = sim::FaultKind::kActuatorDeadReported;
  j6.at_s = 5.0;
  c.faults.push_back(j6);
  hal::SimClock clock;
  app::RtRunOptions o;
  o.lossless = true;
  app::HostRtRun run(c, clock, o);
  run.startThreads();
  run.runCycles(1);
  long allocations = 0;
  {
    test::CountAllocations count;
    [[maybe_unused]] const test::EigenNoMalloc guard;
    run.runCycles(110000);
    allocations = count.allocations() + count.frees();
  }
  const app::RtRunSummary r = run.finish();
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(r.cycles, 110001u);
  EXPECT_GT(r.mode_cycles[static_cast<int>(fw::Mode::kFullyActuated)], 19000u);
  EXPECT_GT(r.mode_cycles[static_cast<int>(fw::Mode::kUnderactuated)], 29000u);
  EXPECT_GT(r.mode_cycles[static_cast<int>(fw::Mode::kSafeStop)], 0u);
  EXPECT_GT(r.mode_cycles[static_cast<int>(fw::Mode::kLatched)], 50000u);
  EXPECT_EQ(r.final_mode, "latched");
  EXPECT_NE(r.safe_stop_cycle, app::kNever);
  EXPECT_EQ(r.telemetry_pushed, 110001u);
  EXPECT_EQ(r.telemetry_dropped, 0u);
  EXPECT_EQ(r.telemetry_written, 110001u);
  EXPECT_EQ(r.flight_files.size(), 2u);  // one per fault
}

TEST(RtRunSimulated, KConsecutiveOverrunsSafeStopAtTheExactCycle) {
  // Sleeps 3000..3004 wake 150 us late: each of those cycles ends after its next deadline (the
  // work takes no simulated time), so cycle 3004 is the K-th (K = 5) consecutive overrun and
  // cycle 3005 raises consecutive_overruns and starts the safe stop.
  TempDir dir;
  config::RunConfig c = paperRun(dir);
  c.faults.clear();
  c.firmware.executive.overrun_fault_cycles = 5;
  hal::SimClock clock;
  for (std::uint64_t s = 3000; s < 3005; ++s) clock.setLateWakeup(s, 150000);
  app::RtRunOptions o;
  o.lossless = true;
  app::HostRtRun run(c, clock, o);
  run.startThreads();
  run.runCycles(4000);
  const app::RtRunSummary r = run.finish();
  EXPECT_EQ(r.overruns, 5u);
  EXPECT_EQ(r.max_consecutive_overruns, 5u);
  EXPECT_EQ(r.consecutive_overrun_faults, 1u);
  EXPECT_EQ(r.missed_periods, 5u);
  EXPECT_EQ(r.safe_stop_cycle, 3005u);
  EXPECT_EQ(r.safe_stop_cause, "consecutive_overruns");
  EXPECT_EQ(r.final_mode, "latched");
  ASSERT_EQ(r.faults.size(), 1u);
  EXPECT_EQ(r.faults[0].event.code, fw::FaultCode::kConsecutiveOverruns);
  EXPECT_EQ(r.faults[0].event.cycle, 3005u);

  // The log says the same, cycle by cycle, with the measured periods the TDE used.
  app::TdlogReader log(dir.file("telemetry.tdlog"));
  ASSERT_EQ(log.records(), 4000u);
  fw::TelemetryRecord rec;
  std::uint64_t first_stop = app::kNever;
  while (log.next(rec)) {
    const std::uint64_t k = rec.cycle.cycle;
    if (first_stop == app::kNever && rec.cycle.mode == static_cast<std::uint8_t>(fw::Mode::kSafeStop)) first_stop = k;
    if (k >= 3000 && k < 3005) {
      EXPECT_EQ(rec.overrun, 1) << "cycle " << k;
      EXPECT_EQ(rec.wakeup_latency_ns, 150000) << "cycle " << k;
    } else {
      EXPECT_EQ(rec.overrun, 0) << "cycle " << k;
    }
    if (k == 3000) {
      EXPECT_EQ(rec.period_measured_s, 250e-6);  // 100 us + 150 late
    }
    if (k == 3001) {
      EXPECT_EQ(rec.period_measured_s, 200e-6);  // skipped one grid point, late again
    }
    if (k == 3005) {
      EXPECT_EQ(rec.period_measured_s, 50e-6);  // on time again, 150 us after the late wake-up
      EXPECT_EQ(rec.cycle.fault_code, static_cast<std::uint16_t>(fw::FaultCode::kConsecutiveOverruns));
    }
  }
  EXPECT_EQ(first_stop, 3005u);
}

TEST(RtRunSimulated, WatchdogTripMakesTheNextWriteCommandDrivesOff) {
  TempDir dir;
  config::RunConfig c = paperRun(dir);
  c.faults.clear();
  hal::SimClock clock;
  app::HostRtRun run(c, clock, app::RtRunOptions{true, false, false, 0});
  run.startThreads();
  run.runCycles(100);
  for (const auto& t : (*run.firmwareLoop().simulated()).truth()) EXPECT_FALSE(t.braked);
  run.rtCycle().trip();  // as the watchdog's thread would, between two cycles here
  run.runCycles(1);
  EXPECT_TRUE(run.rtCycle().drivesOff());
  EXPECT_EQ(run.rtCycle().drivesOffSinceCycle(), 100u);
  run.runCycles(100);  // past the brake's engage delay
  for (const auto& t : (*run.firmwareLoop().simulated()).truth()) {
    EXPECT_TRUE(t.braked);
    EXPECT_EQ(t.delivered_torque_Nm, 0.0);
  }
  (void)run.finish();
}

TEST(RunFileBus, TheMastersFaultThresholdsLoadAndReachSocketCanConfig) {
  const std::string v = "[{name: can0, bitrate: 0}]";
  const config::RunConfig d = config::parseRunConfig(busRun(v, sixOn("can0")), "run.yaml", kRunsDir);
  const hal::SocketCanConfig ds = app::socketCanConfig(d.bus, 1e-4);
  EXPECT_EQ(ds.heartbeat_timeout_s, 0.3) << "3 x the drives' 100 ms";
  EXPECT_EQ(ds.tx_drop_fault_cycles, 3);
  EXPECT_EQ(ds.node_conflict_syncs, 3);
  EXPECT_EQ(ds.node_conflict_window_syncs, 100);
  const std::string keys = "  heartbeat: {drive_period_s: 0.05, consumer_timeout_s: 0.4}\n  tx_drop_fault_cycles: 7\n"
                           "  node_conflict_syncs: 5\n  node_conflict_window_syncs: 50\n";
  const config::RunConfig c = config::parseRunConfig(busRun(v, sixOn("can0"), keys), "run.yaml", kRunsDir);
  const hal::SocketCanConfig s = app::socketCanConfig(c.bus, 1e-4);
  EXPECT_EQ(s.heartbeat_timeout_s, 0.4);
  EXPECT_EQ(s.tx_drop_fault_cycles, 7);
  EXPECT_EQ(s.node_conflict_syncs, 5);
  EXPECT_EQ(s.node_conflict_window_syncs, 50);
  EXPECT_NO_THROW(hal::SocketCanBus{s});
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can0"), "  tx_drop_fault_cycles: 0\n")), HasSubstr("bus.tx_drop_fault_cycles"));
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can0"), "  node_conflict_syncs: 17\n")),
              AllOf(HasSubstr("bus.node_conflict_syncs"), HasSubstr("'17'"), HasSubstr("16")));
  EXPECT_THAT(runErrorOf(busRun(v, sixOn("can0"), "  node_conflict_syncs: 4\n  node_conflict_window_syncs: 3\n")),
              AllOf(HasSubstr("bus.node_conflict_window_syncs"), HasSubstr("node_conflict_syncs = 4")));
  hal::SocketCanConfig bad = s;
  bad.node_conflict_window_syncs = 2;
  EXPECT_THROW(hal::SocketCanBus{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace tdvdc
