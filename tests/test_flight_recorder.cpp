// The flight recorder (firmware/include/tdvdc/firmware/flight_recorder.hpp) and its CSV writer
// (app/device/flight_recorder_writer.hpp): ring order after wrap-around, freeze with a post-trigger
// count, rearm, no allocation on the real-time side, a producer/consumer stress test (run it
// under the tsan preset too), and the files the writer produces.
#include <gtest/gtest.h>

#include <atomic>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "flight_recorder_writer.hpp"
#include "telemetry_log.hpp"
#include "test_support.hpp"
#include "tdvdc/firmware/flight_recorder.hpp"

namespace tdvdc {
namespace {

using fw::CycleRecord;
using fw::FlightRecorder;

// A record whose every field is derived from its cycle number, so a torn or misplaced copy shows.
CycleRecord makeRecord(std::uint64_t cycle) {
  CycleRecord r;
  r.cycle = cycle;
  r.t_s = static_cast<double>(cycle) * 1e-4;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const double c = static_cast<double>(cycle) + 0.125 * j;
    r.q_rad[j] = c;
    r.qd_rad_s[j] = -c;
    r.q_ref_rad[j] = c + 1.0;
    r.tau_cmd_Nm[j] = c + 2.0;
    r.tau_meas_Nm[j] = c + 3.0;
    r.tde_estimate_Nm[j] = c + 4.0;
    r.detector_signal[j] = c + 5.0;
  }
  r.mode = static_cast<std::uint8_t>(cycle % 7);
  r.passive = static_cast<fw::JointMask>(cycle % 64);
  r.fault_code = static_cast<std::uint16_t>(cycle & 0xffffu);
  r.fault_joint = static_cast<std::uint8_t>(cycle % 7);
  return r;
}

bool consistent(const CycleRecord& r) {
  const CycleRecord e = makeRecord(r.cycle);
  return r.t_s == e.t_s && r.q_rad == e.q_rad && r.qd_rad_s == e.qd_rad_s && r.q_ref_rad == e.q_ref_rad &&
         r.tau_cmd_Nm == e.tau_cmd_Nm && r.tau_meas_Nm == e.tau_meas_Nm && r.tde_estimate_Nm == e.tde_estimate_Nm &&
         r.detector_signal == e.detector_signal && r.mode == e.mode && r.passive == e.passive &&
         r.fault_code == e.fault_code && r.fault_joint == e.fault_joint;
}

std::vector<std::uint64_t> cycles(const std::vector<CycleRecord>& v) {
  std::vector<std::uint64_t> c;
  for (const CycleRecord& r : v) c.push_back(r.cycle);
  return c;
}

std::vector<std::uint64_t> range(std::uint64_t first, std::uint64_t last_inclusive) {
  std::vector<std::uint64_t> c;
  for (std::uint64_t i = first; i <= last_inclusive; ++i) c.push_back(i);
  return c;
}

TEST(CycleRecord, DefaultsToZero) {
  const CycleRecord r;
  EXPECT_EQ(r.cycle, 0u);
  EXPECT_EQ(r.t_s, 0.0);
  EXPECT_TRUE(r.q_rad.isZero(0.0) && r.qd_rad_s.isZero(0.0) && r.q_ref_rad.isZero(0.0) && r.tau_cmd_Nm.isZero(0.0) &&
              r.tau_meas_Nm.isZero(0.0) && r.tde_estimate_Nm.isZero(0.0) && r.detector_signal.isZero(0.0));
  EXPECT_EQ(r.mode, 0);
  EXPECT_EQ(r.passive, 0);
  EXPECT_EQ(r.fault_code, 0);
  EXPECT_EQ(r.fault_joint, 0);
}

TEST(FlightRecorder, RejectsZeroCapacity) { EXPECT_THROW(FlightRecorder(0), std::invalid_argument); }

TEST(FlightRecorder, SnapshotNeedsFrozen) {
  FlightRecorder rec(8);
  rec.record(makeRecord(1));
  std::vector<CycleRecord> out{makeRecord(99)};
  EXPECT_FALSE(rec.frozen());
  EXPECT_EQ(rec.snapshot(out), 0u);
  EXPECT_TRUE(out.empty());
}

// (a) Before and after wrap-around the ring holds exactly the last `capacity` records, oldest first.
TEST(FlightRecorder, KeepsTheLastCapacityRecordsOldestFirst) {
  constexpr std::size_t kCap = 100;
  for (const std::uint64_t n : {std::uint64_t{1}, std::uint64_t{37}, std::uint64_t{99}, std::uint64_t{100},
                                std::uint64_t{101}, std::uint64_t{250}, std::uint64_t{1000}}) {
    FlightRecorder rec(kCap);
    EXPECT_EQ(rec.capacity(), kCap);
    for (std::uint64_t i = 0; i < n; ++i) rec.record(makeRecord(i));
    EXPECT_EQ(rec.recorded(), n);
    rec.freeze();
    ASSERT_TRUE(rec.frozen());
    std::vector<CycleRecord> out;
    const std::size_t got = rec.snapshot(out);
    const std::uint64_t kept = std::min<std::uint64_t>(n, kCap);
    ASSERT_EQ(got, kept) << "n = " << n;
    ASSERT_EQ(out.size(), kept);
    EXPECT_EQ(cycles(out), range(n - kept, n - 1)) << "n = " << n;
    for (const CycleRecord& r : out) EXPECT_TRUE(consistent(r)) << "cycle " << r.cycle;
  }
}

// (b) freeze(N) keeps N more records, then stops; record() is ignored afterwards.
TEST(FlightRecorder, FreezeKeepsPostTriggerRecordsThenStops) {
  FlightRecorder rec(50);
  for (std::uint64_t i = 0; i < 200; ++i) rec.record(makeRecord(i));  // wrapped: holds 150..199
  rec.freeze(10);
  EXPECT_FALSE(rec.frozen());
  rec.freeze(0);  // idempotent: the pending freeze stands, this one changes nothing
  EXPECT_FALSE(rec.frozen());
  for (std::uint64_t i = 200; i < 209; ++i) {
    rec.record(makeRecord(i));
    EXPECT_FALSE(rec.frozen()) << "after cycle " << i;
  }
  rec.record(makeRecord(209));  // the 10th post-trigger record
  EXPECT_TRUE(rec.frozen());
  for (std::uint64_t i = 210; i < 300; ++i) rec.record(makeRecord(i));  // ignored
  rec.freeze(5);                                                         // idempotent while frozen
  EXPECT_TRUE(rec.frozen());
  EXPECT_EQ(rec.recorded(), 210u);

  std::vector<CycleRecord> out;
  ASSERT_EQ(rec.snapshot(out), 50u);
  EXPECT_EQ(cycles(out), range(160, 209));  // 40 pre-trigger + 10 post-trigger
  // A second snapshot of the same frozen ring gives the same records.
  std::vector<CycleRecord> again;
  ASSERT_EQ(rec.snapshot(again), 50u);
  EXPECT_EQ(cycles(again), cycles(out));
}

TEST(FlightRecorder, CompletePendingFreezeStopsWithWhatWasRecorded) {
  FlightRecorder rec(50);
  EXPECT_FALSE(rec.completePendingFreeze());  // nothing pending: changes nothing
  EXPECT_FALSE(rec.frozen());
  for (std::uint64_t i = 0; i < 30; ++i) rec.record(makeRecord(i));
  rec.freeze(10);
  for (std::uint64_t i = 30; i < 33; ++i) rec.record(makeRecord(i));  // 3 of the 10 post-trigger records
  EXPECT_FALSE(rec.frozen());
  EXPECT_TRUE(rec.completePendingFreeze());
  EXPECT_TRUE(rec.frozen());
  EXPECT_FALSE(rec.completePendingFreeze());  // already frozen
  rec.record(makeRecord(33));                 // ignored while frozen
  std::vector<CycleRecord> out;
  ASSERT_EQ(rec.snapshot(out), 33u);
  EXPECT_EQ(cycles(out), range(0, 32));
  rec.rearm();
  EXPECT_FALSE(rec.frozen());
}

TEST(FlightRecorder, PostTriggerCountIsClampedToKeepPreFaultHistory) {
  FlightRecorder rec(20);
  for (std::uint64_t i = 0; i < 30; ++i) rec.record(makeRecord(i));
  rec.freeze(1000);  // clamped to capacity - 1 = 19
  for (std::uint64_t i = 30; i < 48; ++i) rec.record(makeRecord(i));
  EXPECT_FALSE(rec.frozen());
  rec.record(makeRecord(48));
  ASSERT_TRUE(rec.frozen());
  std::vector<CycleRecord> out;
  ASSERT_EQ(rec.snapshot(out), 20u);
  EXPECT_EQ(out.front().cycle, 29u);  // the last pre-trigger record survives
  EXPECT_EQ(out.back().cycle, 48u);
}

// (c) rearm() empties the ring and resumes recording; it does nothing unless frozen.
TEST(FlightRecorder, RearmResumes) {
  FlightRecorder rec(10);
  for (std::uint64_t i = 0; i < 25; ++i) rec.record(makeRecord(i));
  rec.rearm();  // not frozen: a no-op, history kept
  rec.freeze();
  std::vector<CycleRecord> out;
  ASSERT_EQ(rec.snapshot(out), 10u);
  EXPECT_EQ(cycles(out), range(15, 24));

  rec.rearm();
  EXPECT_FALSE(rec.frozen());
  EXPECT_EQ(rec.snapshot(out), 0u);
  for (std::uint64_t i = 100; i < 104; ++i) rec.record(makeRecord(i));
  rec.freeze();
  ASSERT_EQ(rec.snapshot(out), 4u);  // only what came after the rearm
  EXPECT_EQ(cycles(out), range(100, 103));

  rec.rearm();
  for (std::uint64_t i = 200; i < 233; ++i) rec.record(makeRecord(i));
  rec.freeze(3);
  for (std::uint64_t i = 233; i < 236; ++i) rec.record(makeRecord(i));
  ASSERT_TRUE(rec.frozen());
  ASSERT_EQ(rec.snapshot(out), 10u);
  EXPECT_EQ(cycles(out), range(226, 235));
  EXPECT_EQ(rec.recorded(), 25u + 4u + 36u);
}

// (d) The real-time side allocates nothing: record (filling, wrapping), freeze, frozen, and
// recording again after a rearm.
TEST(FlightRecorder, RealTimeSideAllocatesNothing) {
  FlightRecorder rec(20000);  // 2 s at 10 kHz
  const CycleRecord r = makeRecord(7);
  std::vector<CycleRecord> out;
  long allocations = 0;
  {
    test::CountAllocations c;
    for (int i = 0; i < 50000; ++i) rec.record(r);
    rec.freeze(100);
    rec.freeze(0);
    for (int i = 0; i < 200; ++i) rec.record(r);
    allocations += c.allocations() + c.frees();
  }
  ASSERT_TRUE(rec.frozen());
  rec.snapshot(out);  // the consumer may allocate
  rec.rearm();
  {
    test::CountAllocations c;
    for (int i = 0; i < 1000; ++i) rec.record(r);
    rec.freeze();
    bool f = rec.frozen();
    EXPECT_TRUE(f);
    (void)rec.recorded();
    rec.rearm();  // noexcept and allocation-free too
    allocations += c.allocations() + c.frees();
  }
  EXPECT_EQ(allocations, 0);
}

// (e) One producer records 200 000 cycles and freezes every 10 000 (never waiting); one consumer
// snapshots each frozen ring, checks it holds consecutive, intact records, and rearms. Run under
// the tsan preset this is the check on the documented orderings.
TEST(FlightRecorder, ConcurrentProducerAndConsumer) {
  constexpr std::uint64_t kRecords = 200000;
  constexpr std::uint64_t kFreezeEvery = 10000;
  constexpr std::size_t kCap = 1000;
  FlightRecorder rec(kCap);
  std::atomic<bool> producer_done{false};

  std::thread producer([&] {
    const std::size_t posts[] = {0, 1, 17, 500, 5000};
    for (std::uint64_t i = 0; i < kRecords; ++i) {
      rec.record(makeRecord(i));
      if ((i + 1) % kFreezeEvery == 0) rec.freeze(posts[(i / kFreezeEvery) % 5]);
    }
    rec.freeze(0);  // so at least the last stretch is always there to collect
    producer_done.store(true, std::memory_order_release);
  });

  long snapshots = 0, bad_order = 0, torn = 0, oversize = 0, records_seen = 0;
  std::thread consumer([&] {
    std::vector<CycleRecord> buf;
    buf.reserve(kCap);
    for (;;) {
      const bool done = producer_done.load(std::memory_order_acquire);  // before frozen(): see below
      if (rec.frozen()) {
        const std::size_t n = rec.snapshot(buf);
        if (n != buf.size() || n > kCap) ++oversize;
        for (std::size_t k = 0; k < buf.size(); ++k) {
          if (k > 0 && buf[k].cycle != buf[k - 1].cycle + 1) ++bad_order;
          if (!consistent(buf[k])) ++torn;
        }
        records_seen += static_cast<long>(n);
        ++snapshots;
        rec.rearm();
      } else if (done) {
        break;  // the producer's final freeze happened-before `done`, and it has been collected
      } else {
        std::this_thread::yield();
      }
    }
  });
  producer.join();
  consumer.join();

  EXPECT_GE(snapshots, 1);
  EXPECT_EQ(bad_order, 0);
  EXPECT_EQ(torn, 0);
  EXPECT_EQ(oversize, 0);
  EXPECT_FALSE(rec.frozen());
  EXPECT_LE(rec.recorded(), kRecords);
  std::printf("stress: %ld snapshots, %ld records copied out, %llu of %llu recorded\n", snapshots, records_seen,
              static_cast<unsigned long long>(rec.recorded()), static_cast<unsigned long long>(kRecords));
}

// ---- the writer -----------------------------------------------------------------------------

struct TempDir : test::ScopedTempDir {
  TempDir() : ScopedTempDir("tdvdc_flight_recorder_test_") {}
};

bool waitFor(const std::function<bool()>& cond, std::chrono::seconds timeout = std::chrono::seconds(20)) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!cond()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

std::vector<std::string> readLines(const std::filesystem::path& p) {
  std::ifstream f(p);
  std::vector<std::string> lines;
  for (std::string line; std::getline(f, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream ss(line);
  for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
  return cells;
}

// The telemetry CSV's names for the same CycleRecord fields, in its order (its first 48 columns).
const char* const kExpectedHeader =
    "cycle,t_s,mode,passive,fault_code,fault_joint,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6,"
    "q_ref1,q_ref2,q_ref3,q_ref4,q_ref5,q_ref6,tau_cmd1,tau_cmd2,tau_cmd3,tau_cmd4,tau_cmd5,tau_cmd6,"
    "tau_meas1,tau_meas2,tau_meas3,tau_meas4,tau_meas5,tau_meas6,tde1,tde2,tde3,tde4,tde5,tde6,"
    "det1,det2,det3,det4,det5,det6";

// The column named `name` in kExpectedHeader.
std::size_t column(const std::string& name) {
  const std::vector<std::string> names = splitCsv(kExpectedHeader);
  const auto it = std::find(names.begin(), names.end(), name);
  EXPECT_NE(it, names.end()) << name;
  return static_cast<std::size_t>(it - names.begin());
}

TEST(FlightRecorderWriter, ColumnsAreTheTelemetryCsvColumns) {
  const std::string telemetry = app::telemetryCsvHeader();
  const std::string flight = app::FlightRecorderWriter::csvHeader();
  EXPECT_EQ(telemetry.substr(0, flight.size() + 1), flight + ",");
}

// (f) A fault becomes <dir>/flight_<n>.csv with the header and one row per kept record, and the
// recorder is rearmed; a second fault becomes the next file.
TEST(FlightRecorderWriter, WritesCsvAndRearms) {
  TempDir tmp;
  const std::filesystem::path dir = tmp.path() / "flights";  // created by the writer
  FlightRecorder rec(100);
  app::FlightRecorderWriter writer(rec, dir, std::chrono::milliseconds(1));
  EXPECT_EQ(app::FlightRecorderWriter::csvHeader(), kExpectedHeader);

  for (std::uint64_t i = 0; i < 150; ++i) rec.record(makeRecord(i));
  rec.freeze(0);
  ASSERT_TRUE(waitFor([&] { return writer.filesWritten() == 1; })) << writer.lastError();
  ASSERT_TRUE(waitFor([&] { return !rec.frozen(); }));  // rearmed
  EXPECT_EQ(writer.lastError(), "");
  const std::filesystem::path f1 = dir / "flight_1.csv";
  ASSERT_EQ(writer.files(), std::vector<std::filesystem::path>{f1});
  ASSERT_TRUE(std::filesystem::exists(f1));
  EXPECT_FALSE(std::filesystem::exists(dir / "flight_1.csv.tmp"));

  const std::vector<std::string> lines = readLines(f1);
  ASSERT_EQ(lines.size(), 1u + 100u);
  EXPECT_EQ(lines[0], kExpectedHeader);
  for (std::size_t k = 1; k < lines.size(); ++k) {
    const std::vector<std::string> c = splitCsv(lines[k]);
    ASSERT_EQ(c.size(), 48u) << lines[k];
    const std::uint64_t cycle = 50 + (k - 1);
    const CycleRecord e = makeRecord(cycle);
    EXPECT_EQ(std::stoull(c[column("cycle")]), cycle);
    EXPECT_EQ(std::stod(c[column("t_s")]), e.t_s);  // shortest round-trip form reads back exactly
    EXPECT_EQ(std::stod(c[column("q5")]), e.q_rad[4]);
    EXPECT_EQ(std::stod(c[column("qd2")]), e.qd_rad_s[1]);
    EXPECT_EQ(std::stod(c[column("q_ref4")]), e.q_ref_rad[3]);
    EXPECT_EQ(std::stod(c[column("tau_cmd1")]), e.tau_cmd_Nm[0]);
    EXPECT_EQ(std::stod(c[column("tau_meas6")]), e.tau_meas_Nm[5]);
    EXPECT_EQ(std::stod(c[column("tde6")]), e.tde_estimate_Nm[5]);
    EXPECT_EQ(std::stod(c[column("det3")]), e.detector_signal[2]);
    EXPECT_EQ(std::stoul(c[column("mode")]), e.mode);
    EXPECT_EQ(std::stoul(c[column("passive")]), e.passive);
    EXPECT_EQ(std::stoul(c[column("fault_code")]), e.fault_code);
    EXPECT_EQ(std::stoul(c[column("fault_joint")]), e.fault_joint);
  }

  // Recording resumed; the next fault goes to the next file.
  for (std::uint64_t i = 1000; i < 1030; ++i) rec.record(makeRecord(i));
  rec.freeze(0);
  ASSERT_TRUE(waitFor([&] { return writer.filesWritten() == 2; })) << writer.lastError();
  writer.stop();
  const std::vector<std::string> lines2 = readLines(dir / "flight_2.csv");
  ASSERT_EQ(lines2.size(), 1u + 30u);
  EXPECT_EQ(lines2[0], kExpectedHeader);
  EXPECT_EQ(splitCsv(lines2[1])[0], "1000");
  EXPECT_EQ(splitCsv(lines2.back())[0], "1029");
  writer.stop();  // idempotent
}

TEST(FlightRecorderWriter, NeverOverwritesAnEarlierFile) {
  TempDir tmp;
  { std::ofstream(tmp.path() / "flight_1.csv") << "earlier run\n"; }
  FlightRecorder rec(10);
  app::FlightRecorderWriter writer(rec, tmp.path(), std::chrono::milliseconds(1));
  rec.record(makeRecord(3));
  rec.freeze();
  ASSERT_TRUE(waitFor([&] { return writer.filesWritten() == 1; })) << writer.lastError();
  writer.stop();
  EXPECT_EQ(readLines(tmp.path() / "flight_1.csv"), std::vector<std::string>{"earlier run"});
  EXPECT_EQ(readLines(tmp.path() / "flight_2.csv").size(), 2u);
}

TEST(FlightRecorderWriter, StopWritesAPendingFreeze) {
  TempDir tmp;
  FlightRecorder rec(10);
  // A long poll period: the freeze below lands while the thread sleeps; stop() must still write it.
  app::FlightRecorderWriter writer(rec, tmp.path(), std::chrono::milliseconds(200));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  for (std::uint64_t i = 0; i < 5; ++i) rec.record(makeRecord(i));
  rec.freeze();
  writer.stop();
  EXPECT_EQ(writer.filesWritten(), 1u) << writer.lastError();
  EXPECT_EQ(readLines(tmp.path() / "flight_1.csv").size(), 6u);
}

// A write error is kept as a string (not thrown), and the recorder is still rearmed.
TEST(FlightRecorderWriter, KeepsWriteErrorsAsAString) {
  TempDir tmp;
  const std::filesystem::path not_a_dir = tmp.path() / "plain_file";
  { std::ofstream(not_a_dir) << "x\n"; }
  FlightRecorder rec(10);
  app::FlightRecorderWriter writer(rec, not_a_dir / "flights", std::chrono::milliseconds(1));
  rec.record(makeRecord(1));
  rec.freeze();
  ASSERT_TRUE(waitFor([&] { return !writer.lastError().empty(); }));
  ASSERT_TRUE(waitFor([&] { return !rec.frozen(); }));
  writer.stop();
  EXPECT_EQ(writer.filesWritten(), 0u);
  EXPECT_NE(writer.lastError().find("flights"), std::string::npos) << writer.lastError();
}

}  // namespace
}  // namespace tdvdc
