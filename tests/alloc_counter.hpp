// Counts heap allocations (malloc, calloc, realloc, aligned_alloc, posix_memalign, memalign and
// everything built on them: operator new, Eigen's aligned_malloc, std containers) while a
// CountAllocations scope is alive on the current thread. Linked into the tests that prove the
// real-time path allocates nothing. The interposer lives in alloc_counter.cpp.
#pragma once

namespace tdvdc::test {

class CountAllocations {
 public:
  CountAllocations();
  ~CountAllocations();
  CountAllocations(const CountAllocations&) = delete;
  CountAllocations& operator=(const CountAllocations&) = delete;
  // Allocations (and frees) made on this thread since the scope began.
  [[nodiscard]] long allocations() const;
  [[nodiscard]] long frees() const;

 private:
  long alloc_start_;
  long free_start_;
};

}  // namespace tdvdc::test
