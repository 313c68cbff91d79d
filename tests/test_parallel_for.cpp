// app::parallelFor, the worker pool behind `tdvdc scenario`, `tune` and `fault-matrix`: every
// item runs exactly once, and a throwing item neither stops the others nor goes unreported.
#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

#include "parallel_for.hpp"

namespace tdvdc {
namespace {

TEST(ParallelFor, RunsEveryItemOnce) {
  for (std::size_t n : {0u, 1u, 2u, 7u, 100u}) {
    std::vector<std::atomic<int>> runs(n);
    app::parallelFor(n, [&](std::size_t i) { runs[i].fetch_add(1); });
    for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(runs[i].load(), 1) << "n = " << n << ", item " << i;
  }
}

TEST(ParallelFor, RethrowsTheFirstFailureAfterEveryItemRan) {
  constexpr std::size_t kN = 20;
  std::vector<std::atomic<int>> runs(kN);
  try {
    app::parallelFor(kN, [&](std::size_t i) {
      runs[i].fetch_add(1);
      if (i == 5 || i == 13) throw std::runtime_error("item " + std::to_string(i));
    });
    FAIL() << "nothing was rethrown";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "item 5");  // the lowest failing item, whichever thread finished first
  }
  for (std::size_t i = 0; i < kN; ++i) EXPECT_EQ(runs[i].load(), 1) << "item " << i;
}

}  // namespace
}  // namespace tdvdc
