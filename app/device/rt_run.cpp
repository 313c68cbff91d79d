#include "rt_run.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <stdexcept>
#include <thread>

#include "cpu_dma_latency.hpp"
#include "flight_recorder_writer.hpp"
#include "telemetry_log.hpp"
#include "tdvdc/firmware/flight_recorder.hpp"
#include "tdvdc/hal/posix_clock.hpp"
#include "tdvdc/hal/rt_setup.hpp"
#include "tdvdc/hal/sim_clock.hpp"
#include "tdvdc/hal/watchdog_thread.hpp"

namespace tdvdc::app {

namespace {

std::atomic<RtCycle*> g_interruptible{nullptr};
extern "C" void tdvdcRunStopSignal(int) {
  // A lock-free atomic load and store: async-signal-safe.
  if (RtCycle* c = g_interruptible.load()) c->requestStop();
}

// SIGTERM and SIGINT ask `cycle` for a controlled stop while this lives (the previous handlers
// come back after).
class StopOnSignals {
 public:
  explicit StopOnSignals(RtCycle& cycle) {
    g_interruptible.store(&cycle);
    previous_int_ = std::signal(SIGINT, tdvdcRunStopSignal);
    previous_term_ = std::signal(SIGTERM, tdvdcRunStopSignal);
  }
  ~StopOnSignals() {
    std::signal(SIGINT, previous_int_ == SIG_ERR ? SIG_DFL : previous_int_);
    std::signal(SIGTERM, previous_term_ == SIG_ERR ? SIG_DFL : previous_term_);
    g_interruptible.store(nullptr);
  }
  StopOnSignals(const StopOnSignals&) = delete;
  StopOnSignals& operator=(const StopOnSignals&) = delete;

 private:
  void (*previous_int_)(int) = SIG_DFL;
  void (*previous_term_)(int) = SIG_DFL;
};

}  // namespace

double stopDeadline_s(const fw::FirmwareConfig& f) { return 2.0 * (f.modes.max_stop_time_s + f.modes.brake_hold_s); }

RtRun::RtRun(const config::DeviceConfig& config, const LoopFactory& make_loop, fw::MonotonicClock& clock, RtRunOptions options)
    : config_(config), options_(options) {
  // The executive always detects: fault monitor + mode machine (the scenario's fault_handling
  // known_instant is a simulated-time device of `tdvdc scenario`).
  DeviceLoopOptions lo;
  lo.controller = config_.controller;
  lo.fault_handling = fw::FaultHandling::kMonitor;
  lo.real_time = true;
  lo.flight_recorder = true;
  lo.defer_start = true;
  ring_ = std::make_unique<fw::TelemetryRing>();
  loop_ = make_loop(lo, clock);
  if (!loop_) throw std::logic_error("RtRun: the loop factory built no loop");
  rt_cycle_ = std::make_unique<RtCycle>(loop_->loop(), clock, ring_.get());
  executive_ = std::make_unique<fw::Executive>(config_.firmware.executive, clock, *rt_cycle_);
  rt_cycle_->start();
  if (options_.keep_wakeup_samples > 0) {
    wakeup_samples_ns_.assign(options_.keep_wakeup_samples, 0);
    rt_cycle_->keepWakeupLatencies(wakeup_samples_ns_.data(), wakeup_samples_ns_.size());
  }
}

RtRun::~RtRun() {
  // Threads first: they reference the ring and the recorder.
  if (logger_) logger_->stop();
  if (flight_writer_) flight_writer_->stop();
}

void RtRun::startThreads() {
  TelemetryLoggerOptions lo;
  if (options_.telemetry_files) {
    lo.csv_path = config_.telemetry.csv_path;
    lo.tdlog_path = config_.telemetry.tdlog_path;
    for (const std::string& f : {lo.csv_path, lo.tdlog_path}) {
      const std::filesystem::path dir = std::filesystem::path(f).parent_path();
      if (!f.empty() && !dir.empty()) std::filesystem::create_directories(dir);
    }
  }
  lo.progress_every_s = config_.telemetry.progress_s;
  logger_ = std::make_unique<TelemetryLogger>(*ring_, lo);
  logger_->start();
  if (options_.flight_recorder_files && !config_.flight_recorder_dir.empty()) {
    flight_writer_ = std::make_unique<FlightRecorderWriter>(*loop_->firmware().flightRecorder(), config_.flight_recorder_dir);
  }
}

void RtRun::startBus() {
  if (!loop_->started()) loop_->start();
}

void RtRun::runCycles(std::uint64_t n) {
  startBus();
  fw::Executive& exec = *executive_;
  const fw::TelemetryRing& ring = *ring_;
  const fw::FlightRecorder& recorder = *loop_->firmware().flightRecorder();
  const bool drained = logger_ != nullptr;
  const auto t0 = std::chrono::steady_clock::now();
  RtCycle& rc = *rt_cycle_;
  const auto stop_cycles = static_cast<std::uint64_t>(std::ceil(stopDeadline_s(config_.firmware) / config_.firmware.period_s));
  for (std::uint64_t i = 0; i < n && !exec.stopRequested(); ++i) {
    exec.runOnce();
    if (rc.stopRequested()) {
      if (rc.stopDone()) break;
      // A stop that does not latch in time: every drive off, then out (the drives' own brakes).
      if (rc.stopRaisedCycle() != kNever && exec.stats().cycles > rc.stopRaisedCycle() + stop_cycles) {
        rc.trip();
        exec.runOnce();
        break;
      }
    }
    if (!options_.lossless) continue;
    while ((drained && ring.size_approx() + 1 >= fw::TelemetryRing::capacity()) ||
           (flight_writer_ != nullptr && recorder.frozen())) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }
  wall_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

RtRunSummary RtRun::finish() {
  if (finished_) throw std::logic_error("RtRun::finish(): called twice");
  finished_ = true;
  if (logger_) logger_->stop();
  // The loop has stopped on this thread: a fault near the end is still written, with the
  // aftermath it had.
  loop_->firmware().flightRecorder()->completePendingFreeze();
  if (flight_writer_) flight_writer_->stop();

  RtRunSummary r;
  r.run_name = std::filesystem::path(config_.source_path).stem().string();
  r.scenario = config_.name;
  r.controller = fw::controllerName(config_.controller);
  r.period_s = config_.firmware.period_s;
  r.wall_s = wall_s_;
  const fw::ExecutiveStats& es = executive_->stats();
  r.cycles = es.cycles;
  r.overruns = es.overruns;
  r.max_consecutive_overruns = es.max_consecutive_overruns;
  r.missed_periods = es.missed_periods;
  r.consecutive_overrun_faults = es.consecutive_overrun_faults;
  r.wakeup_latency = es.wakeup_latency;
  r.cycle = es.cycle;
  r.stage = es.stage;
  r.plant_step = rt_cycle_->plantStep();
  r.write_excl_plant = rt_cycle_->writeExclPlant();
  r.cycle_excl_plant = rt_cycle_->cycleExclPlant();
  r.wakeup_samples_ns.assign(wakeup_samples_ns_.begin(),
                             wakeup_samples_ns_.begin() + static_cast<std::ptrdiff_t>(std::min<std::uint64_t>(
                                                              wakeup_samples_ns_.size(), es.cycles)));
  const fw::TelemetryRing& ring = *ring_;
  r.telemetry_pushed = ring.pushed();
  r.telemetry_dropped = ring.dropped();
  if (logger_) {
    r.telemetry_written = logger_->recordsWritten();
    r.telemetry_bytes = logger_->bytesWritten();
    r.telemetry_error = logger_->lastError();
  }
  const fw::ControlCycle& cc = rt_cycle_->control();
  r.final_mode = fw::modeName(cc.mode());
  r.mode_cycles = rt_cycle_->modeCycles();
  r.faults.assign(rt_cycle_->faults().begin(), rt_cycle_->faults().begin() + rt_cycle_->faultsKept());
  r.faults_raised = rt_cycle_->faultsRaised();
  r.safe_stop_cycle = rt_cycle_->safeStopCycle();
  if (r.safe_stop_cycle != kNever) r.safe_stop_cause = fw::faultName(rt_cycle_->safeStopCause());
  r.drives_off_cycle = rt_cycle_->drivesOffSinceCycle();
  r.stop_requested = rt_cycle_->stopRequested();
  r.stop_raised_cycle = rt_cycle_->stopRaisedCycle();
  r.stopped_at_rest = rt_cycle_->stopDone();
  r.watchdog_tripped = rt_cycle_->drivesOff();
  if (flight_writer_) {
    for (const auto& f : flight_writer_->files()) r.flight_files.push_back(f.string());
    r.flight_error = flight_writer_->lastError();
  }
  return r;
}

RtRunSummary runRealtime(const config::DeviceConfig& config, const LoopFactory& make_loop, const RealtimeOptions& options) {
  if (options.run.lossless) throw std::invalid_argument("runRealtime: lossless would stall the wall-clock loop");
  hal::PosixClock clock;
  RtRun run(config, make_loop, clock, options.run);
  // Threads first, at normal priority: a thread inherits its creator's SCHED_FIFO.
  run.startThreads();
  hal::WatchdogThreadOptions wo;
  // Above the loop, so a runaway SCHED_FIFO loop cannot starve its own watchdog.
  if (config.firmware.rt.fifo_priority > 0) wo.fifo_priority = std::min(99, config.firmware.rt.fifo_priority + 1);
  // Off the loop's CPU when the loop is pinned (and another CPU is allowed): on the same CPU the
  // watchdog, being above the loop, would preempt it every period.
  const int loop_cpu = config.firmware.rt.cpu;
  if (loop_cpu >= 0) {
    cpu_set_t allowed;
    CPU_ZERO(&allowed);
    if (sched_getaffinity(0, sizeof allowed, &allowed) == 0) {
      for (int i = 0; i < 64; ++i) {
        if (i != loop_cpu && CPU_ISSET(i, &allowed)) wo.cpu_mask |= std::uint64_t{1} << i;
      }
    }
  }
  hal::WatchdogThread watchdog(config.firmware.executive, run.executive().heartbeat(), run.rtCycle(), wo);

  hal::RtSetupOptions ro;
  ro.enforce = config.firmware.rt.enforce;
  ro.lock_memory = config.firmware.rt.lock_memory;
  ro.fifo_priority = config.firmware.rt.fifo_priority;
  ro.cpu = config.firmware.rt.cpu;
  const hal::RtSetupReport report = hal::applyRtSetup(ro);  // enforce: throws, ~RtRun stops the threads
  if (options.print_setup) {
    std::printf("real-time set-up (%s):\n%s", config.firmware.rt.enforce ? "enforce" : "permissive", hal::describe(report).c_str());
    std::fflush(stdout);
  }
  std::optional<CpuDmaLatencyHold> dma;
  if (options.hold_cpu_dma_latency) dma.emplace(0);

  run.startBus();  // after every set-up step: from NMT start on, SYNC and heartbeat never pause
  if (options.watchdog) watchdog.start();
  {
    const StopOnSignals signals(run.rtCycle());
    run.runCycles(options.cycles > 0 ? options.cycles : std::numeric_limits<std::uint64_t>::max());
  }
  watchdog.stop();
  const std::string dma_text = !dma ? "not requested" : dma->held() ? "held at 0 us" : dma->error();
  dma.reset();
  // Back to normal scheduling for the wind-down (draining, writing, printing).
  sched_param sp{};
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);

  RtRunSummary r = run.finish();
  r.wall_clock = true;
  r.rt_setup = hal::describe(report);
  r.rt_setup_ok = report.allOk();
  r.cpu_dma_latency = dma_text;
  if (watchdog.tripped()) r.watchdog_tripped = true;
  if (options.watchdog) {
    // snprintf, not string concatenation: GCC 12's -Wrestrict misfires on the latter here.
    char text[512];
    int n = wo.fifo_priority > 0 ? std::snprintf(text, sizeof text, "SCHED_FIFO %d", wo.fifo_priority)
                                 : std::snprintf(text, sizeof text, "inherited policy");
    const auto room = [&] { return n >= 0 && static_cast<std::size_t>(n) < sizeof text; };
    if (wo.cpu_mask != 0) {
      if (room()) n += std::snprintf(text + n, sizeof text - static_cast<std::size_t>(n), ", CPUs");
      for (int i = 0; i < 64; ++i) {
        if (((wo.cpu_mask >> i) & 1u) != 0 && room()) n += std::snprintf(text + n, sizeof text - static_cast<std::size_t>(n), " %d", i);
      }
      if (room()) n += std::snprintf(text + n, sizeof text - static_cast<std::size_t>(n), " (not the loop's %d)", loop_cpu);
    } else if (loop_cpu >= 0 && room()) {
      n += std::snprintf(text + n, sizeof text - static_cast<std::size_t>(n), ", on the loop's CPU %d (no other CPU allowed)", loop_cpu);
    }
    if (room()) {
      std::snprintf(text + n, sizeof text - static_cast<std::size_t>(n), "%s",
                    watchdog.schedulingApplied() ? ": applied" : ": REFUSED (running with what it inherited)");
    }
    r.watchdog_scheduling = text;
  }
  return r;
}

RtRunSummary runSimulated(const config::DeviceConfig& config, const LoopFactory& make_loop, std::uint64_t cycles) {
  hal::SimClock clock;
  RtRunOptions o;
  o.lossless = true;
  RtRun run(config, make_loop, clock, o);
  run.startThreads();
  {
    const StopOnSignals signals(run.rtCycle());
    run.runCycles(cycles);
  }
  return run.finish();
}

namespace {

std::string us(std::int64_t ns) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", static_cast<double>(ns) * 1e-3);
  return b;
}

std::string row(const char* name, const fw::TimingStats& s) {
  char b[200];
  std::snprintf(b, sizeof b, "  %-22s %9s %9s %9s %9s\n", name, us(s.percentile_ns(50)).c_str(),
                us(s.percentile_ns(99)).c_str(), us(s.percentile_ns(99.9)).c_str(), us(s.max_ns()).c_str());
  return b;
}

}  // namespace

std::string formatSummary(const RtRunSummary& r) {
  std::string out;
  char b[512];
  const double T = r.period_s;
  std::snprintf(b, sizeof b, "%s: scenario %s, controller %s, %s, period %.0f us\n", r.run_name.c_str(),
                r.scenario.c_str(), r.controller.c_str(), r.wall_clock ? "wall clock" : "simulated time (SimClock)",
                T * 1e6);
  out += b;
  std::snprintf(b, sizeof b,
                "cycles %llu (%.4f s of control), %.3f s wall; overruns %llu (max consecutive %llu, "
                "consecutive-overrun faults %llu), missed periods %llu\n",
                static_cast<unsigned long long>(r.cycles), static_cast<double>(r.cycles) * T, r.wall_s,
                static_cast<unsigned long long>(r.overruns), static_cast<unsigned long long>(r.max_consecutive_overruns),
                static_cast<unsigned long long>(r.consecutive_overrun_faults),
                static_cast<unsigned long long>(r.missed_periods));
  out += b;
  std::snprintf(b, sizeof b, "wake-up latency [us]: p50 %s, p99 %s, max %s\n", us(r.wakeup_latency.percentile_ns(50)).c_str(),
                us(r.wakeup_latency.percentile_ns(99)).c_str(), us(r.wakeup_latency.max_ns()).c_str());
  out += b;
  std::snprintf(b, sizeof b, "timing [us]              %9s %9s %9s %9s\n", "p50", "p99", "p99.9", "max");
  out += b;
  for (std::size_t s = 0; s < fw::kNumStages; ++s) {
    const auto stage = static_cast<fw::Stage>(s);
    out += row(stage == fw::Stage::kWrite ? "write (incl. plant)" : fw::stageName(stage), r.stage[s]);
  }
  out += row("  plant step", r.plant_step);
  out += row("  write excl. plant", r.write_excl_plant);
  out += row("cycle (incl. plant)", r.cycle);
  out += row("cycle excl. plant", r.cycle_excl_plant);
  out += "  (percentiles: upper edges of 1.6 %-wide histogram bins; cycle = wake-up to end of telemetry publish)\n";
  std::snprintf(b, sizeof b, "telemetry: pushed %llu, dropped %llu, written %llu (%.1f MB)%s%s\n",
                static_cast<unsigned long long>(r.telemetry_pushed), static_cast<unsigned long long>(r.telemetry_dropped),
                static_cast<unsigned long long>(r.telemetry_written), static_cast<double>(r.telemetry_bytes) * 1e-6,
                r.telemetry_error.empty() ? "" : "; ERROR: ", r.telemetry_error.c_str());
  out += b;
  std::snprintf(b, sizeof b, "modes [cycles]: fully_actuated %llu, underactuated %llu, safe_stop %llu, latched %llu; final mode %s\n",
                static_cast<unsigned long long>(r.mode_cycles[0]), static_cast<unsigned long long>(r.mode_cycles[1]),
                static_cast<unsigned long long>(r.mode_cycles[2]), static_cast<unsigned long long>(r.mode_cycles[3]),
                r.final_mode.c_str());
  out += b;
  std::snprintf(b, sizeof b, "faults: %llu confirmed%s\n", static_cast<unsigned long long>(r.faults_raised),
                r.faults_raised == 0 ? "" : ":");
  out += b;
  for (const RtFault& f : r.faults) {
    const std::string joint = f.event.joint >= 0 ? ", joint " + std::to_string(f.event.joint + 1) : "";
    std::snprintf(b, sizeof b, "  %s (0x%03x)%s, cycle %llu, t = %.4f s\n", fw::faultName(f.event.code),
                  static_cast<unsigned>(f.event.code), joint.c_str(), static_cast<unsigned long long>(f.event.cycle), f.t_s);
    out += b;
  }
  if (r.safe_stop_cycle != kNever) {
    std::snprintf(b, sizeof b, "safe stop: from cycle %llu, cause %s\n", static_cast<unsigned long long>(r.safe_stop_cycle),
                  r.safe_stop_cause.c_str());
  } else {
    std::snprintf(b, sizeof b, "safe stop: none\n");
  }
  out += b;
  if (r.stop_requested) {
    if (r.stop_raised_cycle == kNever) {
      std::snprintf(b, sizeof b, "stop requested: after the last cycle\n");
    } else {
      std::snprintf(b, sizeof b, "stop requested: raised in cycle %llu; %s\n", static_cast<unsigned long long>(r.stop_raised_cycle),
                    r.stopped_at_rest ? "the arm latched at rest" : "NOT at rest in time: every drive switched off");
    }
    out += b;
  }
  if (r.wall_clock) {
    if (r.watchdog_tripped && r.drives_off_cycle != kNever) {
      std::snprintf(b, sizeof b, "watchdog: TRIPPED; zero torque + disable + brake from cycle %llu\n",
                    static_cast<unsigned long long>(r.drives_off_cycle));
    } else {
      std::snprintf(b, sizeof b, "watchdog: %s\n", r.watchdog_tripped ? "TRIPPED (after the last cycle)" : "not tripped");
    }
    out += b;
    if (!r.watchdog_scheduling.empty()) out += "watchdog thread: " + r.watchdog_scheduling + "\n";
  }
  if (!r.flight_files.empty() || !r.flight_error.empty()) {
    out += "flight recorder:";
    for (const auto& f : r.flight_files) out += " " + f;
    if (!r.flight_error.empty()) out += " ERROR: " + r.flight_error;
    out += "\n";
  }
  std::snprintf(b, sizeof b, "run complete: %llu cycles, final mode %s, %llu fault(s), %llu overrun(s), %llu dropped\n",
                static_cast<unsigned long long>(r.cycles), r.final_mode.c_str(),
                static_cast<unsigned long long>(r.faults_raised), static_cast<unsigned long long>(r.overruns),
                static_cast<unsigned long long>(r.telemetry_dropped));
  out += b;
  return out;
}

}  // namespace tdvdc::app
