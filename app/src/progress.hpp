// Progress of a long study run (scenario, tune, fault-matrix) on a terminal: one line on stderr,
// rewritten in place ("fault-matrix: 57/182 cases, 1m20s"). Set-up / study side only, never the
// control cycle: workers (parallelFor) count finished items with tick() (an atomic increment, no
// lock, no I/O); one printer thread owned by Progress reads the count and writes the line. Quiet
// (no thread, no output) unless enabled, e.g. when stderr is not a terminal or with --quiet.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <mutex>
#include <string>
#include <thread>

namespace tdvdc::app {

class Progress {
 public:
  // label: "fault-matrix"; unit: "cases". enabled false: tick() only counts.
  Progress(std::string label, std::size_t total, std::string unit, bool enabled);
  ~Progress();  // stops the printer; the last line is "N/N <unit>, <time>" and a newline
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void tick() noexcept { done_.fetch_add(1, std::memory_order_relaxed); }
  [[nodiscard]] std::size_t done() const noexcept { return done_.load(std::memory_order_relaxed); }

  // Whether progress goes to stderr by default: it is a terminal and the user did not say --quiet.
  static bool wanted(bool quiet);
  // "1m20s", "7s", "1h02m": an elapsed time for the progress line.
  static std::string formatElapsed(double seconds);

 private:
  void print(bool final);

  std::string label_, unit_;
  std::size_t total_;
  std::atomic<std::size_t> done_{0};
  double start_s_ = 0.0;
  bool enabled_;
  std::mutex m_;  // for the printer's wake-up only; workers never take it
  std::condition_variable cv_;
  bool stop_ = false;
  std::string last_;  // the line last printed (the printer thread's; rewritten only when it changes)
  std::thread printer_;
};

}  // namespace tdvdc::app
