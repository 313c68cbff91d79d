// Set-up / study side only (not the real-time path): runs fn(i) for every i in [0, n) on up to
// hardware_concurrency() threads, item i on thread i % threads. Every item runs even if another
// throws; the first exception (lowest i) is rethrown once all threads have joined, so a failing
// run neither terminates the process nor hides behind the others.
#pragma once

#include <algorithm>
#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

namespace tdvdc::app {

template <typename Fn>
void parallelFor(std::size_t n, Fn&& fn) {
  const std::size_t threads = std::max<std::size_t>(1, std::min<std::size_t>(std::thread::hardware_concurrency(), n));
  std::vector<std::exception_ptr> errors(n);  // one slot per item: no sharing between threads
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (std::size_t w = 0; w < threads; ++w) {
    pool.emplace_back([&, w] {
      for (std::size_t i = w; i < n; i += threads) {
        try {
          fn(i);
        } catch (...) {
          errors[i] = std::current_exception();
        }
      }
    });
  }
  for (auto& t : pool) t.join();
  for (const auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace tdvdc::app
