#include "tdvdc/hal/posix_clock.hpp"

#include <cerrno>
#include <ctime>

namespace tdvdc::hal {

namespace {
constexpr std::int64_t kNsPerS = 1000000000;
}

std::int64_t PosixClock::now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);  // cannot fail for CLOCK_MONOTONIC with a valid pointer
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

void PosixClock::sleepUntil_ns(std::int64_t deadline_ns) noexcept {
  if (deadline_ns < 0) deadline_ns = 0;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerS);
  // Absolute deadline: after a signal the same deadline is simply retried (no remainder to carry).
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace tdvdc::hal
