// The device program's configuration and loop (app/config/device_file.hpp, app/device/): every
// shipped device file loads and is the firmware of the scenario its run file simulates; a run file
// that names a device takes the device's firmware and sections; the stop asked of the program
// (SIGTERM / SIGINT) brings the arm to rest, latched, through the cycle, allocation-free; the
// cycle's own faults are raised once.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <Eigen/Core>

#include "alloc_counter.hpp"
#include "config/config_error.hpp"
#include "config/device_file.hpp"
#include "config/run_file.hpp"
#include "config_print.hpp"
#include "host_run.hpp"
#include "test_support.hpp"
#include "tdvdc/hal/sim_clock.hpp"

namespace tdvdc {
namespace {

using ::testing::HasSubstr;

const std::string kDevicesDir = std::string(TDVDC_DATA_DIR) + "/devices";
const std::string kRunsDir = std::string(TDVDC_DATA_DIR) + "/runs";

std::string readFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// The firmware sections as check-config prints them (fault_handling aside: a device always runs
// the monitor, whatever its scenario's experiment says).
std::string printedFirmware(fw::FirmwareConfig f, const fw::TaskPath& path) {
  f.fault_handling = fw::FaultHandling::kMonitor;
  char* buf = nullptr;
  std::size_t size = 0;
  std::FILE* out = open_memstream(&buf, &size);
  {
    app::Printer p(out);
    app::printFirmware(p, f, path);
  }
  std::fclose(out);
  std::string s(buf, size);
  std::free(buf);
  return s;
}

TEST(DeviceFiles, EveryShippedDeviceFileLoads) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(kDevicesDir)) {
    if (e.path().extension() != ".yaml") continue;
    SCOPED_TRACE(e.path().string());
    const config::DeviceConfig d = config::loadDeviceConfig(e.path().string());
    EXPECT_EQ(d.bus.backend, config::BusBackend::kSocketCan) << "a box's drives are on a bus";
    EXPECT_EQ(d.firmware.executive.period_s, d.firmware.period_s);
    EXPECT_EQ(d.firmware.fault_handling, fw::FaultHandling::kMonitor);
    EXPECT_GT(config::pathEndTime_s(d.path), 0.0);
    ++n;
  }
  EXPECT_GE(n, 4);
}

TEST(DeviceFiles, TheirFirmwareIsTheirScenarios) {
  // A run file pairs a device with the scenario whose plant it simulates; the device's firmware and
  // path must be that scenario's, so that `tdvdc run` of the run file is the scenario's case.
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(kRunsDir)) {
    if (e.path().extension() != ".yaml") continue;
    const config::RunConfig r = config::loadRunConfig(e.path().string());
    if (r.device_path.empty()) continue;
    SCOPED_TRACE(e.path().string());
    const config::Scenario s = config::loadScenario(r.scenario_path);
    EXPECT_EQ(printedFirmware(r.firmware, r.path), printedFirmware(s.firmware, s.experiment.path));
    ++n;
  }
  EXPECT_GE(n, 4);
}

TEST(DeviceFiles, ARunFileWithADeviceTakesTheDevicesFirmwareAndSections) {
  const config::RunConfig r = config::loadRunConfig(kRunsDir + "/paper_ur10_j5_vcan.yaml");
  const config::DeviceConfig d = config::loadDeviceConfig(kDevicesDir + "/paper_ur10_j5_vcan.yaml");
  EXPECT_EQ(r.device_path, std::filesystem::path(kDevicesDir + "/paper_ur10_j5_vcan.yaml").lexically_normal().string());
  EXPECT_EQ(r.name, d.name);
  EXPECT_EQ(r.bus.backend, d.bus.backend);
  EXPECT_EQ(r.bus.reply_timeout_s, d.bus.reply_timeout_s);
  EXPECT_EQ(r.telemetry.csv_path, d.telemetry.csv_path);
  EXPECT_EQ(r.firmware.period_s, d.firmware.period_s);
  EXPECT_EQ(r.scenario_name, "paper_ur10_j5");
  EXPECT_EQ(r.duration_s, 8.0);
  ASSERT_EQ(r.faults.size(), 1u);  // the scenario's: joint 5 at 2 s
  EXPECT_EQ(r.faults[0].joint, 5);
  // The composed scenario runs the device's firmware on the scenario's plant.
  const config::Scenario s = r.scenario();
  EXPECT_EQ(s.plant.model_path, config::loadScenario(r.scenario_path).plant.model_path);
  EXPECT_EQ(s.firmware.nominal_model_path, d.firmware.nominal_model_path);
  EXPECT_EQ(s.experiment.path.waypoints.size(), d.path.waypoints.size());
}

TEST(DeviceFiles, HostOnlyKeysAreRefusedAtTheKey) {
  const std::string base = readFile(kDevicesDir + "/paper_ur10_j5_vcan.yaml");
  for (const char* extra : {"duration_s: 8.0\n", "plant: {preset: ideal}\n", "faults: []\n", "initial_offset_rad: [0, 0, 0, 0, 0, 0]\n",
                            "disturbance: none\n", "scenario: ../scenarios/paper_ur10_j5.yaml\n"}) {
    SCOPED_TRACE(extra);
    try {
      (void)config::parseDeviceConfig(base + extra, "dev.yaml", kDevicesDir);
      ADD_FAILURE() << "accepted";
    } catch (const config::ConfigError& e) {
      const std::string key = std::string(extra).substr(0, std::string(extra).find(':'));
      EXPECT_THAT(e.what(), HasSubstr("dev.yaml"));
      EXPECT_THAT(e.what(), HasSubstr("unknown key '" + key + "'"));
    }
  }
}

TEST(DeviceFiles, APathEndsAtItsLastWaypointTimesItsRepeats) {
  config::DeviceConfig d = config::loadDeviceConfig(kDevicesDir + "/paper_ur10_j5_vcan.yaml");
  EXPECT_DOUBLE_EQ(config::pathEndTime_s(d.path), 6.0);
  d.path.repeats = 3;
  EXPECT_DOUBLE_EQ(config::pathEndTime_s(d.path), 18.0);
}

// The stop asked of the program: one kStopRequested event, a controlled stop from that cycle,
// latched at rest within stopDeadline_s, and runCycles returns there; allocation-free.
TEST(StopRequested, TheArmComesToRestLatchedAndTheRunEndsThere) {
  config::RunConfig c = config::loadRunConfig(kRunsDir + "/paper_ur10_j5_rt.yaml");
  c.faults.clear();
  c.telemetry = {};
  c.flight_recorder_dir.clear();
  hal::SimClock clock;
  app::RtRunOptions o;
  o.lossless = true;
  o.telemetry_files = false;
  o.flight_recorder_files = false;
  app::HostRtRun run(c, clock, o);
  run.startThreads();
  run.runCycles(12000);  // mid-path (the arm moves at 1.2 s)
  ASSERT_EQ(run.rtCycle().control().mode(), fw::Mode::kFullyActuated);
  run.rtCycle().requestStop();
  long allocations = 0;
  {
    test::CountAllocations count;
    [[maybe_unused]] const test::EigenNoMalloc guard;
    run.runCycles(1000000);
    allocations = count.allocations() + count.frees();
  }
  const app::RtRunSummary r = run.finish();
  EXPECT_EQ(allocations, 0);
  EXPECT_TRUE(r.stop_requested);
  EXPECT_TRUE(r.stopped_at_rest);
  EXPECT_EQ(r.final_mode, "latched");
  EXPECT_EQ(r.stop_raised_cycle, 12000u);
  EXPECT_EQ(r.safe_stop_cycle, 12000u) << "the stop starts in the cycle the request is raised";
  EXPECT_EQ(r.safe_stop_cause, "stop_requested");
  const double deadline_cycles = app::stopDeadline_s(c.firmware) / c.firmware.period_s;
  EXPECT_LT(static_cast<double>(r.cycles - 12000u), deadline_cycles) << "ended at the latch, not at the bound";
  EXPECT_EQ(r.faults_raised, 1u);
  ASSERT_EQ(r.faults.size(), 1u);
  EXPECT_EQ(r.faults[0].event.code, fw::FaultCode::kStopRequested);
  // Latched: every drive disabled and braked in the last cycle's commands.
  const fw::CycleCommands& cmd = run.firmwareLoop().loop().commands();
  EXPECT_EQ(cmd.enable, fw::kNoJoints);
  EXPECT_EQ(cmd.brake, fw::JointMask{0x3F}) << "every joint braked";
}

}  // namespace
}  // namespace tdvdc
