// The simulated drives as CiA 402 nodes: sim::SimulatedDrives, unchanged, behind the
// drive side of the CiA 301 / 402 protocol of docs/protocol.md, so that the SocketCAN master
// (hal::SocketCanBus) can be tested against them on a real (v)can. docs/socketcan.md.
//
//   Cia402DriveSide    the drive side without sockets: each drive's CiA 402 power state machine
//                      run from the controlword, RPDO1 -> hal::BusCommands, one plant step per
//                      SYNC, the TPDO1 / TPDO2 / EMCY frames of the new sample; optionally the
//                      wire time vcan does not have (bus-time mode, BusTimeConfig).
//   CanDriveServer     Cia402DriveSide on raw CAN sockets, one per interface: NMT per node
//                      (boot-up on reset, heartbeats), RPDOs latched, one SimulatedDrives::cycle
//                      per SYNC round (the SYNC has arrived on every interface: lockstep), TPDOs
//                      sent; the bus-level fault kinds (heartbeat_stop, link_down, drive_reset).
//   Cia402LoopbackBus  a hal::DriveBus: the master's half (DriveCommander, the codec's
//                      quantisation) and Cia402DriveSide in one process, frames passed in memory
//                      ("codec: cia402"): what the CAN pair must reproduce bit for bit.
#pragma once

#include <array>
#include <memory>
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "tdvdc/hal/cia402_codec.hpp"
#include "tdvdc/hal/drive_bus.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace tdvdc::sim {

// As hal::kMaxCanInterfaces (the master's limit), without the SocketCAN header.
inline constexpr int kMaxBusInterfaces = 4;

// Bus-time mode (docs/socketcan.md, "Bus time"): each interface is a virtual
// wire at `bitrate_bps`, in simulated time. SYNC k starts at k * period_s; cycle k's master frames
// (each drive's RPDO1, the SYNC, both heartbeats amortised over their periods) and then the
// drives' answers (EMCY, TPDO1, TPDO2, by CAN-ID priority) occupy it back to back, each for its
// worst-case length (hal::budget::classicFrameBits), after whatever the earlier cycles left on
// it. An answer frame that would end later than one period after its SYNC is not delivered
// (counted late): on a wire the master would have it too late for this cycle. A feasible bus
// never has a late frame; an over-subscribed one accumulates a backlog and goes stale.
struct BusTimeConfig {
  bool enabled = false;
  double period_s = 1e-4;
  double master_heartbeat_s = 0.1;  // 0: none
  double drive_heartbeat_s = 0.1;   // each drive's; 0: none
  std::array<std::uint32_t, kMaxBusInterfaces> bitrate_bps{};  // nominal bit/s of each interface used
  bool sync_counter = false;  // the SYNC carries the counter (0x1019 != 0): 1 byte, 10 bits more
};

struct Cia402DriveConfig {
  // Node-ID of drive j (joint j+1). Default j+1. Unique per interface.
  std::array<std::uint8_t, hal::kMaxDrives> nodes{1, 2, 3, 4, 5, 6};
  std::array<hal::cia402::DriveScaling, hal::kMaxDrives> scaling{};
  // Interface index of drive j (0..kMaxBusInterfaces-1). Default 0.
  std::array<std::uint8_t, hal::kMaxDrives> interface{};
  BusTimeConfig bus_time{};
  // kFdAggregate (docs/protocol.md, "CAN FD layout"): the drives of an interface take their RPDO
  // from the FD command 200 (slot j = drive j) and answer with one FD feedback 180 + g, g the node
  // of the interface's first drive (a multi-axis node), axis j = drive j, once every drive of the
  // interface has a new sample (a silent drive silences its interface's frame). Not with bus time.
  hal::cia402::BusLayout layout = hal::cia402::BusLayout::kClassic;
};

// The statusword a drive in `state` reports (voltage-enabled bit set where the voltage is on):
// switch on disabled 0x0040, ready 0x0031, switched on 0x0033, operation enabled 0x0037, quick stop
// 0x0017, fault 0x0008; others 0x0000.
[[nodiscard]] std::uint16_t statuswordOf(hal::cia402::PowerState state) noexcept;
// One SYNC's transition of the CiA 402 power state machine for `controlword` (device control
// commands, CiA 402 transitions 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 16). Fault and fault reaction
// are left to the caller (the simulated drive's fault latch decides them).
[[nodiscard]] hal::cia402::PowerState nextPowerState(hal::cia402::PowerState state, std::uint16_t controlword) noexcept;

// The EMCY error code of a drive whose master's heartbeat timed out (CiA 301 0x8130, "life guard
// error or heartbeat error"; docs/protocol.md, "Heartbeat and boot-up").
inline constexpr std::uint16_t kEmcyHeartbeatLost = 0x8130;

// The consumer of one producer's heartbeat (CiA 301 0x1016): armed by the first heartbeat heard
// (not by a boot-up), expired once the last one is older than the consumer time, once per silence
// (re-armed by the next heartbeat). Times in ns on any one clock; consumer time 0: not consumed.
class HeartbeatConsumer {
 public:
  explicit HeartbeatConsumer(std::int64_t consumer_time_ns = 0) noexcept : timeout_ns_(consumer_time_ns) {}
  void heard(std::int64_t now_ns) noexcept {
    last_ns_ = now_ns;
    armed_ = timeout_ns_ > 0;
  }
  // Not armed again until the next heartbeat (NMT reset: the consumer waits for the first one).
  void disarm() noexcept { armed_ = false; }
  // True exactly once per silence: at the first call with now - last heartbeat > consumer time.
  [[nodiscard]] bool expired(std::int64_t now_ns) noexcept {
    if (!armed_ || now_ns - last_ns_ <= timeout_ns_) return false;
    armed_ = false;
    age_at_expiry_ns_ = now_ns - last_ns_;
    return true;
  }
  [[nodiscard]] bool armed() const noexcept { return armed_; }
  // How old the last heartbeat was when the consumer expired (the consumer time plus the lag of
  // whoever calls expired()); 0 before the first expiry.
  [[nodiscard]] std::int64_t ageAtExpiry_ns() const noexcept { return age_at_expiry_ns_; }

 private:
  std::int64_t timeout_ns_ = 0;
  std::int64_t last_ns_ = 0;
  std::int64_t age_at_expiry_ns_ = 0;
  bool armed_ = false;
};

// One frame of the drive side, with the drive (0..5) that sends it.
struct DriveFrame {
  hal::cia402::CanFrame frame{};
  int drive = -1;
};

class Cia402DriveSide {
 public:
  // Up to EMCY + TPDO1 + TPDO2 per drive per SYNC.
  static constexpr int kMaxFramesPerSync = 3 * hal::kMaxDrives;
  using Frames = std::array<DriveFrame, kMaxFramesPerSync>;

  // Validates the scaling (std::invalid_argument), the node-IDs, the interfaces and the bus time.
  explicit Cia402DriveSide(const Cia402DriveConfig& config);

  // Every drive back to switch on disabled, its link up, no RPDO received, `sample` (the simulated
  // drives' feedback after start()) as the current sample; the virtual wires idle.
  void reset(const hal::BusFeedback& sample) noexcept;
  // RPDO1 of a drive: latched until the next SYNC (a synchronous RPDO).
  void latchRpdo(int drive, const hal::cia402::Rpdo1& rpdo) noexcept { rpdo_[static_cast<std::size_t>(drive)] = rpdo; }
  // Drive j with `node` on interface `interface`, -1 if none.
  [[nodiscard]] int driveOf(int interface, std::uint8_t node) const noexcept;
  // FD layout: the drive whose node sends interface i's feedback frame (its first drive), -1 if none.
  [[nodiscard]] int fdProducer(int interface) const noexcept { return fd_producer_[static_cast<std::size_t>(interface)]; }
  // A SYNC: each drive's state machine from its latched controlword; torque, brake, fault reset
  // into hal::BusCommands (enable only in operation enabled); ONE SimulatedDrives::cycle; then per
  // drive that produced a new sample: EMCY (on a change of its error code), TPDO1, TPDO2; in
  // bus-time mode without the frames that miss their window. Returns the frame count; `status`
  // the simulated drives' CycleStatus, kBusError while the simulated bus is off. Synchronous
  // TPDOs (transmission type 1) exist only as answers to a SYNC: the first one after reset() or
  // armSetupSync() is the master's set-up SYNC (answered without a bus-time window).
  int sync(SimulatedDrives& drives, Frames& out, hal::CycleStatus& status) noexcept;
  // The next SYNC is a set-up SYNC (the nodes entered operational again).
  void armSetupSync() noexcept { setup_sync_ = true; }

  // Bus-level faults (the drive server's). The node reset: switch on disabled, the RPDO forgotten
  // (controlword 0, the brake output at its reset value: engaged) until a new one is latched.
  void resetDrive(int drive) noexcept;
  // The drive's link is gone (its interface is down): it holds its last RPDO for the simulated
  // drives' drive_silent_timeout_cycles SYNCs, then zero torque and brake (its own link timeout).
  void loseLink(int drive) noexcept;
  // The master's heartbeat timed out (0x1016 consumer, 0x6007 abort connection option = fault):
  // the drive's fault reaction. From the next SYNC on it is in Fault (statusword 0x0008), torque
  // off, disabled, its brake applied, whatever the RPDO says, until a fault-reset edge (controlword
  // bit 7 0 -> 1), which takes it to switch on disabled (transition 15) and sends EMCY 0x0000.
  // Writes the EMCY (kEmcyHeartbeatLost) the drive sends at once into `emcy` and returns true; false
  // (nothing written) when the drive is in that fault already.
  bool masterHeartbeatLost(int drive, hal::cia402::CanFrame& emcy) noexcept;
  [[nodiscard]] bool heartbeatFault(int drive) const noexcept { return hb_fault_[static_cast<std::size_t>(drive)]; }
  // What the last SYNC applied to the simulated drives (after the state machine and any fault
  // reaction).
  [[nodiscard]] const hal::BusCommands& lastCommands() const noexcept { return commands_; }

  [[nodiscard]] hal::cia402::PowerState state(int drive) const noexcept { return state_[static_cast<std::size_t>(drive)]; }
  [[nodiscard]] std::uint64_t syncs() const noexcept { return syncs_; }
  [[nodiscard]] const Cia402DriveConfig& config() const noexcept { return config_; }
  // Per drive: each confirmed hop of the state machine, as the state reached (a log for tests).
  [[nodiscard]] std::uint32_t hopsTo(int drive, hal::cia402::PowerState s) const noexcept {
    return hops_[static_cast<std::size_t>(drive)][static_cast<std::size_t>(s)];
  }
  // Bus-time mode: answer frames not delivered (late), per drive; the backlog of interface i at
  // the end of the last SYNC (how long after its window its last frame ended, 0 if none) [s].
  [[nodiscard]] std::uint64_t lateFrames(int drive) const noexcept { return late_[static_cast<std::size_t>(drive)]; }
  [[nodiscard]] double backlog_s(int interface) const noexcept { return backlog_s_[static_cast<std::size_t>(interface)]; }

 private:
  int framesOf(int drive, Frames& out, int n) const noexcept;
  // Drive j's sample as the objects carry it (statusword, position, velocity, torque).
  void objectsOf(int drive, hal::cia402::Tpdo1& t1, hal::cia402::Tpdo2& t2) const noexcept;
  // Bus-time mode: drops the frames of out[0..n) that miss SYNC k's window; returns the new count.
  int applyBusTime(std::uint64_t k, Frames& out, int n) noexcept;

  Cia402DriveConfig config_;
  std::array<hal::cia402::DriveScale, hal::kMaxDrives> scale_;
  std::array<hal::cia402::Rpdo1, hal::kMaxDrives> rpdo_{};
  std::array<hal::cia402::PowerState, hal::kMaxDrives> state_{};
  std::array<std::uint16_t, hal::kMaxDrives> sent_error_{};
  std::array<std::array<std::uint32_t, 9>, hal::kMaxDrives> hops_{};
  std::array<int, hal::kMaxDrives> link_lost_syncs_{};  // -1: link up; else SYNCs since it was lost
  std::array<bool, hal::kMaxDrives> hb_fault_{};        // the master's heartbeat lost: latched
  std::array<bool, hal::kMaxDrives> last_reset_bit_{};  // controlword bit 7 at the last SYNC (edge)
  std::array<int, kMaxBusInterfaces> fd_producer_{-1, -1, -1, -1};
  hal::BusCommands commands_{};
  hal::BusFeedback sample_{};
  std::uint64_t syncs_ = 0;      // every SYNC (= plant steps), the set-up SYNC included
  std::uint64_t bus_syncs_ = 0;  // the cyclic ones: bus time's SYNC index
  bool setup_sync_ = true;
  // Bus time: per interface, the master's frames of one cycle [s], when the wire is free [s
  // since SYNC 0], the frame time per payload length [s]; late frames per drive.
  std::array<double, kMaxBusInterfaces> master_time_s_{};
  std::array<double, kMaxBusInterfaces> wire_free_s_{};
  std::array<double, kMaxBusInterfaces> backlog_s_{};
  std::array<std::array<double, 9>, kMaxBusInterfaces> frame_time_s_{};
  std::array<std::uint64_t, hal::kMaxDrives> late_{};
};

struct CanDriveInterface {
  std::string name = "vcan0";
  bool fd = false;  // CAN_RAW_FD_FRAMES on the socket (needed by the FD layout)
};

// Test hook: drive `drive`'s answers (EMCY, TPDO1, TPDO2) to SYNC round `sync` (0: the master's
// set-up SYNC, k + 1: cycle k's) are held for delay_s, or until just before its answers to the
// next SYNC, whichever comes first: a node's frames keep their order, so a late answer is one
// that lost arbitration (a SYNC wins it over every TPDO) or a slow drive. docs/socketcan.md.
struct CanReplyDelay {
  int drive = 0;
  std::uint64_t sync = 0;
  double delay_s = 0.0;
};

struct CanDriveServerConfig {
  // One interface (all drives on interface 0): its name and CAN FD; used when `interfaces` is
  // empty.
  std::string interface = "vcan0";
  bool fd = false;                    // CAN_RAW_FD_FRAMES on the socket (needed by the FD layout)
  Cia402DriveConfig drives{};
  double heartbeat_period_s = 0.1;    // 0x1017 = 100 ms (wall clock, as a drive's own timer)
  // serve() returns (true) once every node on a live interface is stopped by the master's NMT
  // stop (000#02 for all nodes or ours), or no interface is left: `tdvdc drives` ends with the
  // run it served.
  bool return_on_nmt_stop = false;
  // serve() returns (true) after this many SYNC rounds served (plant steps); 0: no limit.
  std::uint64_t max_syncs = 0;
  // Several interfaces, by index (Cia402DriveConfig::interface); one socket each, an interface
  // without a drive is not opened. Empty: {interface, fd}.
  std::vector<CanDriveInterface> interfaces{};
  // The drives' 0x1019 (synchronous counter overflow value): 0, SYNC without data (the default,
  // as hal::SocketCanConfig::sync_overflow); 2..240, each SYNC carries the counter 1..value.
  // Either way a SYNC that does not fit is counted (sync_counter_errors) and served.
  std::uint8_t sync_overflow = 0;
  std::vector<CanReplyDelay> reply_delays{};
  // The drives' consumer of the master's heartbeat (0x1016, wall clock like the producer): a drive
  // that has heard the master's heartbeat (700 + master_node) on its interface and then hears none
  // for longer than this takes its fault reaction (Cia402DriveSide::masterHeartbeatLost: EMCY
  // 0x8130, Fault, brake) until a fault reset. 0: not consumed (CiA 301: consumer time 0).
  double master_heartbeat_timeout_s = 0.0;
  std::uint8_t master_node = 0x7F;
};

struct CanDriveServerCounters {
  std::uint64_t frames_received = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t tx_dropped = 0;   // ENOBUFS / EAGAIN (or the link down)
  std::uint64_t bad_frames = 0;   // refused by the codec / not for us
  std::uint64_t syncs = 0;        // SYNC rounds served (= plant steps)
  std::uint64_t rpdos = 0;
  std::uint64_t nmt = 0;
  std::uint64_t master_heartbeats = 0;
  std::uint64_t late_frames = 0;  // bus-time mode: answers not delivered (Cia402DriveSide::lateFrames)
  // The bus-level faults applied (each once), and a link that could not be set down / up
  // (errno kept in link_errno).
  std::uint64_t heartbeats_stopped = 0;
  std::uint64_t drive_resets = 0;
  std::uint64_t links_set_down = 0;
  std::uint64_t link_errors = 0;
  int link_errno = 0;
  std::uint64_t links_lost = 0;   // an interface found down (ENETDOWN ...) that we did not set down
  // SYNCs whose counter did not follow (a gap: a lost SYNC), had none though 0x1019 != 0, or had
  // one though 0x1019 = 0; the counter of the last SYNC served (0: none).
  std::uint64_t sync_counter_errors = 0;
  std::uint8_t last_sync_counter = 0;
  std::uint64_t delayed_frames = 0;  // answers held by reply_delays
  // The master's heartbeat consumer: expiries (per interface) and the drives that took the fault
  // reaction (each once per silence); how old the master's last heartbeat was at the last expiry.
  std::uint64_t master_heartbeat_timeouts = 0;
  std::uint64_t heartbeat_fault_reactions = 0;
  std::int64_t master_heartbeat_age_at_timeout_ns = 0;
  std::uint64_t syncs_at_master_heartbeat_timeout = 0;  // SYNC rounds served when it last expired
};

class CanDriveServer {
 public:
  // Opens and binds one socket per interface with drives (std::runtime_error naming the interface
  // and what failed) and start()s the simulated drives; `drives` must outlive the server and is
  // used by serve() only. The bus-level faults are the drives' options().faults of kind
  // heartbeat_stop, link_down and drive_reset, each at its start cycle (= SYNC round).
  CanDriveServer(SimulatedDrives& drives, CanDriveServerConfig config);
  // Sets the interfaces it set down (link_down) up again.
  ~CanDriveServer();
  CanDriveServer(const CanDriveServer&) = delete;
  CanDriveServer& operator=(const CanDriveServer&) = delete;

  // Serves until `stop` is true (checked at least every 10 ms). For a thread or a process.
  // Returns false on a socket error (errno kept), true when stopped.
  bool serve(const std::atomic<bool>& stop);

  // Read after serve() returned (or from serve()'s thread).
  [[nodiscard]] const CanDriveServerCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const Cia402DriveSide& driveSide() const noexcept { return side_; }
  // The NMT state of drive j's node.
  [[nodiscard]] hal::cia402::NmtState nmtState(int drive = 0) const noexcept { return nmt_[static_cast<std::size_t>(drive)]; }
  // Time between consecutive SYNC rounds as they complete (CLOCK_MONOTONIC): in lockstep the
  // master's whole cycle (its round trip, controller and this server's plant step).
  [[nodiscard]] const fw::TimingStats& syncInterval() const noexcept { return sync_interval_; }

 private:
  static constexpr int kBatch = 32;  // frames per sendmmsg / recvmmsg
  struct Port {
    std::string name;
    int fd = -1;
    int ifindex = 0;
    bool used = false;       // has drives: opened
    bool alive = false;      // opened and its link up
    bool set_down = false;   // we set it down (link_down): set it up again at the end
    bool sync_pending = false;
    std::uint8_t last_sync_counter = 0;  // 0: none since NMT start (the next is 1)
    HeartbeatConsumer master_hb{};       // the master's heartbeat on this interface
    // Frames read after this round's SYNC, handled once the round is done.
    std::array<hal::cia402::CanFrame, kBatch> held{};
    int held_n = 0;
    int held_next = 0;
    // Frames to send (flushed with one sendmmsg).
    std::array<hal::cia402::CanFrame, kBatch> out{};
    int out_n = 0;
  };

  void queue(int interface, const hal::cia402::CanFrame& frame) noexcept;
  void flush(int interface) noexcept;
  void flushAll() noexcept;
  void sendHeartbeats() noexcept;
  // false: a socket error other than the link going down.
  bool drain(int interface) noexcept;
  void handle(int interface, const hal::cia402::CanFrame& frame) noexcept;
  void handleNmt(int interface, const hal::cia402::CanFrame& frame) noexcept;
  // The plant step once every live interface with an operational node has its SYNC.
  [[nodiscard]] bool roundComplete() const noexcept;
  void checkSyncCounter(Port& p, const hal::cia402::Sync& s) noexcept;
  void releaseDelayed() noexcept;
  // The master's heartbeat consumers: the fault reaction on each interface whose consumer expired.
  void checkMasterHeartbeat(std::int64_t now_ns) noexcept;
  void syncRound() noexcept;
  void applyBusFaults(std::int64_t cycle) noexcept;
  void setLinkDown(int interface) noexcept;
  void linkLost(int interface) noexcept;
  [[nodiscard]] bool finished() const noexcept;

  SimulatedDrives& drives_;
  CanDriveServerConfig config_;
  Cia402DriveSide side_;
  std::array<Port, kMaxBusInterfaces> ports_{};
  int n_ports_ = 0;
  std::array<hal::cia402::NmtState, hal::kMaxDrives> nmt_{};
  std::array<bool, hal::kMaxDrives> heartbeat_stopped_{};
  bool nmt_stop_seen_ = false;
  // Bus-level faults from the drives' options: kind, drive, start cycle, applied.
  struct BusFault {
    FaultKind kind = FaultKind::kHeartbeatStop;
    int drive = 0;
    std::int64_t at_cycle = 0;
    bool applied = false;
    bool done = false;  // link_down: the link has been set down
  };
  std::vector<BusFault> bus_faults_;
  CanDriveServerCounters counters_{};
  Cia402DriveSide::Frames frames_{};
  std::int64_t next_heartbeat_ns_ = 0;
  std::int64_t last_sync_ns_ = 0;
  fw::TimingStats sync_interval_{};
  // Answers held by reply_delays (one round's), and when they go out.
  Cia402DriveSide::Frames delayed_{};
  int delayed_n_ = 0;
  std::int64_t release_ns_ = 0;
};

// "codec: cia402" in one process: SimulatedDrives behind the master's DriveCommander and an
// encode / decode round trip of every frame (start() answers the master's set-up SYNC: one plant
// step, as over CAN; std::runtime_error naming a drive that does not answer it), with the same freshness rules as hal::SocketCanBus
// (sequence advances for drives that sent TPDO1 and TPDO2; sample_age_s 0 for a fresh sample),
// and the same answer to a bus-off: where the master reads the drive server's error frame, the
// simulated drives' kBusError here raises bus_off (0x106) on every joint once per outage
// (takeEvents) and the cycle is kPartial, not kBusError. It has no NMT and no heartbeats: the
// bus-only fault kinds are refused (FirmwareLoop).
class Cia402LoopbackBus final : public hal::DriveBus {
 public:
  Cia402LoopbackBus(SimulatedDrives& drives, const Cia402DriveConfig& config);
  // The same, owning the drives (a loop that owns its bus owns them with it).
  Cia402LoopbackBus(std::unique_ptr<SimulatedDrives> drives, const Cia402DriveConfig& config);
  void start(hal::BusFeedback& first) override;
  [[nodiscard]] int numDrives() const noexcept override { return hal::kMaxDrives; }
  [[nodiscard]] double periodSeconds() const noexcept override { return drives_.periodSeconds(); }
  // As hal::SocketCanBus: the simulated drives' transport delay (docs/socketcan.md).
  [[nodiscard]] int commandLatencyCycles() const noexcept override { return drives_.commandLatencyCycles(); }
  hal::CycleStatus cycle(const hal::BusCommands& commands, hal::BusFeedback& feedback) noexcept override;
  int takeEvents(fw::FaultEvent* out, int capacity) noexcept override;
  [[nodiscard]] const Cia402DriveSide& driveSide() const noexcept { return side_; }

 private:
  // Decodes the drive side's frames into published_ (got1_ / got2_ per drive).
  void receive(int n) noexcept;

  std::unique_ptr<SimulatedDrives> owned_;  // null when the caller owns the drives
  SimulatedDrives& drives_;
  Cia402DriveSide side_;
  std::array<hal::cia402::DriveScale, hal::kMaxDrives> scale_;
  std::array<hal::cia402::DriveCommander, hal::kMaxDrives> commander_{};
  Cia402DriveSide::Frames frames_{};
  hal::BusFeedback published_{};
  std::array<bool, hal::kMaxDrives> got1_{};
  std::array<bool, hal::kMaxDrives> got2_{};
  // FD layout: the velocity rebuilt as the master does (the last position, its SYNC; this SYNC).
  std::array<std::int32_t, hal::kMaxDrives> fd_counts_{};
  std::array<std::uint64_t, hal::kMaxDrives> fd_sync_{};
  std::array<bool, hal::kMaxDrives> fd_has_counts_{};
  std::uint64_t rx_sync_ = 0;
  bool bus_off_ = false;  // in a bus-off outage (raised; re-armed by the next answer)
  std::array<fw::FaultEvent, hal::kMaxDrives> events_{};
  int event_count_ = 0;
};

}  // namespace tdvdc::sim
