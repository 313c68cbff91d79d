// Wake-up latency: cyclictest (rt-tests) as the reference for what this machine's scheduler gives,
// and one percentile definition shared with our own loop's figures so the two compare.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace tdvdc::bench {

// Wake-up latency (actual minus intended wake-up time). p50 / p99 are nearest-rank percentiles:
// the smallest sample x such that at least ceil(p * samples) samples are <= x.
struct LatencyStats {
  double p50_us = 0.0;
  double p99_us = 0.0;
  double max_us = 0.0;
  long samples = 0;
};

// The same percentiles from raw samples (our loop's side); all zero for no samples.
LatencyStats latencyFromSamples(std::vector<double> us);

// cyclictest's histogram, summed over its threads: a count per whole-microsecond bin, the
// wake-ups beyond its range and the max. Kept as counts so that short windows can be pooled
// (addHistogram) before the percentiles are taken.
struct LatencyHistogram {
  std::vector<long> count_by_us;  // [k]: wake-ups with a latency of k us (truncated)
  long overflows = 0;             // beyond the range: counted as samples and in max_us only
  long max_us = -1;               // cyclictest's own max; -1: none
  [[nodiscard]] long samples() const;
};

// Adds h's counts to `into` (the max is the larger): the pooled histogram of several runs.
void addHistogram(LatencyHistogram& into, const LatencyHistogram& h);

// The nearest-rank percentiles of a histogram (as parseCyclictestHistogram). nullopt and *error
// set if it is empty or a percentile lies beyond its range.
std::optional<LatencyStats> latencyFromHistogram(const LatencyHistogram& h, std::string* error);

// The histogram of `cyclictest -q -h<range_us>` output (see parseCyclictestHistogram), without the
// percentiles. nullopt and *error set if there is none or it is cut off.
std::optional<LatencyHistogram> parseCyclictestOutput(const std::string& output, std::string* error);

// Parses the output of `cyclictest -q -h<range_us>` (one or more threads, counts summed): the
// histogram lines "<bin_us> <count>...", "# Histogram Overflows:" and "# Max Latencies:". The bins
// are whole microseconds (cyclictest truncates), so p50 / p99 are too; max is cyclictest's own.
// nullopt and *error set if there is no histogram or a percentile lies beyond its range.
std::optional<LatencyStats> parseCyclictestHistogram(const std::string& output, std::string* error);

// Runs `cyclictest -m -p<priority> -i<interval_us> -l<seconds / interval> -q -h<range>` (one
// SCHED_FIFO thread, clock_nanosleep on absolute deadlines, memory locked) and parses its
// histogram. nullopt and *error set if cyclictest is missing, fails, or reports fewer samples
// than asked for. Blocks for `seconds`.
std::optional<LatencyStats> runCyclictest(double seconds, int interval_us, int priority, std::string* error);
// The same run's histogram, for pooling (the percentiles are not taken, so a window whose p99
// lies beyond the range still counts).
std::optional<LatencyHistogram> runCyclictestHistogram(double seconds, int interval_us, int priority, std::string* error);

}  // namespace tdvdc::bench
