// The CiA 301 / CiA 402 frame codec of the SocketCAN backend: pure functions between CAN frames and
// the drive-level types of drive_bus.hpp (DriveCommand, DriveFeedback). No sockets, no state except
// the fault-reset edge of FaultResetEdge / DriveCommander. The wire format, byte by byte, with the
// COB-IDs, scaling, ranges and the state machine, is docs/protocol.md.
//
// Real-time contract: every function below is noexcept, allocates nothing and throws nothing,
// except DriveScale's constructor (set-up: validates the scaling, throws std::invalid_argument) and
// the std::string convenience formatter (allocates; for tools and tests).
//
// Decoders return a DecodeStatus and write their output only when it is kOk. Encoders return an
// EncodeStatus and write the frame only when it is kOk or kSaturated.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "tdvdc/hal/drive_bus.hpp"

namespace tdvdc::hal::cia402 {

// ---------------------------------------------------------------------------------------------
// Frames

// can_id flags and masks, same values as <linux/can.h> (the backend static_asserts the equality).
inline constexpr std::uint32_t kCanEffFlag = 0x80000000u;  // 29-bit identifier
inline constexpr std::uint32_t kCanRtrFlag = 0x40000000u;  // remote transmission request
inline constexpr std::uint32_t kCanErrFlag = 0x20000000u;  // error message frame
inline constexpr std::uint32_t kCanSffMask = 0x000007FFu;
inline constexpr std::uint32_t kCanEffMask = 0x1FFFFFFFu;
// CAN FD flags (canfd_frame::flags).
inline constexpr std::uint8_t kFdFlagBrs = 0x01;  // bit-rate switch
inline constexpr std::uint8_t kFdFlagEsi = 0x02;  // error state indicator
inline constexpr std::uint8_t kClassicMaxLen = 8;
inline constexpr std::uint8_t kFdMaxLen = 64;

// Layout-compatible with struct canfd_frame (<linux/can.h>): can_id at 0, len at 4, flags at 5,
// data at 8, 72 bytes. `fd` sits in canfd_frame::__res0: the backend sets it from the number of
// bytes read (CAN_MTU 16 / CANFD_MTU 72) and clears it before write(). For a classic frame, `len`
// is the DLC (0..8) and `flags` is 0.
struct CanFrame {
  std::uint32_t id = 0;    // identifier plus kCanEffFlag / kCanRtrFlag / kCanErrFlag
  std::uint8_t len = 0;    // payload bytes: 0..8 classic; 0..8, 12, 16, 20, 24, 32, 48, 64 FD
  std::uint8_t flags = 0;  // FD only: kFdFlagBrs, kFdFlagEsi
  bool fd = false;         // a CAN FD frame (canfd_frame::__res0)
  std::uint8_t reserved = 0;
  alignas(8) std::array<std::uint8_t, 64> data{};
};
static_assert(sizeof(CanFrame) == 72, "CanFrame must match struct canfd_frame (CANFD_MTU)");
static_assert(offsetof(CanFrame, len) == 4 && offsetof(CanFrame, flags) == 5 && offsetof(CanFrame, data) == 8,
              "CanFrame must match struct canfd_frame's layout");

// A length a CAN FD frame can carry (0..8, 12, 16, 20, 24, 32, 48, 64).
[[nodiscard]] bool isFdLength(std::uint8_t len) noexcept;
// Frames compare equal on id, fd, flags, len and the first len bytes (the bytes on the wire).
[[nodiscard]] bool sameFrame(const CanFrame& a, const CanFrame& b) noexcept;

// ---------------------------------------------------------------------------------------------
// CiA 301 identifiers (predefined connection set, 11-bit COB-IDs, node-ID 1..127)

inline constexpr std::uint32_t kCobNmt = 0x000;
inline constexpr std::uint32_t kCobSync = 0x080;
inline constexpr std::uint32_t kCobEmcyBase = 0x080;
inline constexpr std::uint32_t kCobTime = 0x100;
inline constexpr std::uint32_t kCobTpdo1Base = 0x180;
inline constexpr std::uint32_t kCobRpdo1Base = 0x200;
inline constexpr std::uint32_t kCobTpdo2Base = 0x280;
inline constexpr std::uint32_t kCobSdoTxBase = 0x580;  // server -> client (response)
inline constexpr std::uint32_t kCobSdoRxBase = 0x600;  // client -> server (request)
inline constexpr std::uint32_t kCobHeartbeatBase = 0x700;
// The CAN FD aggregate command frame (BusLayout::kFdAggregate): RPDO1 with node-ID 0, which no
// drive has, consumed by every drive (each maps its own slot, the others as dummy entries).
inline constexpr std::uint32_t kCobFdCommand = 0x200;
inline constexpr std::uint8_t kMinNode = 1;
inline constexpr std::uint8_t kMaxNode = 127;
[[nodiscard]] constexpr bool isNodeId(std::uint8_t node) noexcept { return node >= kMinNode && node <= kMaxNode; }

enum class FrameKind : std::uint8_t {
  kUnknown = 0,  // restricted / unassigned identifiers, 29-bit, RTR and error frames
  kNmt,          // 0x000
  kSync,         // 0x080
  kEmcy,         // 0x080 + node
  kTime,         // 0x100
  kTpdo1,        // 0x180 + node
  kRpdo1,        // 0x200 + node
  kTpdo2,        // 0x280 + node
  kRpdo2,        // 0x300 + node
  kTpdo3,        // 0x380 + node
  kRpdo3,        // 0x400 + node
  kTpdo4,        // 0x480 + node
  kRpdo4,        // 0x500 + node
  kSdoResponse,  // 0x580 + node
  kSdoRequest,   // 0x600 + node
  kHeartbeat,    // 0x700 + node (boot-up, heartbeat)
  kLss,          // 0x7E4 (slave -> master), 0x7E5 (master -> slave)
  kFdCommand,    // 0x200 (node 0): the FD aggregate command
};
struct CobInfo {
  FrameKind kind = FrameKind::kUnknown;
  std::uint8_t node = 0;  // 1..127 for per-node objects; 0 for NMT, SYNC, TIME, LSS, FD command, unknown
};
// What a received identifier is. `can_id` with flags as in CanFrame::id: any of EFF/RTR/ERR gives
// kUnknown (the predefined connection set is 11-bit data frames only).
[[nodiscard]] CobInfo classify(std::uint32_t can_id) noexcept;
[[nodiscard]] inline CobInfo classify(const CanFrame& frame) noexcept { return classify(frame.id); }
// "nmt", "sync", "emcy", "time", "tpdo1", ..., "heartbeat", "lss", "fd_command", "unknown".
[[nodiscard]] const char* toString(FrameKind kind) noexcept;

// ---------------------------------------------------------------------------------------------
// Status codes

enum class DecodeStatus : std::uint8_t {
  kOk = 0,
  kWrongFrameType,  // 29-bit / RTR / error frame, or classic where FD is expected (or the reverse)
  kUnknownId,       // the identifier is not the object this decoder reads
  kWrongNode,       // the right object of another node
  kWrongDlc,        // the payload length differs from the mapping
  kOutOfRange,      // a field holds a value the protocol does not define
};
enum class EncodeStatus : std::uint8_t {
  kOk = 0,
  kSaturated,   // written, with a value clamped to its range (target torque)
  kWrongNode,   // node-ID outside 1..127 (0..127 for NMT); nothing written
  kOutOfRange,  // a value outside its range (not finite, undefined enumerator, ...); nothing written
};
// "ok", "wrong_frame_type", "unknown_id", "wrong_node", "wrong_dlc", "out_of_range".
[[nodiscard]] const char* toString(DecodeStatus status) noexcept;
// "ok", "saturated", "wrong_node", "out_of_range".
[[nodiscard]] const char* toString(EncodeStatus status) noexcept;

// ---------------------------------------------------------------------------------------------
// CiA 301 network management, SYNC, heartbeat, EMCY

enum class NmtCommand : std::uint8_t {
  kStart = 0x01,                // -> operational
  kStop = 0x02,                 // -> stopped
  kEnterPreOperational = 0x80,  // -> pre-operational
  kResetNode = 0x81,            // -> initialisation, boot-up, pre-operational
  kResetCommunication = 0x82,   // -> initialisation, boot-up, pre-operational
};
// Heartbeat / boot-up state byte.
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};
struct Nmt {
  NmtCommand command = NmtCommand::kEnterPreOperational;
  std::uint8_t node = 0;  // 0: all nodes
};
struct Sync {
  bool has_counter = false;  // DLC 1 (0x1019 != 0) or DLC 0
  std::uint8_t counter = 0;  // 1..240
};
inline constexpr std::uint8_t kSyncCounterMax = 240;
struct Emcy {
  std::uint16_t error_code = 0;    // 0x603F / CiA 301 table; 0x00xx: error reset / no error
  std::uint8_t error_register = 0; // copy of 0x1001
  std::array<std::uint8_t, 5> manufacturer{};
  [[nodiscard]] bool isReset() const noexcept { return (error_code & 0xFF00u) == 0; }
};
// "start", "stop", ... / "boot_up", "stopped", "operational", "pre_operational".
[[nodiscard]] const char* toString(NmtCommand command) noexcept;
[[nodiscard]] const char* toString(NmtState state) noexcept;

// 000#ccnn. node 0 = all nodes.
EncodeStatus encodeNmt(NmtCommand command, std::uint8_t node, CanFrame& out) noexcept;
// 080# (no counter) or 080#cc (counter 1..240).
void encodeSync(CanFrame& out) noexcept;
EncodeStatus encodeSync(std::uint8_t counter, CanFrame& out) noexcept;
// 700+n#ss: the master's heartbeat (or, for the simulated drives, a drive's heartbeat / boot-up).
EncodeStatus encodeHeartbeat(std::uint8_t node, NmtState state, CanFrame& out) noexcept;
// 080+n#cccc rr mmmmmmmmmm (drive side; for simulated drives and tests).
EncodeStatus encodeEmcy(std::uint8_t node, const Emcy& emcy, CanFrame& out) noexcept;

DecodeStatus decodeNmt(const CanFrame& frame, Nmt& out) noexcept;
DecodeStatus decodeSync(const CanFrame& frame, Sync& out) noexcept;
// Heartbeat / boot-up of `node`. Bit 7 (the node-guarding toggle) must be 0: guarding is not used.
DecodeStatus decodeHeartbeat(const CanFrame& frame, std::uint8_t node, NmtState& out) noexcept;
DecodeStatus decodeEmcy(const CanFrame& frame, std::uint8_t node, Emcy& out) noexcept;

// ---------------------------------------------------------------------------------------------
// CiA 402 power state machine

namespace controlword {
inline constexpr std::uint16_t kSwitchOn = 1u << 0;
inline constexpr std::uint16_t kEnableVoltage = 1u << 1;
inline constexpr std::uint16_t kQuickStopInactive = 1u << 2;  // quick stop is active LOW
inline constexpr std::uint16_t kEnableOperation = 1u << 3;
inline constexpr std::uint16_t kFaultResetBit = 1u << 7;      // acts on its 0 -> 1 edge
inline constexpr std::uint16_t kHalt = 1u << 8;
// Commands (CiA 402 device control).
inline constexpr std::uint16_t kCmdShutdown = 0x0006;         // transitions 2, 6, 8
inline constexpr std::uint16_t kCmdSwitchOn = 0x0007;         // 3; also "disable operation" (5)
inline constexpr std::uint16_t kCmdEnableOperation = 0x000F;  // 4, 16
inline constexpr std::uint16_t kCmdDisableVoltage = 0x0000;   // 7, 9, 10, 12
inline constexpr std::uint16_t kCmdQuickStop = 0x0002;        // 11 (7, 10)
inline constexpr std::uint16_t kCmdFaultReset = 0x0080;       // 15, on the rising edge of bit 7
}  // namespace controlword

enum class PowerState : std::uint8_t {
  kUnknown = 0,  // a statusword matching no state pattern
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
};
// The state a statusword (0x6041) reports: (sw & mask) == value, masks 0x004F / 0x006F.
[[nodiscard]] PowerState powerState(std::uint16_t statusword) noexcept;
// "not_ready_to_switch_on", "switch_on_disabled", ..., "fault", "unknown".
[[nodiscard]] const char* toString(PowerState state) noexcept;
// The controlword that takes a drive in `state` one hop towards operation enabled. The hop is
// confirmed by the next statusword: calling this every cycle with the drive's latest state sends
// the next command only once the previous one has shown in the statusword.
//   switch on disabled -> shutdown 0x06; ready to switch on -> switch on 0x07;
//   switched on, operation enabled -> enable operation 0x0F;
//   quick stop active -> disable voltage 0x00 (to switch on disabled, then up again);
//   not ready, fault reaction active, fault, unknown -> disable voltage 0x00 (wait; a fault needs
//   the fault-reset edge, FaultResetEdge).
[[nodiscard]] std::uint16_t controlwordTowardsEnabled(PowerState state) noexcept;

// Turns a fault-reset request (a level, DriveCommand::fault_reset) into controlword bit 7 so that
// the drive sees exactly one 0 -> 1 edge per request: bit 7 is 1 while the request holds and the
// previous controlword sent already had bit 7 = 0 or 1-because-of-this-request. Right after
// construction (what the drive last sampled is unknown) the first request cycle sends 0.
class FaultResetEdge {
 public:
  // Bit 7 for this cycle's controlword.
  bool step(bool request) noexcept;
  void reset() noexcept { last_ = Last::kUnknown; }

 private:
  enum class Last : std::uint8_t { kUnknown, kLow, kHigh };
  Last last_ = Last::kUnknown;
};

// ---------------------------------------------------------------------------------------------
// Scaling (per drive; set-up validation)

enum class VelocityUnit : std::uint8_t {
  kCountsPerSecond = 0,  // 0x606C in position counts (0x6064 units) per second: the default
  kMotorRpm = 1,         // 0x606C in motor revolutions per minute; joint speed = rpm / gear_ratio
};
struct DriveScaling {
  // Position 0x6064 in encoder counts per JOINT revolution (after the gear). [1, 2^29]: position
  // range +-2^31 counts = +-4 revolutions at the maximum, more below it.
  std::uint32_t counts_per_rev = 1u << 20;
  VelocityUnit velocity_unit = VelocityUnit::kCountsPerSecond;
  // Motor rated torque 0x6076 [mN.m], [1, 10^7]: 1000 per mille of 0x6071 / 0x6077.
  std::uint32_t rated_torque_mNm = 1000;
  // Joint torque per drive torque (and motor speed per joint speed for kMotorRpm), [1, 1000]. 1
  // when the drive's torque already refers to the joint.
  double gear_ratio = 1.0;
  // The command's clamp, per mille of 0x6076, [1, 32767]; keep it <= the drive's 0x6072.
  std::uint16_t max_torque_permille = 1000;
  // The drive reports a torque measurement in 0x6077 (DriveFeedback::torque_valid).
  bool torque_measured = true;
};
// The ranges and resolutions that follow from a DriveScaling.
struct DriveRanges {
  double position_rad = 0.0;           // |position| representable in 0x6064 (int32)
  double position_lsb_rad = 0.0;
  double velocity_rad_s = 0.0;         // |velocity| representable in 0x606C (int32)
  double velocity_lsb_rad_s = 0.0;
  double torque_command_Nm = 0.0;      // |target torque| after the clamp
  double torque_feedback_Nm = 0.0;     // |torque actual| representable in 0x6077 (int16)
  double torque_lsb_Nm = 0.0;          // one per mille
};

// Raw process data (what the frames carry, unscaled).
struct Rpdo1 {
  std::uint16_t controlword = controlword::kCmdDisableVoltage;  // 0x6040
  std::int16_t target_torque_permille = 0;                       // 0x6071
  std::uint8_t digital_outputs = 0;  // 0x60FE:01 bits 0..7; bit 0 = set brake; bits 1..7 must be 0
};
inline constexpr std::uint8_t kOutputBrake = 0x01;
struct Tpdo1 {
  std::uint16_t statusword = 0;     // 0x6041
  std::int32_t position_counts = 0; // 0x6064
};
struct Tpdo2 {
  std::int32_t velocity = 0;        // 0x606C, VelocityUnit
  std::int16_t torque_permille = 0; // 0x6077
};
// One axis of the CAN FD aggregate feedback frame (no velocity: see docs/protocol.md).
struct FdFeedbackAxis {
  std::uint16_t statusword = 0;
  std::int32_t position_counts = 0;
  std::int16_t torque_permille = 0;
};

class DriveScale {
 public:
  // Throws std::invalid_argument naming the key, its value and the allowed range.
  explicit DriveScale(const DriveScaling& scaling);
  [[nodiscard]] const DriveScaling& scaling() const noexcept { return s_; }
  [[nodiscard]] const DriveRanges& ranges() const noexcept { return r_; }

  [[nodiscard]] double positionRad(std::int32_t counts) const noexcept { return counts * rad_per_count_; }
  [[nodiscard]] double velocityRadS(std::int32_t velocity) const noexcept { return velocity * rad_s_per_unit_; }
  [[nodiscard]] double torqueNm(std::int16_t permille) const noexcept { return permille * nm_per_permille_; }
  // Joint torque -> 0x6071, rounded to nearest, clamped to +-max_torque_permille (kSaturated).
  // Not finite: kOutOfRange, `out` unchanged.
  EncodeStatus torquePermille(double torque_Nm, std::int16_t& out) const noexcept;
  // Inverses for the drive side (simulated drives, tests): kOutOfRange when the value does not
  // fit the object's type (or is not finite), `out` unchanged.
  EncodeStatus positionCounts(double position_rad, std::int32_t& out) const noexcept;
  EncodeStatus velocityUnits(double velocity_rad_s, std::int32_t& out) const noexcept;
  EncodeStatus torqueFeedbackPermille(double torque_Nm, std::int16_t& out) const noexcept;

  // Scaled into the feedback; each writes only the fields its object carries.
  void apply(const Tpdo1& pdo, DriveFeedback& fb) const noexcept;        // statusword, position
  void apply(const Tpdo2& pdo, DriveFeedback& fb) const noexcept;        // velocity, torque(+valid)
  void apply(const FdFeedbackAxis& a, DriveFeedback& fb) const noexcept; // statusword, position, torque

 private:
  DriveScaling s_;
  DriveRanges r_;
  double rad_per_count_ = 0.0;
  double rad_s_per_unit_ = 0.0;
  double nm_per_permille_ = 0.0;
};

// EMCY into the feedback: error_code = the code, or 0 for an error reset (0x00xx). The code is
// held until the reset arrives: EMCY is sent once per change, not repeated.
void applyEmcy(const Emcy& emcy, DriveFeedback& fb) noexcept;

// ---------------------------------------------------------------------------------------------
// Process data objects (classic CAN, BusLayout::kClassic)

// RPDO1 200+n, 5 bytes: controlword (u16 LE), target torque (i16 LE), 0x60FE:01 bits 0..7.
inline constexpr std::uint8_t kRpdo1Len = 5;
// TPDO1 180+n, 6 bytes: statusword (u16 LE), position actual (i32 LE).
inline constexpr std::uint8_t kTpdo1Len = 6;
// TPDO2 280+n, 6 bytes: velocity actual (i32 LE), torque actual (i16 LE).
inline constexpr std::uint8_t kTpdo2Len = 6;

EncodeStatus encodeRpdo1(std::uint8_t node, const Rpdo1& pdo, CanFrame& out) noexcept;
EncodeStatus encodeTpdo1(std::uint8_t node, const Tpdo1& pdo, CanFrame& out) noexcept;
EncodeStatus encodeTpdo2(std::uint8_t node, const Tpdo2& pdo, CanFrame& out) noexcept;
DecodeStatus decodeRpdo1(const CanFrame& frame, std::uint8_t node, Rpdo1& out) noexcept;
DecodeStatus decodeTpdo1(const CanFrame& frame, std::uint8_t node, Tpdo1& out) noexcept;
DecodeStatus decodeTpdo2(const CanFrame& frame, std::uint8_t node, Tpdo2& out) noexcept;
// Decode and scale into the feedback in one step (nothing written unless kOk).
DecodeStatus decodeTpdo1(const CanFrame& frame, std::uint8_t node, const DriveScale& scale, DriveFeedback& fb) noexcept;
DecodeStatus decodeTpdo2(const CanFrame& frame, std::uint8_t node, const DriveScale& scale, DriveFeedback& fb) noexcept;

// ---------------------------------------------------------------------------------------------
// CAN FD aggregate layout (BusLayout::kFdAggregate)

enum class BusLayout : std::uint8_t {
  kClassic = 0,  // per drive: RPDO1 (5 B), TPDO1 (6 B), TPDO2 (6 B); classic CAN
  kFdAggregate,  // one FD command frame for all drives (32 B) and one FD feedback frame (48 B)
};
// "classic", "fd_aggregate".
[[nodiscard]] const char* toString(BusLayout layout) noexcept;
// Command: id 0x200, FD with BRS, 32 bytes: slot j (drive j, joint j+1) at bytes 5j..5j+4 with
// RPDO1's 5-byte layout; bytes 30, 31 are 0.
inline constexpr std::uint8_t kFdCommandSlotLen = 5;
inline constexpr std::uint8_t kFdCommandLen = 32;
// Feedback: id 0x180 + node of the producer (a multi-axis drive or a gateway), FD, 48 bytes:
// axis j at bytes 8j..8j+7: statusword (u16 LE), position actual (i32 LE), torque actual (i16 LE).
inline constexpr std::uint8_t kFdFeedbackSlotLen = 8;
inline constexpr std::uint8_t kFdFeedbackLen = 48;
using FdCommand = std::array<Rpdo1, kMaxDrives>;
using FdFeedback = std::array<FdFeedbackAxis, kMaxDrives>;

EncodeStatus encodeFdCommand(const FdCommand& slots, CanFrame& out) noexcept;
DecodeStatus decodeFdCommand(const CanFrame& frame, FdCommand& out) noexcept;
EncodeStatus encodeFdFeedback(std::uint8_t node, const FdFeedback& axes, CanFrame& out) noexcept;
DecodeStatus decodeFdFeedback(const CanFrame& frame, std::uint8_t node, FdFeedback& out) noexcept;
// The FD feedback has no velocity: the receiver rebuilds it from two positions `syncs` SYNCs apart
// (position difference in counts, exact in 64 bits, over syncs * period_s). 0 when syncs <= 0 (no
// previous position). The master and the in-process codec bus use this one expression, so that
// both give the same bits.
[[nodiscard]] double fdVelocityRadS(const DriveScale& scale, std::int32_t previous_counts, std::int32_t counts,
                                    std::int64_t syncs, double period_s) noexcept;

// ---------------------------------------------------------------------------------------------
// Master side, one drive: DriveCommand + latest statusword -> RPDO1 payload

class DriveCommander {
 public:
  // controlword: not enabled -> disable voltage (0x0000); enabled -> controlwordTowardsEnabled;
  // in fault: bit 7 from the fault-reset edge (FaultResetEdge), the rest 0. Target torque: the
  // command's, scaled and clamped, only while enabled and the statusword says operation enabled;
  // 0 otherwise (so that a drive is never enabled onto a stale torque). Brake: 0x60FE:01 bit 0.
  // Returns the torque's status (kOk / kSaturated); a non-finite torque while enabled gives
  // kOutOfRange and a disable-voltage payload (written) so that the drive never keeps running on
  // garbage.
  EncodeStatus command(const DriveCommand& cmd, std::uint16_t statusword, const DriveScale& scale, Rpdo1& out) noexcept;
  void reset() noexcept { edge_.reset(); }

 private:
  FaultResetEdge edge_;
};

// ---------------------------------------------------------------------------------------------
// candump / cansend text (can-utils' compact frame format and `candump -l` / `-L` log lines)
//
//   123#DEADBEEF      classic, 3 hex digits for 11-bit ids, 8 for 29-bit (and error frames)
//   123#R  123#R4     remote request (optional DLC)
//   123##1DEADBEEF    CAN FD, one hex digit of FD flags after '##'
//   (1699999999.123456) vcan0 181#3700E8030000     log line: (seconds.microseconds) interface frame

inline constexpr std::size_t kCandumpFrameTextMax = 8 + 2 + 1 + 2 * 64 + 1;  // incl. NUL
// "(" 20 digits "." 6 digits ") " IFNAMSIZ " " frame NUL
inline constexpr std::size_t kCandumpLogLineMax = 1 + 20 + 1 + 6 + 2 + 16 + 1 + kCandumpFrameTextMax;

// The frame in can-utils' compact format (uppercase hex, no separators), NUL-terminated. Returns
// the characters written without the NUL; 0 (and buf[0] = NUL when size > 0) if it does not fit.
std::size_t formatCandump(const CanFrame& frame, char* buf, std::size_t size) noexcept;
// A `candump -L` line without the newline: "(%010lu.%06lu) IFACE FRAME". 0 if it does not fit or
// usec > 999999.
std::size_t formatCandumpLog(const CanFrame& frame, std::uint64_t sec, std::uint32_t usec, std::string_view iface,
                             char* buf, std::size_t size) noexcept;
// Convenience (allocates; not for the real-time path).
std::string formatCandump(const CanFrame& frame);

enum class ParseStatus : std::uint8_t {
  kOk = 0,
  kBadTimestamp,  // "(" seconds "." six digits ")" expected
  kBadInterface,  // missing, or longer than 15 characters
  kBadId,         // not 3 or 8 hex digits then '#'; 29-bit value > 0x1FFFFFFF
  kBadData,       // odd number of hex digits, a non-hex character, a misplaced '.'
  kBadLength,     // more than 8 (classic) / 64 (FD) bytes, an FD length that does not exist, RTR DLC > 8
  kTrailing,      // something after the frame other than one direction token (R, T, D)
};
// "ok", "bad_timestamp", ...
[[nodiscard]] const char* toString(ParseStatus status) noexcept;
// What a log line carries besides the frame.
struct CandumpMeta {
  bool has_timestamp = false;
  std::uint64_t sec = 0;
  std::uint32_t usec = 0;
  std::string_view iface;  // points into the parsed line
  char direction = 0;      // 'R', 'T', 'D' when the line ends with one (candump -x, asc2log); else 0
};
// A frame in the compact format ("123#DEADBEEF", '.' between bytes allowed, hex either case).
ParseStatus parseCandumpFrame(std::string_view text, CanFrame& out) noexcept;
// A `candump -l` / `-L` log line ("(sec.usec) iface frame [R|T|D]"; a trailing "\n" or "\r\n" is
// allowed), or a bare frame. `out` and `meta` are written only on kOk.
ParseStatus parseCandumpLine(std::string_view line, CanFrame& out, CandumpMeta* meta = nullptr) noexcept;

}  // namespace tdvdc::hal::cia402
