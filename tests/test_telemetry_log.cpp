// Telemetry's non-real-time side (app/device/telemetry_log.hpp): the logger's CSV and tdlog files
// agree byte for byte after conversion, the tdlog reader refuses damaged files with a message
// that says what is wrong, progress reports, and a 10 kHz producer for 2 s loses nothing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "telemetry_log.hpp"
#include "test_support.hpp"
#include "tdvdc/firmware/telemetry.hpp"

namespace tdvdc {
namespace {

using ::testing::HasSubstr;

struct TempDir : test::ScopedTempDir {
  TempDir() : ScopedTempDir("tdvdc_telemetry_test_") {}
};

std::string readAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}
void writeAll(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Awkward values on purpose: negative, tiny, huge, -0, non-finite, every integer width's range.
fw::TelemetryRecord makeRecord(std::uint64_t k) {
  fw::TelemetryRecord r;
  r.cycle.cycle = k;
  r.cycle.t_s = static_cast<double>(k) * 1e-4;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const double x = static_cast<double>(k) + 0.1 * j;
    r.cycle.q_rad[j] = std::sin(x);
    r.cycle.qd_rad_s[j] = -1.0 / (x + 1.0);
    r.cycle.q_ref_rad[j] = x * 1e-300;
    r.cycle.tau_cmd_Nm[j] = x * 1e300;
    r.cycle.tau_meas_Nm[j] = j == 0 ? -0.0 : std::cos(x) * 123.456;
    r.cycle.tde_estimate_Nm[j] = k % 97 == 0 ? std::numeric_limits<double>::infinity() : 1.0 / 3.0;
    r.cycle.detector_signal[j] = k % 89 == 0 ? std::numeric_limits<double>::quiet_NaN() : x;
  }
  r.cycle.mode = static_cast<std::uint8_t>(k % 5);
  r.cycle.passive = static_cast<fw::JointMask>(k % 64);
  r.cycle.fault_code = static_cast<std::uint16_t>(k % 70000);
  r.cycle.fault_joint = static_cast<std::uint8_t>(k % 7);
  for (std::size_t i = 0; i < fw::kNumStages; ++i) r.stage_ns[i] = static_cast<std::uint32_t>(k * 1000 + i);
  r.cycle_ns = k % 11 == 0 ? std::numeric_limits<std::uint32_t>::max() : static_cast<std::uint32_t>(k);
  r.wakeup_latency_ns = static_cast<std::int32_t>(k % 2 == 0 ? -static_cast<std::int64_t>(k) : k);
  if (k % 13 == 0) r.wakeup_latency_ns = std::numeric_limits<std::int32_t>::min();
  r.period_measured_s = 1e-4 + 1e-9 * static_cast<double>(k % 17);
  r.overrun = static_cast<std::uint8_t>(k % 2);
  return r;
}

// Runs records 0..n-1 through a ring and a logger into csv and tdlog paths (either may be "").
std::uint64_t logRecords(std::uint64_t n, const std::string& csv, const std::string& tdlog) {
  auto ring = std::make_unique<fw::TelemetryRing>();
  app::TelemetryLoggerOptions opt;
  opt.csv_path = csv;
  opt.tdlog_path = tdlog;
  opt.write_buffer_bytes = 64 * 1024;  // several flushes, not one
  app::TelemetryLogger logger(*ring, opt);
  logger.start();
  for (std::uint64_t k = 0; k < n; ++k) {
    while (!ring->tryPush(makeRecord(k))) {  // the test wants every record, so it waits
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }
  logger.stop();
  EXPECT_EQ(logger.lastError(), "");
  return logger.recordsWritten();
}

std::string tdlogError(const std::string& path) {
  try {
    app::TdlogReader reader(path);
  } catch (const app::TdlogError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Telemetry, StageNames) {
  EXPECT_STREQ(fw::stageName(fw::Stage::kRead), "read");
  EXPECT_STREQ(fw::stageName(fw::Stage::kEstimate), "estimate");
  EXPECT_STREQ(fw::stageName(fw::Stage::kControl), "control");
  EXPECT_STREQ(fw::stageName(fw::Stage::kMonitor), "monitor");
  EXPECT_STREQ(fw::stageName(fw::Stage::kWrite), "write");
  EXPECT_EQ(static_cast<std::size_t>(fw::Stage::kWrite) + 1, fw::kNumStages);
  EXPECT_EQ(fw::TelemetryRing::capacity(), 8192u);
}

TEST(TelemetryCsv, HeaderNamesEveryColumnInOrder) {
  const std::string h = app::telemetryCsvHeader();
  EXPECT_EQ(h.substr(0, 52), "cycle,t_s,mode,passive,fault_code,fault_joint,q1,q2,");
  EXPECT_THAT(h, HasSubstr(",q6,qd1,"));
  EXPECT_THAT(h, HasSubstr(",qd6,q_ref1,"));
  EXPECT_THAT(h, HasSubstr(",q_ref6,tau_cmd1,"));
  EXPECT_THAT(h, HasSubstr(",tau_cmd6,tau_meas1,"));
  EXPECT_THAT(h, HasSubstr(",tau_meas6,tde1,"));
  EXPECT_THAT(h, HasSubstr(",tde6,det1,"));
  EXPECT_THAT(h, HasSubstr(",det6,read_ns,estimate_ns,control_ns,monitor_ns,write_ns,cycle_ns,"));
  EXPECT_TRUE(h.ends_with(",cycle_ns,wakeup_latency_ns,period_measured_s,overrun"));
  std::string row;
  app::appendTelemetryCsvRow(row, makeRecord(3));
  const auto commas = [](const std::string& s) { return std::count(s.begin(), s.end(), ','); };
  EXPECT_EQ(commas(h), 6 + 7 * 6 + 5 + 4 - 1);
  EXPECT_EQ(commas(row), commas(h));
  EXPECT_EQ(row.back(), '\n');
}

TEST(TelemetryCsv, DoublesRoundTrip) {
  const fw::TelemetryRecord r = makeRecord(12345);
  std::string row;
  app::appendTelemetryCsvRow(row, r);
  std::vector<std::string> cells;
  std::stringstream ss(row.substr(0, row.size() - 1));
  for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
  ASSERT_EQ(cells.size(), 57u);
  EXPECT_EQ(std::strtod(cells[1].c_str(), nullptr), r.cycle.t_s);
  for (int j = 0; j < fw::kNumJoints; ++j) {
    EXPECT_EQ(std::strtod(cells[6 + j].c_str(), nullptr), r.cycle.q_rad[j]);
    EXPECT_EQ(std::strtod(cells[18 + j].c_str(), nullptr), r.cycle.q_ref_rad[j]);  // 1e-296-ish
  }
  EXPECT_EQ(std::strtod(cells[55].c_str(), nullptr), r.period_measured_s);
  EXPECT_EQ(cells[54], std::to_string(r.wakeup_latency_ns));
}

TEST(TelemetryLog, ConvertedTdlogIsByteIdenticalToTheCsv) {
  TempDir tmp;
  constexpr std::uint64_t kN = 20000;  // > ring capacity: the logger drains while we push
  EXPECT_EQ(logRecords(kN, tmp.file("a.csv"), tmp.file("a.tdlog")), kN);
  ASSERT_EQ(app::convertTdlogToCsv(tmp.file("a.tdlog"), tmp.file("b.csv")), 0);
  const std::string a = readAll(tmp.file("a.csv"));
  const std::string b = readAll(tmp.file("b.csv"));
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), static_cast<long>(kN + 1));
  EXPECT_TRUE(a == b) << "CSV " << a.size() << " bytes, converted " << b.size() << " bytes";
  EXPECT_EQ(readAll(tmp.file("a.tdlog")).size(),
            app::tdlogHeader(0).size() + kN * app::tdlogRecordBytes());

  // And the reader gives back every record exactly (compared in packed form: NaN-safe).
  app::TdlogReader reader(tmp.file("a.tdlog"));
  EXPECT_EQ(reader.records(), kN);
  fw::TelemetryRecord r;
  std::uint64_t k = 0;
  std::string got, want;
  while (reader.next(r)) {
    got.clear();
    want.clear();
    app::appendTdlogRecord(got, r);
    app::appendTdlogRecord(want, makeRecord(k));
    ASSERT_EQ(got, want) << "record " << k;
    ++k;
  }
  EXPECT_EQ(k, kN);
}

TEST(TelemetryLog, EitherFileMayBeOff) {
  TempDir tmp;
  EXPECT_EQ(logRecords(100, tmp.file("only.csv"), ""), 100u);
  EXPECT_EQ(logRecords(100, "", tmp.file("only.tdlog")), 100u);
  EXPECT_EQ(logRecords(100, "", ""), 100u);
  EXPECT_TRUE(std::filesystem::exists(tmp.file("only.csv")));
  EXPECT_TRUE(std::filesystem::exists(tmp.file("only.tdlog")));
  ASSERT_EQ(app::convertTdlogToCsv(tmp.file("only.tdlog"), tmp.file("conv.csv")), 0);
  EXPECT_EQ(readAll(tmp.file("only.csv")), readAll(tmp.file("conv.csv")));
}

TEST(TelemetryLog, EmptyLogConvertsToTheHeaderOnly) {
  TempDir tmp;
  EXPECT_EQ(logRecords(0, "", tmp.file("e.tdlog")), 0u);
  ASSERT_EQ(app::convertTdlogToCsv(tmp.file("e.tdlog"), tmp.file("e.csv")), 0);
  EXPECT_EQ(readAll(tmp.file("e.csv")), app::telemetryCsvHeader() + "\n");
}

class DamagedTdlog : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(logRecords(10, "", good_), 10u);
    bytes_ = readAll(good_);
  }
  // Writes `b` as bad.tdlog and returns the reader's message.
  std::string errorFor(const std::string& b) {
    writeAll(bad_, b);
    return tdlogError(bad_);
  }
  void putU32(std::size_t offset, std::uint32_t v) { std::memcpy(bytes_.data() + offset, &v, sizeof v); }

  TempDir tmp_;
  std::string good_ = tmp_.file("good.tdlog");
  std::string bad_ = tmp_.file("bad.tdlog");
  std::string bytes_;
};

TEST_F(DamagedTdlog, GoodFileReads) { EXPECT_EQ(tdlogError(good_), "(no error)"); }

TEST_F(DamagedTdlog, BadMagic) {
  bytes_[1] = 'X';
  const std::string e = errorFor(bytes_);
  EXPECT_THAT(e, HasSubstr(bad_));
  EXPECT_THAT(e, HasSubstr("bad magic"));
  EXPECT_THAT(errorFor("a,b,c\n1,2,3\n"), HasSubstr("bad magic"));  // e.g. a CSV given by mistake
}

TEST_F(DamagedTdlog, WrongVersion) {
  putU32(8, 2);
  const std::string e = errorFor(bytes_);
  EXPECT_THAT(e, HasSubstr(bad_));
  EXPECT_THAT(e, HasSubstr("unsupported format version 2"));
}

TEST_F(DamagedTdlog, OtherByteOrder) {
  putU32(12, 0x04030201u);
  EXPECT_THAT(errorFor(bytes_), HasSubstr("other byte order"));
}

TEST_F(DamagedTdlog, RecordSizeNotMatchingTheFieldTable) {
  putU32(20, static_cast<std::uint32_t>(app::tdlogRecordBytes() + 8));
  const std::string e = errorFor(bytes_);
  EXPECT_THAT(e, HasSubstr(bad_));
  EXPECT_THAT(e, HasSubstr("record size " + std::to_string(app::tdlogRecordBytes() + 8) +
                           " does not match the field table"));
}

TEST_F(DamagedTdlog, FieldTableNotPackedInOrder) {
  putU32(40 + 48 * 2 + 40, 2);  // field 2 ("mode", u8) claims 2 elements: field 3 is misplaced
  EXPECT_THAT(errorFor(bytes_), HasSubstr("field 3 'passive' u8 x 1 at offset 17: expected offset 18"));
}

TEST_F(DamagedTdlog, FieldTableOfAnotherRecord) {
  bytes_[40 + 4] = 'X';  // field 0 "cycle" -> "cyclX": consistent, but not this build's record
  EXPECT_THAT(errorFor(bytes_), HasSubstr("field table is not this build's TelemetryRecord: field 0 'cyclX'"));
}

TEST_F(DamagedTdlog, Truncated) {
  const std::size_t header = app::tdlogHeader(0).size();
  const std::size_t rec = app::tdlogRecordBytes();
  // Half a record missing at the end.
  std::string e = errorFor(bytes_.substr(0, bytes_.size() - rec / 2));
  EXPECT_THAT(e, HasSubstr(bad_));
  EXPECT_THAT(e, HasSubstr("truncated"));
  EXPECT_THAT(e, HasSubstr("the last record has"));
  // Whole records missing: the header's count tells.
  e = errorFor(bytes_.substr(0, header + 7 * rec));
  EXPECT_THAT(e, HasSubstr("truncated: the header says 10 records, the file holds 7"));
  // Inside the header and the field table.
  EXPECT_THAT(errorFor(bytes_.substr(0, 20)), HasSubstr("truncated header"));
  EXPECT_THAT(errorFor(bytes_.substr(0, 100)), HasSubstr("truncated field table"));
  EXPECT_THAT(errorFor(bytes_.substr(0, 3)), HasSubstr("truncated"));
}

TEST_F(DamagedTdlog, UnknownCountAcceptsWholeRecords) {
  // A writer that never closed (crash) leaves the count unknown: whole records are still read.
  std::memcpy(bytes_.data() + app::kTdlogRecordCountOffset, &app::kTdlogCountUnknown, sizeof app::kTdlogCountUnknown);
  writeAll(bad_, bytes_.substr(0, bytes_.size() - app::tdlogRecordBytes()));
  app::TdlogReader reader(bad_);
  EXPECT_EQ(reader.records(), 9u);
}

TEST_F(DamagedTdlog, ConversionRefusesAndLeavesNoOutput) {
  bytes_[0] = 'x';
  writeAll(bad_, bytes_);
  const std::string out = tmp_.file("out.csv");
  ::testing::internal::CaptureStderr();
  const int rc = app::convertTdlogToCsv(bad_, out);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, 2);  // bad input
  EXPECT_THAT(err, HasSubstr(bad_ + ": not a tdlog file: bad magic"));
  EXPECT_FALSE(std::filesystem::exists(out));
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(app::convertTdlogToCsv(tmp_.file("missing.tdlog"), out), 2);
  EXPECT_THAT(::testing::internal::GetCapturedStderr(), HasSubstr("missing.tdlog: cannot read"));
}

TEST(TelemetryLogger, ReportsProgressEveryNSecondsOfRecords) {
  auto ring = std::make_unique<fw::TelemetryRing>();
  std::vector<app::TelemetryProgress> reports;
  app::TelemetryLoggerOptions opt;
  opt.progress_every_s = 1.0;
  opt.on_progress = [&](const app::TelemetryProgress& p) { reports.push_back(p); };  // logger thread
  app::TelemetryLogger logger(*ring, opt);
  logger.start();
  for (std::uint64_t k = 0; k <= 3500; ++k) {  // 3.5 s of records at 1 kHz
    fw::TelemetryRecord r;
    r.cycle.cycle = k;
    r.cycle.t_s = static_cast<double>(k) * 1e-3;
    while (!ring->tryPush(r)) std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  logger.stop();  // joins: `reports` is ours again
  ASSERT_EQ(reports.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(reports[i].t_s, static_cast<double>(1000 * (i + 1)) * 1e-3);
    EXPECT_EQ(reports[i].records_written, 1000 * (i + 1) + 1);
  }
  EXPECT_EQ(logger.recordsWritten(), 3501u);
}

TEST(TelemetryLogger, UnwritableFileFailsAtStart) {
  auto ring = std::make_unique<fw::TelemetryRing>();
  app::TelemetryLoggerOptions opt;
  opt.csv_path = "/nonexistent_dir_for_tdvdc/x.csv";
  app::TelemetryLogger logger(*ring, opt);
  try {
    logger.start();
    FAIL() << "start() did not throw";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent_dir_for_tdvdc/x.csv"));
  }
}

// The requirement at the test's scale: a producer at 10 kHz (absolute deadlines) for 2 s
// while the logger writes CSV and tdlog to disk drops nothing. No timing is asserted: only a
// logger stalled for the ring's 0.8 s could drop.
TEST(TelemetryLogger, KeepsUpWithA10kHzProducer) {
  TempDir tmp;
  const app::TelemetryBenchResult r = app::measureTelemetryDrops(2.0, 100e-6, tmp.file("bench"));
  std::printf("10 kHz for 2 s (%s): %llu pushed, %llu dropped, %llu written, %.1f MB, %.2f s, max wake-up latency %.0f us\n",
              r.scheduling.c_str(), static_cast<unsigned long long>(r.records_pushed),
              static_cast<unsigned long long>(r.records_dropped), static_cast<unsigned long long>(r.records_written),
              static_cast<double>(r.bytes_written) * 1e-6, r.seconds, static_cast<double>(r.wakeup_latency_max_ns) * 1e-3);
  EXPECT_EQ(r.error, "");
  EXPECT_EQ(r.records_pushed, 20000u);
  EXPECT_EQ(r.records_dropped, 0u);
  EXPECT_EQ(r.records_written, r.records_pushed);
  // The files it wrote agree with each other.
  ASSERT_EQ(app::convertTdlogToCsv(tmp.file("bench/telemetry_bench.tdlog"), tmp.file("conv.csv")), 0);
  const std::string csv = readAll(tmp.file("bench/telemetry_bench.csv"));
  EXPECT_TRUE(csv == readAll(tmp.file("conv.csv")));
  EXPECT_EQ(csv.size() + std::filesystem::file_size(tmp.file("bench/telemetry_bench.tdlog")), r.bytes_written);
}

}  // namespace
}  // namespace tdvdc
