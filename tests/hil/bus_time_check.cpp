// HIL (ctest hil_bus_time, under run_on_vcan.sh --vcan 3): bus-time mode (run file `bus_time:
// true`, docs/socketcan.md "Bus time"). vcan has no bit timing; in bus-time mode the drive side
// imposes each interface's worst-case wire time in simulated time, so a configuration the bus
// budget calls infeasible fails on vcan as it would on a wire: its answers miss their cycle, the
// drives go stale, the fault monitor's freshness detector (c) stops the arm. A feasible one loses
// nothing. Each configuration runs over vcan (hal::SocketCanBus against sim::CanDriveServer in a
// thread, lockstep) and in process (codec cia402 with the same bus time): the first confirmed
// fault, its cycle, the mode sequence and the late-frame count must agree, and each must behave
// as its budget says. Prints one line per configuration; exits 1 on a failure.
//
// usage: bus_time_check RUNS_DIR   (the directory the scenario paths are relative to: docs/runs)
#include <cstdio>
#include <string>
#include <vector>

#include "config/run_file.hpp"
#include "hil_runs.hpp"
#include "tdvdc/hal/bus_budget.hpp"

namespace {

using namespace tdvdc;

struct Setup {
  std::string name;
  std::string scenario;                  // file stem in docs/scenarios
  std::vector<std::vector<int>> groups;  // joints (1-based) per interface vcan0, vcan1, ...
  bool expect_stale = false;
  long cycles = 0;                       // run length; a stale run stops 5 cycles after the fault
};

std::string runYaml(const Setup& s) {
  std::string y = "scenario: ../scenarios/" + s.scenario + ".yaml\nduration_s: 8\ncontroller: td_vdc\n"
                  "bus:\n  backend: socketcan\n  codec: cia402\n  lockstep: true\n  bus_time: true\n"
                  "  reply_timeout_s: 0.2\n  boot_timeout_s: 5.0\n"
                  "  heartbeat: {master_period_s: 0.1, drive_period_s: 0.1, consumer_timeout_s: 0.3}\n  interfaces:\n";
  for (std::size_t i = 0; i < s.groups.size(); ++i) y += "    - {name: vcan" + std::to_string(i) + ", bitrate: 1000000}\n";
  y += "  scaling: {counts_per_rev: 16777216, rated_torque_mNm: 50000, max_torque_permille: 7000, torque_measured: true}\n"
       "  drives:\n";
  for (std::size_t i = 0; i < s.groups.size(); ++i) {
    int node = 1;
    for (int j : s.groups[i]) {
      y += "    - {joint: " + std::to_string(j) + ", interface: vcan" + std::to_string(i) + ", node_id: " + std::to_string(node++);
      if (j >= 4) y += ", scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}";
      y += "}\n";
    }
  }
  y += "executive: {overrun_fault_cycles: 10, watchdog_periods: 100}\n"
       "rt: {mode: permissive, fifo_priority: 0, cpu: -1, lock_memory: false}\n";
  return y;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s RUNS_DIR\n", argv[0]);
    return 2;
  }
  const std::string runs_dir = argv[1];
  const std::vector<Setup> setups = {
      {"10 kHz, six drives on one 1 Mbit/s bus", "paper_ur10_j5", {{1, 2, 3, 4, 5, 6}}, true, 200},
      {"1 kHz, six drives on one 1 Mbit/s bus", "paper_ur10_j5_1khz", {{1, 2, 3, 4, 5, 6}}, true, 200},
      {"1 kHz, two drives on each of three 1 Mbit/s buses", "paper_ur10_j5_1khz", {{1, 2}, {3, 4}, {5, 6}}, false, 500},
  };
  int failures = 0;
  for (const Setup& s : setups) {
    config::RunConfig c;
    try {
      c = config::parseRunConfig(runYaml(s), "bus_time_check.yaml", runs_dir);
    } catch (const std::exception& e) {
      std::printf("bus_time_check: %s: the run file is refused: %s\n", s.name.c_str(), e.what());
      ++failures;
      continue;
    }
    double worst_load = 0.0;
    for (const auto& in : config::budgetInputs(c)) worst_load = std::max(worst_load, hal::budget::budgetFor(in).load);
    const long after = s.expect_stale ? 5 : -1;
    // In process: the loopback bus's drive side counts the late frames.
    const auto late_in = [](app::FirmwareLoop& fl, tdvdc_hil::Outcome& o) {
      double late = 0;
      if (const auto* b = dynamic_cast<const sim::Cia402LoopbackBus*>(&fl.bus())) {
        for (int j = 0; j < 6; ++j) late += static_cast<double>(b->driveSide().lateFrames(j));
      }
      o.values.push_back(late);
    };
    config::RunConfig ci = c;
    config::overrideBus(ci, config::BusBackend::kSim, config::BusCodec::kCia402);
    const tdvdc_hil::Outcome in = tdvdc_hil::runCase(ci, s.cycles, after, late_in);
    const tdvdc_hil::Outcome bus = tdvdc_hil::runOverBus(c, in.ran ? in.cycles : s.cycles, -1,
                                                        [](const sim::CanDriveServer& srv, tdvdc_hil::Outcome& o) {
                                                          o.values.push_back(static_cast<double>(srv.counters().late_frames));
                                                        });
    std::string why;
    const auto fail = [&](const std::string& w) { why += (why.empty() ? "" : "; ") + w; };
    if (!in.ran) fail("in process: " + in.error);
    if (!bus.ran) fail("over vcan: " + bus.error);
    if (in.ran && bus.ran) {
      if (in.code != bus.code || in.joint != bus.joint || in.detect_cycle != bus.detect_cycle) fail("a different first fault");
      if (in.modes != bus.modes) fail("a different mode sequence");
      if (in.values != bus.values) fail("a different late-frame count");
      const double late = bus.values.empty() ? 0.0 : bus.values[0];
      if (s.expect_stale) {
        if (bus.code != fw::FaultCode::kFeedbackStale) fail("expected feedback_stale (the answers miss their cycles)");
        if (tdvdc_hil::modesText(bus).find("safe_stop") == std::string::npos) fail("expected a safe stop");
        if (!(late > 0)) fail("expected late frames");
      } else {
        if (bus.code != fw::FaultCode::kNone) fail("a feasible bus raised a fault");
        if (late != 0) fail("a feasible bus lost frames");
      }
    }
    std::printf("bus_time_check: %-50s worst load %6.1f %%: %s first fault %s at cycle %ld (in process: %s at %ld), "
                "modes %s, late frames %.0f over vcan / %.0f in process, %ld cycles, %.1f s over vcan  %s%s\n",
                s.name.c_str(), worst_load * 100.0, s.expect_stale ? "expect stale;" : "expect nothing lost;",
                fw::faultName(bus.code), bus.detect_cycle, fw::faultName(in.code), in.detect_cycle,
                tdvdc_hil::modesText(bus).c_str(), bus.values.empty() ? -1.0 : bus.values[0],
                in.values.empty() ? -1.0 : in.values[0], bus.cycles, bus.wall_s, why.empty() ? "ok" : "FAILED: ", why.c_str());
    std::fflush(stdout);
    if (!why.empty()) ++failures;
  }
  std::printf("bus_time_check: %s\n", failures == 0 ? "PASSED" : "FAILED");
  return failures == 0 ? 0 : 1;
}
