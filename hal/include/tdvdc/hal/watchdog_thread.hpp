// The software watchdog's thread: every period it checks a fw::Watchdog against the executive's
// heartbeat on a PosixClock (absolute deadlines). When the heartbeat has not changed for more than
// watchdog_periods periods (as seen by one of these checks, one period apart), the watchdog
// calls its fw::WatchdogAction::trip() once, from THIS thread, and stays tripped until the next
// start(). This thread never touches the bus: what a trip does is the action's business (tdvdc
// run's RtCycle sets a flag, and its real-time thread's write stage then commands zero torque,
// drive disabled and brake on to every drive).
//
// Priority: a runaway SCHED_FIFO loop starves every thread below it on its CPU, so in production
// the watchdog must run above the loop's priority (fifo_priority) or on another CPU (cpu).
#pragma once

#include <atomic>
#include <cstdint>
#include <thread>

#include "tdvdc/firmware/executive.hpp"

namespace tdvdc::hal {

struct WatchdogThreadOptions {
  int fifo_priority = 0;  // 0: inherit the creator's policy; else SCHED_FIFO at this priority
  int cpu = -1;           // -1: no affinity (unless cpu_mask)
  // With cpu == -1: the CPUs (bit i = CPU i, 0..63) the thread may run on; 0 = inherit. tdvdc run
  // gives it every CPU the process had except the loop's, so the check never preempts the loop.
  std::uint64_t cpu_mask = 0;
};

class WatchdogThread {
 public:
  // Validates params (throws std::invalid_argument). heartbeat and action must outlive the thread.
  WatchdogThread(const fw::ExecutiveParams& params, const std::atomic<std::uint64_t>& heartbeat,
                 fw::WatchdogAction& action, WatchdogThreadOptions options = {});
  ~WatchdogThread();  // stop()
  WatchdogThread(const WatchdogThread&) = delete;
  WatchdogThread& operator=(const WatchdogThread&) = delete;

  // Starts checking (the first check arms the watchdog with the current heartbeat). Throws
  // std::logic_error if running, std::system_error if the thread cannot be created.
  void start();
  void stop() noexcept;  // returns within about one period
  [[nodiscard]] bool running() const noexcept { return thread_.joinable(); }
  [[nodiscard]] bool tripped() const noexcept { return tripped_.load(std::memory_order_acquire); }
  // Whether the options' priority / affinity were applied inside the thread (false if refused).
  [[nodiscard]] bool schedulingApplied() const noexcept { return sched_ok_.load(std::memory_order_acquire); }

 private:
  void loop() noexcept;

  fw::Watchdog watchdog_;
  std::int64_t period_ns_;
  const std::atomic<std::uint64_t>& heartbeat_;
  WatchdogThreadOptions options_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> tripped_{false};
  std::atomic<bool> sched_ok_{false};
  std::thread thread_;
};

}  // namespace tdvdc::hal
