#include "flight_recorder_writer.hpp"

#include <charconv>
#include <cstdio>
#include <exception>
#include <system_error>
#include <utility>

namespace tdvdc::app {

namespace {

void appendNumber(std::string& s, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  s.append(buf, r.ptr);
}

void appendNumber(std::string& s, std::uint64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  s.append(buf, r.ptr);
}

void appendJoints(std::string& s, const fw::JointVec& v) {
  for (int j = 0; j < fw::kNumJoints; ++j) {
    s += ',';
    appendNumber(s, v[j]);
  }
}

void appendRow(std::string& s, const fw::CycleRecord& r) {
  appendNumber(s, r.cycle);
  s += ',';
  appendNumber(s, r.t_s);
  appendJoints(s, r.q_rad);
  appendJoints(s, r.qd_rad_s);
  appendJoints(s, r.q_ref_rad);
  appendJoints(s, r.tau_cmd_Nm);
  appendJoints(s, r.tau_meas_Nm);
  appendJoints(s, r.tde_estimate_Nm);
  appendJoints(s, r.detector_signal);
  for (const std::uint64_t v : {std::uint64_t{r.mode}, std::uint64_t{r.passive}, std::uint64_t{r.fault_code},
                                std::uint64_t{r.fault_joint}}) {
    s += ',';
    appendNumber(s, v);
  }
  s += '\n';
}

// Writes `text` to `path` via path.tmp and a rename; returns an empty string or the error.
std::string writeFileAtomically(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) return "cannot open " + tmp.string() + " for writing";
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
  std::string h = "cycle,t_s";
  for (const char* prefix : {"q", "qd", "qref", "tau_cmd", "tau_meas", "H", "sig"}) {
    for (int j = 1; j <= fw::kNumJoints; ++j) {
      h += ',';
      h += prefix;
      h += static_cast<char>('0' + j);
    }
  }
  h += ",mode,passive,fault_code,fault_joint";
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
