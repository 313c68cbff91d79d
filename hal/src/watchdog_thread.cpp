#include "tdvdc/hal/watchdog_thread.hpp"

#include <pthread.h>
#include <sched.h>

#include <stdexcept>

#include "tdvdc/hal/posix_clock.hpp"

namespace tdvdc::hal {

WatchdogThread::WatchdogThread(const fw::ExecutiveParams& params, const std::atomic<std::uint64_t>& heartbeat,
                               fw::WatchdogAction& action, WatchdogThreadOptions options)
    : watchdog_(params, action), period_ns_(fw::period_ns(params)), heartbeat_(heartbeat), options_(options) {}

WatchdogThread::~WatchdogThread() { stop(); }

void WatchdogThread::start() {
  if (thread_.joinable()) throw std::logic_error("WatchdogThread::start: already running");
  stop_.store(false, std::memory_order_release);
  tripped_.store(false, std::memory_order_release);
  watchdog_.reset();  // only this thread touches watchdog_ while no loop runs
  thread_ = std::thread([this] { loop(); });
}

void WatchdogThread::stop() noexcept {
  stop_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
}

void WatchdogThread::loop() noexcept {
  bool sched_ok = true;
  if (options_.fifo_priority != 0) {
    sched_param sp{};
    sp.sched_priority = options_.fifo_priority;
    sched_ok = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0 && sched_ok;
  }
  if (options_.cpu >= 0 && options_.cpu < CPU_SETSIZE) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<unsigned>(options_.cpu), &set);
    sched_ok = pthread_setaffinity_np(pthread_self(), sizeof(set), &set) == 0 && sched_ok;
  } else if (options_.cpu != -1) {
    sched_ok = false;
  } else if (options_.cpu_mask != 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (unsigned i = 0; i < 64 && i < CPU_SETSIZE; ++i) {
      if ((options_.cpu_mask >> i) & 1u) CPU_SET(i, &set);
    }
    sched_ok = pthread_setaffinity_np(pthread_self(), sizeof(set), &set) == 0 && sched_ok;
  }
  sched_ok_.store(sched_ok, std::memory_order_release);

  PosixClock clock;
  std::int64_t deadline = clock.now_ns();
  while (!stop_.load(std::memory_order_acquire)) {
    const std::int64_t now = clock.now_ns();
    // The acquire pairs with the executive's release store of the heartbeat.
    if (watchdog_.check(now, heartbeat_.load(std::memory_order_acquire))) {
      tripped_.store(true, std::memory_order_release);
    }
    deadline += period_ns_;
    // Fell behind (a check or a wake-up took longer than a period): the next check is a whole
    // period from now, never "at once". At SCHED_FIFO a deadline already past would not block,
    // and a thread that never blocks starves every thread below it on its CPU: the loop whose
    // heartbeat it watches, and whatever that loop waits for.
    const std::int64_t after = clock.now_ns();
    if (deadline <= after) deadline = after + period_ns_;
    clock.sleepUntil_ns(deadline);
  }
}

}  // namespace tdvdc::hal
