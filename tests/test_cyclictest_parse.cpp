// The cyclictest histogram parser on output captured from real runs on the development VM, and
// latencyFromSamples on known inputs: both sides of the wake-up comparison share one definition.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cyclictest.hpp"

namespace tdvdc::bench {
namespace {

// `cyclictest -m -p80 -i100 -l2000 -q -h40` (2000 wake-ups, 3 beyond the 40 us range).
const std::string kRun2000 = R"(# /dev/cpu_dma_latency set to 0us
# Histogram
000000 000000
000001 000000
000002 000000
000003 000432
000004 001190
000005 000253
000006 000027
000007 000009
000008 000016
000009 000011
000010 000013
000011 000011
000012 000009
000013 000006
000014 000004
000015 000004
000016 000002
000017 000002
000018 000001
000019 000001
000020 000000
000021 000001
000022 000001
000023 000000
000024 000001
000025 000001
000026 000000
000027 000000
000028 000000
000029 000001
000030 000000
000031 000000
000032 000000
000033 000000
000034 000001
000035 000000
000036 000000
000037 000000
000038 000000
000039 000000
# Total: 000001997
# Min Latencies: 00003
# Avg Latencies: 00004
# Max Latencies: 00059
# Histogram Overflows: 00003
# Histogram Overflow at cycle number:
# Thread 0: 01044 01121 01180
)";

// `cyclictest -m -p80 -i100 -l20000 -q -h5`: most wake-ups beyond the 5 us range.
const std::string kRunMostlyOverflowed = R"(# /dev/cpu_dma_latency set to 0us
# Histogram
000000 000000
000001 000000
000002 000000
000003 003695
000004 012862
# Total: 000016557
# Min Latencies: 00003
# Avg Latencies: 00004
# Max Latencies: 00144
# Histogram Overflows: 03443
# Histogram Overflow at cycle number:
# Thread 0: 00000 00001 00002 00003 00004 # 03438 others
)";

TEST(CyclictestParse, RealRun) {
  std::string error;
  const auto s = parseCyclictestHistogram(kRun2000, &error);
  ASSERT_TRUE(s) << error;
  EXPECT_EQ(s->samples, 2000);  // 1997 in range + 3 overflows
  // Cumulative counts: 432 at 3 us, 1622 at 4 us (>= rank 1000); 1977 at 13 us, 1981 at 14 us (>= rank 1980).
  EXPECT_EQ(s->p50_us, 4.0);
  EXPECT_EQ(s->p99_us, 14.0);
  EXPECT_EQ(s->max_us, 59.0);
}

TEST(CyclictestParse, SameDefinitionAsLatencyFromSamples) {
  std::string error;
  const auto parsed = parseCyclictestHistogram(kRun2000, &error);
  ASSERT_TRUE(parsed) << error;
  // The histogram as raw samples: each bin's value count times; the 3 overflows at >= 40 us (one
  // of them the max).
  const long counts[] = {0, 0, 0, 432, 1190, 253, 27, 9, 16, 11, 13, 11, 9, 6, 4, 4, 2, 2, 1, 1,
                         0, 1, 1, 0, 1,   1,   0,  0, 0, 1,  0,  0,  0, 0, 1, 0, 0, 0, 0, 0};
  std::vector<double> us;
  for (long bin = 0; bin < 40; ++bin) us.insert(us.end(), static_cast<std::size_t>(counts[bin]), static_cast<double>(bin));
  us.insert(us.end(), {45.0, 50.0, 59.0});
  const LatencyStats raw = latencyFromSamples(us);
  EXPECT_EQ(raw.samples, parsed->samples);
  EXPECT_EQ(raw.p50_us, parsed->p50_us);
  EXPECT_EQ(raw.p99_us, parsed->p99_us);
  EXPECT_EQ(raw.max_us, parsed->max_us);
}

TEST(CyclictestParse, PercentileBeyondRangeIsAnErrorNotANumber) {
  std::string error;
  EXPECT_FALSE(parseCyclictestHistogram(kRunMostlyOverflowed, &error));
  EXPECT_NE(error.find("p99 lies beyond its histogram range"), std::string::npos) << error;
  EXPECT_NE(error.find("3443 of 20000"), std::string::npos) << error;
}

TEST(CyclictestParse, NoHistogramIsAnError) {
  std::string error;
  // What cyclictest prints (exit status 0) for an option it does not know.
  EXPECT_FALSE(parseCyclictestHistogram("cyclictest: invalid option -- 'n'\ncyclictest V 2.40\nUsage:\n", &error));
  EXPECT_NE(error.find("no latency histogram"), std::string::npos) << error;
  EXPECT_FALSE(parseCyclictestHistogram("", &error));
}

TEST(CyclictestParse, CutOffHistogramIsAnError) {
  const std::string cut = "000003 000010\n# Total: 000000020\n# Max Latencies: 00009\n# Histogram Overflows: 00000\n";
  std::string error;
  EXPECT_FALSE(parseCyclictestHistogram(cut, &error));
  EXPECT_NE(error.find("holds 10 samples, its total says 20"), std::string::npos) << error;
}

// Two threads (-t2): one column per thread; counts add up, the max is the larger.
TEST(CyclictestParse, ThreadColumnsAreSummed) {
  const std::string two =
      "# Histogram\n000001 000001 000000\n000002 000002 000003\n000003 000001 000001\n"
      "# Total: 000000004 000000004\n# Max Latencies: 00003 00017\n# Histogram Overflows: 00000 00000\n";
  std::string error;
  const auto s = parseCyclictestHistogram(two, &error);
  ASSERT_TRUE(s) << error;
  EXPECT_EQ(s->samples, 8);
  EXPECT_EQ(s->p50_us, 2.0);  // rank 4: cumulative 1, 6
  EXPECT_EQ(s->p99_us, 3.0);  // rank 8
  EXPECT_EQ(s->max_us, 17.0);
}

// The bench pools short windows (docs/benchmarks.md, "Wake-up latency"): the percentiles of the
// summed histograms are those of all the windows' samples together, not a mean of the windows'.
TEST(CyclictestParse, PooledWindowsAreTheirSamplesTogether) {
  std::string error;
  const auto a = parseCyclictestOutput(kRun2000, &error);
  ASSERT_TRUE(a) << error;
  // A second, slower window: 2000 wake-ups, 1000 at 10 us, 980 at 20 us, 20 at 30 us, max 30.
  const std::string slow =
      "# Histogram\n000010 001000\n000020 000980\n000030 000020\n"
      "# Total: 000002000\n# Max Latencies: 00030\n# Histogram Overflows: 00000\n";
  const auto b = parseCyclictestOutput(slow, &error);
  ASSERT_TRUE(b) << error;
  LatencyHistogram pooled;
  addHistogram(pooled, *a);
  addHistogram(pooled, *b);
  EXPECT_EQ(pooled.samples(), 4000);
  EXPECT_EQ(pooled.overflows, 3);
  EXPECT_EQ(pooled.max_us, 59);
  const auto s = latencyFromHistogram(pooled, &error);
  ASSERT_TRUE(s) << error;

  const long counts[] = {0, 0, 0, 432, 1190, 253, 27, 9, 16, 11, 13, 11, 9, 6, 4, 4, 2, 2, 1, 1,
                         0, 1, 1, 0, 1,   1,   0,  0, 0, 1,  0,  0,  0, 0, 1, 0, 0, 0, 0, 0};
  std::vector<double> us;
  for (long bin = 0; bin < 40; ++bin) us.insert(us.end(), static_cast<std::size_t>(counts[bin]), static_cast<double>(bin));
  us.insert(us.end(), {45.0, 50.0, 59.0});
  us.insert(us.end(), 1000, 10.0);
  us.insert(us.end(), 980, 20.0);
  us.insert(us.end(), 20, 30.0);
  const LatencyStats raw = latencyFromSamples(us);
  EXPECT_EQ(s->samples, raw.samples);
  EXPECT_EQ(s->p50_us, raw.p50_us);
  EXPECT_EQ(s->p99_us, raw.p99_us);
  EXPECT_EQ(s->max_us, raw.max_us);
  // Rank 2000 of 4000: 1938 at <= 9 us, 2951 at <= 10 us; rank 3960: 2991 at <= 19 us, 3971 at <= 20 us.
  EXPECT_EQ(s->p50_us, 10.0);
  EXPECT_EQ(s->p99_us, 20.0);
  // Neither window's p99 (14 and 20 us), nor their mean: the pooled samples'.
}

TEST(CyclictestParse, EmptyHistogramHasNoPercentiles) {
  std::string error;
  EXPECT_FALSE(latencyFromHistogram(LatencyHistogram{}, &error));
  EXPECT_NE(error.find("empty"), std::string::npos) << error;
}

TEST(LatencyFromSamples, NearestRank) {
  std::vector<double> v;
  for (int k = 100; k >= 1; --k) v.push_back(k);  // unsorted on purpose
  const LatencyStats s = latencyFromSamples(v);
  EXPECT_EQ(s.samples, 100);
  EXPECT_EQ(s.p50_us, 50.0);
  EXPECT_EQ(s.p99_us, 99.0);
  EXPECT_EQ(s.max_us, 100.0);

  const LatencyStats four = latencyFromSamples({4.5, 1.25, 3.0, 2.0});
  EXPECT_EQ(four.p50_us, 2.0);  // rank ceil(0.5 * 4) = 2
  EXPECT_EQ(four.p99_us, 4.5);  // rank ceil(0.99 * 4) = 4
  EXPECT_EQ(four.max_us, 4.5);

  const LatencyStats one = latencyFromSamples({7.0});
  EXPECT_EQ(one.p50_us, 7.0);
  EXPECT_EQ(one.p99_us, 7.0);
  EXPECT_EQ(one.max_us, 7.0);
}

TEST(LatencyFromSamples, EmptyIsAllZero) {
  const LatencyStats s = latencyFromSamples({});
  EXPECT_EQ(s.samples, 0);
  EXPECT_EQ(s.p50_us, 0.0);
  EXPECT_EQ(s.p99_us, 0.0);
  EXPECT_EQ(s.max_us, 0.0);
}

}  // namespace
}  // namespace tdvdc::bench
