// fw::MonotonicClock on the real OS: CLOCK_MONOTONIC (never steps with NTP or settimeofday) and
// absolute-deadline sleeps, so the schedule does not drift by the time spent computing the delay.
#pragma once

#include <cstdint>

#include "tdvdc/firmware/executive.hpp"

namespace tdvdc::hal {

class PosixClock final : public fw::MonotonicClock {
 public:
  std::int64_t now_ns() noexcept override;                         // clock_gettime(CLOCK_MONOTONIC)
  void sleepUntil_ns(std::int64_t deadline_ns) noexcept override;  // clock_nanosleep(TIMER_ABSTIME), EINTR retried
};

}  // namespace tdvdc::hal
