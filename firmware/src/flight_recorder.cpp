#include "tdvdc/firmware/flight_recorder.hpp"

#include <algorithm>
#include <stdexcept>

namespace tdvdc::fw {

FlightRecorder::FlightRecorder(std::size_t capacity_records) {
  if (capacity_records == 0) throw std::invalid_argument("FlightRecorder: capacity must be at least 1 record");
  records_.resize(capacity_records);
}

void FlightRecorder::record(const CycleRecord& r) noexcept {
  // ACQUIRE: pairs with rearm()'s release, so the consumer's reads and clearing of the ring
  // happen-before this write.
  const std::uint64_t s = state_.load(std::memory_order_acquire);
  if (s == kFrozen) return;

  records_[head_] = r;
  head_ = (head_ + 1 == records_.size()) ? 0 : head_ + 1;
  if (count_ < records_.size()) ++count_;
  recorded_.store(recorded_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);  // single writer

  if (s >= kFreezingBase) {
    const std::uint64_t remaining = s - kFreezingBase;  // records still to take, this one included
    if (remaining <= 1) {
      // RELEASE: publishes this record, head_ and count_ to the consumer's acquire of kFrozen.
      state_.store(kFrozen, std::memory_order_release);
    } else {
      state_.store(s - 1, std::memory_order_relaxed);  // countdown: publishes nothing
    }
  }
}

void FlightRecorder::freeze(std::size_t post_trigger_records) noexcept {
  // Only the producer leaves kRecording, so this load-then-store cannot race with another
  // transition: while the state is not kFrozen the consumer never writes it. ACQUIRE, like
  // record()'s, so a freeze right after a rearm() is ordered after the consumer's clearing.
  if (state_.load(std::memory_order_acquire) != kRecording) return;  // pending or frozen: first trigger wins
  const std::size_t n = std::min(post_trigger_records, records_.size() - 1);
  if (n == 0) {
    // RELEASE: publishes every record written so far to the consumer's acquire of kFrozen.
    state_.store(kFrozen, std::memory_order_release);
  } else {
    state_.store(kFreezingBase + n, std::memory_order_relaxed);  // countdown: publishes nothing
  }
}

bool FlightRecorder::completePendingFreeze() noexcept {
  // Producer only, like freeze(): while the state is freezing(n) the consumer never writes it.
  if (state_.load(std::memory_order_acquire) < kFreezingBase) return false;
  state_.store(kFrozen, std::memory_order_release);  // publishes the records, as in freeze(0)
  return true;
}

bool FlightRecorder::frozen() const noexcept {
  // ACQUIRE: a caller that sees true may read the ring (snapshot() acquires again itself).
  return state_.load(std::memory_order_acquire) == kFrozen;
}

std::size_t FlightRecorder::snapshot(std::vector<CycleRecord>& out) const {
  out.clear();
  // ACQUIRE: pairs with the producer's release store of kFrozen; the ring is ours until rearm().
  if (state_.load(std::memory_order_acquire) != kFrozen) return 0;
  const std::size_t cap = records_.size();
  // Until the ring has wrapped (count_ < cap) the oldest record is slot 0, since rearm() and
  // construction start at head_ = 0; after it, the oldest is the next slot to be overwritten.
  const std::size_t oldest = (count_ < cap) ? 0 : head_;
  out.reserve(count_);
  for (std::size_t i = 0; i < count_; ++i) {
    const std::size_t k = oldest + i;
    out.push_back(records_[k < cap ? k : k - cap]);
  }
  return count_;
}

void FlightRecorder::rearm() noexcept {
  // ACQUIRE: pairs with the producer's release of kFrozen, so its writes of head_/count_
  // happen-before ours below. Not frozen: the ring belongs to the producer; do nothing.
  if (state_.load(std::memory_order_acquire) != kFrozen) return;
  head_ = 0;
  count_ = 0;
  // RELEASE: pairs with record()'s acquire; the clearing above (and every earlier snapshot read
  // on this thread) happens-before the producer's next ring write.
  state_.store(kRecording, std::memory_order_release);
}

}  // namespace tdvdc::fw
