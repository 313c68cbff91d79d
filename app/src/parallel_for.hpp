// Set-up / study side only (not the real-time path): runs fn(i) for every i in [0, n) on up to
// hardware_concurrency() threads (or max_threads, if > 0), item i on thread i % threads (the calling thread takes the
// strides of threads that could not be started). Every item runs even if another throws; the
// first exception (lowest i) is rethrown once all threads have joined, so a failing run neither
// terminates the process nor hides behind the others.
#pragma once

#include <algorithm>
#include <cstddef>
#include <exception>
#include <system_error>
#include <thread>
#include <vector>

namespace tdvdc::app {

template <typename Fn>
void parallelFor(std::size_t n, Fn&& fn, std::size_t max_threads = 0) {
  if (n == 0) return;
  const std::size_t cores = max_threads > 0 ? max_threads : std::thread::hardware_concurrency();
  const std::size_t threads = std::max<std::size_t>(1, std::min<std::size_t>(cores, n));
  std::vector<std::exception_ptr> errors(n);  // one slot per item: no sharing between threads
  const auto stride = [&](std::size_t w) {
    for (std::size_t i = w; i < n; i += threads) {
      try {
        fn(i);
      } catch (...) {
        errors[i] = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(threads);
  std::size_t w = 0;
  for (; w < threads; ++w) {
    try {
      pool.emplace_back(stride, w);
    } catch (const std::system_error&) {
      break;  // no more threads (resource limits): this thread takes the remaining strides
    }
  }
  for (; w < threads; ++w) stride(w);
  for (auto& t : pool) t.join();
  for (const auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace tdvdc::app
