// The flight recorder's non-real-time side: a thread that polls a FlightRecorder every few
// milliseconds and, each time it finds it frozen (a fault), copies it out, writes
// <dir>/flight_<n>.csv and rearms it. Errors (cannot create or write the file) are kept as a
// string for the owner to report; nothing is thrown across threads. The recorder is rearmed even
// after a failed write, so a later fault is still caught.
//
// CSV: one header line naming the columns, then one row per cycle, oldest first. The columns are
// the telemetry CSV's for the same CycleRecord, under the same names and in the same order (its
// first 48; app/src/cycle_record_fields.hpp is the one list, docs/telemetry.md the units):
//   cycle,t_s,mode,passive,fault_code,fault_joint,q1..q6,qd1..qd6,q_ref1..q_ref6,
//   tau_cmd1..tau_cmd6,tau_meas1..tau_meas6,tde1..tde6,det1..det6
// Units: t_s [s]; q, q_ref [rad]; qd [rad/s]; tau_cmd, tau_meas, tde (TDE estimate H) [N m]; det =
// the monitor's residual per joint (units per detector); mode = the mode machine's state; passive
// = the passive joint mask (bit j = joint j+1); fault_code = FaultCode number (0 none);
// fault_joint 1-based (0 none). Numbers as in every CSV here (app/src/csv_writer.hpp): integers
// in decimal, doubles in shortest round-trip form.
//
// <n> starts at 1 and skips names that already exist in <dir>, so earlier recordings are never
// overwritten. A file appears under its final name only once complete (written as .tmp, renamed).
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "tdvdc/firmware/flight_recorder.hpp"

namespace tdvdc::app {

class FlightRecorderWriter {
 public:
  // Starts the thread. `recorder` must outlive this object (or its stop()). `dir` is created if
  // missing (on the first write).
  FlightRecorderWriter(fw::FlightRecorder& recorder, std::filesystem::path dir,
                       std::chrono::milliseconds poll_period = std::chrono::milliseconds(2));
  ~FlightRecorderWriter();  // stop()
  FlightRecorderWriter(const FlightRecorderWriter&) = delete;
  FlightRecorderWriter& operator=(const FlightRecorderWriter&) = delete;

  // Stops polling and joins the thread; a recorder frozen at that moment is still written out
  // first. Idempotent.
  void stop();

  // Any thread.
  [[nodiscard]] std::size_t filesWritten() const noexcept { return files_written_.load(std::memory_order_acquire); }
  [[nodiscard]] std::vector<std::filesystem::path> files() const;  // written so far, in order
  [[nodiscard]] std::string lastError() const;                       // empty if none

  // The header line (without the newline); exposed for tests and docs.
  static std::string csvHeader();

 private:
  void run();
  void writeOut();  // the recorder is frozen: snapshot, write, rearm

  fw::FlightRecorder& recorder_;
  const std::filesystem::path dir_;
  const std::chrono::milliseconds poll_period_;
  std::vector<fw::CycleRecord> buffer_;  // writer thread only; reused between faults
  std::size_t next_index_ = 1;           // writer thread only

  mutable std::mutex mutex_;  // guards files_ and last_error_ (non-RT side only)
  std::vector<std::filesystem::path> files_;
  std::string last_error_;
  std::atomic<std::size_t> files_written_{0};
  std::atomic<bool> stop_requested_{false};
  std::thread thread_;  // last: started after every member above is initialised
};

}  // namespace tdvdc::app
