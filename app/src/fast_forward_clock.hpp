// A clock that runs at real speed but never sleeps: now_ns() is CLOCK_MONOTONIC plus all the time
// sleepUntil_ns() skipped, and sleepUntil_ns() jumps straight to its deadline. The executive on
// this clock therefore runs back to back with a perfect schedule (wake-up = deadline, the
// measured period = the nominal one while a cycle fits in it) while every stage and cycle is
// timed on the real clock: tdvdc-bench's "cycle_us" over 10^6 cycles without waiting 100 s.
#pragma once

#include <cstdint>

#include "tdvdc/firmware/executive.hpp"
#include "tdvdc/hal/posix_clock.hpp"

namespace tdvdc::app {

class FastForwardClock final : public fw::MonotonicClock {
 public:
  std::int64_t now_ns() noexcept override { return real_.now_ns() + skipped_ns_; }
  void sleepUntil_ns(std::int64_t deadline_ns) noexcept override {
    const std::int64_t now = now_ns();
    if (deadline_ns > now) skipped_ns_ += deadline_ns - now;
  }
  // Between cycles: the real time from pause() to resume() is taken out of now_ns() (still
  // monotonic), so a benchmark can give the CPU back without the loop seeing a late wake-up.
  void pause() noexcept { paused_at_ns_ = real_.now_ns(); }
  void resume() noexcept { skipped_ns_ -= real_.now_ns() - paused_at_ns_; }

 private:
  hal::PosixClock real_;
  std::int64_t skipped_ns_ = 0;
  std::int64_t paused_at_ns_ = 0;
};

}  // namespace tdvdc::app
