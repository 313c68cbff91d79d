// `tdvdc run`: the controller at wall-clock rate through the executive, against the in-process
// simulated drives (docs/run_format.md, docs/executive.md). Everything the run needs is built
// and allocated by the RtRun constructor; the real-time part is runCycles().
//
//   RT thread (this one)                    non-RT threads
//   fw::Executive -> RtCycle (rt_cycle.hpp) TelemetryLogger: ring -> CSV / tdlog, progress
//     the FirmwareLoop (firmware_loop.hpp): FlightRecorderWriter: flight_<n>.csv on a fault
//     the firmware's ControlCycle, the bus hal::WatchdogThread: heartbeat -> RtCycle::trip()
//     (the simulated drives: plant in write) (wall clock only)
//
// The same RtRun runs in simulated time on a hal::SimClock (runSimulated: tests, the
// release-vs-debug comparison): there nothing is real-time, so runCycles() waits BETWEEN cycles
// while the ring is nearly full or a frozen flight recorder is waiting for its writer; every
// record is logged and the logs are bitwise reproducible. The cycle itself never waits.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "config/run_file.hpp"
#include "firmware_loop.hpp"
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
  std::string run_name;  // the run file's stem
  std::string scenario;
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
  // watchdog (wall clock only)
  bool watchdog_tripped = false;
  std::string watchdog_scheduling;  // its priority and CPUs, and whether they were granted
  std::uint64_t drives_off_cycle = kNever;
  // flight recorder
  std::vector<std::string> flight_files;
  std::string flight_error;
};

class RtRun {
 public:
  // Builds and allocates everything on `clock` (not started). Throws on a bad configuration.
  RtRun(const config::RunConfig& config, fw::MonotonicClock& clock, RtRunOptions options = {});
  ~RtRun();
  RtRun(const RtRun&) = delete;
  RtRun& operator=(const RtRun&) = delete;

  // Starts the logger and the flight-recorder writer threads (opens the files; may throw).
  void startThreads();
  // The real-time part, on the calling thread: n cycles (fewer if a stop is requested).
  void runCycles(std::uint64_t n);
  // Stops the threads (everything pushed is written) and gathers the figures. Once.
  RtRunSummary finish();

  [[nodiscard]] fw::Executive& executive() noexcept { return *executive_; }
  [[nodiscard]] RtCycle& rtCycle() noexcept { return *rt_cycle_; }
  [[nodiscard]] const RtCycle& rtCycle() const noexcept { return *rt_cycle_; }
  [[nodiscard]] FirmwareLoop& firmwareLoop() noexcept { return *loop_; }
  [[nodiscard]] const config::RunConfig& config() const noexcept { return config_; }

 private:
  config::RunConfig config_;
  RtRunOptions options_;
  std::unique_ptr<FirmwareLoop> loop_;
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
  std::uint64_t cycles = 0;           // 0: round(duration_s / period_s)
  bool hold_cpu_dma_latency = false;  // /dev/cpu_dma_latency at 0 during the loop, as cyclictest does
  bool print_setup = true;            // the set-up report on stdout before the loop
  bool watchdog = true;               // false: no watchdog thread (benchmarks, to tell its cost apart)
};

// Wall clock (hal::PosixClock): the real-time set-up of the run file (on this thread, which is
// back at SCHED_OTHER on return), the watchdog thread, the cycles or until SIGINT. Throws on an
// enforce-mode set-up failure or a file that cannot be opened.
RtRunSummary runRealtime(const config::RunConfig& config, const RealtimeOptions& options = {});
// Simulated time (hal::SimClock, no real-time set-up, no watchdog thread), lossless.
RtRunSummary runSimulated(const config::RunConfig& config, std::uint64_t cycles);

// The exit report: counts, latency and timing percentiles, telemetry, modes, faults. Its last
// line is "run complete: <cycles> cycles, ...".
std::string formatSummary(const RtRunSummary& summary);

}  // namespace tdvdc::app
