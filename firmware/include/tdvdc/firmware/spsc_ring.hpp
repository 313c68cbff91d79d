// A bounded single-producer/single-consumer ring for handing records from the real-time thread
// to a non-real-time one (telemetry: telemetry.hpp, docs/telemetry.md).
//
// Real-time contract: tryPush() and tryPop() are noexcept, O(1), wait-free, allocation-, lock-
// and syscall-free. The slots are allocated once, in the constructor. When the ring is full,
// tryPush() drops the NEW record and counts it: the producer never waits for the consumer.
//
// Threads: exactly ONE producer thread (tryPush) and ONE consumer thread (tryPop) at a time.
// pushed(), dropped() and size_approx() may be called from any thread.
//
// Indices: head_ (next slot to write, written by the producer only) and tail_ (next slot to
// read, written by the consumer only) count monotonically and are reduced modulo N only to
// address a slot, so full is head - tail == N and empty is head == tail (64 bits: no wrap in
// practice, 58 000 years at 10 kHz). Each index lives on its own cache line with the state only
// its owner writes; each thread keeps a private copy of the other's index (tail_cache_,
// head_cache_) and reloads the shared one only when its copy says full / empty, so in steady
// state the lines are not bounced between cores on every call.
//
// Memory orderings (the slots are plain memory; ownership of a slot moves through the indices):
//   * Producer: writes slot[h], then head_.store(h + 1, RELEASE). Consumer: head_.load(ACQUIRE);
//     if it reads a value > h, the producer's write of slot[h] happens-before the consumer's
//     read of slot[h] (no torn or stale record).
//   * Consumer: reads slot[t], then tail_.store(t + 1, RELEASE). Producer: tail_.load(ACQUIRE)
//     before it decides there is room; if it reads a value > t, the consumer's read of slot[t]
//     happens-before the producer's overwrite of that slot (index t + N).
//   * Each thread loads its OWN index relaxed: it is the only writer, so it sees its last store.
//   * A stale cached index is always conservative: the producer's tail_cache_ <= tail_ makes
//     the ring look fuller, the consumer's head_cache_ <= head_ makes it look emptier; either
//     only triggers a reload, never an unsafe access.
//   * pushed_ and dropped_ have one writer (the producer), which updates them with a relaxed
//     load + store (no read-modify-write on the RT path). They publish nothing: another thread
//     reads a recent value; after it joins the producer (or otherwise synchronises with it) the
//     values are exact, and then pushed() == records popped + dropped() + size_approx().
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <type_traits>

namespace tdvdc::fw {

// What the ring requires of its element type: copied by assignment without allocating, locking
// or throwing, nothing to destroy. True for trivially copyable types; a type that the language
// does not call trivially copyable only because of a user-provided but plain member-wise copy
// (Eigen's fixed-size matrices) may opt in by specialising this (telemetry.hpp does).
template <class T>
inline constexpr bool kSpscRingElement = std::is_trivially_copyable_v<T>;

// Separates the producer's and the consumer's state (x86-64 and most ARMv8 cores: 64 bytes).
inline constexpr std::size_t kCacheLineBytes = 64;

template <class T, std::size_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "SpscRing capacity must be a power of two >= 2");
  static_assert(kSpscRingElement<T>, "SpscRing elements must be trivially copyable (or opt in via kSpscRingElement)");
  static_assert(std::is_trivially_destructible_v<T>, "SpscRing elements must be trivially destructible");
  static_assert(std::is_default_constructible_v<T>, "SpscRing preallocates default-constructed slots");
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "the RT path needs lock-free 64-bit atomics");

 public:
  using value_type = T;
  static constexpr std::size_t kCapacity = N;

  // Allocates the N slots (set-up only; may throw std::bad_alloc).
  SpscRing() : slots_(std::make_unique<T[]>(N)) {}
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  // Producer only. Copies `v` into the ring and returns true, or, if the ring is full, drops it,
  // counts the drop and returns false. Never waits.
  bool tryPush(const T& v) noexcept {
    const std::uint64_t head = head_.load(std::memory_order_relaxed);  // own index
    pushed_.store(pushed_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    if (head - tail_cache_ == N) {
      // Looks full: refresh. ACQUIRE pairs with the consumer's RELEASE store in tryPop(), so its
      // read of the slot we are about to reuse happens-before our write.
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ == N) {
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[head & kMask] = v;
    // RELEASE: publishes the slot written above to the consumer's ACQUIRE load of head_.
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Consumer only. Moves the oldest record into `out` and returns true, or returns false (and
  // leaves `out` alone) if the ring is empty.
  bool tryPop(T& out) noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);  // own index
    if (tail == head_cache_) {
      // Looks empty: refresh. ACQUIRE pairs with the producer's RELEASE store in tryPush(), so
      // the slot's contents written before it are visible here.
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    out = slots_[tail & kMask];
    // RELEASE: our read of the slot happens-before the producer reuses it (its ACQUIRE of tail_).
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  // Any thread. Records offered to tryPush() (accepted + dropped).
  [[nodiscard]] std::uint64_t pushed() const noexcept { return pushed_.load(std::memory_order_relaxed); }
  // Any thread. Records tryPush() dropped because the ring was full.
  [[nodiscard]] std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  // Any thread. Records held, in [0, N]; exact only when neither side is running.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    // tail_ first: head_ never decreases, so the difference cannot go negative.
    const std::uint64_t tail = tail_.load(std::memory_order_acquire);
    const std::uint64_t head = head_.load(std::memory_order_acquire);
    const std::uint64_t n = head - tail;
    return static_cast<std::size_t>(n > N ? N : n);
  }
  [[nodiscard]] static constexpr std::size_t capacity() noexcept { return N; }

 private:
  static constexpr std::uint64_t kMask = N - 1;

  // Read-only after construction (both threads read it): its own line, so no writes share it.
  alignas(kCacheLineBytes) const std::unique_ptr<T[]> slots_;

  // Producer's line: written by the producer only.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> head_{0};
  std::uint64_t tail_cache_ = 0;  // producer's copy of tail_
  std::atomic<std::uint64_t> pushed_{0};
  std::atomic<std::uint64_t> dropped_{0};

  // Consumer's line: written by the consumer only.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> tail_{0};
  std::uint64_t head_cache_ = 0;  // consumer's copy of head_
  // (alignas makes sizeof a multiple of 64, so no neighbouring object shares this line either.)
};

}  // namespace tdvdc::fw
