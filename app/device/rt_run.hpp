// The device loop at wall-clock rate through the executive, with its non-real-time threads: what
// `tdvdcd` runs on a box and `tdvdc run` runs on the host (docs/executive.md). Everything the run
// needs is built and allocated by the RtRun constructor; the real-time part is runCycles().
//
//   RT thread (this one)                    non-RT threads
//   fw::Executive -> RtCycle (rt_cycle.hpp) TelemetryLogger: ring -> CSV / tdlog, progress
//     the DeviceLoop (device_loop.hpp):     FlightRecorderWriter: flight_<n>.csv on a fault
//     the firmware's ControlCycle, the bus hal::WatchdogThread: heartbeat -> RtCycle::trip()
//     (simulated drives: plant in write)    (wall clock only)
//
// The loop's drives come from a factory: the SocketCAN master on a box (makeDeviceBus), simulated
// drives or a run file's CAN drives on the host (app/src/host_run.hpp).
// The same RtRun runs in simulated time on a hal::SimClock (tests, the release-vs-debug
// comparison): there nothing is real-time, so runCycles() waits BETWEEN cycles while the ring is
// nearly full or a frozen flight recorder is waiting for its writer; every record is logged and the
// logs are bitwise reproducible. The cycle itself never waits.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <functional>

#include "config/device_file.hpp"
#include "device_loop.hpp"
#include "rt_cycle.hpp"
#include "tdvdc/firmware/executive.hpp"


namespace tdvdc::app {

class TelemetryLogger;
class FlightRecorderWriter;

struct RtRunOptions {
  // Wait between cycles so that no telemetry record is dropped and every flight recording is
  // written before the next fault (simulated time only: on the wall clock it would stall the loop).
  bool lossless = false;
  // false: the logger drains the ring without writing files (benchmarks); the run file's paths
  // are ignored.
  bool telemetry_files = true;
  bool flight_recorder_files = true;
  // Keep the raw wake-up latency of the first n cycles (benchmarks); 0: none.
  std::size_t keep_wakeup_samples = 0;
};

struct RtRunSummary {
  std::string run_name;  // the run or device file's stem
  std::string scenario;  // the configuration's name (a device's, or a run file's scenario)
  std::string controller;
  bool wall_clock = false;
  double period_s = 0.0;
  double wall_s = 0.0;  // runCycles() only
  std::string rt_setup;  // hal::describe() of the set-up report (wall clock)
  bool rt_setup_ok = true;
  std::string cpu_dma_latency = "not requested";  // "held at 0 us", or why not
  // executive
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;
  std::uint64_t max_consecutive_overruns = 0;
  std::uint64_t missed_periods = 0;
  std::uint64_t consecutive_overrun_faults = 0;
  fw::TimingStats wakeup_latency;
  fw::TimingStats cycle;  // wake-up to the work's return, plant included
  std::array<fw::TimingStats, fw::kNumStages> stage;
  fw::TimingStats plant_step, write_excl_plant, cycle_excl_plant;
  std::vector<std::int64_t> wakeup_samples_ns;  // RtRunOptions::keep_wakeup_samples
  // telemetry
  std::uint64_t telemetry_pushed = 0;
  std::uint64_t telemetry_dropped = 0;
  std::uint64_t telemetry_written = 0;
  std::uint64_t telemetry_bytes = 0;
  std::string telemetry_error;
  // modes and faults
  std::string final_mode;
  std::array<std::uint64_t, 4> mode_cycles{};  // by fw::Mode
  std::vector<RtFault> faults;                 // the first RtCycle::kMaxFaultsKept
  std::uint64_t faults_raised = 0;
  std::uint64_t safe_stop_cycle = kNever;
  std::string safe_stop_cause = "none";
  // a stop asked of the program (SIGTERM / SIGINT on the wall clock)
  bool stop_requested = false;
  std::uint64_t stop_raised_cycle = kNever;
  bool stopped_at_rest = false;  // latched at rest within stopDeadline_s of the request
  // watchdog (wall clock only)
  bool watchdog_tripped = false;
  std::string watchdog_scheduling;  // its priority and CPUs, and whether they were granted
  std::uint64_t drives_off_cycle = kNever;
  // flight recorder
  std::vector<std::string> flight_files;
  std::string flight_error;
};

// Builds the started device loop of a run: the drives, the firmware on them (options as RtRun
// sets them: the configuration's controller, the monitor, real-time, the flight recorder; the
// factory sets the horizon), timing a simulated plant on `clock`.
using LoopFactory = std::function<std::unique_ptr<DeviceLoop>(const DeviceLoopOptions& options, fw::MonotonicClock& clock)>;

// How long a stop asked of the program may take to latch at rest: the stop ramp, the brakes'
// hand-over and as long again for the tracking lag.
[[nodiscard]] double stopDeadline_s(const fw::FirmwareConfig& firmware);

class RtRun {
 public:
  // Builds and allocates everything on `clock` (not started). Throws on a bad configuration.
  RtRun(const config::DeviceConfig& config, const LoopFactory& make_loop, fw::MonotonicClock& clock, RtRunOptions options = {});
  virtual ~RtRun();
  RtRun(const RtRun&) = delete;
  RtRun& operator=(const RtRun&) = delete;

  // Starts the logger and the flight-recorder writer threads (opens the files; may throw).
  void startThreads();
  // Brings the drives up (DeviceLoop::start: boot-up, NMT start, the first feedback); may throw.
  // The constructor builds the loop without starting it, so that everything a run sets up
  // (threads, memory lock, priorities) comes before: from here on the drives expect SYNC and the
  // master's heartbeat every period. runCycles() starts it if nobody has.
  void startBus();
  // The real-time part, on the calling thread: n cycles, fewer if the executive is stopped or a
  // stop asked of the program (RtCycle::requestStop) has latched the arm at rest; past
  // stopDeadline_s after the request the drives are switched off (RtCycle::trip) and it returns.
  void runCycles(std::uint64_t n);
  // Stops the threads (everything pushed is written) and gathers the figures. Once.
  RtRunSummary finish();

  [[nodiscard]] fw::Executive& executive() noexcept { return *executive_; }
  [[nodiscard]] RtCycle& rtCycle() noexcept { return *rt_cycle_; }
  [[nodiscard]] const RtCycle& rtCycle() const noexcept { return *rt_cycle_; }
  [[nodiscard]] DeviceLoop& deviceLoop() noexcept { return *loop_; }
  [[nodiscard]] const config::DeviceConfig& config() const noexcept { return config_; }

 private:
  config::DeviceConfig config_;
  RtRunOptions options_;
  std::unique_ptr<DeviceLoop> loop_;
  std::unique_ptr<fw::TelemetryRing> ring_;
  std::unique_ptr<RtCycle> rt_cycle_;
  std::unique_ptr<fw::Executive> executive_;
  std::unique_ptr<TelemetryLogger> logger_;
  std::unique_ptr<FlightRecorderWriter> flight_writer_;
  std::vector<std::int64_t> wakeup_samples_ns_;
  double wall_s_ = 0.0;
  bool finished_ = false;
};

struct RealtimeOptions {
  RtRunOptions run;                   // lossless must stay false on the wall clock
  std::uint64_t cycles = 0;           // 0: until SIGTERM / SIGINT (then the arm is stopped)
  bool hold_cpu_dma_latency = false;  // /dev/cpu_dma_latency at 0 during the loop, as cyclictest does
  bool print_setup = true;            // the set-up report on stdout before the loop
  bool watchdog = true;               // false: no watchdog thread (benchmarks, to tell its cost apart)
};

// Wall clock (hal::PosixClock): the real-time set-up of the configuration (on this thread, which
// is back at SCHED_OTHER on return), the watchdog thread, then the cycles until SIGTERM / SIGINT
// (a controlled stop, latched at rest) or options.cycles. Throws on an enforce-mode set-up failure
// or a file that cannot be opened.
RtRunSummary runRealtime(const config::DeviceConfig& config, const LoopFactory& make_loop, const RealtimeOptions& options = {});
// Simulated time (hal::SimClock, no real-time set-up, no watchdog thread), lossless; SIGTERM /
// SIGINT stop the arm as on the wall clock.
RtRunSummary runSimulated(const config::DeviceConfig& config, const LoopFactory& make_loop, std::uint64_t cycles);

// The exit report: counts, latency and timing percentiles, telemetry, modes, faults. Its last
// line is "run complete: <cycles> cycles, ...".
std::string formatSummary(const RtRunSummary& summary);

}  // namespace tdvdc::app
