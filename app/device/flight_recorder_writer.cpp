#include "flight_recorder_writer.hpp"

#include <cerrno>
#include <cstring>

#include <cstdio>
#include <exception>
#include <system_error>
#include <utility>

#include "csv_writer.hpp"
#include "cycle_record_fields.hpp"

namespace tdvdc::app {

namespace {

void appendRow(std::string& s, const fw::CycleRecord& r) {
  CsvLine line(s);
  forEachCycleRecordField(r, [&](const char*, const auto& m) { fieldCells(line, m); });
  line.end();
}

// Writes `text` to `path` via path.tmp and a rename; returns an empty string or the error.
std::string writeFileAtomically(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) return "cannot open " + tmp.string() + " for writing: " + std::strerror(errno);
  const bool wrote = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const bool closed = std::fclose(f) == 0;
  std::error_code ec;
  if (!wrote || !closed) {
    std::filesystem::remove(tmp, ec);
    return "cannot write " + tmp.string();
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return "cannot rename " + tmp.string() + " to " + path.string() + ": " + ec.message();
  }
  return {};
}

}  // namespace

std::string FlightRecorderWriter::csvHeader() {
  std::string h;
  CsvLine line(h);
  const fw::CycleRecord r{};
  forEachCycleRecordField(r, [&](const char* name, const auto& m) { fieldColumns(line, name, fieldElements(m).second); });
  return h;
}

FlightRecorderWriter::FlightRecorderWriter(fw::FlightRecorder& recorder, std::filesystem::path dir,
                                           std::chrono::milliseconds poll_period)
    : recorder_(recorder), dir_(std::move(dir)), poll_period_(poll_period), thread_([this] { run(); }) {}

FlightRecorderWriter::~FlightRecorderWriter() { stop(); }

void FlightRecorderWriter::stop() {
  stop_requested_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
}

std::vector<std::filesystem::path> FlightRecorderWriter::files() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return files_;
}

std::string FlightRecorderWriter::lastError() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_error_;
}

void FlightRecorderWriter::run() {
  for (;;) {
    // Read the stop flag before looking at the recorder, so a freeze that happened before
    // stop() is still written out on this last pass.
    const bool stopping = stop_requested_.load(std::memory_order_acquire);
    if (recorder_.frozen()) writeOut();
    if (stopping) return;
    std::this_thread::sleep_for(poll_period_);
  }
}

void FlightRecorderWriter::writeOut() {
  std::string error;
  std::filesystem::path path;
  try {
    recorder_.snapshot(buffer_);
    std::error_code ec;
    std::filesystem::create_directories(dir_, ec);
    if (ec) {
      error = "cannot create " + dir_.string() + ": " + ec.message();
    } else {
      for (;; ++next_index_) {
        path = dir_ / ("flight_" + std::to_string(next_index_) + ".csv");
        if (!std::filesystem::exists(path, ec)) break;
      }
      ++next_index_;
      std::string text = csvHeader() + '\n';
      text.reserve(text.size() + buffer_.size() * 600);
      for (const fw::CycleRecord& r : buffer_) appendRow(text, r);
      error = writeFileAtomically(path, text);
    }
  } catch (const std::exception& e) {  // e.g. bad_alloc: kept, never thrown across threads
    error = std::string("flight recorder write failed: ") + e.what();
  }
  // Rearm even after a failure: the next fault must still be caught.
  recorder_.rearm();

  std::lock_guard<std::mutex> lock(mutex_);
  if (error.empty()) {
    files_.push_back(path);
    files_written_.fetch_add(1, std::memory_order_release);
  } else {
    last_error_ = error;
  }
}

}  // namespace tdvdc::app
