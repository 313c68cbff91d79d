#include "tdvdc/hal/sim_clock.hpp"

#include <algorithm>
#include <utility>

namespace tdvdc::hal {

void SimClock::sleepUntil_ns(std::int64_t deadline_ns) noexcept {
  const std::int64_t late = sleeps_ < late_ns_.size() ? late_ns_[sleeps_] : 0;
  ++sleeps_;
  now_ns_ = std::max(now_ns_, deadline_ns) + std::max<std::int64_t>(late, 0);
}

void SimClock::advance_ns(std::int64_t dt_ns) noexcept { now_ns_ += std::max<std::int64_t>(dt_ns, 0); }

void SimClock::setLateWakeup(std::uint64_t sleep_index, std::int64_t late_ns) {
  if (sleep_index >= late_ns_.size()) late_ns_.resize(sleep_index + 1, 0);
  late_ns_[sleep_index] = late_ns;
}

void SimClock::setLateWakeups(std::vector<std::int64_t> late_ns_by_sleep) { late_ns_ = std::move(late_ns_by_sleep); }

}  // namespace tdvdc::hal
