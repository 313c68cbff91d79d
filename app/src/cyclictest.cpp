#include "cyclictest.hpp"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>

extern char** environ;

namespace tdvdc::bench {
namespace {

// Histogram range passed to -h: 100 periods at 10 kHz. Latencies beyond it are still counted
// (as overflows) and in the max, only a percentile there cannot be resolved.
constexpr int kHistogramRange_us = 10000;

// Nearest rank (1-based) of the num/den quantile of n samples, in integers so that e.g. 0.99 * 100
// cannot round up to 100.
long nearestRank(long n, long num, long den) { return std::max(1L, (n * num + den - 1) / den); }

void setError(std::string* error, const std::string& what) {
  if (error != nullptr) *error = what;
}

// The last few lines of a command's output, to put into an error message.
std::string tail(const std::string& s, std::size_t max_chars = 600) {
  return s.size() <= max_chars ? s : "..." + s.substr(s.size() - max_chars);
}

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

std::vector<long> numbersAfter(const std::string& line, std::size_t pos) {
  std::istringstream in(line.substr(pos));
  std::vector<long> v;
  long x = 0;
  while (in >> x) v.push_back(x);
  return v;
}

}  // namespace

LatencyStats latencyFromSamples(std::vector<double> us) {
  LatencyStats s;
  s.samples = static_cast<long>(us.size());
  if (us.empty()) return s;
  std::sort(us.begin(), us.end());
  s.p50_us = us[static_cast<std::size_t>(nearestRank(s.samples, 50, 100) - 1)];
  s.p99_us = us[static_cast<std::size_t>(nearestRank(s.samples, 99, 100) - 1)];
  s.max_us = us.back();
  return s;
}

long LatencyHistogram::samples() const {
  long n = overflows;
  for (const long c : count_by_us) n += c;
  return n;
}

void addHistogram(LatencyHistogram& into, const LatencyHistogram& h) {
  if (into.count_by_us.size() < h.count_by_us.size()) into.count_by_us.resize(h.count_by_us.size(), 0);
  for (std::size_t k = 0; k < h.count_by_us.size(); ++k) into.count_by_us[k] += h.count_by_us[k];
  into.overflows += h.overflows;
  into.max_us = std::max(into.max_us, h.max_us);
}

std::optional<LatencyHistogram> parseCyclictestOutput(const std::string& output, std::string* error) {
  // Far beyond any -h range we pass: a bin above it is not cyclictest's histogram.
  constexpr long kMaxBin_us = 1000000;
  LatencyHistogram h;
  long total = -1;
  bool any_bin = false;
  std::istringstream in(output);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (startsWith(line, "# Total:")) {
      total = 0;
      for (long c : numbersAfter(line, std::strlen("# Total:"))) total += c;
    } else if (startsWith(line, "# Histogram Overflows:")) {
      for (long c : numbersAfter(line, std::strlen("# Histogram Overflows:"))) h.overflows += c;
    } else if (startsWith(line, "# Max Latencies:")) {
      for (long m : numbersAfter(line, std::strlen("# Max Latencies:"))) h.max_us = std::max(h.max_us, m);
    } else if (!line.empty() && std::isdigit(static_cast<unsigned char>(line[0])) != 0) {
      const std::vector<long> v = numbersAfter(line, 0);
      if (v.size() < 2 || v[0] < 0 || v[0] > kMaxBin_us) continue;
      long count = 0;
      for (std::size_t k = 1; k < v.size(); ++k) count += v[k];
      const auto bin = static_cast<std::size_t>(v[0]);
      if (h.count_by_us.size() <= bin) h.count_by_us.resize(bin + 1, 0);
      h.count_by_us[bin] += count;
      any_bin = true;
    }
  }
  if (!any_bin || h.max_us < 0) {
    setError(error, "no latency histogram in cyclictest's output:\n" + tail(output));
    return std::nullopt;
  }
  const long in_range = h.samples() - h.overflows;
  if (total >= 0 && total != in_range) {  // cut-off output
    setError(error, "cyclictest's histogram holds " + std::to_string(in_range) + " samples, its total says " +
                        std::to_string(total) + ":\n" + tail(output));
    return std::nullopt;
  }
  return h;
}

std::optional<LatencyStats> latencyFromHistogram(const LatencyHistogram& h, std::string* error) {
  LatencyStats s;
  s.samples = h.samples();  // "# Total:" leaves the overflows out; they are samples all the same
  if (s.samples == 0) {
    setError(error, "cyclictest's histogram is empty");
    return std::nullopt;
  }
  auto at_rank = [&](long rank, const char* name, double& out) {
    long cum = 0;
    for (std::size_t k = 0; k < h.count_by_us.size(); ++k) {
      cum += h.count_by_us[k];
      if (cum >= rank) {
        out = static_cast<double>(k);
        return true;
      }
    }
    setError(error, std::string("cyclictest ") + name + " lies beyond its histogram range (" +
                        std::to_string(h.overflows) + " of " + std::to_string(s.samples) +
                        " samples overflowed; max " + std::to_string(h.max_us) + " us)");
    return false;
  };
  if (!at_rank(nearestRank(s.samples, 50, 100), "p50", s.p50_us)) return std::nullopt;
  if (!at_rank(nearestRank(s.samples, 99, 100), "p99", s.p99_us)) return std::nullopt;
  s.max_us = static_cast<double>(h.max_us);
  return s;
}

std::optional<LatencyStats> parseCyclictestHistogram(const std::string& output, std::string* error) {
  const std::optional<LatencyHistogram> h = parseCyclictestOutput(output, error);
  if (!h) return std::nullopt;
  std::string stats_error;
  std::optional<LatencyStats> s = latencyFromHistogram(*h, &stats_error);
  if (!s) setError(error, stats_error + (h->samples() == 0 ? ":\n" + tail(output) : ""));
  return s;
}

std::optional<LatencyHistogram> runCyclictestHistogram(double seconds, int interval_us, int priority,
                                                       std::string* error) {
  if (!(seconds > 0.0) || interval_us <= 0 || priority < 1 || priority > 99) {
    setError(error, "cyclictest: bad arguments (seconds > 0, interval_us > 0, priority 1..99)");
    return std::nullopt;
  }
  const long loops = std::max(1L, std::lround(seconds * 1e6 / interval_us));
  std::vector<std::string> args = {"cyclictest",
                                   "-m",
                                   "-p" + std::to_string(priority),
                                   "-i" + std::to_string(interval_us),
                                   "-l" + std::to_string(loops),
                                   "-q",
                                   "-h" + std::to_string(kHistogramRange_us)};
  std::string command;
  for (const auto& a : args) command.append(command.empty() ? "" : " ").append(a);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  int fd[2];
  if (pipe(fd) != 0) {
    setError(error, std::string("cyclictest: pipe: ") + std::strerror(errno));
    return std::nullopt;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addclose(&actions, fd[0]);
  posix_spawn_file_actions_adddup2(&actions, fd[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, fd[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, fd[1]);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "cyclictest", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(fd[1]);
  if (rc != 0) {
    close(fd[0]);
    setError(error, rc == ENOENT ? "cyclictest not found on PATH (Debian package rt-tests; "
                                   "toolchain/bootstrap.sh installs it)"
                                 : std::string("cannot run cyclictest: ") + std::strerror(rc));
    return std::nullopt;
  }
  std::string output;
  char buf[4096];
  for (;;) {
    const ssize_t n = read(fd[0], buf, sizeof buf);
    if (n > 0) {
      output.append(buf, static_cast<std::size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  close(fd[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    setError(error, "`" + command + "` failed (" +
                        (WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                           : "killed by signal " + std::to_string(WTERMSIG(status))) +
                        "):\n" + tail(output));
    return std::nullopt;
  }
  std::string parse_error;
  std::optional<LatencyHistogram> h = parseCyclictestOutput(output, &parse_error);
  if (!h) {
    setError(error, "`" + command + "`: " + parse_error);
    return std::nullopt;
  }
  // A short count would mean cyclictest stopped early (it exits 0 on some failures, e.g. a bad option).
  if (h->samples() != loops) {
    setError(error, "`" + command + "` reported " + std::to_string(h->samples()) + " samples, expected " +
                        std::to_string(loops) + ":\n" + tail(output));
    return std::nullopt;
  }
  return h;
}

std::optional<LatencyStats> runCyclictest(double seconds, int interval_us, int priority, std::string* error) {
  const std::optional<LatencyHistogram> h = runCyclictestHistogram(seconds, interval_us, priority, error);
  if (!h) return std::nullopt;
  std::string stats_error;
  std::optional<LatencyStats> s = latencyFromHistogram(*h, &stats_error);
  if (!s) setError(error, stats_error);
  return s;
}

}  // namespace tdvdc::bench
