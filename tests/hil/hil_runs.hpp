// The HIL tests' runs of a run file in simulated time through the executive (app::RtRun on a
// hal::SimClock, as `tdvdc run --simulated-cycles`): in process as the run file's bus section
// says, or over the bus against sim::CanDriveServer in a thread (as `tdvdc drives`), with what a
// fault test compares: the confirmed faults with their cycle and the mode sequence.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "config/run_file.hpp"
#include "drives_cmd.hpp"
#include "firmware_loop.hpp"
#include "host_run.hpp"
#include "tdvdc/firmware/fault_codes.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/hal/sim_clock.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"

namespace tdvdc_hil {

using namespace tdvdc;

struct Confirmed {
  fw::FaultCode code = fw::FaultCode::kNone;
  int joint = 0;    // 1-based
  long cycle = -1;  // the executive cycle (0-based) in which it was confirmed
};

struct Outcome {
  bool ran = false;
  std::string error;
  fw::FaultCode code = fw::FaultCode::kNone;
  int joint = 0;                   // 1-based; 0 none
  long detect_cycle = -1;          // the executive cycle that confirmed it (0-based); -1 none
  std::vector<std::string> modes;  // the mode sequence, "mode@cycle"
  std::vector<std::pair<std::string, long>> mode_steps;  // the same as (mode, cycle)
  std::string final_mode;
  long cycles = 0;
  double wall_s = 0.0;
  std::string also;                // the other codes confirmed in the run
  std::vector<Confirmed> faults;   // every confirmed fault kept by the run (RtCycle's first 16)
  // Set by the caller's probe (inspect) at the end of the run, e.g. counters.
  std::vector<double> values;
};

inline std::string modesText(const Outcome& o) {
  std::string s;
  for (const std::string& m : o.modes) s += (s.empty() ? "" : " > ") + m;
  return s;
}

// "fully_actuated > safe_stop (+1)": each change's cycle relative to `origin` (the fault's).
inline std::string modesFrom(const Outcome& o, long origin) {
  std::string s;
  for (std::size_t i = 0; i < o.mode_steps.size(); ++i) {
    s += (s.empty() ? "" : " > ") + o.mode_steps[i].first;
    if (i > 0) {
      const long d = o.mode_steps[i].second - origin;
      s += " (" + std::string(d >= 0 ? "+" : "") + std::to_string(d) + ")";
    }
  }
  return s;
}

// Runs `c` (its bus section decides the backend) for up to `limit` cycles; stops `after` cycles
// past the first confirmed fault when `after` >= 0.
// `inspect` (optional) sees the run's FirmwareLoop after the last cycle.
inline Outcome runCase(const config::RunConfig& c, long limit, long after,
                       const std::function<void(app::FirmwareLoop&, Outcome&)>& inspect = {}) {
  Outcome o;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    hal::SimClock clock;
    app::RtRunOptions ro;
    ro.lossless = false;  // no telemetry threads: nothing to wait for
    ro.telemetry_files = false;
    ro.flight_recorder_files = false;
    app::HostRtRun run(c, clock, ro);
    fw::Mode mode = run.rtCycle().control().mode();
    o.modes.push_back(std::string(fw::modeName(mode)) + "@0");
    o.mode_steps.emplace_back(fw::modeName(mode), 0);
    long stop_at = limit;
    for (long i = 0; i < stop_at; ++i) {
      run.runCycles(1);
      ++o.cycles;
      const fw::Mode m = run.rtCycle().control().mode();
      if (m != mode) {
        mode = m;
        o.modes.push_back(std::string(fw::modeName(m)) + "@" + std::to_string(i));
        o.mode_steps.emplace_back(fw::modeName(m), i);
      }
      while (static_cast<int>(o.faults.size()) < run.rtCycle().faultsKept()) {
        const fw::FaultEvent& e = run.rtCycle().faults()[o.faults.size()].event;
        o.faults.push_back(Confirmed{e.code, e.joint + 1, i});
      }
      if (o.detect_cycle < 0 && run.rtCycle().faultsKept() > 0) {
        const fw::FaultEvent& e = run.rtCycle().faults()[0].event;
        o.code = e.code;
        o.joint = e.joint + 1;
        o.detect_cycle = i;
        if (after >= 0) stop_at = std::min(limit, i + 1 + after);
      }
    }
    o.final_mode = fw::modeName(mode);
    for (int f = 1; f < run.rtCycle().faultsKept(); ++f) {
      const fw::FaultEvent& e = run.rtCycle().faults()[static_cast<std::size_t>(f)].event;
      const std::string one = std::string(fw::faultName(e.code)) + "/j" + std::to_string(e.joint + 1);
      if (o.also.find(one) == std::string::npos) o.also += (o.also.empty() ? "" : " ") + one;
    }
    if (inspect) inspect(run.firmwareLoop(), o);
    o.ran = true;
  } catch (const std::exception& e) {
    o.error = e.what();
  }
  o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return o;
}

// The same over the bus: the drive server in a thread on the run file's interfaces.
// `inspect_server` (optional) sees the server after it stopped.
inline Outcome runOverBus(const config::RunConfig& c, long limit, long after,
                          const std::function<void(const sim::CanDriveServer&, Outcome&)>& inspect_server = {}) {
  Outcome o;
  std::unique_ptr<sim::SimulatedDrives> drives;
  std::unique_ptr<sim::CanDriveServer> server;
  try {
    drives = app::makeSimulatedDrives(c.scenario(), c.controller, true);
    server = std::make_unique<sim::CanDriveServer>(*drives, app::driveServerConfig(c));
  } catch (const std::exception& e) {
    o.error = std::string("drive server: ") + e.what();
    return o;
  }
  std::atomic<bool> stop{false};
  bool served = true;
  std::thread th([&] { served = server->serve(stop); });
  o = runCase(c, limit, after);  // its SocketCanBus sends the NMT stop when it is destroyed
  stop.store(true);
  th.join();
  if (!served && o.error.empty()) o.error = "drive server: socket error";
  if (inspect_server) inspect_server(*server, o);
  return o;
}

}  // namespace tdvdc_hil
