// The assembled firmware loop of `tdvdc run`, set up once and stepped cycle by cycle: RtRun (the
// composition root's FirmwareLoop on the in-process simulated drives, RtCycle, the executive) on
// a simulated clock, telemetry into its ring (no logger: the ring drops when full, as on the
// wall clock with a slow logger), the flight recorder without files. The paper's path
// (paper_ur10_j5_detect), TD-VDC in its real-time setting, every detector with d's probe, the
// mode machine, the feasibility lookup; joint 5 dead at cycle 5000 (underactuated), joint 6 at
// 15 000 (safe stop, then latched). The tests that prove the real-time path allocates nothing
// and makes no system call share it.
#pragma once

#include <memory>
#include <string>

#include "config/run_file.hpp"
#include "config/scenario_file.hpp"
#include "host_run.hpp"
#include "tdvdc/hal/sim_clock.hpp"
#include "test_support.hpp"

namespace tdvdc::test {

struct LoopFixture {
  hal::SimClock clock;
  app::HostRtRun run{runConfig(), clock, app::RtRunOptions{}};
  LoopFixture() { run.startBus(); }

  // One cycle of the executive: wake-up, read, estimate, control, monitor, write, publish.
  void step() noexcept { run.executive().runOnce(); }
  [[nodiscard]] fw::Mode mode() const noexcept { return run.rtCycle().control().mode(); }
  [[nodiscard]] const fw::FlightRecorder& recorder() noexcept { return *run.firmwareLoop().firmware().flightRecorder(); }

  // The run of this fixture on `scenario_file` (under docs/scenarios/).
  static config::RunConfig runConfig(const std::string& scenario_file = "paper_ur10_j5_detect.yaml") {
    config::RunConfig c = config::runOfScenario(config::loadScenario(kDataDir + "/scenarios/" + scenario_file));
    c.source_path = "loop_fixture";
    c.firmware.monitor.actuator_effectiveness = true;  // d with its probe
    c.faults.clear();
    for (int joint : {5, 6}) {
      sim::FaultSpec f;
      f.joint = joint;
      f.kind = sim::FaultKind::kActuatorDeadReported;
      f.at_cycle = joint == 5 ? 5000 : 15000;
      c.faults.push_back(f);
    }
    return c;
  }
};

}  // namespace tdvdc::test
