#include "telemetry_log.hpp"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <memory>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <utility>

#include "csv_writer.hpp"
#include "cycle_record_fields.hpp"

namespace tdvdc::app {

namespace {

// ---- the one description of a record's fields: tdlog table, packing, CSV columns ----------

// Calls f(name, member) for every field, in file/CSV order: the CycleRecord's fields (the list
// the flight recordings share, cycle_record_fields.hpp), then the executive's timing. Rec is
// TelemetryRecord, maybe const.
template <class Rec, class F>
void forEachField(Rec& r, F&& f) {
  forEachCycleRecordField(r.cycle, f);
  f("stage_ns", r.stage_ns);
  f("cycle_ns", r.cycle_ns);
  f("wakeup_latency_ns", r.wakeup_latency_ns);
  f("period_measured_s", r.period_measured_s);
  f("overrun", r.overrun);
}

template <class>
inline constexpr bool kAlwaysFalse = false;

template <class E>
constexpr TdlogType typeOf() {
  if constexpr (std::is_same_v<E, std::uint8_t>) return TdlogType::kU8;
  else if constexpr (std::is_same_v<E, std::uint16_t>) return TdlogType::kU16;
  else if constexpr (std::is_same_v<E, std::uint32_t>) return TdlogType::kU32;
  else if constexpr (std::is_same_v<E, std::uint64_t>) return TdlogType::kU64;
  else if constexpr (std::is_same_v<E, std::int32_t>) return TdlogType::kI32;
  else if constexpr (std::is_same_v<E, double>) return TdlogType::kF64;
  else static_assert(kAlwaysFalse<E>, "add the type to TdlogType and docs/telemetry.md");
}

const char* typeName(std::uint32_t t) {
  switch (static_cast<TdlogType>(t)) {
    case TdlogType::kU8: return "u8";
    case TdlogType::kU16: return "u16";
    case TdlogType::kU32: return "u32";
    case TdlogType::kU64: return "u64";
    case TdlogType::kI32: return "i32";
    case TdlogType::kF64: return "f64";
  }
  return nullptr;
}

std::uint32_t typeBytes(std::uint32_t t) {
  switch (static_cast<TdlogType>(t)) {
    case TdlogType::kU8: return 1;
    case TdlogType::kU16: return 2;
    case TdlogType::kU32: return 4;
    case TdlogType::kU64: return 8;
    case TdlogType::kI32: return 4;
    case TdlogType::kF64: return 8;
  }
  return 0;
}

void putU32(std::string& s, std::uint32_t v) { s.append(reinterpret_cast<const char*>(&v), sizeof v); }
void putU64(std::string& s, std::uint64_t v) { s.append(reinterpret_cast<const char*>(&v), sizeof v); }
std::uint32_t getU32(const unsigned char* p) {
  std::uint32_t v = 0;
  std::memcpy(&v, p, sizeof v);
  return v;
}
std::uint64_t getU64(const unsigned char* p) {
  std::uint64_t v = 0;
  std::memcpy(&v, p, sizeof v);
  return v;
}

std::string hexBytes(const unsigned char* p, std::size_t n) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s;
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0) s += ' ';
    s += kHex[p[i] >> 4];
    s += kHex[p[i] & 0xF];
  }
  return s;
}

std::string describe(const std::string& name, std::uint32_t type, std::uint32_t count, std::uint32_t offset) {
  const char* t = typeName(type);
  std::string s = "'" + name + "' ";
  s.append(t != nullptr ? t : ("type " + std::to_string(type)).c_str());
  s.append(" x ").append(std::to_string(count)).append(" at offset ").append(std::to_string(offset));
  return s;
}

void unpackTdlogRecord(const unsigned char* in, fw::TelemetryRecord& r) {
  std::size_t offset = 0;
  forEachField(r, [&](const char*, auto& m) {
    const auto [p, n] = fieldElements(m);
    std::memcpy(p, in + offset, sizeof(*p) * n);  // into the element type: no aliasing issue
    offset += sizeof(*p) * n;
  });
}

std::string errnoText() { return std::error_code(errno, std::generic_category()).message(); }  // thread-safe

}  // namespace

// ---- CSV ---------------------------------------------------------------------------------------

std::string telemetryCsvHeader() {
  std::string h;
  CsvLine line(h);
  const fw::TelemetryRecord r{};
  forEachField(r, [&](const char* name, const auto& m) {
    const std::size_t n = fieldElements(m).second;
    if (n > 1 && std::string_view(name) == "stage_ns") {
      for (std::size_t i = 0; i < n; ++i) line.name(std::string(fw::stageName(static_cast<fw::Stage>(i))) + "_ns");
    } else {
      fieldColumns(line, name, n);
    }
  });
  return h;
}

void appendTelemetryCsvRow(std::string& out, const fw::TelemetryRecord& r) {
  CsvLine line(out);
  forEachField(r, [&](const char*, const auto& m) { fieldCells(line, m); });
  line.end();
}

// ---- tdlog -------------------------------------------------------------------------------------

const std::vector<TdlogField>& tdlogFields() {
  static const std::vector<TdlogField> fields = [] {
    std::vector<TdlogField> v;
    std::uint32_t offset = 0;
    const fw::TelemetryRecord r{};
    forEachField(r, [&](const char* name, const auto& m) {
      const auto [p, n] = fieldElements(m);
      using E = std::remove_cv_t<std::remove_pointer_t<std::remove_const_t<decltype(p)>>>;
      v.push_back({name, typeOf<E>(), sizeof(E), static_cast<std::uint32_t>(n), offset});
      offset += static_cast<std::uint32_t>(sizeof(E) * n);
    });
    return v;
  }();
  return fields;
}

std::size_t tdlogRecordBytes() {
  const TdlogField& last = tdlogFields().back();
  return last.offset + std::size_t{last.element_bytes} * last.count;
}

std::string tdlogHeader(std::uint64_t record_count) {
  const std::vector<TdlogField>& fields = tdlogFields();
  std::string h(reinterpret_cast<const char*>(kTdlogMagic.data()), kTdlogMagic.size());
  putU32(h, kTdlogVersion);
  putU32(h, kTdlogEndianMarker);
  putU32(h, static_cast<std::uint32_t>(kTdlogFixedHeaderBytes + kTdlogFieldEntryBytes * fields.size()));
  putU32(h, static_cast<std::uint32_t>(tdlogRecordBytes()));
  putU32(h, static_cast<std::uint32_t>(fields.size()));
  putU32(h, 0);
  putU64(h, record_count);
  for (const TdlogField& f : fields) {
    std::string name = f.name;
    name.resize(32, '\0');
    h += name;
    putU32(h, static_cast<std::uint32_t>(f.type));
    putU32(h, f.element_bytes);
    putU32(h, f.count);
    putU32(h, f.offset);
  }
  return h;
}

void appendTdlogRecord(std::string& out, const fw::TelemetryRecord& r) {
  forEachField(r, [&](const char*, const auto& m) {
    const auto [p, n] = fieldElements(m);
    out.append(reinterpret_cast<const char*>(p), sizeof(*p) * n);
  });
}

namespace {

// ---- the reader's checks of a file's header, each throwing TdlogError("<path>: <what>") -------

TdlogError tdlogError(const std::string& path, const std::string& what) { return TdlogError(path + ": " + what); }

// The fixed header's fields.
struct TdlogFixedHeader {
  std::uint32_t header_bytes = 0;  // fixed header + field table
  std::uint32_t record_bytes = 0;
  std::uint32_t field_count = 0;
  std::uint64_t count = 0;  // records, or kTdlogCountUnknown
};

// Reads the fixed header from the start of `file`: magic, byte order, version, a plausible field
// count and the header size it implies.
TdlogFixedHeader readTdlogFixedHeader(std::FILE* file, const std::string& path) {
  unsigned char fixed[kTdlogFixedHeaderBytes] = {};
  const std::size_t got = std::fread(fixed, 1, sizeof fixed, file);
  if (got < kTdlogMagic.size()) {
    throw tdlogError(path, "truncated: " + std::to_string(got) + " bytes, not even the 8-byte tdlog magic");
  }
  if (std::memcmp(fixed, kTdlogMagic.data(), kTdlogMagic.size()) != 0) {
    throw tdlogError(path, "not a tdlog file: bad magic " + hexBytes(fixed, 8) + " (expected " +
                               hexBytes(kTdlogMagic.data(), 8) + ")");
  }
  if (got < sizeof fixed) {
    throw tdlogError(path,
                     "truncated header: " + std::to_string(got) + " of " + std::to_string(sizeof fixed) + " bytes");
  }
  const std::uint32_t version = getU32(fixed + 8);
  const std::uint32_t marker = getU32(fixed + 12);
  TdlogFixedHeader h;
  h.header_bytes = getU32(fixed + 16);
  h.record_bytes = getU32(fixed + 20);
  h.field_count = getU32(fixed + 24);
  h.count = getU64(fixed + kTdlogRecordCountOffset);
  if (marker == 0x04030201u) {
    throw tdlogError(path, "written in the other byte order (endianness marker bytes " + hexBytes(fixed + 12, 4) +
                               "); this reader does not byte-swap");
  }
  if (marker != kTdlogEndianMarker) throw tdlogError(path, "bad endianness marker bytes " + hexBytes(fixed + 12, 4));
  if (version != kTdlogVersion) {
    throw tdlogError(path, "unsupported format version " + std::to_string(version) + " (this build reads version " +
                               std::to_string(kTdlogVersion) + ")");
  }
  if (h.field_count == 0 || h.field_count > 4096) {
    throw tdlogError(path, "implausible field count " + std::to_string(h.field_count));
  }
  const std::uint64_t expected_header = kTdlogFixedHeaderBytes + std::uint64_t{kTdlogFieldEntryBytes} * h.field_count;
  if (h.header_bytes != expected_header) {
    throw tdlogError(path, "header size " + std::to_string(h.header_bytes) + " does not match its " +
                               std::to_string(h.field_count) + " fields (expected " + std::to_string(expected_header) +
                               ")");
  }
  return h;
}

// Reads the field table that follows the fixed header (the file has `size` bytes).
std::vector<unsigned char> readTdlogFieldTable(std::FILE* file, const std::string& path, std::uintmax_t size,
                                               const TdlogFixedHeader& h) {
  if (size < h.header_bytes) {
    throw tdlogError(path, "truncated field table: file has " + std::to_string(size) + " bytes, header needs " +
                               std::to_string(h.header_bytes));
  }
  std::vector<unsigned char> table(kTdlogFieldEntryBytes * h.field_count);
  if (std::fread(table.data(), 1, table.size(), file) != table.size()) {
    throw tdlogError(path, "cannot read the field table");
  }
  return table;
}

// The table must describe exactly record_bytes packed bytes, and be this build's table.
void checkTdlogFieldTable(const std::vector<unsigned char>& table, const std::string& path, const TdlogFixedHeader& h) {
  const std::vector<TdlogField>& ours = tdlogFields();
  std::uint64_t end = 0;
  std::string mismatch;
  for (std::uint32_t i = 0; i < h.field_count; ++i) {
    const unsigned char* e = table.data() + kTdlogFieldEntryBytes * i;
    if (std::memchr(e, '\0', 32) == nullptr) {
      throw tdlogError(path, "field " + std::to_string(i) + ": name not NUL-terminated");
    }
    const std::string name(reinterpret_cast<const char*>(e));
    const std::uint32_t type = getU32(e + 32), elem = getU32(e + 36), n = getU32(e + 40), offset = getU32(e + 44);
    const std::string where = "field " + std::to_string(i) + " " + describe(name, type, n, offset);
    if (typeName(type) == nullptr) throw tdlogError(path, where + ": unknown type code " + std::to_string(type));
    if (elem != typeBytes(type)) {
      throw tdlogError(path, where + ": element size " + std::to_string(elem) + " for its type");
    }
    if (offset != end) {
      throw tdlogError(path, where + ": expected offset " + std::to_string(end) + " (fields are packed in order)");
    }
    end += std::uint64_t{elem} * n;
    if (mismatch.empty()) {
      if (i >= ours.size()) {
        mismatch = where + " is not in this build's record";
      } else if (const TdlogField& o = ours[i];
                 name != o.name || type != static_cast<std::uint32_t>(o.type) || n != o.count) {
        mismatch = where + ", expected " + describe(o.name, static_cast<std::uint32_t>(o.type), o.count, o.offset);
      }
    }
  }
  if (end != h.record_bytes) {
    throw tdlogError(path, "record size " + std::to_string(h.record_bytes) +
                               " does not match the field table (its fields take " + std::to_string(end) + " bytes)");
  }
  if (mismatch.empty() && h.field_count != ours.size()) {
    mismatch = std::to_string(h.field_count) + " fields, this build's record has " + std::to_string(ours.size());
  }
  if (!mismatch.empty()) throw tdlogError(path, "field table is not this build's TelemetryRecord: " + mismatch);
}

// The whole records after the header of a `size`-byte file: all of them, and as many as the
// header says unless the count is unknown (the writer did not close cleanly).
std::uint64_t countTdlogRecords(const std::string& path, std::uintmax_t size, const TdlogFixedHeader& h) {
  const std::uint64_t payload = size - h.header_bytes;
  const std::uint64_t whole = payload / h.record_bytes;
  if (payload % h.record_bytes != 0) {
    throw tdlogError(path, "truncated: the last record has " + std::to_string(payload % h.record_bytes) + " of " +
                               std::to_string(h.record_bytes) + " bytes (after " + std::to_string(whole) +
                               " whole records)");
  }
  if (h.count != kTdlogCountUnknown && whole < h.count) {
    throw tdlogError(path, "truncated: the header says " + std::to_string(h.count) + " records, the file holds " +
                               std::to_string(whole));
  }
  if (h.count != kTdlogCountUnknown && whole > h.count) {
    throw tdlogError(path, "the header says " + std::to_string(h.count) + " records, the file holds " +
                               std::to_string(whole) + " (trailing data)");
  }
  return whole;
}

}  // namespace

TdlogReader::TdlogReader(const std::string& path) : path_(path) {
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw tdlogError(path, "cannot read: " + ec.message());
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) throw tdlogError(path, "cannot open: " + errnoText());
  try {
    const TdlogFixedHeader header = readTdlogFixedHeader(file_, path);
    checkTdlogFieldTable(readTdlogFieldTable(file_, path, size, header), path, header);
    records_ = countTdlogRecords(path, size, header);  // count unknown: every whole record
    buffer_.resize(std::size_t{header.record_bytes} * 4096);
  } catch (...) {
    std::fclose(file_);
    file_ = nullptr;
    throw;
  }
}

TdlogReader::~TdlogReader() {
  if (file_ != nullptr) std::fclose(file_);
}

bool TdlogReader::next(fw::TelemetryRecord& r) {
  if (read_ >= records_) return false;
  const std::size_t record_bytes = tdlogRecordBytes();
  if (next_in_buffer_ == buffered_) {
    const std::uint64_t left = records_ - read_;
    const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(left, buffer_.size() / record_bytes));
    if (std::fread(buffer_.data(), record_bytes, want, file_) != want) {
      throw TdlogError(path_ + ": read error at record " + std::to_string(read_) + ": " + errnoText());
    }
    buffered_ = want;
    next_in_buffer_ = 0;
  }
  unpackTdlogRecord(buffer_.data() + next_in_buffer_ * record_bytes, r);
  ++next_in_buffer_;
  ++read_;
  return true;
}

int convertTdlogToCsv(const std::string& in, const std::string& out) {
  std::FILE* f = nullptr;
  bool created = false;
  try {
    TdlogReader reader(in);  // refuses a bad file before `out` is touched
    f = std::fopen(out.c_str(), "wb");
    if (f == nullptr) throw std::runtime_error("cannot open " + out + " for writing: " + errnoText());
    created = true;
    constexpr std::size_t kChunkBytes = std::size_t{1} << 20;
    std::string text = telemetryCsvHeader() + '\n';
    text.reserve(kChunkBytes + 8192);
    auto write = [&] {
      if (std::fwrite(text.data(), 1, text.size(), f) != text.size()) {
        throw std::runtime_error("cannot write " + out + ": " + errnoText());
      }
      text.clear();
    };
    fw::TelemetryRecord r;
    while (reader.next(r)) {
      appendTelemetryCsvRow(text, r);
      if (text.size() >= kChunkBytes) write();
    }
    write();
    const int closed = std::fclose(f);
    f = nullptr;
    if (closed != 0) throw std::runtime_error("cannot write " + out + ": " + errnoText());
    return 0;
  } catch (const std::exception& e) {
    if (f != nullptr) std::fclose(f);
    if (created) {
      std::error_code ec;
      std::filesystem::remove(out, ec);
    }
    std::fprintf(stderr, "tdvdc log2csv: error: %s\n", e.what());
    // A bad input file is the caller's mistake (exit 2, as bad options and configuration are);
    // a failure to write the CSV is the run's (1).
    return dynamic_cast<const TdlogError*>(&e) != nullptr ? 2 : 1;
  }
}

// ---- the logger --------------------------------------------------------------------------------

TelemetryLogger::TelemetryLogger(fw::TelemetryRing& ring, TelemetryLoggerOptions options)
    : ring_(ring), options_(std::move(options)) {}

TelemetryLogger::~TelemetryLogger() { stop(); }

std::string TelemetryLogger::lastError() const {
  std::lock_guard<std::mutex> lock(error_mutex_);
  return last_error_;
}

void TelemetryLogger::start() {
  if (thread_.joinable() || stop_requested_.load(std::memory_order_relaxed)) {
    throw std::logic_error("TelemetryLogger::start(): already started (or stopped); a logger runs once");
  }
  auto open = [&](Sink& s, const std::string& path, std::string header) {
    if (path.empty()) return;
    s.path = path;
    s.file = std::fopen(path.c_str(), "wb");
    if (s.file == nullptr) throw std::runtime_error("telemetry: cannot open " + path + " for writing: " + errnoText());
    std::setvbuf(s.file, nullptr, _IONBF, 0);  // buffered here, in large blocks
    s.buffer = std::move(header);
    s.buffer.reserve(options_.write_buffer_bytes + 8192);  // + one row: no reallocation while running
  };
  try {
    open(csv_, options_.csv_path, telemetryCsvHeader() + '\n');
    open(tdlog_, options_.tdlog_path, tdlogHeader(kTdlogCountUnknown));
  } catch (...) {
    for (Sink* s : {&csv_, &tdlog_}) {
      if (s->file != nullptr) std::fclose(s->file);
      s->file = nullptr;
    }
    throw;
  }
  next_progress_t_s_ = options_.progress_every_s;
  thread_ = std::thread([this] { run(); });
}

void TelemetryLogger::stop() {
  stop_requested_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
}

void TelemetryLogger::fail(Sink& s, const std::string& what) {
  s.failed = true;
  s.buffer.clear();
  std::lock_guard<std::mutex> lock(error_mutex_);
  if (last_error_.empty()) last_error_ = what;
}

void TelemetryLogger::flush(Sink& s) {
  if (s.file == nullptr || s.failed || s.buffer.empty()) return;
  const std::size_t n = std::fwrite(s.buffer.data(), 1, s.buffer.size(), s.file);
  bytes_written_.store(bytes_written_.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  if (n != s.buffer.size()) {
    fail(s, "telemetry: cannot write " + s.path + ": " + errnoText());
    return;
  }
  s.buffer.clear();  // keeps its capacity
}

void TelemetryLogger::close(Sink& s, bool patch_count) {
  if (s.file == nullptr) return;
  flush(s);
  if (patch_count && !s.failed) {
    const std::uint64_t count = records_written_.load(std::memory_order_relaxed);
    if (std::fseek(s.file, static_cast<long>(kTdlogRecordCountOffset), SEEK_SET) != 0 ||
        std::fwrite(&count, sizeof count, 1, s.file) != 1) {
      fail(s, "telemetry: cannot write the record count into " + s.path + ": " + errnoText());
    }
  }
  if (std::fclose(s.file) != 0 && !s.failed) fail(s, "telemetry: cannot write " + s.path + ": " + errnoText());
  s.file = nullptr;
}

void TelemetryLogger::writeRecord(const fw::TelemetryRecord& r) {
  if (csv_.file != nullptr && !csv_.failed) {
    appendTelemetryCsvRow(csv_.buffer, r);
    if (csv_.buffer.size() >= options_.write_buffer_bytes) flush(csv_);
  }
  if (tdlog_.file != nullptr && !tdlog_.failed) {
    appendTdlogRecord(tdlog_.buffer, r);
    if (tdlog_.buffer.size() >= options_.write_buffer_bytes) flush(tdlog_);
  }
  const std::uint64_t written = records_written_.load(std::memory_order_relaxed) + 1;
  records_written_.store(written, std::memory_order_relaxed);
  if (options_.progress_every_s > 0.0 && r.cycle.t_s >= next_progress_t_s_) {
    const TelemetryProgress p{r.cycle.t_s, written, ring_.dropped()};
    next_progress_t_s_ = (std::floor(r.cycle.t_s / options_.progress_every_s) + 1.0) * options_.progress_every_s;
    if (options_.on_progress) {
      options_.on_progress(p);
    } else {
      std::fprintf(stderr, "telemetry: t = %.1f s, %llu records, %llu dropped\n", p.t_s,
                   static_cast<unsigned long long>(p.records_written), static_cast<unsigned long long>(p.dropped));
    }
  }
}

void TelemetryLogger::run() noexcept {
  using Clock = std::chrono::steady_clock;
  auto last_flush = Clock::now();
  const auto flush_idle = std::chrono::duration<double>(options_.flush_idle_s);
  fw::TelemetryRecord r;
  for (;;) {
    // Read the flag before draining: whatever was pushed before stop() is in the ring by now.
    const bool stopping = stop_requested_.load(std::memory_order_acquire);
    bool any = false;
    try {
      // At most one ring's worth per pass, so a producer that outpaces us cannot keep us from
      // seeing stop().
      for (std::size_t k = 0; k < fw::TelemetryRing::capacity() && ring_.tryPop(r); ++k) {
        any = true;
        writeRecord(r);
      }
      if (!any && !stopping && Clock::now() - last_flush >= flush_idle) {
        flush(csv_);
        flush(tdlog_);
        last_flush = Clock::now();
      }
    } catch (const std::exception& e) {  // e.g. a throwing progress callback: kept, not rethrown
      std::lock_guard<std::mutex> lock(error_mutex_);
      if (last_error_.empty()) last_error_ = std::string("telemetry logger: ") + e.what();
    }
    if (stopping && !any) break;
    if (!any) std::this_thread::sleep_for(options_.idle_sleep);
  }
  close(csv_, false);
  close(tdlog_, true);
}

// ---- benchmark ---------------------------------------------------------------------------------

namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000;

std::int64_t toNs(const timespec& t) { return std::int64_t{t.tv_sec} * kNsPerS + t.tv_nsec; }
timespec fromNs(std::int64_t ns) {
  timespec t{};
  t.tv_sec = static_cast<time_t>(ns / kNsPerS);
  t.tv_nsec = static_cast<long>(ns % kNsPerS);
  return t;
}
std::int64_t nowNs() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return toNs(t);
}

// A cycle of a slow pick-and-place motion: every double has full-length digits, as in a run.
void fillBenchRecord(fw::TelemetryRecord& r, std::uint64_t cycle, double t_s, std::int64_t latency_ns,
                     double period_s) {
  r.cycle.cycle = cycle;
  r.cycle.t_s = t_s;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const double s = std::sin(0.7 * t_s + 0.9 * j);
    const double c = std::cos(0.7 * t_s + 0.9 * j);
    r.cycle.q_rad[j] = 1.1 * s;
    r.cycle.qd_rad_s[j] = 0.77 * c;
    r.cycle.q_ref_rad[j] = 1.1 * s + 1e-4 * c;
    r.cycle.tau_cmd_Nm[j] = 40.0 * c + 3.0 * s;
    r.cycle.tau_meas_Nm[j] = 40.0 * c + 3.1 * s;
    r.cycle.tde_estimate_Nm[j] = 0.1 * s * c;
    r.cycle.detector_signal[j] = 1e-3 * s;
  }
  r.cycle.mode = 1;
  for (std::size_t i = 0; i < fw::kNumStages; ++i) r.stage_ns[i] = static_cast<std::uint32_t>(400 + 97 * i + cycle % 113);
  r.cycle_ns = 3000 + static_cast<std::uint32_t>(cycle % 1013);
  r.wakeup_latency_ns = static_cast<std::int32_t>(std::min<std::int64_t>(latency_ns, INT32_MAX));
  r.period_measured_s = period_s;
  r.overrun = 0;
}

}  // namespace

TelemetryBenchResult measureTelemetryDrops(double seconds, double period_s, const std::string& dir) {
  if (!(seconds > 0.0) || !(period_s > 0.0)) {
    throw std::invalid_argument("measureTelemetryDrops: seconds and period_s must be > 0");
  }
  std::filesystem::create_directories(dir);
  const auto ring = std::make_unique<fw::TelemetryRing>();
  TelemetryLoggerOptions opt;
  opt.csv_path = (std::filesystem::path(dir) / "telemetry_bench.csv").string();
  opt.tdlog_path = (std::filesystem::path(dir) / "telemetry_bench.tdlog").string();
  TelemetryLogger logger(*ring, opt);
  logger.start();

  TelemetryBenchResult res;
  const auto cycles = static_cast<std::uint64_t>(std::llround(seconds / period_s));
  const auto period_ns = static_cast<std::int64_t>(std::llround(period_s * 1e9));
  std::thread producer([&] {
    sched_param sp{};
    sp.sched_priority = 80;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    res.sched_fifo = rc == 0;
    res.scheduling = rc == 0 ? "SCHED_FIFO 80"
                             : "SCHED_OTHER (SCHED_FIFO 80 refused: " +
                                   std::error_code(rc, std::generic_category()).message() + ")";
    fw::TelemetryRecord r;
    const std::int64_t t0_ns = nowNs();
    std::int64_t deadline_ns = t0_ns;
    std::int64_t prev_wake_ns = t0_ns;
    for (std::uint64_t k = 0; k < cycles; ++k) {
      deadline_ns += period_ns;
      const timespec deadline = fromNs(deadline_ns);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr) == EINTR) {
      }
      const std::int64_t wake_ns = nowNs();
      const std::int64_t latency_ns = wake_ns - deadline_ns;
      res.wakeup_latency_max_ns = std::max(res.wakeup_latency_max_ns, latency_ns);
      const double measured_period_s = static_cast<double>(wake_ns - prev_wake_ns) * 1e-9;
      fillBenchRecord(r, k, static_cast<double>(k) * period_s, latency_ns, measured_period_s);
      prev_wake_ns = wake_ns;
      ring->tryPush(r);
    }
    res.seconds = static_cast<double>(nowNs() - t0_ns) * 1e-9;
  });
  producer.join();
  logger.stop();
  res.records_pushed = ring->pushed();
  res.records_dropped = ring->dropped();
  res.records_written = logger.recordsWritten();
  res.bytes_written = logger.bytesWritten();
  res.error = logger.lastError();
  return res;
}

}  // namespace tdvdc::app
