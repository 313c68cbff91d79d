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

}  // namespace tdvdc::bench
