#include "progress.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <system_error>

namespace tdvdc::app {

namespace {

double nowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

Progress::Progress(std::string label, std::size_t total, std::string unit, bool enabled)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), start_s_(nowSeconds()), enabled_(enabled) {
  if (!enabled_) return;
  try {
    printer_ = std::thread([this] {
      std::unique_lock<std::mutex> lock(m_);
      // Four updates a second: smooth enough, and a negligible cost beside the runs themselves.
      while (!cv_.wait_for(lock, std::chrono::milliseconds(250), [this] { return stop_; })) print(false);
    });
  } catch (const std::system_error&) {
    enabled_ = false;  // no thread to spare (resource limits): no progress line, the run goes on
  }
}

Progress::~Progress() {
  if (!enabled_) return;
  {
    const std::lock_guard<std::mutex> lock(m_);
    stop_ = true;
  }
  cv_.notify_one();
  printer_.join();
  print(true);
}

bool Progress::wanted(bool quiet) { return !quiet && ::isatty(STDERR_FILENO) == 1; }

std::string Progress::formatElapsed(double seconds) {
  const long s = static_cast<long>(seconds);
  char b[32];
  if (s >= 3600) {
    std::snprintf(b, sizeof b, "%ldh%02ldm", s / 3600, (s % 3600) / 60);
  } else if (s >= 60) {
    std::snprintf(b, sizeof b, "%ldm%02lds", s / 60, s % 60);
  } else {
    std::snprintf(b, sizeof b, "%lds", s);
  }
  return b;
}

void Progress::print(bool final) {
  char line[256];
  std::snprintf(line, sizeof line, "%s: %zu/%zu %s, %s", label_.c_str(), done(), total_, unit_.c_str(),
                formatElapsed(nowSeconds() - start_s_).c_str());
  if (!final && last_ == line) return;
  last_ = line;
  // \r and "erase to end of line" (ESC [ K): the line is rewritten in place.
  std::fprintf(stderr, "\r%s\x1b[K%s", line, final ? "\n" : "");
  std::fflush(stderr);
}

}  // namespace tdvdc::app
