// Telemetry's non-real-time side (docs/telemetry.md): a logger thread that drains the real-time
// thread's TelemetryRing (firmware/include/tdvdc/firmware/telemetry.hpp) into a CSV file and/or
// a binary "tdlog" file, the tdlog reader, and the tdlog -> CSV conversion behind
// `tdvdc log2csv`. Both CSV paths write rows with the same function, so a converted tdlog is
// byte-identical to the CSV the logger wrote from the same records.
//
// CSV: one header line, then one row per cycle, in ring order:
//   cycle,t_s,mode,passive,fault_code,fault_joint,q1..q6,qd1..qd6,q_ref1..q_ref6,
//   tau_cmd1..tau_cmd6,tau_meas1..tau_meas6,tde1..tde6,det1..det6,
//   read_ns,estimate_ns,control_ns,monitor_ns,write_ns,cycle_ns,wakeup_latency_ns,
//   period_measured_s,overrun
// Units: t_s, period_measured_s [s]; q, q_ref [rad]; qd [rad/s]; tau_cmd, tau_meas, tde (TDE
// estimate) [N m]; det = the monitor's residual per joint; *_ns [ns]. Integers in decimal;
// doubles in shortest round-trip form (std::to_chars: parsing the text gives back the same
// double, like %.17g but without the noise digits).
//
// tdlog, format version 1. All integers in the writer's byte order, which must be little-endian
// to be read back (the endianness marker says which; the reader refuses the other). Header:
//   offset size
//        0    8  magic: 'T' 'D' 'L' 'O' 'G' '\r' '\n' 0x1A
//        8    4  u32 format version (1)
//       12    4  u32 endianness marker 0x01020304 (bytes 04 03 02 01 when little-endian)
//       16    4  u32 header size H = 40 + 48 * F (bytes before the first record)
//       20    4  u32 record size R (bytes per record)
//       24    4  u32 field count F
//       28    4  u32 reserved, 0
//       32    8  u64 record count; 0xFFFFFFFFFFFFFFFF while the file is being written (patched
//                on a clean close)
//       40 48*F  field table, one 48-byte entry per field, in record order:
//                  char name[32] (NUL-padded), u32 type, u32 element size [bytes],
//                  u32 element count, u32 offset in the record [bytes]
//   then the records: R bytes each, the fields packed in table order (no padding), so the
//   fields' offsets run 0, size_0, size_0 + size_1, ... and R is the sum of their sizes.
//   Types: 1 u8, 2 u16, 3 u32, 4 u64, 5 i32, 6 f64 (IEEE 754 binary64).
// The fields are the CSV's columns: an element count of 6 is a per-joint vector (CSV columns
// name1..name6) and "stage_ns" (u32 x 5) is the per-stage times (CSV read_ns..write_ns).
// The reader refuses, naming the file and the problem: a bad magic, another version, the other
// byte order, a record size that does not match the field table, a field table other than this
// build's, and a truncated file (short header, a partial last record, or fewer records than the
// header's count).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "tdvdc/firmware/telemetry.hpp"

namespace tdvdc::app {

// ---- CSV -------------------------------------------------------------------------------------

// The header line (no newline).
std::string telemetryCsvHeader();
// Appends one row and its newline. The only CSV row writer (logger and conversion both use it).
void appendTelemetryCsvRow(std::string& out, const fw::TelemetryRecord& r);

// ---- tdlog -----------------------------------------------------------------------------------

inline constexpr std::array<unsigned char, 8> kTdlogMagic = {'T', 'D', 'L', 'O', 'G', '\r', '\n', 0x1A};
inline constexpr std::uint32_t kTdlogVersion = 1;
inline constexpr std::uint32_t kTdlogEndianMarker = 0x01020304;
inline constexpr std::uint64_t kTdlogCountUnknown = ~std::uint64_t{0};
inline constexpr std::size_t kTdlogFixedHeaderBytes = 40;
inline constexpr std::size_t kTdlogFieldEntryBytes = 48;
inline constexpr std::size_t kTdlogRecordCountOffset = 32;

enum class TdlogType : std::uint32_t { kU8 = 1, kU16 = 2, kU32 = 3, kU64 = 4, kI32 = 5, kF64 = 6 };

struct TdlogField {
  std::string name;
  TdlogType type = TdlogType::kU8;
  std::uint32_t element_bytes = 0;
  std::uint32_t count = 0;
  std::uint32_t offset = 0;
};

// This build's field table and record size (the packed TelemetryRecord).
const std::vector<TdlogField>& tdlogFields();
std::size_t tdlogRecordBytes();
// The header bytes for `record_count` records (kTdlogCountUnknown while writing).
std::string tdlogHeader(std::uint64_t record_count);
// Appends r packed per tdlogFields() (tdlogRecordBytes() bytes).
void appendTdlogRecord(std::string& out, const fw::TelemetryRecord& r);

// A tdlog file that cannot be read; what() names the file and what is wrong.
class TdlogError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads a tdlog file record by record. The constructor checks the whole file's shape (header,
// field table, size) and throws TdlogError before any record is read.
class TdlogReader {
 public:
  explicit TdlogReader(const std::string& path);
  ~TdlogReader();
  TdlogReader(const TdlogReader&) = delete;
  TdlogReader& operator=(const TdlogReader&) = delete;

  [[nodiscard]] std::uint64_t records() const noexcept { return records_; }
  // The next record into r; false after the last. Throws TdlogError on a read error.
  bool next(fw::TelemetryRecord& r);

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t records_ = 0;
  std::uint64_t read_ = 0;
  std::vector<unsigned char> buffer_;
  std::size_t buffered_ = 0;  // records in buffer_
  std::size_t next_in_buffer_ = 0;
};

// `tdvdc log2csv`: writes `out` (the logger's CSV for the same records). Returns 0, or prints
// the error to stderr, removes a partial `out` and returns 2 when `in` is missing or not a whole
// tdlog (TdlogError), 1 when `out` cannot be written.
int convertTdlogToCsv(const std::string& in, const std::string& out);

// ---- the logger ------------------------------------------------------------------------------

struct TelemetryProgress {
  double t_s = 0.0;                  // the last record's t_s
  std::uint64_t records_written = 0;
  std::uint64_t dropped = 0;         // the ring's drop counter
};

struct TelemetryLoggerOptions {
  std::string csv_path;    // empty: no CSV
  std::string tdlog_path;  // empty: no tdlog
  // Record time (t_s) between progress reports; 0: none. Without a callback a report is one
  // line on stderr: "telemetry: t = 12.0 s, 120000 records, 0 dropped".
  double progress_every_s = 0.0;
  std::function<void(const TelemetryProgress&)> on_progress;
  // Per file: written out when this full, when idle for flush_idle_s, and on stop().
  std::size_t write_buffer_bytes = std::size_t{1} << 20;
  double flush_idle_s = 1.0;
  // Sleep when the ring is empty (the logger never spins).
  std::chrono::microseconds idle_sleep{1000};
};

class TelemetryLogger {
 public:
  // `ring` must outlive the logger (or its stop()). Nothing is opened until start().
  TelemetryLogger(fw::TelemetryRing& ring, TelemetryLoggerOptions options);
  ~TelemetryLogger();  // stop()
  TelemetryLogger(const TelemetryLogger&) = delete;
  TelemetryLogger& operator=(const TelemetryLogger&) = delete;

  // Opens the files (throws std::runtime_error naming the file) and starts the thread. Once.
  void start();
  // Drains what is in the ring, writes everything out, patches the tdlog record count, closes
  // the files and joins. Everything pushed before the call (that happens-before it, e.g. by
  // joining the producer first) is written. Idempotent.
  void stop();

  // Any thread.
  [[nodiscard]] std::uint64_t recordsWritten() const noexcept { return records_written_.load(std::memory_order_relaxed); }
  // Bytes handed to the files so far (CSV + tdlog, headers included); final after stop().
  [[nodiscard]] std::uint64_t bytesWritten() const noexcept { return bytes_written_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::string lastError() const;  // empty if none; a failed file is abandoned

 private:
  struct Sink {
    std::string path;
    std::FILE* file = nullptr;
    std::string buffer;
    bool failed = false;
  };
  void run() noexcept;
  void writeRecord(const fw::TelemetryRecord& r);
  void flush(Sink& s);
  void close(Sink& s, bool patch_count);
  void fail(Sink& s, const std::string& what);

  fw::TelemetryRing& ring_;
  const TelemetryLoggerOptions options_;
  Sink csv_;    // logger thread only while running
  Sink tdlog_;  // logger thread only while running
  double next_progress_t_s_ = 0.0;
  std::atomic<std::uint64_t> records_written_{0};
  std::atomic<std::uint64_t> bytes_written_{0};
  std::atomic<bool> stop_requested_{false};
  mutable std::mutex error_mutex_;
  std::string last_error_;
  std::thread thread_;
};

// ---- benchmark -------------------------------------------------------------------------------

struct TelemetryBenchResult {
  std::uint64_t records_pushed = 0;
  std::uint64_t records_dropped = 0;
  std::uint64_t records_written = 0;
  std::uint64_t bytes_written = 0;  // CSV + tdlog
  double seconds = 0.0;             // wall time of the producer loop
  bool sched_fifo = false;          // the producer ran at SCHED_FIFO 80
  std::string scheduling;           // "SCHED_FIFO 80", or "SCHED_OTHER (SCHED_FIFO 80 refused: ...)"
  std::int64_t wakeup_latency_max_ns = 0;
  std::string error;                // the logger's lastError(), empty if none
};

// A producer thread at `period_s` (absolute clock_nanosleep deadlines; SCHED_FIFO 80 if
// permitted) pushes realistic records for `seconds` while a TelemetryLogger writes
// dir/telemetry_bench.csv and dir/telemetry_bench.tdlog (dir is created). Prints nothing.
TelemetryBenchResult measureTelemetryDrops(double seconds, double period_s, const std::string& dir);

}  // namespace tdvdc::app
