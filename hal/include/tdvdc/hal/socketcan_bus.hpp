// The SocketCAN master: six CiA 402 drives in cyclic synchronous torque behind the
// DriveBus interface, over raw CAN sockets (PF_CAN / SOCK_RAW / CAN_RAW), classic layout
// (RPDO1 200+n, SYNC 080, TPDO1 180+n, TPDO2 280+n) or the CAN FD aggregate layout (FD command
// 200, FD feedback 180+g per interface; docs/protocol.md). How the master and a drive exchange,
// the lockstep and the counters: docs/socketcan.md.
//
// start() is set-up (opens the sockets, NMT reset and start, waits for each drive's boot-up and
// heartbeat, then sends a set-up SYNC and waits for each drive's answer to it, the first feedback; throws std::runtime_error naming the interface / drive and
// what failed). cycle() is the real-time path: noexcept, no allocation, no exception, only
// send / recv / ppoll system calls (and clock_gettime, a vDSO call), problems reported as data:
// counters, states and the fault events it finds itself (takeEvents: error-passive, bus-off, link
// down, transmit drops, node-ID conflicts, unexpected boot-ups, heartbeat timeouts, each on the
// joints of the interface or the drive it concerns; docs/socketcan.md, "Faults the master finds").
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "tdvdc/hal/cia402_codec.hpp"
#include "tdvdc/hal/drive_bus.hpp"

namespace tdvdc::hal {

inline constexpr int kMaxCanInterfaces = 4;

struct SocketCanInterface {
  std::string name = "can0";  // e.g. "can0", "vcan0"
  bool fd = false;            // CAN_RAW_FD_FRAMES (needed by BusLayout::kFdAggregate)
};

struct SocketCanDrive {
  int interface = 0;           // index into SocketCanConfig::interfaces
  std::uint8_t node = 1;       // CiA 301 node-ID 1..127, unique per interface
  cia402::DriveScaling scaling{};
};

struct SocketCanConfig {
  std::vector<SocketCanInterface> interfaces{SocketCanInterface{}};
  // Drive j (joint j+1); exactly kMaxDrives entries. Default: all on interface 0, node j+1.
  std::array<SocketCanDrive, kMaxDrives> drives{};
  double period_s = 1e-4;             // the control period (SYNC period); periodSeconds()
  double reply_timeout_s = 5e-4;      // how long cycle() waits after the SYNC for the TPDOs
  double heartbeat_period_s = 0.1;    // the master's heartbeat 77F (producer time)
  double boot_timeout_s = 2.0;        // per phase of start(): boot-up, heartbeat, first feedback
  std::uint8_t master_node = 0x7F;    // the master's heartbeat COB-ID is 700 + master_node
  // true: every cycle sends the SYNC and waits for all TPDOs of that SYNC (up to reply_timeout_s)
  // before returning; the drives (or a simulated drive server) advance exactly once per cycle.
  // false: cycle() sends the SYNC and returns at once with what is in the receive queue (the
  // previous SYNC's answers), for a bus whose answers arrive within the next period.
  bool lockstep = true;
  // The master's heartbeat consumer (0x1016): a drive whose last heartbeat was read longer ago
  // than this raises heartbeat_timeout (CLOCK_MONOTONIC; monitoring starts with the drive's
  // operational heartbeat in start()). 3 x the drives' 100 ms producer time by default.
  double heartbeat_timeout_s = 0.3;
  // An interface on which a frame was dropped (ENOBUFS / EAGAIN) in this many consecutive cycles
  // raises transmit_dropped; fewer are counted only. 3 = the fault monitor's stale_cycles: a
  // drive without a new set-point for 3 periods is judged like one without a new sample for 3.
  int tx_drop_fault_cycles = 3;
  // node_id_conflict: a drive with two differing TPDOs of one object for one SYNC in this many
  // SYNCs (1..kMaxNodeConflictSyncs) within node_conflict_window_syncs SYNCs. One such SYNC is
  // counted, and its sample withheld, but not raised.
  int node_conflict_syncs = 3;
  int node_conflict_window_syncs = 100;
  // The drives' 0x1019 (CiA 301 synchronous counter overflow value): 0, SYNC without data (080#,
  // the default, as the bus budget counts it); 2..240, SYNC with the counter 1..sync_overflow
  // (080#01, ..., then 1 again), starting at 1 with start()'s set-up SYNC. The drives check it
  // (a gap is a lost SYNC); the TPDOs do not carry it: which SYNC a TPDO answers the master knows
  // from the order (docs/socketcan.md, "Late replies").
  int sync_overflow = 0;
  // kClassic: per drive RPDO1 / TPDO1 / TPDO2. kFdAggregate (docs/protocol.md, "CAN FD layout";
  // every interface with drives must be `fd`): per interface and cycle one FD command frame 200
  // (slot j = drive j) and one FD feedback frame 180 + g from the interface's first drive's node g
  // (axis j = drive j; no velocity: rebuilt from the positions, cia402::fdVelocityRadS).
  cia402::BusLayout layout = cia402::BusLayout::kClassic;

  SocketCanConfig();
};

inline constexpr int kMaxNodeConflictSyncs = 16;

// The state of one interface's CAN controller, from its error frames (linux/can/error.h).
enum class CanBusState : std::uint8_t {
  kErrorActive = 0,  // the default; again after CAN_ERR_CRTL_ACTIVE / CAN_ERR_RESTARTED
  kErrorWarning,     // CAN_ERR_CRTL_RX_WARNING / TX_WARNING (an error counter >= 96)
  kErrorPassive,     // CAN_ERR_CRTL_RX_PASSIVE / TX_PASSIVE (>= 128): bus_error_passive
  kBusOff,           // CAN_ERR_BUSOFF (> 255): bus_off; left on CAN_ERR_RESTARTED or a valid TPDO
};
// "error_active", "error_warning", "error_passive", "bus_off".
const char* toString(CanBusState state) noexcept;

// Per interface, monotonically increasing; read them between cycles (plain data, one writer).
// Every frame read is in frames_received and in at most one of the frame counters below it.
struct SocketCanCounters {
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_received = 0;  // every frame read, error frames included
  std::uint64_t tx_dropped = 0;       // send refused with ENOBUFS / EAGAIN (counted, not retried)
  std::uint64_t tx_errors = 0;        // any other send error, link down aside (-> kBusError)
  std::uint64_t rx_errors = 0;        // a receive error other than EAGAIN, link down aside (-> kBusError)
  std::uint64_t rx_overflows = 0;     // frames the kernel dropped for a full receive queue (SO_RXQ_OVFL)
  std::uint64_t link_errors = 0;      // send / receive failing with ENETDOWN, ENODEV, ENXIO; POLLHUP
  std::uint64_t link_down = 0;        // times the link went down (each raises link_down)
  // Frames refused: the codec's DecodeStatus (wrong_dlc, out_of_range included), a statusword in
  // no CiA 402 state, an object or node that is not ours. Never applied.
  std::uint64_t bad_frames = 0;
  std::uint64_t wrong_dlc = 0;        // of bad_frames: DecodeStatus::kWrongDlc (or a short read)
  std::uint64_t out_of_range = 0;     // of bad_frames: kOutOfRange, or a statusword in no state
  std::uint64_t rx_late = 0;          // a TPDO of the previous SYNC, none accepted for it (after the wait)
  // Late replies: SYNCs whose TPDOs came only after their wait (read before the next SYNC, or in
  // the next wait as the first of two sets from a drive that owed them); never published.
  std::uint64_t late_replies = 0;
  std::uint64_t duplicate_tpdos = 0;  // a second TPDO of one object for one SYNC, same bytes: ignored
  std::uint64_t conflicting_tpdos = 0;  // ... different bytes: evidence of a node-ID conflict
  std::uint64_t withheld_samples = 0; // drive samples not published: both differing TPDOs in one wait
  std::uint64_t error_frames = 0;     // CAN_ERR_FLAG frames
  std::uint64_t error_warning = 0;    // error frames with a CAN_ERR_CRTL warning bit
  std::uint64_t error_passive = 0;    // error frames with a CAN_ERR_CRTL passive bit
  std::uint64_t bus_off = 0;          // error frames with CAN_ERR_BUSOFF
  std::uint64_t restarts = 0;         // error frames with CAN_ERR_RESTARTED
  std::uint64_t emcy = 0;             // EMCY frames applied
  std::uint64_t heartbeats = 0;       // drive heartbeats received while running
  std::uint64_t heartbeat_not_operational = 0;  // of them: pre-operational / stopped while running
  std::uint64_t unexpected_bootups = 0;  // 70n#00 after start(): the drive reset (a fault)
  std::uint64_t heartbeat_timeouts = 0;  // consumer timeouts raised
  std::uint64_t node_id_conflicts = 0;   // node_id_conflict raised
  std::uint64_t tx_drop_faults = 0;      // transmit_dropped raised
};

// Per drive (node), the same meaning as the interface counters of the same name.
struct SocketCanDriveCounters {
  std::uint64_t rx_late = 0;
  std::uint64_t late_replies = 0;
  std::uint64_t duplicate_tpdos = 0;
  std::uint64_t conflicting_tpdos = 0;
  std::uint64_t withheld_samples = 0;
  std::uint64_t unexpected_bootups = 0;
  std::uint64_t heartbeat_timeouts = 0;
  std::uint64_t node_id_conflicts = 0;
  // The oldest the drive's last heartbeat got (CLOCK_MONOTONIC, measured at the end of each
  // cycle while its interface is up): the margin to heartbeat_timeout_s.
  std::int64_t max_heartbeat_age_ns = 0;
};

// One interface now.
struct SocketCanInterfaceState {
  CanBusState bus = CanBusState::kErrorActive;
  bool link_up = true;
  int tx_drop_cycles = 0;          // consecutive cycles with a dropped frame, up to now
  std::uint8_t tx_error_count = 0; // data[6] / data[7] of the last error frame with CAN_ERR_CNT
  std::uint8_t rx_error_count = 0;
};

// Per bus.
struct SocketCanStats {
  std::uint64_t cycles = 0;
  std::uint64_t partial_cycles = 0;   // kPartial returned
  std::uint64_t bus_error_cycles = 0; // kBusError returned
  std::uint64_t events_raised = 0;    // fault events queued for takeEvents
  std::uint64_t events_lost = 0;      // ... not queued: the queue (kMaxPendingEvents) was full
};

class SocketCanBus final : public DriveBus {
 public:
  // Pending fault events (takeEvents): enough for every code on every joint at once.
  static constexpr int kMaxPendingEvents = 64;

  // Validates the configuration (std::invalid_argument naming the key); opens nothing.
  explicit SocketCanBus(SocketCanConfig config);
  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  void start(BusFeedback& first) override;
  [[nodiscard]] int numDrives() const noexcept override { return kMaxDrives; }
  [[nodiscard]] double periodSeconds() const noexcept override { return config_.period_s; }
  // 1: the RPDO sent in cycle k reaches the drive before SYNC k and is applied from SYNC k (CiA
  // 301 synchronous RPDO); the TPDOs that cycle k returns were sampled AT SYNC k, before that
  // command acted, so the measured torque of cycle k answers the command of cycle k-1. A simulated
  // drive server reproduces this when its SimulatedDrives run with transport_delay_cycles = 1
  // (docs/socketcan.md, "Command latency").
  [[nodiscard]] int commandLatencyCycles() const noexcept override { return 1; }
  // kBusError only for what cannot be put on an interface (a send / receive / ppoll error other
  // than a full queue or a link that is down); bus-off, link down and the rest are fault events
  // on the joints they affect (takeEvents), and the drives that did not answer make it kPartial.
  CycleStatus cycle(const BusCommands& commands, BusFeedback& feedback) noexcept override;
  // The faults found since the last call, oldest first, each once per outage / occurrence
  // (docs/socketcan.md, "Faults the master finds"). FaultEvent::cycle is the number of the
  // cycle() that found it (stats().cycles after it).
  int takeEvents(fw::FaultEvent* out, int capacity) noexcept override;

  [[nodiscard]] const SocketCanConfig& config() const noexcept { return config_; }
  [[nodiscard]] const SocketCanCounters& counters(int interface) const noexcept {
    return counters_[static_cast<std::size_t>(interface)];
  }
  [[nodiscard]] const SocketCanDriveCounters& driveCounters(int drive) const noexcept {
    return drive_counters_[static_cast<std::size_t>(drive)];
  }
  [[nodiscard]] const SocketCanInterfaceState& interfaceState(int interface) const noexcept {
    return if_state_[static_cast<std::size_t>(interface)];
  }
  [[nodiscard]] const SocketCanStats& stats() const noexcept { return stats_; }
  // Interface i's txqueuelen as start() read it (0: a queueless device such as vcan; -1 before).
  // start() refuses one shorter than a cycle's frames on that interface.
  [[nodiscard]] long txQueueLength(int interface) const noexcept { return tx_queue_len_[static_cast<std::size_t>(interface)]; }
  // The kernel's receive stamp (SO_TIMESTAMPNS, CLOCK_REALTIME, docs/hil.md) of drive j's last
  // published TPDO1 [ns since the epoch]; 0 before the first.
  [[nodiscard]] std::int64_t lastRxStampRealtime_ns(int drive) const noexcept {
    return rx_stamp_ns_[static_cast<std::size_t>(drive)];
  }
  // The last NMT state drive j's heartbeat reported, and when it was read (CLOCK_MONOTONIC ns).
  [[nodiscard]] cia402::NmtState lastHeartbeatState(int drive) const noexcept {
    return hb_state_[static_cast<std::size_t>(drive)];
  }
  [[nodiscard]] std::int64_t lastHeartbeat_ns(int drive) const noexcept {
    return hb_ns_[static_cast<std::size_t>(drive)];
  }
  // The statusword drive j last reported, and the last controlword sent to it.
  [[nodiscard]] std::uint16_t lastControlword(int drive) const noexcept {
    return last_cw_[static_cast<std::size_t>(drive)];
  }

 private:
  enum class Rx : std::uint8_t { kNone, kSocketError };
  // When a frame is handled: during start(); in cycle() before this cycle's SYNC (in lockstep
  // its TPDOs belong to the previous SYNC); after the SYNC.
  enum class Phase : std::uint8_t { kSetup, kBeforeSync, kAfterSync };
  // The bytes of the TPDO accepted for a SYNC (to tell a duplicate from a conflicting twin).
  struct Payload {
    std::uint8_t len = 0;
    std::array<std::uint8_t, 8> data{};
  };
  void closeAll() noexcept;
  // Sends one frame on interface i; false when it was not sent (counted).
  bool send(int i, const cia402::CanFrame& frame) noexcept;
  // Reads every pending frame of interface i and handles it.
  Rx drain(int i, Phase phase) noexcept;
  void handle(int i, const cia402::CanFrame& frame, std::int64_t stamp_ns, Phase phase) noexcept;
  void handleTpdo(int i, int j, const cia402::CanFrame& frame, std::uint8_t node, bool one, std::int64_t stamp_ns,
                  Phase phase) noexcept;
  // FD layout: the feedback frame of interface i, one object per drive on it.
  void handleFdFeedback(int i, const cia402::CanFrame& frame, std::int64_t stamp_ns, Phase phase) noexcept;
  // One object (TPDO1 or TPDO2; an FD axis counts as both) of drive j with its bytes: late,
  // duplicate, conflicting or accepted (then `apply` scales it into the staging copy).
  template <typename Apply>
  void takeObject(int i, int j, bool one, const std::uint8_t* bytes, std::uint8_t len, std::int64_t stamp_ns, Phase phase,
                  const Apply& apply) noexcept;
  void handleErrorFrame(int i, const cia402::CanFrame& frame) noexcept;
  // Fault events: on joint j; on every joint of interface i.
  void raise(fw::FaultCode code, int j) noexcept;
  void raiseInterface(fw::FaultCode code, int i) noexcept;
  void linkDown(int i) noexcept;
  void linkUp(int i) noexcept;
  void leaveBusOff(int i) noexcept;
  // A SYNC in which drive j sent two differing TPDOs of one object: node_id_conflict once there
  // are node_conflict_syncs of them within node_conflict_window_syncs.
  void conflictEvidence(int j, std::uint64_t sync) noexcept;
  void restartConsumers(int i) noexcept;
  // Set-up helpers (throw).
  void sendOrThrow(int i, const cia402::CanFrame& frame, const char* what);
  void waitFor(const char* what, bool (SocketCanBus::*done)(int) const, double timeout_s);
  [[nodiscard]] bool bootedUp(int j) const { return booted_[static_cast<std::size_t>(j)]; }
  [[nodiscard]] bool operational(int j) const {
    return hb_state_[static_cast<std::size_t>(j)] == cia402::NmtState::kOperational;
  }
  [[nodiscard]] bool hasFirstFeedback(int j) const { return got1_[static_cast<std::size_t>(j)] && got2_[static_cast<std::size_t>(j)]; }
  [[nodiscard]] std::string driveName(int j) const;
  // Drive j's answered SYNC into published_ (sequence + 1, the sample's age).
  void publish(int j, std::int64_t realtime_now_ns) noexcept;
  // A late reply of drive j to SYNC `sync` (counted once per SYNC).
  void lateReply(int j, std::uint64_t sync) noexcept;
  // The next SYNC frame (with the counter when sync_overflow != 0).
  void encodeNextSync(cia402::CanFrame& f) noexcept;

  SocketCanConfig config_;
  std::vector<cia402::DriveScale> scale_;
  std::array<int, kMaxCanInterfaces> fd_{-1, -1, -1, -1};
  std::array<long, kMaxCanInterfaces> tx_queue_len_{-1, -1, -1, -1};
  int n_if_ = 0;
  std::array<SocketCanCounters, kMaxCanInterfaces> counters_{};
  std::array<SocketCanInterfaceState, kMaxCanInterfaces> if_state_{};
  std::array<bool, kMaxCanInterfaces> passive_raised_{};
  std::array<bool, kMaxCanInterfaces> tx_drop_raised_{};
  std::array<bool, kMaxCanInterfaces> dropped_now_{};  // a frame dropped in this cycle
  std::array<SocketCanDriveCounters, kMaxDrives> drive_counters_{};
  SocketCanStats stats_{};
  std::array<cia402::DriveCommander, kMaxDrives> commander_{};
  BusFeedback published_{};
  // This SYNC's answers, not yet published: TPDO1 / TPDO2 accepted (the first of each wins), their
  // bytes, the scaled values, TPDO1's kernel stamp; withheld_ when a differing twin came too.
  std::array<bool, kMaxDrives> got1_{};
  std::array<bool, kMaxDrives> got2_{};
  std::array<Payload, kMaxDrives> acc1_{};
  std::array<Payload, kMaxDrives> acc2_{};
  std::array<DriveFeedback, kMaxDrives> staged_{};
  std::array<std::int64_t, kMaxDrives> staged_stamp_ns_{};
  std::array<bool, kMaxDrives> withheld_{};
  // FD layout: the producer node of each interface's feedback frame; per drive the staged and the
  // last published position [counts] and the SYNC it answered (the velocity is rebuilt from them).
  std::array<std::uint8_t, kMaxCanInterfaces> fd_node_{};
  std::array<std::int32_t, kMaxDrives> staged_counts_{};
  std::array<std::int32_t, kMaxDrives> published_counts_{};
  std::array<std::uint64_t, kMaxDrives> published_sync_{};
  std::array<bool, kMaxDrives> has_published_counts_{};
  // Lockstep: drive j's TPDO1 / TPDO2 of the previous SYNC did not come in its wait (the drive
  // was expected to answer). Its first frame of that object in this cycle may be that late reply:
  // the wait then wants a second one, and only at the timeout takes a single one as this SYNC's.
  std::array<bool, kMaxDrives> owed1_{};
  std::array<bool, kMaxDrives> owed2_{};
  std::array<bool, kMaxDrives> expected_{};  // this SYNC's answer was waited for
  std::array<std::uint64_t, kMaxDrives> last_late_sync_{};
  std::array<bool, kMaxDrives> booted_{};
  std::array<cia402::NmtState, kMaxDrives> hb_state_{};
  std::array<std::int64_t, kMaxDrives> hb_ns_{};
  std::array<bool, kMaxDrives> hb_timed_out_{};
  std::array<std::int64_t, kMaxDrives> rx_stamp_ns_{};
  std::array<std::uint16_t, kMaxDrives> last_cw_{};
  // Node-ID conflict evidence per drive: the SYNCs of the last kMaxNodeConflictSyncs (ring).
  std::array<std::array<std::uint64_t, kMaxNodeConflictSyncs>, kMaxDrives> conflict_syncs_{};
  std::array<int, kMaxDrives> conflict_next_{};
  std::array<std::uint64_t, kMaxDrives> last_conflict_sync_{};
  std::array<bool, kMaxDrives> conflict_raised_{};
  // node -> drive index per interface (-1: none), for the receive path.
  std::array<std::array<std::int8_t, 128>, kMaxCanInterfaces> drive_of_{};
  // The pending events: a ring of kMaxPendingEvents.
  std::array<fw::FaultEvent, kMaxPendingEvents> events_{};
  int event_head_ = 0;
  int event_count_ = 0;
  std::uint8_t sync_counter_ = 0;  // the counter of the last SYNC sent (0: none yet)
  std::uint64_t sync_ = 0;  // this cycle's SYNC (stats_.cycles + 1 during cycle()); 0: start()'s feedback
  std::int64_t heartbeat_timeout_ns_ = 0;
  std::int64_t last_master_hb_ns_ = 0;
  bool running_ = false;
};

}  // namespace tdvdc::hal
