// A simulated fw::MonotonicClock for exact, deterministic tests of the executive: time moves only
// when told. sleepUntil_ns() jumps to max(now, deadline) plus the lateness configured for that
// sleep (the n-th call, 0-based, is the n-th cycle's wake-up); advance_ns() lets a fake work
// "take" its execution time. Configure before the run (may allocate); the run itself allocates
// nothing. One thread.
#pragma once

#include <cstdint>
#include <vector>

#include "tdvdc/firmware/executive.hpp"

namespace tdvdc::hal {

class SimClock final : public fw::MonotonicClock {
 public:
  explicit SimClock(std::int64_t start_ns = 0) noexcept : now_ns_(start_ns) {}

  std::int64_t now_ns() noexcept override { return now_ns_; }
  void sleepUntil_ns(std::int64_t deadline_ns) noexcept override;

  void advance_ns(std::int64_t dt_ns) noexcept;  // dt_ns < 0 counts as 0 (monotonic)
  // The wake-up of sleep number `sleep_index` comes late_ns (>= 0) after its deadline.
  void setLateWakeup(std::uint64_t sleep_index, std::int64_t late_ns);
  void setLateWakeups(std::vector<std::int64_t> late_ns_by_sleep);  // index = sleep number
  [[nodiscard]] std::uint64_t sleeps() const noexcept { return sleeps_; }

 private:
  std::int64_t now_ns_;
  std::uint64_t sleeps_ = 0;
  std::vector<std::int64_t> late_ns_;
};

}  // namespace tdvdc::hal
