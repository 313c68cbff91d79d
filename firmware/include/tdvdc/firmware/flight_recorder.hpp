// The flight recorder: a preallocated ring holding the last `capacity` control cycles (state,
// commands, estimates, detector signals, mode), frozen on a fault so the history that led to it
// survives, and copied out by a non-real-time thread (app/device/flight_recorder_writer.hpp writes
// it as CSV) which then rearms it.
//
// Real-time contract: record(), freeze() and frozen() are noexcept, O(1), allocation-, lock- and
// I/O-free. The ring is allocated once, in the constructor; its capacity never changes.
//
// Threads: ONE producer (the control cycle: record(), freeze()) and ONE consumer (the writer:
// snapshot(), rearm()). frozen(), capacity() and recorded() may be called from any thread.
//
// Hand-off: the ring (records_, head_, count_) is plain memory whose ownership moves between the
// two threads through one atomic state word, state_:
//
//   kRecording ──freeze(N>0)──▶ freezing(N) ──N more record()s──▶ kFrozen ──rearm()──▶ kRecording
//        │                          └──completePendingFreeze()──────▲
//        └──────────────freeze(0)────────────────────────────────────▲
//
//   * Only the producer changes state_ while it is not kFrozen (recording -> freezing -> frozen);
//     only the consumer changes it while it is kFrozen (frozen -> recording). So each transition
//     has exactly one writer and none can be lost.
//   * The producer's store of kFrozen is a RELEASE: every ring write before it (the last record,
//     head_, count_) happens-before anything the consumer does after its ACQUIRE load that sees
//     kFrozen (snapshot() and rearm() both begin with one).
//   * rearm() clears head_/count_ and then stores kRecording with RELEASE; record() loads state_
//     with ACQUIRE before it writes the ring, so the consumer's last reads of the ring and its
//     clearing of it happen-before the producer's next write.
//   * The countdown stores (freezing(N) -> freezing(N-1), recording -> freezing(N)) are relaxed:
//     the consumer acts only on kFrozen, and nothing is published by them.
//   * recorded_ (a lifetime counter for diagnostics) is written by the producer only, relaxed.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "tdvdc/firmware/controller.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::fw {

// One control cycle as the recorder keeps it. Plain data; copied whole into the ring.
struct CycleRecord {
  std::uint64_t cycle = 0;  // control-cycle counter
  double t_s = 0.0;         // controller time
  JointVec q_rad = JointVec::Zero();            // measured position
  JointVec qd_rad_s = JointVec::Zero();         // measured velocity
  JointVec q_ref_rad = JointVec::Zero();        // reference position
  JointVec tau_cmd_Nm = JointVec::Zero();       // commanded torque (after saturation)
  JointVec tau_meas_Nm = JointVec::Zero();      // drive-measured torque
  JointVec tde_estimate_Nm = JointVec::Zero();  // TDE estimate H of the lumped unknown dynamics
  JointVec detector_signal = JointVec::Zero();  // per joint, the monitor's main residual (units per detector)
  std::uint8_t mode = 0;                        // the mode machine's state, as an integer
  JointMask passive = kNoJoints;                // passive (dead-actuator) set; bit j: joint j+1
  std::uint16_t fault_code = 0;                 // first FaultCode number since start / reset, 0 = none
  std::uint8_t fault_joint = 0;                 // its joint, 1-based (FaultEvent::joint + 1), 0 = none
};

class FlightRecorder {
 public:
  // Allocates the ring (set-up only). E.g. 2 s at 10 kHz = 20000 records, plus a margin.
  // Throws std::invalid_argument for capacity 0.
  explicit FlightRecorder(std::size_t capacity_records);
  FlightRecorder(const FlightRecorder&) = delete;
  FlightRecorder& operator=(const FlightRecorder&) = delete;

  // Producer (RT thread). O(1) copy into the ring, overwriting the oldest record once full.
  // Ignored while frozen. Counts down a pending freeze.
  void record(const CycleRecord& r) noexcept;
  // Producer (RT thread). Stop recording after post_trigger_records more records (0: at once),
  // so the ring keeps the pre-fault history plus a little of the aftermath. post_trigger_records
  // is clamped to capacity() - 1, so at least the last pre-trigger record survives. Idempotent:
  // while a freeze is pending or the ring is frozen, further calls change nothing (the first
  // trigger wins).
  void freeze(std::size_t post_trigger_records = 0) noexcept;
  // Producer, once it records no more (the end of a run). A freeze still waiting for its
  // post-trigger records completes now with what has been recorded, so a fault near the end
  // still leaves its history. Returns true if it completed one; otherwise changes nothing.
  bool completePendingFreeze() noexcept;
  // Any thread. True once the ring has stopped (the consumer may then snapshot() it).
  [[nodiscard]] bool frozen() const noexcept;

  // Consumer (non-RT thread). While frozen: replaces `out` with the records held, oldest first,
  // and returns their number (at most capacity()). Not frozen: clears `out`, returns 0.
  // May allocate (into `out`).
  std::size_t snapshot(std::vector<CycleRecord>& out) const;
  // Consumer (non-RT thread). If frozen: empties the ring and resumes recording. Otherwise a
  // no-op (the ring belongs to the producer then).
  void rearm() noexcept;

  [[nodiscard]] std::size_t capacity() const noexcept { return records_.size(); }
  // Any thread. Records accepted by record() since construction (all rearms included).
  [[nodiscard]] std::uint64_t recorded() const noexcept { return recorded_.load(std::memory_order_relaxed); }

 private:
  // state_ encoding: kRecording, kFrozen, or kFreezingBase + n with n >= 1 records still to take.
  static constexpr std::uint64_t kRecording = 0;
  static constexpr std::uint64_t kFrozen = 1;
  static constexpr std::uint64_t kFreezingBase = 2;

  std::vector<CycleRecord> records_;  // fixed size = capacity; never resized after construction
  std::size_t head_ = 0;              // next slot to write
  std::size_t count_ = 0;             // valid records since the last rearm, <= capacity
  std::atomic<std::uint64_t> state_{kRecording};
  std::atomic<std::uint64_t> recorded_{0};
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "the RT path needs a lock-free state word");
};

}  // namespace tdvdc::fw
