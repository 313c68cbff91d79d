// tdvdc-bench: the project's benchmark program. Prints median / p99 / max figures measured on
// this machine (never asserted by a test: the VM is noisy and not real-time).
//   plant: simulated-drive cycles (plant included) per wall second, as a real-time factor,
//          median of --runs runs of --sim-seconds simulated seconds each.
//   inverse dynamics: our RNEA vs MuJoCo's mj_inverse and Orocos KDL's ChainIdSolver_RNE on the
//          same UR10.
//   control step: one TD-VDC step with the Cartesian task and IK, fully and underactuated.
//   wake-up latency: cyclictest at the loop's period and priority (what the OS gives), and our own
//          loop (`tdvdc run`'s executive, RtCycle and simulated drives) at the same period and
//          priority, /dev/cpu_dma_latency held at 0 like cyclictest does, alternating in short
//          windows so that the machine's drift does not set their ratio; pooled and per window.
//   real-time cycle: read .. telemetry publish, excluding the plant, 10^6 cycles back to back.
//   telemetry: records dropped by `tdvdc run`'s loop at 10 kHz with the logger writing to disk.
//   vcan cycle: the SocketCAN master's round trip per cycle over a real vcan against the simulated
//          drive server, in lockstep (--vcan IFACE; --vcan-only for this group alone, e.g. inside
//          tests/hil/run_on_vcan.sh); without CAN the key is null and a reason says why.
#include <linux/can.h>
#include <net/if.h>
#include <pthread.h>
#include <sys/socket.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <atomic>
#include <thread>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "cli.hpp"
#include "config/config_error.hpp"
#include "monitor_bench.hpp"
#include "config/model_file.hpp"
#include "config/run_file.hpp"
#include "config/scenario_file.hpp"
#include "cyclictest.hpp"
#include "fast_forward_clock.hpp"
#include "json_out.hpp"
#include "kdl_peer.hpp"
#include "firmware_loop.hpp"
#include "host_run.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/state_estimator.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/hal/cia402_codec.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using namespace tdvdc;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const auto idx = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(idx, v.size() - 1)];
}

// Real-time factor of the simulated drives: simulated seconds per wall second.
double plantRealTimeFactor(const fw::RobotModel& plant_model, const sim::SimOptions& options,
                           double sim_seconds) {
  sim::SimOptions o = options;
  o.disturbance = sim::Disturbance::kPaperEq33;
  sim::SimulatedDrives drives(plant_model, o);
  const fw::Chain chain = fw::makeChain(plant_model);
  fw::JointVec q_hold;
  q_hold << 0.0, -1.2, 1.6, 0.3, -0.8, 0.0;
  hal::BusFeedback fb;
  drives.reset(q_hold, fw::JointVec::Zero(), fb);
  fw::JointVec g;
  fw::gravityTorques(chain, q_hold, g);
  const double kp[6] = {4000, 4000, 2000, 400, 400, 50};
  const double kd[6] = {200, 200, 100, 10, 10, 1};
  hal::BusCommands cmd;
  const auto cycles = static_cast<long>(sim_seconds / o.period_s);
  const auto t0 = Clock::now();
  for (long k = 0; k < cycles; ++k) {
    for (std::size_t j = 0; j < 6; ++j) {
      const auto& d = fb.drive[j];
      cmd.drive[j] = {g[static_cast<int>(j)] + kp[j] * (q_hold[static_cast<int>(j)] - d.position_rad) -
                          kd[j] * d.velocity_rad_s,
                      true, false};
    }
    drives.cycle(cmd, fb);
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  return sim_seconds / wall;
}

struct Stats {
  double median = 0, p99 = 0, p999 = 0, max = 0;
};

Stats stats(std::vector<double> v) {
  Stats s;
  s.median = percentile(v, 0.5);
  s.p99 = percentile(v, 0.99);
  s.p999 = percentile(v, 0.999);
  s.max = *std::max_element(v.begin(), v.end());
  return s;
}

app::Json json(const Stats& s) {
  return {{"median", app::jsonNumber(s.median)}, {"p99", app::jsonNumber(s.p99)}, {"p999", app::jsonNumber(s.p999)},
          {"max", app::jsonNumber(s.max)}};
}

// One TD-VDC control step (Cartesian task with IK + controller) timed on its own, inside a
// closed loop on the simulated drives of the paper scenario so that the states are real ones;
// from the fault on, the step is the underactuated one.
struct StepTiming {
  std::vector<double> full_us, under_us;          // task + IK + TD-VDC
  std::vector<double> ctl_full_us, ctl_under_us;  // TD-VDC's step alone
};

StepTiming timeControlSteps(const config::Scenario& s, int cycles) {
  // The real-time path's setting (tdvdc run): the Theorem-1 verification recursion is off. The
  // controller is told of the dead joint 5 at 2 s (no monitor: the step alone).
  app::LoopOptions lo;
  lo.real_time = true;
  lo.fault_handling = fw::FaultHandling::kKnownInstant;
  app::FirmwareLoop fl(s, lo);
  hal::ControlLoop& loop = fl.loop();
  StepTiming out;
  out.full_us.reserve(static_cast<std::size_t>(cycles));
  out.under_us.reserve(static_cast<std::size_t>(cycles));
  const double T = s.firmware.period_s;
  const long fault = static_cast<long>(std::llround(2.0 / T));
  const long total = fault + cycles;
  for (long k = 0; k < total; ++k) {
    if (k == fault) fl.cycle().forcePassive(1u << 4);
    loop.read();
    const auto t0 = Clock::now();
    loop.estimate(static_cast<double>(k) * T, T);  // the task with its IK (and the velocity filter)
    const auto t1 = Clock::now();
    loop.control();
    const auto t2 = Clock::now();
    const double us = std::chrono::duration<double, std::micro>(t2 - t0).count();
    const double ctl_us = std::chrono::duration<double, std::micro>(t2 - t1).count();
    if (k >= fault - cycles && k < fault) {
      out.full_us.push_back(us);
      out.ctl_full_us.push_back(ctl_us);
    }
    if (k >= fault) {
      out.under_us.push_back(us);
      out.ctl_under_us.push_back(ctl_us);
    }
    loop.monitor();
    loop.write();
  }
  return out;
}

// The real-time loop's period and SCHED_FIFO priority: cyclictest runs at these, and so must our
// own loop's wake-up latency measurement when it lands next to it.
constexpr int kLoopPeriod_us = 100;
constexpr int kLoopPriority = 80;

// The full real-time cycle (read, estimate, control, monitor, write, telemetry publish) of `tdvdc
// run`, minus the plant integration inside write, per cycle on the real clock: the RtRun back to
// back on a FastForwardClock (the schedule is perfect, nothing sleeps), SCHED_FIFO 80 when
// permitted, the logger draining the ring without files.
struct CycleBench {
  Stats excl_plant_us, incl_plant_us, plant_us;
  std::uint64_t cycles = 0;
  std::string scheduling;
  double wall_s = 0.0;
};

Stats statsOf(const fw::TimingStats& t) {
  Stats s;
  s.median = static_cast<double>(t.percentile_ns(50)) * 1e-3;
  s.p99 = static_cast<double>(t.percentile_ns(99)) * 1e-3;
  s.p999 = static_cast<double>(t.percentile_ns(99.9)) * 1e-3;
  s.max = static_cast<double>(t.max_ns()) * 1e-3;
  return s;
}

CycleBench timeRtCycles(const config::RunConfig& run, std::uint64_t cycles, int priority) {
  app::FastForwardClock clock;
  app::RtRunOptions o;
  o.telemetry_files = false;
  o.flight_recorder_files = false;
  config::RunConfig c = run;
  c.telemetry.progress_s = 0.0;
  app::HostRtRun r(c, clock, o);
  r.startThreads();  // before the RT thread: they must not inherit SCHED_FIFO
  CycleBench out;
  std::thread rt([&] {
    sched_param sp{};
    sp.sched_priority = priority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    out.scheduling = rc == 0 ? "SCHED_FIFO " + std::to_string(priority)
                             : std::string("SCHED_OTHER (SCHED_FIFO refused: ") + std::strerror(rc) + ")";
    // A SCHED_FIFO thread that never sleeps is throttled for 50 ms per second (sched_rt_runtime_us
    // 950000), which would show as 50 ms "cycles": 2000 cycles (~16 ms), then 2 ms off the CPU,
    // hidden from the loop by the clock's pause.
    constexpr std::uint64_t kChunk = 2000;
    for (std::uint64_t done = 0; done < cycles; done += kChunk) {
      r.runCycles(std::min(kChunk, cycles - done));
      clock.pause();
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      clock.resume();
    }
  });
  rt.join();
  const app::RtRunSummary s = r.finish();
  out.excl_plant_us = statsOf(s.cycle_excl_plant);
  out.incl_plant_us = statsOf(s.cycle);
  out.plant_us = statsOf(s.plant_step);
  out.cycles = s.cycles;
  out.wall_s = s.wall_s;
  return out;
}

// Our loop's wake-up latency: `tdvdc run` on the wall clock (its real-time set-up at `priority`,
// memory locked, its watchdog thread), /dev/cpu_dma_latency held at 0, files off. Samples are
// truncated to whole microseconds, as cyclictest's are, before the shared percentile definition.
struct OursLatency {
  std::optional<bench::LatencyStats> stats;
  std::string note;  // scheduling / PM QoS caveats
};

// One window of our loop: the raw samples (for pooling) and the caveats.
struct OursWindow {
  std::vector<double> us;
  std::string note;
};

OursWindow measureOurWakeups(const config::RunConfig& run, double seconds, int period_us, int priority, bool watchdog) {
  config::RunConfig c = run;
  c.firmware.rt.enforce = false;
  c.firmware.rt.fifo_priority = priority;
  c.firmware.rt.lock_memory = true;
  c.telemetry.progress_s = 0.0;
  app::RealtimeOptions ro;
  ro.cycles = static_cast<std::uint64_t>(std::llround(seconds * 1e6 / period_us));
  ro.run.telemetry_files = false;
  ro.run.flight_recorder_files = false;
  ro.run.keep_wakeup_samples = ro.cycles;
  ro.hold_cpu_dma_latency = true;
  ro.print_setup = false;
  ro.watchdog = watchdog;
  const app::RtRunSummary s = app::runRealtime(c, ro);
  OursWindow out;
  if (s.rt_setup.find("FAILED  SCHED_FIFO") != std::string::npos) out.note += "SCHED_FIFO refused; ";
  if (s.cpu_dma_latency != "held at 0 us") out.note += "cpu_dma_latency: " + s.cpu_dma_latency + "; ";
  if (s.watchdog_tripped) out.note += "the watchdog tripped (a stall longer than its timeout); ";
  out.us.reserve(s.wakeup_samples_ns.size());
  for (const std::int64_t ns : s.wakeup_samples_ns) out.us.push_back(std::floor(static_cast<double>(ns) * 1e-3));
  return out;
}

// Telemetry drops: `tdvdc run`'s loop on the wall clock for `seconds` at the run's period, the
// logger writing CSV and tdlog into `dir`.
app::RtRunSummary measureRunTelemetry(const config::RunConfig& run, double seconds, const std::string& dir) {
  config::RunConfig c = run;
  c.duration_s = seconds;
  c.firmware.rt.enforce = false;
  c.telemetry.csv_path = (std::filesystem::path(dir) / "telemetry.csv").string();
  c.telemetry.tdlog_path = (std::filesystem::path(dir) / "telemetry.tdlog").string();
  c.telemetry.progress_s = 0.0;
  c.flight_recorder_dir.clear();
  app::RealtimeOptions ro;
  ro.print_setup = false;
  return app::runRealtime(c, ro);
}

app::Json json(const std::optional<bench::LatencyStats>& s) {
  if (!s) return nullptr;  // skipped or failed: no number rather than a made-up one
  return {{"p50", app::jsonNumber(s->p50_us)}, {"p99", app::jsonNumber(s->p99_us)}, {"max", app::jsonNumber(s->max_us)}};
}

// ---- main's sections: the arguments, each measurement group (which prints its own text lines
// as it goes, unless --json), the output at the end ----------------------------------------------

struct BenchArgs {
  bool json = false;
  int runs = 0;
  double sim_seconds = 0.0;
  std::string data;  // TDVDC_DATA_DIR
  fw::RobotModel plant_model;
  config::Scenario scenario;
  int cycles = 0;
  double cyclictest_seconds = 0.0;  // per side, over all windows
  int wakeup_windows = 0;
  config::RunConfig run_config;
  std::uint64_t rt_cycles = 0;
  double telemetry_seconds = 0.0;
  bool run_cyclictest = false;
  bool keep_telemetry_dir = false;  // --telemetry-dir given
  std::string telemetry_dir;
  // vcan_cycle_us (benchVcanCycle): the interface, the run file whose bus and drives it uses,
  // the cycles; asked = --vcan or --vcan-only given (then a missing number is a failure).
  std::string vcan = "vcan0";
  std::string vcan_run;
  std::uint64_t vcan_cycles = 0;
  bool vcan_asked = false;
  bool vcan_only = false;
};

// --help, --version or a bad command line: main returns this code (reportParseError printed why).
struct ExitNow {
  int code;
};

BenchArgs parseArgs(int argc, char** argv) {
  BenchArgs args;
  args.data = TDVDC_DATA_DIR;
  double runs = 5, cycles = 20000, windows = 10, rt_cycles = 1e6, vcan_cycles = 20000;
  std::string plant_model = args.data + "/models/ur10_cb3.yaml";
  std::string scenario = args.data + "/scenarios/paper_ur10_j5.yaml";
  std::string run = args.data + "/runs/paper_ur10_j5_rt.yaml";
  args.vcan_run = args.data + "/runs/paper_ur10_j5_vcan.yaml";
  args.sim_seconds = 2.0;
  args.cyclictest_seconds = 10.0;
  args.telemetry_seconds = 60.0;
  bool no_cyclictest = false;
  CLI::App cli("tdvdc-bench: the benchmarks behind docs/benchmarks.md", "tdvdc-bench");
  app::configureApp(cli);
  cli.footer("Exit 0 ok; 1 a measurement asked for (cyclictest, --vcan) could not be made; 2 bad input.");
  cli.add_flag("--json", args.json, "one JSON document on stdout instead of the text lines");
  cli.add_option("--runs", runs, app::withDefault("repetitions of the plant and inverse-dynamics timings, 1..1000", runs))
      ->type_name("N")->check(app::wholeNumberIn(1, 1000));
  cli.add_option("--sim-seconds", args.sim_seconds, app::withDefault("simulated s per plant timing run, 0.01..3600", args.sim_seconds))
      ->type_name("S")->check(app::numberIn(0.01, 3600));
  cli.add_option("--plant-model", plant_model, app::withDefault("model file of the plant", "docs/models/ur10_cb3.yaml"))->type_name("F");
  cli.add_option("--scenario", scenario, app::withDefault("scenario of the control-step timing", "docs/scenarios/paper_ur10_j5.yaml"))
      ->type_name("FILE");
  cli.add_option("--cycles", cycles, app::withDefault("control steps timed, 1000..1e7", cycles))
      ->type_name("N")->check(app::wholeNumberIn(1000, 1e7));
  cli.add_option("--cyclictest-seconds", args.cyclictest_seconds,
                 app::withDefault("wake-up measurement per side, s, 0.01..3600", args.cyclictest_seconds))
      ->type_name("S")->check(app::numberIn(0.01, 3600));
  cli.add_option("--wakeup-windows", windows, app::withDefault("windows the wake-up measurement is split in, 1..1000", windows))
      ->type_name("N")->check(app::wholeNumberIn(1, 1000));
  cli.add_flag("--no-cyclictest", no_cyclictest, "skip the wake-up comparison with cyclictest");
  cli.add_option("--run", run, app::withDefault("run file of the real-time cycle timing", "docs/runs/paper_ur10_j5_rt.yaml"))->type_name("FILE");
  cli.add_option("--rt-cycles", rt_cycles, app::withDefault("real-time cycles timed, 1000..1e8", rt_cycles))
      ->type_name("N")->check(app::wholeNumberIn(1000, 1e8));
  cli.add_option("--telemetry-seconds", args.telemetry_seconds,
                 app::withDefault("telemetry drop measurement, s, 0..3600 (0: skip)", args.telemetry_seconds))
      ->type_name("S")->check(app::numberIn(0, 3600));
  CLI::Option* telemetry_dir = cli.add_option("--telemetry-dir", args.telemetry_dir, "keep the telemetry files there (default: a temporary directory)")
      ->type_name("DIR");
  CLI::Option* vcan = cli.add_option("--vcan", args.vcan, app::withDefault("CAN interface of the vcan round trip", args.vcan))->type_name("IF");
  cli.add_option("--vcan-cycles", vcan_cycles, app::withDefault("cycles of the vcan round trip, 10..1e8", vcan_cycles))
      ->type_name("N")->check(app::wholeNumberIn(10, 1e8));
  cli.add_option("--vcan-run", args.vcan_run, app::withDefault("run file of the vcan round trip", "docs/runs/paper_ur10_j5_vcan.yaml"))
      ->type_name("FILE");
  cli.add_flag("--vcan-only", args.vcan_only, "measure the vcan round trip only");
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    throw ExitNow{app::reportParseError(cli, e)};
  }
  args.runs = static_cast<int>(runs);
  args.plant_model = config::loadRobotModel(plant_model);
  args.scenario = config::loadScenario(scenario);
  args.cycles = static_cast<int>(cycles);
  args.wakeup_windows = static_cast<int>(windows);
  // At least 100 wake-ups per window, so that a window's p99 is a sample and not its max.
  if (args.cyclictest_seconds / args.wakeup_windows * 1e6 / kLoopPeriod_us < 100.0) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "options --cyclictest-seconds %g / --wakeup-windows %d: a window must hold at least 100 wake-ups of %d us"
                  " (>= %g s)",
                  args.cyclictest_seconds, args.wakeup_windows, kLoopPeriod_us, 100 * kLoopPeriod_us * 1e-6);
    throw app::UsageError(b);
  }
  args.run_config = config::loadRunConfig(run);
  args.rt_cycles = static_cast<std::uint64_t>(rt_cycles);
  args.run_cyclictest = !no_cyclictest;
  args.keep_telemetry_dir = telemetry_dir->count() > 0;
  args.vcan_cycles = static_cast<std::uint64_t>(vcan_cycles);
  args.vcan_asked = args.vcan_only || vcan->count() > 0;
  return args;
}

struct ControlStepResult {
  StepTiming steps;
  Stats under, full;  // task + IK + TD-VDC
};

ControlStepResult benchControlStep(const BenchArgs& args) {
  ControlStepResult r;
  r.steps = timeControlSteps(args.scenario, args.cycles);
  r.under = stats(r.steps.under_us);
  r.full = stats(r.steps.full_us);
  if (!args.json) {
    std::printf("TD-VDC control step incl. Cartesian task + IK [us], %d cycles each, scenario %s:\n", args.cycles,
                args.scenario.name.c_str());
    std::printf("  underactuated (joint 5 passive): median %.2f p99 %.2f p99.9 %.2f max %.2f\n", r.under.median,
                r.under.p99, r.under.p999, r.under.max);
    std::printf("  fully actuated:                  median %.2f p99 %.2f p99.9 %.2f max %.2f\n", r.full.median,
                r.full.p99, r.full.p999, r.full.max);
  }
  return r;
}

// The Kalman state estimator (docs/controller.md "State estimator"): its update alone, per call
// (batches of kBatch calls, so the clock's own cost is shared out), and the control step above
// with it instead of the low-pass, measured back to back with a fresh low-pass run on the same
// scenario so that the difference of the medians is the estimator's cost, not the machine's drift.
struct EstimatorBench {
  Stats update_us;                  // JointStateEstimator::update, six joints
  Stats step_under, step_full;      // task + IK + TD-VDC with the Kalman estimator
  double lowpass_under_median = 0;  // the same step with the low-pass, measured alongside
  double added_us_median = 0;       // kalman minus lowpass, underactuated step
};

EstimatorBench benchEstimator(const BenchArgs& args) {
  EstimatorBench r;
  config::Scenario s = args.scenario;
  fw::EstimatorParams& e = s.firmware.estimator;
  e.kind = fw::EstimatorKind::kKalman;
  if (e.encoder_counts_per_rev == 0) {
    // The bench's scenario may have ideal sensing: the realistic preset's encoder (the cost does
    // not depend on the data).
    e.encoder_counts_per_rev = s.plant.sim.encoder_counts_per_rev != 0 ? s.plant.sim.encoder_counts_per_rev : 1u << 20;
    e.encoder_noise_counts = s.plant.sim.encoder_counts_per_rev != 0 ? s.plant.sim.encoder_noise_counts : 0.5;
  }
  const StepTiming lowpass = timeControlSteps(args.scenario, args.cycles);
  const StepTiming kalman = timeControlSteps(s, args.cycles);
  r.step_under = stats(kalman.under_us);
  r.step_full = stats(kalman.full_us);
  r.lowpass_under_median = median(lowpass.under_us);
  r.added_us_median = r.step_under.median - r.lowpass_under_median;

  const double T = s.firmware.period_s;
  fw::JointStateEstimator est(e, T, fw::JointVec::Constant(1e4));
  est.reset(fw::JointVec::Zero(), fw::JointVec::Zero());
  const double delta = 2.0 * 3.141592653589793 / static_cast<double>(e.encoder_counts_per_rev);
  constexpr int kBatch = 64;
  std::vector<double> per_update_us;
  per_update_us.reserve(static_cast<std::size_t>(args.cycles));
  double sink = 0.0;
  long k = 0;
  std::array<fw::JointVec, kBatch> z;
  for (int b = 0; b < args.cycles; ++b) {
    for (int i = 0; i < kBatch; ++i, ++k) {
      for (int j = 0; j < fw::kNumJoints; ++j) z[static_cast<std::size_t>(i)][j] = delta * std::floor(0.5 * std::sin(3.0 * k * T + j) / delta);
    }
    const auto t0 = Clock::now();
    for (int i = 0; i < kBatch; ++i) est.update(z[static_cast<std::size_t>(i)]);
    const auto t1 = Clock::now();
    sink += est.qdd()[0];
    per_update_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / kBatch);
  }
  r.update_us = stats(per_update_us);
  if (!std::isfinite(sink)) std::fprintf(stderr, "tdvdc-bench: the estimator diverged on its test signal\n");
  if (!args.json) {
    std::printf("state estimator (kalman, 2^%.0f counts) [us]: update alone (6 joints, batches of %d) median %.3f p99 %.3f max %.3f\n",
                std::log2(static_cast<double>(e.encoder_counts_per_rev)), kBatch, r.update_us.median, r.update_us.p99,
                r.update_us.max);
    std::printf("  control step with it, underactuated: median %.2f p99 %.2f p99.9 %.2f max %.2f"
                " (with the low-pass, measured alongside: median %.2f; added %.3f)\n",
                r.step_under.median, r.step_under.p99, r.step_under.p999, r.step_under.max, r.lowpass_under_median,
                r.added_us_median);
    std::printf("  control step with it, fully actuated: median %.2f p99 %.2f p99.9 %.2f max %.2f\n", r.step_full.median,
                r.step_full.p99, r.step_full.p999, r.step_full.max);
  }
  return r;
}

// The medians of the real-time factor: [0] ideal, [1] realistic.
std::vector<double> benchPlant(const BenchArgs& args) {
  struct Case { const char* name; sim::SimOptions options; };
  std::vector<Case> cases = {{"ideal", sim::SimOptions::ideal()}, {"realistic", sim::SimOptions::realistic()}};
  std::vector<double> rtf_median;
  for (const Case& c : cases) {
    std::vector<double> rtf;
    for (int r = 0; r < args.runs; ++r) rtf.push_back(plantRealTimeFactor(args.plant_model, c.options, args.sim_seconds));
    rtf_median.push_back(median(rtf));
    if (!args.json) {
      std::printf("plant %-9s (integrator %s, %d substep(s), period %.0e s): real-time factor median %.1f"
                  " (min %.1f, max %.1f) over %d runs of %.1f s\n",
                  c.name, sim::toString(c.options.integrator), c.options.substeps, c.options.period_s,
                  median(rtf), *std::min_element(rtf.begin(), rtf.end()),
                  *std::max_element(rtf.begin(), rtf.end()), args.runs, args.sim_seconds);
    }
  }
  return rtf_median;
}

struct PeerTimes {
  std::vector<double> ours, mujoco, kdl;  // us per call, one per repetition
};

// Inverse dynamics, ours vs MuJoCo's vs KDL's, at the same random states.
PeerTimes benchInverseDynamics(const BenchArgs& args, const ControlStepResult& step) {
  const fw::Chain chain = fw::makeChain(args.plant_model);
  const sim::MujocoPlant plant(args.plant_model, sim::MjcfOptions{});
  bench::KdlInverseDynamics kdl(args.plant_model);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  constexpr int kStates = 256, kReps = 200;
  std::vector<fw::JointVec> q(kStates), qd(kStates), qdd(kStates);
  for (int s = 0; s < kStates; ++s) {
    for (int j = 0; j < 6; ++j) {
      q[static_cast<std::size_t>(s)][j] = u(rng);
      qd[static_cast<std::size_t>(s)][j] = u(rng);
      qdd[static_cast<std::size_t>(s)][j] = u(rng);
    }
  }
  auto timeIt = [&](auto&& f) {
    std::vector<double> per_call_us;
    fw::JointVec tau;
    double sink = 0.0;
    for (int rep = 0; rep < kReps; ++rep) {
      const auto t0 = Clock::now();
      for (std::size_t s = 0; s < kStates; ++s) {
        f(q[s], qd[s], qdd[s], tau);
        sink += tau[0];
      }
      per_call_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / kStates);
    }
    if (sink == 12345.678) std::puts("");  // keeps the calls from being optimised away
    return per_call_us;
  };
  PeerTimes t;
  t.ours = timeIt([&](const auto& a, const auto& b, const auto& c, auto& tau) {
    fw::inverseDynamics(chain, a, b, c, tau);
  });
  t.mujoco = timeIt([&](const auto& a, const auto& b, const auto& c, auto& tau) {
    plant.inverseDynamics(a, b, c, tau);
  });
  t.kdl = timeIt([&](const auto& a, const auto& b, const auto& c, auto& tau) {
    kdl.inverseDynamics(a, b, c, tau);
  });
  if (!args.json) {
    auto line = [](const char* name, const std::vector<double>& v) {
      std::printf("  %-30s median %.3f p99 %.3f max %.3f\n", name, median(v), percentile(v, 0.99),
                  *std::max_element(v.begin(), v.end()));
    };
    std::printf("inverse dynamics [us per call], %d states x %d repetitions:\n", kStates, kReps);
    line("ours (RNEA)", t.ours);
    line("MuJoCo mj_inverse", t.mujoco);
    line("Orocos KDL ChainIdSolver_RNE", t.kdl);
    const double ours = median(t.ours);
    std::printf("  ratios of medians: ours/MuJoCo %.2f, ours/KDL %.2f; step incl. task + IK / our RNEA: underactuated"
                " %.1f, fully actuated %.1f; TD-VDC step alone / our RNEA: underactuated %.1f (%.3f us), fully"
                " actuated %.1f (%.3f us)\n",
                ours / median(t.mujoco), ours / median(t.kdl), step.under.median / ours, step.full.median / ours,
                median(step.steps.ctl_under_us) / ours, median(step.steps.ctl_under_us),
                median(step.steps.ctl_full_us) / ours, median(step.steps.ctl_full_us));
  }
  return t;
}

// What the fault monitor, mode machine and feasibility lookup add to the control step (the bar
// is in docs/benchmarks.md), on the detect scenario's path, fault-free both ways; the switch cycle.
app::MonitorOverhead benchMonitorOverhead(const BenchArgs& args) {
  const app::MonitorOverhead mon =
      app::measureMonitorOverhead(config::loadScenario(args.data + "/scenarios/paper_ur10_j5_detect.yaml"), 80000);
  if (!args.json) {
    std::printf("fault monitor + mode machine + feasibility [us], %ld cycles each way: step without %.3f, with %.3f"
                " (p99 %.3f), added %.3f (median); the switch cycle %.3f\n",
                mon.cycles, mon.step_without_us_median, mon.step_with_us_median, mon.step_with_us_p99,
                mon.added_us_median, mon.switch_cycle_us);
  }
  return mon;
}

// The real-time cycle without the plant, 10^6 cycles back to back.
CycleBench benchRtCycle(const BenchArgs& args) {
  if (args.run_config.firmware.period_s * 1e6 != kLoopPeriod_us) {
    throw std::runtime_error("--run " + args.run_config.source_path + ": its period is not the loop's " +
                             std::to_string(kLoopPeriod_us) + " us");
  }
  const CycleBench cyc = timeRtCycles(args.run_config, args.rt_cycles, kLoopPriority);
  if (!args.json) {
    std::printf("real-time cycle [us] (read .. telemetry publish), %llu cycles back to back, %s, run %s:\n",
                static_cast<unsigned long long>(cyc.cycles), cyc.scheduling.c_str(), args.run_config.source_path.c_str());
    auto line = [](const char* name, const Stats& st) {
      std::printf("  %-22s median %.2f p99 %.2f p99.9 %.2f max %.2f\n", name, st.median, st.p99, st.p999, st.max);
    };
    line("excluding the plant", cyc.excl_plant_us);
    line("plant step", cyc.plant_us);
    line("including the plant", cyc.incl_plant_us);
  }
  return cyc;
}

// One window of the wake-up comparison: each side's figures over that window alone.
struct WakeupWindow {
  std::optional<bench::LatencyStats> cyclictest, ours, ours_without_watchdog;
  bool cyclictest_first = true;  // the order within the window (it alternates)
  [[nodiscard]] std::optional<double> p99Ratio() const {
    if (!cyclictest || !ours || !(cyclictest->p99_us > 0.0)) return std::nullopt;
    return ours->p99_us / cyclictest->p99_us;
  }
};

struct WakeupResult {
  double window_s = 0.0;
  std::vector<WakeupWindow> windows;
  // Pooled over the windows (all samples together); cyclictest empty: skipped or failed.
  std::optional<bench::LatencyStats> cyclictest;
  OursLatency ours, ours_without_watchdog;
  bool have_ratio = false;
  double ratio = 0.0;                // p99 ours / cyclictest, of the pooled figures
  std::vector<double> window_ratios;  // the per-window p99 ratios that exist, in window order
};

// Wake-up latency: what the OS gives a SCHED_FIFO thread at the loop's period (cyclictest), and
// our loop at the same period and priority, with and without its watchdog thread. They take turns
// in short windows (cyclictest, ours, ours without watchdog; the reverse order in every other
// window), so that a slow drift of the machine's load, which moves two long windows' p99s apart by
// 10-15 %, falls on both sides alike; the figures are pooled over the windows.
WakeupResult benchWakeups(const BenchArgs& args) {
  WakeupResult w;
  w.window_s = args.cyclictest_seconds / args.wakeup_windows;
  bool cyclictest_ok = args.run_cyclictest;
  bench::LatencyHistogram cyclictest_pooled;
  std::vector<double> ours_pooled, without_watchdog_pooled;
  std::string ours_notes, without_watchdog_notes;
  auto addNote = [](std::string& notes, const std::string& note) {
    if (!note.empty() && notes.find(note) == std::string::npos) notes += note;
  };
  for (int i = 0; i < args.wakeup_windows; ++i) {
    WakeupWindow win;
    win.cyclictest_first = i % 2 == 0;
    auto cyclictest = [&] {
      if (!cyclictest_ok) return;
      std::string error;
      const std::optional<bench::LatencyHistogram> h =
          bench::runCyclictestHistogram(w.window_s, kLoopPeriod_us, kLoopPriority, &error);
      if (!h) {  // missing, refused, cut short: no pooled figure either
        std::fprintf(stderr, "tdvdc-bench: wake-up latency, window %d: %s\n", i + 1, error.c_str());
        cyclictest_ok = false;
        return;
      }
      win.cyclictest = bench::latencyFromHistogram(*h, &error);
      if (!win.cyclictest) std::fprintf(stderr, "tdvdc-bench: wake-up latency, window %d: %s\n", i + 1, error.c_str());
      bench::addHistogram(cyclictest_pooled, *h);
    };
    auto ours = [&](bool watchdog) {
      OursWindow o = measureOurWakeups(args.run_config, w.window_s, kLoopPeriod_us, kLoopPriority, watchdog);
      (watchdog ? win.ours : win.ours_without_watchdog) = bench::latencyFromSamples(o.us);
      std::vector<double>& pooled = watchdog ? ours_pooled : without_watchdog_pooled;
      pooled.insert(pooled.end(), o.us.begin(), o.us.end());
      addNote(watchdog ? ours_notes : without_watchdog_notes, o.note);
    };
    if (win.cyclictest_first) {
      cyclictest();
      ours(true);
      // The same loop without its watchdog thread (which wakes every period one priority above):
      // tells the watchdog's share apart from the VM's noise.
      ours(false);
    } else {
      ours(false);
      ours(true);
      cyclictest();
    }
    if (const std::optional<double> r = win.p99Ratio()) w.window_ratios.push_back(*r);
    w.windows.push_back(win);
  }
  if (cyclictest_ok) {
    std::string error;
    w.cyclictest = bench::latencyFromHistogram(cyclictest_pooled, &error);
    if (!w.cyclictest) std::fprintf(stderr, "tdvdc-bench: wake-up latency, pooled: %s\n", error.c_str());
  }
  w.ours.stats = bench::latencyFromSamples(std::move(ours_pooled));
  w.ours.note = ours_notes;
  w.ours_without_watchdog.stats = bench::latencyFromSamples(std::move(without_watchdog_pooled));
  w.ours_without_watchdog.note = without_watchdog_notes;
  if (!w.ours.note.empty()) std::fprintf(stderr, "tdvdc-bench: our wake-up latency: %s\n", w.ours.note.c_str());
  w.have_ratio = w.cyclictest && w.ours.stats && w.cyclictest->p99_us > 0.0;
  w.ratio = w.have_ratio ? w.ours.stats->p99_us / w.cyclictest->p99_us : 0.0;
  return w;
}

// Telemetry: drops at 10 kHz with the logger writing CSV + tdlog to disk; empty with
// --telemetry-seconds 0.
std::optional<app::RtRunSummary> benchTelemetry(const BenchArgs& args) {
  std::optional<app::RtRunSummary> tele;
  if (args.telemetry_seconds > 0.0) {
    const std::string dir = args.keep_telemetry_dir ? args.telemetry_dir
                                                 : (std::filesystem::temp_directory_path() /
                                                    ("tdvdc-bench-telemetry-" + std::to_string(getpid()))).string();
    std::filesystem::create_directories(dir);
    tele = measureRunTelemetry(args.run_config, args.telemetry_seconds, dir);
    if (!args.keep_telemetry_dir) std::filesystem::remove_all(dir);
    if (!tele->telemetry_error.empty()) std::fprintf(stderr, "tdvdc-bench: telemetry: %s\n", tele->telemetry_error.c_str());
  }
  return tele;
}

// One control cycle's frames for six drives through the CiA 402 codec (its bar: docs/benchmarks.md):
// the master's side, encode each drive's RPDO1 (torque scaled to per mille, controlword, brake) and
// the SYNC, decode each drive's TPDO1 and TPDO2 into its DriveFeedback. Timed in batches of 100
// cycles (the clock's own cost spread over them); the statistics are per cycle.
Stats benchCodec(const BenchArgs& args) {
  namespace c4 = hal::cia402;
  c4::DriveScaling scaling;
  const c4::DriveScale scale(scaling);
  std::array<c4::CanFrame, 6> rpdo{}, tpdo1{}, tpdo2{};
  c4::CanFrame sync{};
  for (int j = 0; j < 6; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const auto node = static_cast<std::uint8_t>(j + 1);
    (void)c4::encodeTpdo1(node, c4::Tpdo1{0x0637, 123456 * (j + 1)}, tpdo1[k]);
    (void)c4::encodeTpdo2(node, c4::Tpdo2{-4567 * (j + 1), static_cast<std::int16_t>(-100 * j)}, tpdo2[k]);
  }
  hal::BusCommands cmd;
  for (int j = 0; j < 6; ++j) cmd.drive[static_cast<std::size_t>(j)] = {10.0 * j - 25.0, true, false, j == 4};
  hal::BusFeedback fb;
  constexpr int kBatch = 100, kBatches = 2000;
  std::vector<double> us;
  us.reserve(kBatches);
  volatile std::uint32_t sink = 0;
  for (int b = 0; b < kBatches; ++b) {
    const auto t0 = Clock::now();
    for (int i = 0; i < kBatch; ++i) {
      for (std::size_t k = 0; k < 6; ++k) {
        const hal::DriveCommand& d = cmd.drive[k];
        c4::Rpdo1 pdo;
        pdo.controlword = d.enable ? c4::controlword::kCmdEnableOperation : c4::controlword::kCmdDisableVoltage;
        (void)scale.torquePermille(d.torque_Nm + 1e-3 * i, pdo.target_torque_permille);
        pdo.digital_outputs = d.brake ? c4::kOutputBrake : 0;
        (void)c4::encodeRpdo1(static_cast<std::uint8_t>(k + 1), pdo, rpdo[k]);
      }
      c4::encodeSync(sync);
      for (std::size_t k = 0; k < 6; ++k) {
        (void)c4::decodeTpdo1(tpdo1[k], static_cast<std::uint8_t>(k + 1), scale, fb.drive[k]);
        (void)c4::decodeTpdo2(tpdo2[k], static_cast<std::uint8_t>(k + 1), scale, fb.drive[k]);
      }
      sink = sink + rpdo[static_cast<std::size_t>(i % 6)].data[2] + fb.drive[0].statusword;
    }
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / kBatch);
  }
  const Stats s = stats(us);
  if (!args.json) std::printf("CAN codec, one cycle of six drives (6 RPDO1 + SYNC encoded, 6 TPDO1 + 6 TPDO2 decoded) [us]: "
              "median %.3f p99 %.3f max %.3f\n", s.median, s.p99, s.max);
  return s;
}

// ---- vcan_cycle_us: the SocketCAN master's round trip over a real vcan ------------------------

struct VcanCycleResult {
  std::optional<Stats> round_trip_us;  // per DriveBus::cycle; empty: not measured (`missing` says why)
  std::string missing;
  std::string interface, run;
  std::uint64_t cycles = 0;
  double wall_s = 0.0;   // the whole run: controller, round trips, the server's plant steps
  double start_s = 0.0;  // SocketCanBus::start (NMT reset, boot-ups, first feedback)
  std::uint64_t partial = 0, bus_error = 0, dropped = 0, late = 0, bad = 0;
};

// Why this process cannot open a raw CAN socket on `iface`, or "" when it can (cheap: before the
// simulated drives are built).
std::string whyNoCan(const std::string& iface) {
  const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (s < 0) {
    const int e = errno;
    return std::string("socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: ") + std::strerror(e) +
           (e == EAFNOSUPPORT ? " (this kernel has no CAN)" : "") +
           "; measure it under tests/hil/run_on_vcan.sh -- build/bin/tdvdc-bench --vcan-only --json";
  }
  ::close(s);
  if (::if_nametoindex(iface.c_str()) == 0) {
    return "no interface " + iface + " (" + std::strerror(errno) + "); tests/hil/run_on_vcan.sh creates vcan0";
  }
  return "";
}

// `tdvdc run`'s loop (FirmwareLoop with the run file's socketcan bus, the controller, fault
// monitor, mode machine, flight recorder) against `tdvdc drives`' server (sim::CanDriveServer
// around the same simulated drives) in a thread, both on `iface`, lockstep, `cycles` cycles back
// to back in simulated time; each DriveBus::cycle (6 RPDO1 + SYNC out, the server's plant step,
// 12 TPDOs back) timed on the steady clock. Nothing is checked here: the HIL tests do that.
VcanCycleResult measureVcanCycles(const config::RunConfig& run_in, const std::string& iface, std::uint64_t cycles) {
  VcanCycleResult out;
  out.interface = iface;
  out.run = run_in.source_path;
  if (run_in.bus.backend != config::BusBackend::kSocketCan || run_in.bus.interfaces.size() != 1) {
    throw std::runtime_error("--vcan-run " + run_in.source_path + ": needs bus.backend socketcan with one interface");
  }
  out.missing = whyNoCan(iface);
  if (!out.missing.empty()) return out;
  config::RunConfig run = run_in;
  run.bus.interfaces[0].name = iface;
  const std::unique_ptr<sim::SimulatedDrives> drives = app::makeSimulatedDrives(run.scenario(), run.controller, true);
  sim::CanDriveServerConfig sc;
  sc.interface = iface;
  sc.fd = run.bus.interfaces[0].fd;
  sc.drives = app::cia402DriveConfig(run.bus);
  sc.heartbeat_period_s = run.bus.drive_heartbeat_s;
  sim::CanDriveServer server(*drives, sc);  // bound before the master resets the nodes
  std::atomic<bool> stop{false};
  std::thread th([&] { (void)server.serve(stop); });
  struct Join {
    std::atomic<bool>& stop;
    std::thread& th;
    ~Join() {
      stop = true;
      th.join();
    }
  } join{stop, th};
  app::LoopOptions lo;  // as RtRun builds it (rt_run.cpp)
  lo.controller = run.controller;
  lo.bus = run.bus;
  lo.horizon_s = run.duration_s;
  lo.fault_handling = fw::FaultHandling::kMonitor;
  lo.real_time = true;
  lo.flight_recorder = true;
  const auto t0 = Clock::now();
  app::FirmwareLoop fl(run.scenario(), lo);  // starts the bus: boot-up, NMT start, first feedback
  out.start_s = std::chrono::duration<double>(Clock::now() - t0).count();
  hal::ControlLoop& loop = fl.loop();
  std::vector<double> us;
  us.reserve(cycles);
  const double T = run.firmware.period_s;
  const auto w0 = Clock::now();
  for (std::uint64_t k = 0; k < cycles; ++k) {
    loop.read();
    loop.estimate(static_cast<double>(k) * T, T);
    loop.control();
    loop.monitor();
    const auto c0 = Clock::now();
    (void)loop.write();
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - c0).count());
  }
  out.wall_s = std::chrono::duration<double>(Clock::now() - w0).count();
  out.cycles = cycles;
  out.round_trip_us = stats(us);
  if (const auto* bus = dynamic_cast<const hal::SocketCanBus*>(&fl.bus())) {
    out.partial = bus->stats().partial_cycles;
    out.bus_error = bus->stats().bus_error_cycles;
    out.dropped = bus->counters(0).tx_dropped;
    out.late = bus->counters(0).rx_late;
    out.bad = bus->counters(0).bad_frames;
  }
  return out;
}

VcanCycleResult benchVcanCycle(const BenchArgs& args) {
  VcanCycleResult v;
  try {
    v = measureVcanCycles(config::loadRunConfig(args.vcan_run), args.vcan, args.vcan_cycles);
  } catch (const std::exception& e) {
    v.round_trip_us.reset();
    v.missing = e.what();
  }
  if (!args.json) {
    if (v.round_trip_us) {
      const Stats& s = *v.round_trip_us;
      std::printf("SocketCAN master over %s, lockstep against the simulated drive server (%s), %llu cycles: round trip "
                  "[us] median %.0f p99 %.0f max %.0f; wall %.1f s (start %.3f s); %llu partial, %llu bus-error "
                  "cycles, %llu dropped, %llu late, %llu bad frames\n",
                  v.interface.c_str(), v.run.c_str(), static_cast<unsigned long long>(v.cycles), s.median, s.p99, s.max,
                  v.wall_s, v.start_s, static_cast<unsigned long long>(v.partial),
                  static_cast<unsigned long long>(v.bus_error), static_cast<unsigned long long>(v.dropped),
                  static_cast<unsigned long long>(v.late), static_cast<unsigned long long>(v.bad));
    } else {
      std::printf("SocketCAN round trip over %s: not measured: %s\n", v.interface.c_str(), v.missing.c_str());
    }
  }
  return v;
}

// {"median", "p99", "max", "cycles", "wall_s", ...}, or null when not measured (the reason is the
// key vcan_cycle_us_missing).
app::Json json(const VcanCycleResult& v) {
  if (!v.round_trip_us) return nullptr;
  const Stats& s = *v.round_trip_us;
  return {{"median", app::jsonNumber(s.median)},
          {"p99", app::jsonNumber(s.p99)},
          {"max", app::jsonNumber(s.max)},
          {"cycles", v.cycles},
          {"wall_s", app::jsonNumber(v.wall_s)},
          {"start_s", app::jsonNumber(v.start_s)},
          {"interface", v.interface},
          {"partial_cycles", v.partial},
          {"bus_error_cycles", v.bus_error},
          {"tx_dropped", v.dropped},
          {"rx_late", v.late},
          {"bad_frames", v.bad}};
}
app::Json jsonMissing(const VcanCycleResult& v) { return v.round_trip_us ? app::Json(nullptr) : app::Json(v.missing); }

struct BenchResults {
  Stats codec;
  ControlStepResult step;
  EstimatorBench estimator;
  std::vector<double> rtf_median;
  PeerTimes peers;
  app::MonitorOverhead monitor;
  CycleBench cycle;
  WakeupResult wakeup;
  std::optional<app::RtRunSummary> telemetry;
  VcanCycleResult vcan;
};

// The windows of the wake-up comparison: their count and length, the spread of the per-window
// p99 ratios, and each window's figures.
app::Json jsonWindows(const WakeupResult& w) {
  using app::jsonNumber;
  app::Json per_window = app::Json::array();
  for (const WakeupWindow& win : w.windows) {
    const std::optional<double> r = win.p99Ratio();
    per_window.push_back({{"cyclictest_first", win.cyclictest_first},
                          {"cyclictest", json(win.cyclictest)},
                          {"ours", json(win.ours)},
                          {"ours_without_watchdog", json(win.ours_without_watchdog)},
                          {"p99_ratio", r ? jsonNumber(*r) : app::Json(nullptr)}});
  }
  const bool any = !w.window_ratios.empty();
  return {{"count", w.windows.size()},
          {"seconds", jsonNumber(w.window_s)},
          {"p99_ratio_median", any ? jsonNumber(median(w.window_ratios)) : app::Json(nullptr)},
          {"p99_ratio_min", any ? jsonNumber(*std::min_element(w.window_ratios.begin(), w.window_ratios.end())) : app::Json(nullptr)},
          {"p99_ratio_max", any ? jsonNumber(*std::max_element(w.window_ratios.begin(), w.window_ratios.end())) : app::Json(nullptr)},
          {"per_window", per_window}};
}

// --json: every figure on one line.
void printJson(const BenchResults& r) {
  using app::jsonNumber;
  const app::Json j = {
      {"control_step_us", json(r.step.under)},
      {"control_step_fully_actuated_us", json(r.step.full)},
      {"estimator_us", json(r.estimator.update_us)},
      {"control_step_kalman_us", json(r.estimator.step_under)},
      {"control_step_kalman_fully_actuated_us", json(r.estimator.step_full)},
      {"estimator_added_us_median", jsonNumber(r.estimator.added_us_median)},
      {"plant_realtime_factor", {{"ideal", jsonNumber(r.rtf_median[0])}, {"realistic", jsonNumber(r.rtf_median[1])}}},
      {"peers_inverse_dynamics_us",
       {{"ours", jsonNumber(median(r.peers.ours))},
        {"mujoco", jsonNumber(median(r.peers.mujoco))},
        {"kdl", jsonNumber(median(r.peers.kdl))}}},
      {"cycle_us", json(r.cycle.excl_plant_us)},
      {"can_codec_us", json(r.codec)},
      {"vcan_cycle_us", json(r.vcan)},
      {"vcan_cycle_us_missing", jsonMissing(r.vcan)},
      {"wakeup_latency_us",
       {{"ours", json(r.wakeup.ours.stats)},
        {"cyclictest", json(r.wakeup.cyclictest)},
        {"ours_without_watchdog", json(r.wakeup.ours_without_watchdog.stats)}}},
      {"wakeup_p99_ratio", r.wakeup.have_ratio ? jsonNumber(r.wakeup.ratio) : app::Json(nullptr)},
      {"wakeup_windows", jsonWindows(r.wakeup)},
      {"telemetry_dropped", r.telemetry ? app::Json(r.telemetry->telemetry_dropped) : app::Json(nullptr)},
      {"tdvdc_step_us",
       {{"fully_actuated", jsonNumber(median(r.step.steps.ctl_full_us))},
        {"underactuated", jsonNumber(median(r.step.steps.ctl_under_us))}}},
      {"monitor_overhead_us",
       {{"step_without", jsonNumber(r.monitor.step_without_us_median)},
        {"step_with", jsonNumber(r.monitor.step_with_us_median)},
        {"added_median", jsonNumber(r.monitor.added_us_median)},
        {"switch_cycle", jsonNumber(r.monitor.switch_cycle_us)}}},
  };
  std::fputs(app::jsonText(j, -1).c_str(), stdout);  // one line
}

// Text: the groups measured last (wake-up latency, telemetry), the others printed as they went.
void printWakeupAndTelemetryText(const BenchArgs& args, const BenchResults& r) {
  const WakeupResult& w = r.wakeup;
  auto cell = [](const std::optional<bench::LatencyStats>& s) {
    char b[48];
    if (s) {
      std::snprintf(b, sizeof b, "%4.0f %4.0f %6.0f", s->p50_us, s->p99_us, s->max_us);
    } else {
      std::snprintf(b, sizeof b, "%16s", "-");
    }
    return std::string(b);
  };
  std::printf("wake-up latency [us], SCHED_FIFO %d, period %d us, %zu windows of %.2f s taking turns (cyclictest,"
              " ours, ours without watchdog; reversed every other window):\n",
              kLoopPriority, kLoopPeriod_us, w.windows.size(), w.window_s);
  std::printf("  window   cyclictest p50 p99 max    ours p50 p99 max    w/o watchdog p50 p99 max   p99 ours/cyclictest\n");
  for (std::size_t i = 0; i < w.windows.size(); ++i) {
    const WakeupWindow& win = w.windows[i];
    const std::optional<double> ratio = win.p99Ratio();
    char rb[16] = "-";
    if (ratio) std::snprintf(rb, sizeof rb, "%.2f", *ratio);
    std::printf("  %6zu   %s    %s    %s   %s\n", i + 1, cell(win.cyclictest).c_str(), cell(win.ours).c_str(),
                cell(win.ours_without_watchdog).c_str(), rb);
  }
  if (w.cyclictest) {
    std::printf("wake-up latency [us], cyclictest, SCHED_FIFO %d, period %d us, %ld wake-ups (pooled): p50 %.0f p99 %.0f"
                " max %.0f\n",
                kLoopPriority, kLoopPeriod_us, w.cyclictest->samples, w.cyclictest->p50_us, w.cyclictest->p99_us,
                w.cyclictest->max_us);
  } else if (!args.run_cyclictest) {
    std::printf("wake-up latency, cyclictest: skipped (--no-cyclictest)\n");
  }
  if (w.ours.stats) {
    std::printf("wake-up latency [us], ours (tdvdc run loop), SCHED_FIFO %d, period %d us, %ld wake-ups (pooled): p50 %.0f"
                " p99 %.0f max %.0f\n",
                kLoopPriority, kLoopPeriod_us, w.ours.stats->samples, w.ours.stats->p50_us, w.ours.stats->p99_us,
                w.ours.stats->max_us);
  }
  if (w.ours_without_watchdog.stats) {
    const bench::LatencyStats& s = *w.ours_without_watchdog.stats;
    std::printf("wake-up latency [us], ours without its watchdog thread, %ld wake-ups (pooled): p50 %.0f p99 %.0f max %.0f\n",
                s.samples, s.p50_us, s.p99_us, s.max_us);
  }
  if (w.have_ratio) std::printf("  ratio of pooled p99s: ours / cyclictest = %.2f\n", w.ratio);
  if (!w.window_ratios.empty()) {
    std::printf("  per-window p99 ratios: median %.2f, min %.2f, max %.2f over %zu windows\n", median(w.window_ratios),
                *std::min_element(w.window_ratios.begin(), w.window_ratios.end()),
                *std::max_element(w.window_ratios.begin(), w.window_ratios.end()), w.window_ratios.size());
  }
  if (const auto& tele = r.telemetry) {
    std::printf("telemetry over %.0f s at %.0f Hz, logger writing CSV + tdlog: pushed %llu, dropped %llu, written %llu"
                " (%.0f MB), %llu overruns\n",
                args.telemetry_seconds, 1.0 / args.run_config.firmware.period_s,
                static_cast<unsigned long long>(tele->telemetry_pushed),
                static_cast<unsigned long long>(tele->telemetry_dropped),
                static_cast<unsigned long long>(tele->telemetry_written), static_cast<double>(tele->telemetry_bytes) * 1e-6,
                static_cast<unsigned long long>(tele->overruns));
  }
}

// --vcan-only: the vcan group alone (inside User-mode Linux the others would take minutes and
// measure UML, not the controller). 1 when not measured.
int vcanOnly(const BenchArgs& args) {
  const VcanCycleResult v = benchVcanCycle(args);
  if (args.json) {
    const app::Json j = {{"vcan_cycle_us", json(v)}, {"vcan_cycle_us_missing", jsonMissing(v)}};
    std::fputs(app::jsonText(j, -1).c_str(), stdout);
  }
  return v.round_trip_us ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const BenchArgs args = parseArgs(argc, argv);
    if (args.vcan_only) return vcanOnly(args);
    BenchResults r;
    r.step = benchControlStep(args);
    r.estimator = benchEstimator(args);
    r.rtf_median = benchPlant(args);
    r.peers = benchInverseDynamics(args, r.step);
    r.codec = benchCodec(args);
    r.monitor = benchMonitorOverhead(args);
    r.cycle = benchRtCycle(args);
    r.wakeup = benchWakeups(args);
    r.telemetry = benchTelemetry(args);
    r.vcan = benchVcanCycle(args);
    if (args.json) {
      printJson(r);
    } else {
      printWakeupAndTelemetryText(args, r);
    }
    if (r.wakeup.have_ratio && args.json) {
      std::fprintf(stderr, "tdvdc-bench: wake-up p99 ours / cyclictest = %.2f (pooled over %zu windows of %.2f s)\n",
                   r.wakeup.ratio, r.wakeup.windows.size(), r.wakeup.window_s);
    }
    // Asked for and not measured is a failure (the other figures are printed all the same).
    return (args.run_cyclictest && !r.wakeup.cyclictest) || (args.vcan_asked && !r.vcan.round_trip_us) ? 1 : 0;
  } catch (const ExitNow& e) {
    return e.code;
  } catch (const app::UsageError& e) {
    std::fprintf(stderr, "tdvdc-bench: %s\n", e.what());
    return app::kExitBadInput;
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "tdvdc-bench: %s\n", e.what());
    return app::kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tdvdc-bench: %s\n", e.what());
    return app::kExitFailed;
  }
}
