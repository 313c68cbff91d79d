// The SPSC ring (firmware/include/tdvdc/firmware/spsc_ring.hpp): order and content, the drop
// policy and its counter, wrap-around, no allocation on push/pop, and a two-thread stress test
// that is meant to be run under the tsan preset too (it exercises every acquire/release pair).
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <thread>

#include "alloc_counter.hpp"
#include "tdvdc/firmware/spsc_ring.hpp"

namespace tdvdc {
namespace {

// Every field derives from seq, so a torn, stale or misplaced copy shows.
struct Item {
  std::uint64_t seq = 0;
  std::uint64_t not_seq = 0;
  double half = 0.0;
  std::array<std::uint32_t, 10> payload{};
};

Item makeItem(std::uint64_t seq) {
  Item it;
  it.seq = seq;
  it.not_seq = ~seq;
  it.half = 0.5 * static_cast<double>(seq);
  for (std::size_t i = 0; i < it.payload.size(); ++i) it.payload[i] = static_cast<std::uint32_t>(seq * 31 + i);
  return it;
}

// True if every field agrees with it.seq.
bool intact(const Item& it) {
  if (it.not_seq != ~it.seq || it.half != 0.5 * static_cast<double>(it.seq)) return false;
  for (std::size_t i = 0; i < it.payload.size(); ++i) {
    if (it.payload[i] != static_cast<std::uint32_t>(it.seq * 31 + i)) return false;
  }
  return true;
}

static_assert(sizeof(fw::SpscRing<Item, 4>) % fw::kCacheLineBytes == 0);
static_assert(alignof(fw::SpscRing<Item, 4>) == fw::kCacheLineBytes);

TEST(SpscRing, PreservesOrderAndContent) {
  fw::SpscRing<Item, 8> ring;
  EXPECT_EQ(ring.capacity(), 8u);
  Item out = makeItem(999);
  EXPECT_FALSE(ring.tryPop(out));
  EXPECT_EQ(out.seq, 999u);  // untouched when empty
  for (std::uint64_t k = 0; k < 5; ++k) EXPECT_TRUE(ring.tryPush(makeItem(k)));
  EXPECT_EQ(ring.size_approx(), 5u);
  for (std::uint64_t k = 0; k < 5; ++k) {
    ASSERT_TRUE(ring.tryPop(out));
    EXPECT_EQ(out.seq, k);
    EXPECT_TRUE(intact(out));
  }
  EXPECT_FALSE(ring.tryPop(out));
  EXPECT_EQ(ring.size_approx(), 0u);
  EXPECT_EQ(ring.pushed(), 5u);
  EXPECT_EQ(ring.dropped(), 0u);
}

TEST(SpscRing, FullRingDropsTheNewRecordAndCountsExactly) {
  fw::SpscRing<Item, 16> ring;
  for (std::uint64_t k = 0; k < 16; ++k) EXPECT_TRUE(ring.tryPush(makeItem(k)));
  for (std::uint64_t k = 16; k < 26; ++k) EXPECT_FALSE(ring.tryPush(makeItem(k)));
  EXPECT_EQ(ring.dropped(), 10u);
  EXPECT_EQ(ring.pushed(), 26u);
  EXPECT_EQ(ring.size_approx(), 16u);
  Item out;
  ASSERT_TRUE(ring.tryPop(out));
  EXPECT_EQ(out.seq, 0u);
  EXPECT_TRUE(ring.tryPush(makeItem(100)));   // one slot free again
  EXPECT_FALSE(ring.tryPush(makeItem(101)));  // and full again
  EXPECT_EQ(ring.dropped(), 11u);
  for (std::uint64_t k = 1; k < 16; ++k) {  // the oldest survive; the dropped ones never appear
    ASSERT_TRUE(ring.tryPop(out));
    EXPECT_EQ(out.seq, k);
  }
  ASSERT_TRUE(ring.tryPop(out));
  EXPECT_EQ(out.seq, 100u);
  EXPECT_FALSE(ring.tryPop(out));
  EXPECT_EQ(ring.pushed(), 28u);
}

TEST(SpscRing, WrapsAroundManyTimes) {
  fw::SpscRing<Item, 8> ring;
  std::uint64_t next_push = 0, next_pop = 0;
  Item out;
  for (int round = 0; round < 20000; ++round) {
    const int batch = 1 + round % 8;  // 1..8, with a varying leftover: every fill level and slot offset
    while (ring.size_approx() > static_cast<std::size_t>(8 - batch)) {
      ASSERT_TRUE(ring.tryPop(out));
      ASSERT_EQ(out.seq, next_pop++);
    }
    for (int i = 0; i < batch; ++i) ASSERT_TRUE(ring.tryPush(makeItem(next_push++)));
    const int take = round % 3 == 0 ? batch : batch / 2;
    for (int i = 0; i < take; ++i) {
      ASSERT_TRUE(ring.tryPop(out));
      ASSERT_EQ(out.seq, next_pop++);
      ASSERT_TRUE(intact(out));
    }
  }
  while (ring.tryPop(out)) ASSERT_EQ(out.seq, next_pop++);
  EXPECT_EQ(next_pop, next_push);
  EXPECT_GT(next_push, 10000u * 8u);  // the indices wrapped >10 000 times
  EXPECT_EQ(ring.dropped(), 0u);
}

TEST(SpscRing, PushAndPopAllocateNothing) {
  auto ring = std::make_unique<fw::SpscRing<Item, 64>>();  // the one allocation, before counting
  Item out;
  long allocations = 0;
  {
    test::CountAllocations count;
    for (std::uint64_t k = 0; k < 100000; ++k) {
      ring->tryPush(makeItem(k));  // fills, then drops (both paths)
      if (k % 3 == 0) ring->tryPop(out);
    }
    while (ring->tryPop(out)) {
    }
    allocations = count.allocations();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(ring->dropped(), 0u);
}

// Both threads wait here until the other has started, so they really overlap.
void meetAtStart(std::atomic<int>& ready) {
  ready.fetch_add(1, std::memory_order_acq_rel);
  while (ready.load(std::memory_order_acquire) < 2) std::this_thread::yield();
}

// One producer as fast as it can, one consumer: every record popped is intact and in order, and
// popped + dropped == pushed. Under ThreadSanitizer this also checks the orderings: a missing
// release/acquire on either index shows up as a data race on the slots.
TEST(SpscRing, TwoThreadStress) {
  constexpr std::uint64_t kRecords = 2'000'000;
  auto ring = std::make_unique<fw::SpscRing<Item, 1024>>();
  std::atomic<bool> producer_done{false};
  std::atomic<int> ready{0};
  std::uint64_t accepted = 0;

  std::thread producer([&] {
    meetAtStart(ready);
    for (std::uint64_t k = 0; k < kRecords; ++k) {
      if (ring->tryPush(makeItem(k))) ++accepted;
    }
    producer_done.store(true, std::memory_order_release);
  });

  meetAtStart(ready);
  std::uint64_t popped = 0, bad = 0, out_of_order = 0;
  std::uint64_t last = 0;
  bool first = true;
  Item out;
  for (;;) {
    // Read the flag first: if it was set, every push is visible to the drain below.
    const bool done = producer_done.load(std::memory_order_acquire);
    bool any = false;
    while (ring->tryPop(out)) {
      any = true;
      ++popped;
      if (!intact(out)) ++bad;
      if (!first && out.seq <= last) ++out_of_order;
      last = out.seq;
      first = false;
    }
    if (done && !any) break;
    if (!any) std::this_thread::yield();
  }
  producer.join();

  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(ring->pushed(), kRecords);
  EXPECT_EQ(popped + ring->dropped(), ring->pushed());
  EXPECT_EQ(popped, accepted);
  EXPECT_GT(popped, 0u);
  EXPECT_EQ(ring->size_approx(), 0u);
  std::printf("stress: %llu pushed, %llu popped, %llu dropped\n", static_cast<unsigned long long>(ring->pushed()),
              static_cast<unsigned long long>(popped), static_cast<unsigned long long>(ring->dropped()));
}

// The same with a producer that retries a dropped record until it goes in: all 2 000 000 arrive,
// exactly once and in order, through ~2000 reuses of every slot of a small ring while it is
// full (the producer waits on the consumer's tail_) and empty (the consumer on head_).
TEST(SpscRing, TwoThreadStressLossless) {
  constexpr std::uint64_t kRecords = 2'000'000;
  auto ring = std::make_unique<fw::SpscRing<Item, 1024>>();
  std::atomic<int> ready{0};
  std::thread producer([&] {
    meetAtStart(ready);
    for (std::uint64_t k = 0; k < kRecords; ++k) {
      while (!ring->tryPush(makeItem(k))) std::this_thread::yield();  // the machine may have one free core
    }
  });
  meetAtStart(ready);
  std::uint64_t next = 0, bad = 0;
  Item out;
  while (next < kRecords) {
    if (!ring->tryPop(out)) {
      std::this_thread::yield();
      continue;
    }
    if (out.seq != next || !intact(out)) ++bad;
    next = out.seq + 1;
  }
  producer.join();
  EXPECT_EQ(bad, 0u);
  EXPECT_FALSE(ring->tryPop(out));
  EXPECT_EQ(ring->pushed() - ring->dropped(), kRecords);  // every retry counted as a drop
  std::printf("lossless stress: %llu records, %llu retries\n", static_cast<unsigned long long>(kRecords),
              static_cast<unsigned long long>(ring->dropped()));
}

}  // namespace
}  // namespace tdvdc
