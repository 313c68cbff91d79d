// The executive (firmware/include/tdvdc/firmware/executive.hpp, docs/executive.md): schedule,
// overrun policy, consecutive-overrun fault, measured period, stage timing, watchdog and the
// RT set-up. Everything timing-related runs on hal::SimClock and is asserted exactly; the two
// wall-clock tests at the end assert only counts and consistency, never a deadline.
#include <gtest/gtest.h>

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <iostream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "tdvdc/firmware/executive.hpp"
#include "tdvdc/hal/posix_clock.hpp"
#include "tdvdc/hal/rt_setup.hpp"
#include "tdvdc/hal/sim_clock.hpp"
#include "tdvdc/hal/watchdog_thread.hpp"

namespace tdvdc {
namespace {

using fw::CycleTiming;
using fw::Executive;
using fw::ExecutiveParams;
using fw::Stage;
using fw::TimingStats;

constexpr std::int64_t kUs = 1000;
constexpr std::int64_t kP = 100 * kUs;  // the default period, ns

// Takes work_ns[cycle] (default_ns beyond the script) of simulated time and logs what it saw.
class ScriptedWork final : public fw::CycleWork {
 public:
  ScriptedWork(hal::SimClock& clock, std::vector<std::int64_t> work_ns, std::int64_t default_ns, std::size_t cycles)
      : clock_(clock), work_ns_(std::move(work_ns)), default_ns_(default_ns) {
    log.reserve(cycles);
  }
  void cycle(const CycleTiming& t) noexcept override {
    log.push_back(t);
    clock_.advance_ns(t.cycle < work_ns_.size() ? work_ns_[t.cycle] : default_ns_);
  }
  std::vector<CycleTiming> log;

 private:
  hal::SimClock& clock_;
  std::vector<std::int64_t> work_ns_;
  std::int64_t default_ns_;
};

TEST(Executive, NoLatenessRunsOnTheGridWithTheNominalPeriod) {
  hal::SimClock clock;
  constexpr std::size_t kN = 1000;
  ScriptedWork work(clock, {}, 20 * kUs, kN);
  Executive exec(ExecutiveParams{}, clock, work);
  exec.runCycles(kN);

  ASSERT_EQ(work.log.size(), kN);
  for (std::size_t i = 0; i < kN; ++i) {
    const CycleTiming& t = work.log[i];
    SCOPED_TRACE(i);
    EXPECT_EQ(t.cycle, i);
    EXPECT_EQ(t.deadline_ns, static_cast<std::int64_t>(i) * kP);
    EXPECT_EQ(t.next_deadline_ns, static_cast<std::int64_t>(i + 1) * kP);
    EXPECT_EQ(t.wake_ns, t.deadline_ns);
    EXPECT_EQ(t.wakeup_latency_ns, 0);
    EXPECT_EQ(t.period_measured_s, 1e-4);  // exactly, every cycle including the first
    EXPECT_FALSE(t.overrun_last);
    EXPECT_EQ(t.missed_periods, 0u);
    EXPECT_FALSE(t.consecutive_overruns_fault);
    EXPECT_NE(t.stamper, nullptr);
  }
  const fw::ExecutiveStats& s = exec.stats();
  EXPECT_EQ(s.cycles, kN);
  EXPECT_EQ(s.overruns, 0u);
  EXPECT_EQ(s.missed_periods, 0u);
  EXPECT_EQ(s.max_consecutive_overruns, 0u);
  EXPECT_EQ(s.cycle.count(), kN);
  EXPECT_EQ(s.cycle.max_ns(), 20 * kUs);
  EXPECT_EQ(s.wakeup_latency.max_ns(), 0);
  EXPECT_EQ(exec.heartbeatValue(), kN);
  EXPECT_EQ(exec.nextDeadline_ns(), static_cast<std::int64_t>(kN) * kP);
}

TEST(Executive, LateWakeupsAndLongCyclesGiveExactOverrunsSkipsAndPeriods) {
  // Timeline (us), period 100, K = 3; docs/executive.md walks through the first cycles.
  hal::SimClock clock;
  clock.setLateWakeups({0, 30 * kUs, 0, 0, 120 * kUs});
  const std::vector<std::int64_t> work_us = {10, 10, 150, 10, 10, 250, 100, 101, 200, 150, 150, 10, 10};
  std::vector<std::int64_t> work_ns;
  for (const std::int64_t w : work_us) work_ns.push_back(w * kUs);
  ScriptedWork work(clock, work_ns, 10 * kUs, work_us.size());
  ExecutiveParams params;
  params.overrun_fault_cycles = 3;
  Executive exec(params, clock, work);
  exec.runCycles(work_us.size());

  struct Expected {
    std::int64_t deadline_us, wake_us;
    double period_s;
    bool overrun_last;
    std::uint64_t missed, consecutive;
    bool fault;
  };
  const Expected expected[] = {
      {0, 0, 100e-6, false, 0, 0, false},      // ends 10
      {100, 130, 130e-6, false, 0, 0, false},  // woke 30 late, ends 140 <= 200
      {200, 200, 70e-6, false, 0, 0, false},   // ends 350 > 300: overrun, 300 skipped
      {400, 400, 200e-6, true, 1, 1, false},   // ends 410
      {500, 620, 220e-6, false, 0, 0, false},  // woke 120 late, ends 630 > 600: overrun
      {700, 700, 80e-6, true, 1, 1, false},    // ends 950 > 800: overrun, 800 and 900 skipped
      {1000, 1000, 300e-6, true, 2, 2, false}, // ends 1100 == next deadline: on time
      {1100, 1100, 100e-6, false, 0, 0, false},// ends 1201 > 1200: overrun (1st)
      {1300, 1300, 200e-6, true, 1, 1, false}, // ends 1500 > 1400: overrun (2nd), next 1500
      {1500, 1500, 200e-6, true, 1, 2, false}, // ends 1650 > 1600: overrun (3rd = K)
      {1700, 1700, 200e-6, true, 1, 3, true},  // the fault, once; ends 1850: overrun (4th)
      {1900, 1900, 200e-6, true, 1, 4, false}, // no second fault in the same streak; ends 1910
      {2000, 2000, 100e-6, false, 0, 0, false},
  };
  ASSERT_EQ(work.log.size(), std::size(expected));
  for (std::size_t i = 0; i < std::size(expected); ++i) {
    const CycleTiming& t = work.log[i];
    const Expected& e = expected[i];
    SCOPED_TRACE(i);
    EXPECT_EQ(t.deadline_ns, e.deadline_us * kUs);
    EXPECT_EQ(t.next_deadline_ns, e.deadline_us * kUs + kP);
    EXPECT_EQ(t.wake_ns, e.wake_us * kUs);
    EXPECT_EQ(t.wakeup_latency_ns, (e.wake_us - e.deadline_us) * kUs);
    EXPECT_EQ(t.period_measured_s, e.period_s);
    EXPECT_EQ(t.overrun_last, e.overrun_last);
    EXPECT_EQ(t.missed_periods, e.missed);
    EXPECT_EQ(t.consecutive_overruns, e.consecutive);
    EXPECT_EQ(t.consecutive_overruns_fault, e.fault);
  }
  const fw::ExecutiveStats& s = exec.stats();
  EXPECT_EQ(s.cycles, 13u);
  EXPECT_EQ(s.overruns, 7u);
  EXPECT_EQ(s.missed_periods, 8u);
  EXPECT_EQ(s.consecutive_overruns, 0u);
  EXPECT_EQ(s.max_consecutive_overruns, 4u);
  EXPECT_EQ(s.consecutive_overrun_faults, 1u);
  EXPECT_EQ(s.wakeup_latency.max_ns(), 120 * kUs);
  EXPECT_EQ(s.wakeup_latency.percentile_ns(100), 120 * kUs);
  EXPECT_EQ(s.cycle.max_ns(), 250 * kUs);
  EXPECT_EQ(exec.nextDeadline_ns(), 2100 * kUs);
}

TEST(Executive, FaultFiresInTheCycleAfterTheKthConsecutiveOverrunOnly) {
  // Default K = 10. Cycles 5..24 all overrun: the 10th is cycle 14, reported to cycle 15.
  hal::SimClock clock;
  std::vector<std::int64_t> work_ns(40, 10 * kUs);
  for (int c = 5; c < 25; ++c) work_ns[static_cast<std::size_t>(c)] = 150 * kUs;
  ScriptedWork work(clock, work_ns, 10 * kUs, 40);
  Executive exec(ExecutiveParams{}, clock, work);
  exec.runCycles(40);
  for (std::size_t i = 0; i < 40; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(work.log[i].consecutive_overruns_fault, i == 15);
    EXPECT_EQ(work.log[i].overrun_last, i >= 6 && i <= 25);
    EXPECT_EQ(work.log[i].consecutive_overruns, i >= 6 && i <= 25 ? i - 5 : 0u);
  }
  EXPECT_EQ(exec.stats().overruns, 20u);
  EXPECT_EQ(exec.stats().missed_periods, 20u);  // 150 us cycles: one deadline skipped each
  EXPECT_EQ(exec.stats().max_consecutive_overruns, 20u);
  EXPECT_EQ(exec.stats().consecutive_overrun_faults, 1u);
}

TEST(Executive, NonConsecutiveOverrunsNeverRaiseTheFault) {
  hal::SimClock clock;
  constexpr std::size_t kN = 1000;
  std::vector<std::int64_t> work_ns(kN);
  for (std::size_t i = 0; i < kN; ++i) work_ns[i] = (i % 2 == 0 ? 150 : 10) * kUs;  // every other cycle
  ScriptedWork work(clock, work_ns, 10 * kUs, kN);
  ExecutiveParams params;
  params.overrun_fault_cycles = 2;
  Executive exec(params, clock, work);
  exec.runCycles(kN);
  for (const CycleTiming& t : work.log) EXPECT_FALSE(t.consecutive_overruns_fault);
  EXPECT_EQ(exec.stats().overruns, kN / 2);
  EXPECT_EQ(exec.stats().max_consecutive_overruns, 1u);
  EXPECT_EQ(exec.stats().consecutive_overrun_faults, 0u);
}

TEST(Executive, WithKOneEveryOverrunRaisesTheFault) {
  hal::SimClock clock;
  std::vector<std::int64_t> work_ns(100, 10 * kUs);
  work_ns[10] = work_ns[11] = work_ns[50] = 150 * kUs;
  ScriptedWork work(clock, work_ns, 10 * kUs, 100);
  ExecutiveParams params;
  params.overrun_fault_cycles = 1;
  Executive exec(params, clock, work);
  exec.runCycles(100);
  for (std::size_t i = 0; i < 100; ++i) EXPECT_EQ(work.log[i].consecutive_overruns_fault, i == 11 || i == 51) << i;
  EXPECT_EQ(exec.stats().consecutive_overrun_faults, 2u);  // one streak of 2, one of 1
}

TEST(Executive, RunStopsWhenTheWorkRequestsIt) {
  hal::SimClock clock;
  struct StopAt final : fw::CycleWork {
    Executive* exec = nullptr;
    void cycle(const CycleTiming& t) noexcept override {
      if (t.cycle == 41) exec->requestStop();
    }
  } work;
  Executive exec(ExecutiveParams{}, clock, work);
  work.exec = &exec;
  exec.run();
  EXPECT_EQ(exec.stats().cycles, 42u);
  exec.runCycles(5);  // sticky
  EXPECT_EQ(exec.stats().cycles, 42u);
  exec.clearStop();
  exec.runCycles(5);
  EXPECT_EQ(exec.stats().cycles, 47u);
}

// ---- Stage timing ----------------------------------------------------------------------------------

// Advances the simulated clock by known amounts and marks each stage.
class StagedWork final : public fw::CycleWork {
 public:
  explicit StagedWork(hal::SimClock& clock) : clock_(clock) {}
  void cycle(const CycleTiming& t) noexcept override {
    step(t, Stage::kRead, 1000);
    step(t, Stage::kEstimate, 2000);
    step(t, Stage::kControl, t.cycle == 50 ? 9000 : 5000);
    if (t.cycle % 2 == 0) step(t, Stage::kMonitor, 500);
    step(t, Stage::kWrite, 64);
  }

 private:
  void step(const CycleTiming& t, Stage s, std::int64_t ns) noexcept {
    clock_.advance_ns(ns);
    t.mark(s);
  }
  hal::SimClock& clock_;
};

TEST(Executive, StageTimingIsExact) {
  hal::SimClock clock;
  StagedWork work(clock);
  Executive exec(ExecutiveParams{}, clock, work);
  exec.runCycles(100);
  const auto& st = exec.stats().stage;
  const TimingStats& read = st[static_cast<std::size_t>(Stage::kRead)];
  EXPECT_EQ(read.count(), 100u);
  EXPECT_EQ(read.last_ns(), 1000);
  EXPECT_EQ(read.min_ns(), 1000);
  EXPECT_EQ(read.max_ns(), 1000);
  EXPECT_EQ(read.mean_ns(), 1000.0);
  EXPECT_EQ(read.percentile_ns(50), 1000);  // bin [1000, 1007], clamped to max
  EXPECT_EQ(st[static_cast<std::size_t>(Stage::kEstimate)].max_ns(), 2000);

  const TimingStats& control = st[static_cast<std::size_t>(Stage::kControl)];
  EXPECT_EQ(control.count(), 100u);
  EXPECT_EQ(control.last_ns(), 5000);
  EXPECT_EQ(control.min_ns(), 5000);
  EXPECT_EQ(control.max_ns(), 9000);
  EXPECT_EQ(control.mean_ns(), 5040.0);
  EXPECT_EQ(control.percentile_ns(50), 5055);  // 5000 lies in the bin [4992, 5055]: its upper edge
  EXPECT_EQ(control.percentile_ns(99), 5055);  // the 99th smallest is still 5000
  EXPECT_EQ(control.percentile_ns(99.5), 9000);
  EXPECT_EQ(control.percentile_ns(100), 9000);

  const TimingStats& monitor = st[static_cast<std::size_t>(Stage::kMonitor)];
  EXPECT_EQ(monitor.count(), 50u);  // marked on even cycles only
  EXPECT_EQ(monitor.last_ns(), 500);
  EXPECT_EQ(monitor.percentile_ns(50), 500);
  const TimingStats& write = st[static_cast<std::size_t>(Stage::kWrite)];
  EXPECT_EQ(write.percentile_ns(50), 64);  // exact below 128 ns
  EXPECT_EQ(write.last_ns(), 64);

  // Whole cycle: odd 8064, even 8564, cycle 50 12564.
  const TimingStats& cycle = exec.stats().cycle;
  EXPECT_EQ(cycle.count(), 100u);
  EXPECT_EQ(cycle.last_ns(), 8064);
  EXPECT_EQ(cycle.min_ns(), 8064);
  EXPECT_EQ(cycle.max_ns(), 12564);
  EXPECT_EQ(cycle.percentile_ns(50), 8127);  // bin [8064, 8127]
  EXPECT_EQ(cycle.percentile_ns(51), 8575);  // bin [8448, 8575]
  EXPECT_EQ(cycle.percentile_ns(100), 12564);
  EXPECT_EQ(exec.stats().overruns, 0u);
}

TEST(TimingStats, BinsAreContiguousAndNarrow) {
  for (int i = 0; i + 1 < TimingStats::kNumBins; ++i) {
    const std::int64_t up = TimingStats::binUpper_ns(i);
    ASSERT_EQ(TimingStats::binIndex(up), i);
    ASSERT_EQ(TimingStats::binIndex(up + 1), i + 1);
    if (i > 0) {
      const std::int64_t width = up - TimingStats::binUpper_ns(i - 1);
      ASSERT_LE(static_cast<double>(width), std::max(1.0, static_cast<double>(up) / 64.0)) << i;
    }
  }
  EXPECT_EQ(TimingStats::binIndex(TimingStats::kMaxBinned_ns), TimingStats::kNumBins - 2);
  EXPECT_EQ(TimingStats::binIndex(TimingStats::kMaxBinned_ns + 1), TimingStats::kNumBins - 1);
  EXPECT_EQ(TimingStats::binIndex(-5), 0);
}

TEST(TimingStats, EdgeCases) {
  TimingStats s;
  EXPECT_EQ(s.count(), 0u);
  EXPECT_EQ(s.percentile_ns(50), 0);
  EXPECT_EQ(s.mean_ns(), 0.0);
  for (int v = 1; v <= 100; ++v) s.add(v);
  EXPECT_EQ(s.percentile_ns(0), 1);
  EXPECT_EQ(s.percentile_ns(50), 50);
  EXPECT_EQ(s.percentile_ns(99), 99);
  EXPECT_EQ(s.percentile_ns(99.9), 100);
  EXPECT_EQ(s.percentile_ns(std::numeric_limits<double>::quiet_NaN()), 1);
  EXPECT_EQ(s.percentile_ns(250), 100);
  s.add(5'000'000'000);  // 5 s: overflow bin
  EXPECT_EQ(s.overflow_count(), 1u);
  EXPECT_EQ(s.max_ns(), 5'000'000'000);
  EXPECT_EQ(s.percentile_ns(100), 5'000'000'000);
  s.add(-7);  // counts as 0
  EXPECT_EQ(s.min_ns(), 0);
  EXPECT_EQ(s.last_ns(), 0);
  s.reset();
  EXPECT_EQ(s.count(), 0u);
  EXPECT_EQ(s.max_ns(), 0);
  EXPECT_EQ(s.binCount(0), 0u);
}

// ---- Watchdog --------------------------------------------------------------------------------------

struct CountingAction final : fw::WatchdogAction {
  std::atomic<int> trips{0};
  void trip() noexcept override { trips.fetch_add(1, std::memory_order_relaxed); }
};

TEST(Watchdog, StalledHeartbeatTripsOnceJustAfterTheTimeout) {
  CountingAction action;
  fw::Watchdog wd(ExecutiveParams{}, action);  // 10 periods
  EXPECT_EQ(wd.timeout_ns(), 10 * kP);
  for (std::int64_t k = 0; k <= 100; ++k) {
    const std::uint64_t heartbeat = static_cast<std::uint64_t>(std::min<std::int64_t>(k, 5));  // stalls after k = 5
    // Last change seen at 5P; 15P is exactly 10 periods later (not more), 16P is more.
    EXPECT_EQ(wd.check(k * kP, heartbeat), k == 16) << k;
    EXPECT_EQ(wd.tripped(), k >= 16) << k;
  }
  EXPECT_EQ(action.trips.load(), 1);
  // Latched: a heartbeat that resumes does not clear it, and nothing trips again.
  for (std::int64_t k = 101; k < 200; ++k) EXPECT_FALSE(wd.check(k * kP, static_cast<std::uint64_t>(k)));
  EXPECT_TRUE(wd.tripped());
  EXPECT_EQ(action.trips.load(), 1);
  wd.reset();
  EXPECT_FALSE(wd.tripped());
}

TEST(Watchdog, LiveExecutiveNeverTrips) {
  hal::SimClock clock;
  std::vector<std::int64_t> work_ns(10000, 20 * kUs);
  work_ns[500] = 900 * kUs;  // a long cycle, but within the 1 ms timeout
  ScriptedWork work(clock, work_ns, 20 * kUs, 10000);
  Executive exec(ExecutiveParams{}, clock, work);
  CountingAction action;
  fw::Watchdog wd(ExecutiveParams{}, action);
  for (int i = 0; i < 10000; ++i) {
    exec.runOnce();
    EXPECT_FALSE(wd.check(clock.now_ns(), exec.heartbeatValue()));
  }
  EXPECT_EQ(action.trips.load(), 0);
  EXPECT_EQ(exec.heartbeatValue(), 10000u);
}

// ---- Parameters ------------------------------------------------------------------------------------

TEST(ExecutiveParams, BadValuesAreRefusedNamingTheKey) {
  struct Case {
    std::function<void(ExecutiveParams&)> change;
    const char* key;
  };
  const Case cases[] = {
      {[](ExecutiveParams& p) { p.period_s = 0.0; }, "period_s"},
      {[](ExecutiveParams& p) { p.period_s = -1e-4; }, "period_s"},
      {[](ExecutiveParams& p) { p.period_s = 0.2; }, "period_s"},
      {[](ExecutiveParams& p) { p.period_s = std::nan(""); }, "period_s"},
      {[](ExecutiveParams& p) { p.period_s = std::numeric_limits<double>::infinity(); }, "period_s"},
      {[](ExecutiveParams& p) { p.overrun_fault_cycles = 0; }, "overrun_fault_cycles"},
      {[](ExecutiveParams& p) { p.overrun_fault_cycles = -3; }, "overrun_fault_cycles"},
      {[](ExecutiveParams& p) { p.watchdog_periods = 1; }, "watchdog_periods"},
  };
  hal::SimClock clock;
  ScriptedWork work(clock, {}, 0, 0);
  CountingAction action;
  std::atomic<std::uint64_t> heartbeat{0};
  for (const Case& c : cases) {
    ExecutiveParams p;
    c.change(p);
    SCOPED_TRACE(c.key);
    try {
      fw::validate(p);
      ADD_FAILURE() << "accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(c.key), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("expected"), std::string::npos) << e.what();
    }
    EXPECT_THROW({ Executive e(p, clock, work); }, std::invalid_argument);
    EXPECT_THROW({ fw::Watchdog w(p, action); }, std::invalid_argument);
    EXPECT_THROW({ hal::WatchdogThread w(p, heartbeat, action); }, std::invalid_argument);
  }
  EXPECT_NO_THROW(fw::validate(ExecutiveParams{}));
  ExecutiveParams edge;
  edge.period_s = 0.1;
  edge.overrun_fault_cycles = 1;
  edge.watchdog_periods = 2;
  EXPECT_NO_THROW(fw::validate(edge));
}

// ---- No allocation ---------------------------------------------------------------------------------

// Stage-marking work whose control stage sometimes overruns, in streaks long enough to raise the
// consecutive-overrun fault, so every branch of runOnce is on the counted path.
class PatternWork final : public fw::CycleWork {
 public:
  explicit PatternWork(hal::SimClock& clock) : clock_(clock) {}
  void cycle(const CycleTiming& t) noexcept override {
    const std::uint64_t c = t.cycle;
    clock_.advance_ns(2 * kUs);
    t.mark(Stage::kRead);
    clock_.advance_ns(3 * kUs);
    t.mark(Stage::kEstimate);
    const bool in_streak = c % 5000 < 12;  // 12 consecutive overruns every 5000 cycles
    clock_.advance_ns(c % 97 == 0 || in_streak ? 180 * kUs : 4 * kUs);
    t.mark(Stage::kControl);
    clock_.advance_ns(kUs);
    t.mark(Stage::kMonitor);
    clock_.advance_ns(kUs);
    t.mark(Stage::kWrite);
    if (t.consecutive_overruns_fault) ++faults;
  }
  std::uint64_t faults = 0;

 private:
  hal::SimClock& clock_;
};

TEST(Executive, RunOnceAllocatesNothingOver100000Cycles) {
  constexpr int kN = 100000;
  hal::SimClock clock;
  std::vector<std::int64_t> late(kN, 0);
  for (int i = 0; i < kN; i += 1013) late[static_cast<std::size_t>(i)] = 150 * kUs;
  clock.setLateWakeups(late);
  PatternWork work(clock);
  Executive exec(ExecutiveParams{}, clock, work);
  CountingAction action;
  fw::Watchdog wd(ExecutiveParams{}, action);
  exec.runOnce();  // the first cycle outside the count (nothing should allocate there either)
  test::CountAllocations count;
  for (int i = 1; i < kN; ++i) {
    exec.runOnce();
    wd.check(clock.now_ns(), exec.heartbeatValue());
  }
  EXPECT_EQ(count.allocations(), 0);
  EXPECT_EQ(count.frees(), 0);
  EXPECT_EQ(exec.stats().cycles, static_cast<std::uint64_t>(kN));
  EXPECT_GT(exec.stats().overruns, 1000u);
  EXPECT_EQ(work.faults, 20u);  // one per streak: cycles 0, 5000, ..., 95000
  EXPECT_EQ(action.trips.load(), 0);
}

// ---- RT set-up (real calls; harmless: the affinity target does not exist) -----------------------

TEST(RtSetup, PermissiveReportsFailuresAndContinues) {
  hal::RtSetupOptions o;
  o.enforce = false;
  o.prefault_heap_bytes = 8u << 20;
  o.fifo_priority = 99;
  o.cpu = 4096;
  hal::RtSetupReport report;
  bool threw = false;
  // On its own thread: the priority (if granted) and the affinity are per thread.
  std::thread th([&] {
    try {
      report = hal::applyRtSetup(o);
    } catch (...) {
      threw = true;
    }
  });
  th.join();
  munlockall();  // leave the test process as it was (mlockall is per process)
  EXPECT_FALSE(threw);
  ASSERT_EQ(report.steps.size(), 6u);
  const hal::RtSetupStep* affinity = report.find("affinity");
  ASSERT_NE(affinity, nullptr);
  EXPECT_FALSE(affinity->skipped);
  EXPECT_FALSE(affinity->ok);
  EXPECT_EQ(affinity->error_number, EINVAL);
  EXPECT_FALSE(report.allOk());
  const std::string text = hal::describe(report);
  std::cout << text;
  EXPECT_NE(text.find("FAILED  CPU affinity to cpu 4096"), std::string::npos);
  for (const char* name : {"malloc tuning", "mlockall", "stack prefault", "heap prefault", "SCHED_FIFO"}) {
    ASSERT_NE(report.find(name), nullptr) << name;
    EXPECT_FALSE(report.find(name)->skipped) << name;
  }
}

TEST(RtSetup, EnforceThrowsNamingTheStepAndValue) {
  hal::RtSetupOptions o;
  o.enforce = true;
  o.tune_malloc = false;
  o.lock_memory = false;
  o.prefault_stack_bytes = 0;
  o.prefault_heap_bytes = 0;
  o.fifo_priority = 0;
  o.cpu = 4096;
  try {
    hal::applyRtSetup(o);
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("affinity"), std::string::npos) << m;
    EXPECT_NE(m.find("4096"), std::string::npos) << m;
    EXPECT_NE(m.find("Invalid argument"), std::string::npos) << m;
  }
  o.cpu = -1;
  o.fifo_priority = 100;  // outside 1..99: refused before any call
  try {
    hal::applyRtSetup(o);
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("SCHED_FIFO priority 100"), std::string::npos) << e.what();
  }
  o.fifo_priority = 0;
  const hal::RtSetupReport nothing = hal::applyRtSetup(o);
  EXPECT_TRUE(nothing.allOk());
  for (const hal::RtSetupStep& s : nothing.steps) EXPECT_TRUE(s.skipped) << s.name;
}

// ---- Wall clock (counts and consistency only; this VM is not real-time) -------------------------

class SpinWork final : public fw::CycleWork {
 public:
  void cycle(const CycleTiming& t) noexcept override {
    for (std::size_t s = 0; s < fw::kNumStages; ++s) {
      for (int k = 0; k < 50; ++k) sink_ = sink_ * 1.0000001 + 1.0;
      t.mark(static_cast<Stage>(s));
    }
    if (!(t.period_measured_s > 0.0)) ++non_positive_periods;
  }
  int non_positive_periods = 0;

 private:
  volatile double sink_ = 0.0;
};

TEST(ExecutiveWallClock, SmokeRun2000CyclesAt100us) {
  constexpr std::uint64_t kN = 2000;
  hal::PosixClock clock;
  SpinWork work;
  Executive exec(ExecutiveParams{}, clock, work);
  hal::RtSetupReport report;
  std::thread rt([&] {
    hal::RtSetupOptions o;
    o.enforce = false;
    o.prefault_heap_bytes = 8u << 20;
    report = hal::applyRtSetup(o);
    exec.runCycles(kN);
  });
  rt.join();
  munlockall();
  std::cout << hal::describe(report);
  const fw::ExecutiveStats& s = exec.stats();
  std::cout << "cycles " << s.cycles << ", overruns " << s.overruns << ", missed " << s.missed_periods
            << ", wake-up latency p50/p99/max us " << s.wakeup_latency.percentile_ns(50) / 1e3 << " / "
            << s.wakeup_latency.percentile_ns(99) / 1e3 << " / " << s.wakeup_latency.max_ns() / 1e3
            << ", cycle p50/max us " << s.cycle.percentile_ns(50) / 1e3 << " / " << s.cycle.max_ns() / 1e3 << '\n';
  EXPECT_EQ(s.cycles, kN);
  EXPECT_EQ(exec.heartbeatValue(), kN);
  EXPECT_EQ(s.cycle.count(), kN);
  EXPECT_EQ(s.wakeup_latency.count(), kN);
  for (const TimingStats& st : s.stage) EXPECT_EQ(st.count(), kN);
  for (const TimingStats* st : {&s.cycle, &s.wakeup_latency}) {
    EXPECT_GE(st->max_ns(), st->percentile_ns(50));
    EXPECT_LE(st->min_ns(), st->percentile_ns(50));
    EXPECT_GE(st->min_ns(), 0);
  }
  EXPECT_LE(s.overruns, kN);
  EXPECT_GE(s.missed_periods, s.overruns);  // every overrun skips at least one deadline
  EXPECT_EQ(work.non_positive_periods, 0);
}

TEST(ExecutiveWallClock, RequestStopFromAnotherThread) {
  hal::PosixClock clock;
  SpinWork work;
  Executive exec(ExecutiveParams{}, clock, work);
  std::thread rt([&] { exec.run(); });
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);  // a hang guard only
  while (exec.heartbeatValue() < 50 && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  exec.requestStop();
  rt.join();
  EXPECT_GE(exec.stats().cycles, 50u);
  EXPECT_EQ(exec.stats().cycles, exec.heartbeatValue());
}

TEST(WatchdogThread, TripsOnceOnAStalledHeartbeat) {
  std::atomic<std::uint64_t> heartbeat{7};  // never advances
  CountingAction action;
  hal::WatchdogThread wt(ExecutiveParams{}, heartbeat, action);
  wt.start();
  EXPECT_TRUE(wt.running());
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);  // a hang guard only
  while (!wt.tripped() && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  EXPECT_TRUE(wt.tripped());
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // more checks, still stalled
  wt.stop();
  EXPECT_FALSE(wt.running());
  EXPECT_EQ(action.trips.load(), 1);
  EXPECT_TRUE(wt.schedulingApplied());  // nothing was requested
}

}  // namespace
}  // namespace tdvdc
