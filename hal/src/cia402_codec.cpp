// The CiA 301 / 402 frame codec; the wire format is docs/protocol.md.
#include "tdvdc/hal/cia402_codec.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace tdvdc::hal::cia402 {
namespace {

// ---- little-endian field access
void putU16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFFu);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void putI16(std::uint8_t* p, std::int16_t v) noexcept { putU16(p, static_cast<std::uint16_t>(v)); }
void putI32(std::uint8_t* p, std::int32_t v) noexcept {
  const auto u = static_cast<std::uint32_t>(v);
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((u >> (8 * i)) & 0xFFu);
}
std::uint16_t getU16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (static_cast<unsigned>(p[1]) << 8));
}
std::int16_t getI16(const std::uint8_t* p) noexcept { return static_cast<std::int16_t>(getU16(p)); }
std::int32_t getI32(const std::uint8_t* p) noexcept {
  std::uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return static_cast<std::int32_t>(u);
}

// A fresh frame: every byte (also beyond len) zero, so that frames compare and print reproducibly.
void start(CanFrame& f, std::uint32_t id, std::uint8_t len, bool fd) noexcept {
  f = CanFrame{};
  f.id = id;
  f.len = len;
  f.fd = fd;
  f.flags = fd ? kFdFlagBrs : 0;
}

bool isClassicDataFrame(const CanFrame& f) noexcept {
  return !f.fd && (f.id & (kCanEffFlag | kCanRtrFlag | kCanErrFlag)) == 0;
}
bool isFdDataFrame(const CanFrame& f) noexcept {
  return f.fd && (f.id & (kCanEffFlag | kCanRtrFlag | kCanErrFlag)) == 0;
}

// The common prologue of a per-node decoder: frame type, object, node, length.
DecodeStatus check(const CanFrame& f, bool want_fd, std::uint32_t base, std::uint8_t node, std::uint8_t len) noexcept {
  if (!(want_fd ? isFdDataFrame(f) : isClassicDataFrame(f))) return DecodeStatus::kWrongFrameType;
  const std::uint32_t id = f.id & kCanSffMask;
  if (id != f.id) return DecodeStatus::kWrongFrameType;
  if ((id & ~0x7Fu) != base || (id & 0x7Fu) == 0) return DecodeStatus::kUnknownId;
  if ((id & 0x7Fu) != node) return DecodeStatus::kWrongNode;
  if (f.len != len) return DecodeStatus::kWrongDlc;
  return DecodeStatus::kOk;
}

bool isNmtCommand(std::uint8_t v) noexcept {
  return v == 0x01 || v == 0x02 || v == 0x80 || v == 0x81 || v == 0x82;
}
bool isNmtState(std::uint8_t v) noexcept { return v == 0x00 || v == 0x04 || v == 0x05 || v == 0x7F; }

void putRpdo1(std::uint8_t* p, const Rpdo1& r) noexcept {
  putU16(p, r.controlword);
  putI16(p + 2, r.target_torque_permille);
  p[4] = r.digital_outputs;
}
Rpdo1 getRpdo1(const std::uint8_t* p) noexcept { return {getU16(p), getI16(p + 2), p[4]}; }

constexpr double kTwoPi = 2.0 * std::numbers::pi;

template <typename Int>
EncodeStatus toInt(double v, Int& out) noexcept {
  if (!std::isfinite(v)) return EncodeStatus::kOutOfRange;
  const double r = std::nearbyint(v);
  if (r < static_cast<double>(std::numeric_limits<Int>::min()) || r > static_cast<double>(std::numeric_limits<Int>::max()))
    return EncodeStatus::kOutOfRange;
  out = static_cast<Int>(r);
  return EncodeStatus::kOk;
}

[[noreturn]] void badKey(const char* key, const std::string& value, const char* range) {
  throw std::invalid_argument(std::string("cia402 drive scaling: ") + key + " = " + value + " is out of range " +
                              range);
}

}  // namespace

// ---------------------------------------------------------------------------------------------

bool isFdLength(std::uint8_t len) noexcept {
  return len <= 8 || len == 12 || len == 16 || len == 20 || len == 24 || len == 32 || len == 48 || len == 64;
}

bool sameFrame(const CanFrame& a, const CanFrame& b) noexcept {
  if (a.id != b.id || a.fd != b.fd || a.flags != b.flags || a.len != b.len) return false;
  const std::size_t n = a.len <= kFdMaxLen ? a.len : kFdMaxLen;
  return std::memcmp(a.data.data(), b.data.data(), n) == 0;
}

CobInfo classify(std::uint32_t can_id) noexcept {
  if ((can_id & ~kCanSffMask) != 0) return {};
  const std::uint32_t fc = can_id >> 7;
  const auto node = static_cast<std::uint8_t>(can_id & 0x7Fu);
  static constexpr FrameKind kPerNode[16] = {
      FrameKind::kUnknown,      FrameKind::kEmcy,       FrameKind::kUnknown, FrameKind::kTpdo1,
      FrameKind::kRpdo1,        FrameKind::kTpdo2,      FrameKind::kRpdo2,   FrameKind::kTpdo3,
      FrameKind::kRpdo3,        FrameKind::kTpdo4,      FrameKind::kRpdo4,   FrameKind::kSdoResponse,
      FrameKind::kSdoRequest,   FrameKind::kUnknown,    FrameKind::kHeartbeat, FrameKind::kUnknown};
  if (node == 0) {
    switch (can_id) {
      case kCobNmt: return {FrameKind::kNmt, 0};
      case kCobSync: return {FrameKind::kSync, 0};
      case kCobTime: return {FrameKind::kTime, 0};
      case kCobFdCommand: return {FrameKind::kFdCommand, 0};
      default: return {};
    }
  }
  if (can_id == 0x7E4 || can_id == 0x7E5) return {FrameKind::kLss, 0};
  const FrameKind kind = kPerNode[fc];
  if (kind == FrameKind::kUnknown) return {};
  return {kind, node};
}

const char* toString(FrameKind kind) noexcept {
  switch (kind) {
    case FrameKind::kUnknown: return "unknown";
    case FrameKind::kNmt: return "nmt";
    case FrameKind::kSync: return "sync";
    case FrameKind::kEmcy: return "emcy";
    case FrameKind::kTime: return "time";
    case FrameKind::kTpdo1: return "tpdo1";
    case FrameKind::kRpdo1: return "rpdo1";
    case FrameKind::kTpdo2: return "tpdo2";
    case FrameKind::kRpdo2: return "rpdo2";
    case FrameKind::kTpdo3: return "tpdo3";
    case FrameKind::kRpdo3: return "rpdo3";
    case FrameKind::kTpdo4: return "tpdo4";
    case FrameKind::kRpdo4: return "rpdo4";
    case FrameKind::kSdoResponse: return "sdo_response";
    case FrameKind::kSdoRequest: return "sdo_request";
    case FrameKind::kHeartbeat: return "heartbeat";
    case FrameKind::kLss: return "lss";
    case FrameKind::kFdCommand: return "fd_command";
  }
  return "unknown";
}

const char* toString(DecodeStatus status) noexcept {
  switch (status) {
    case DecodeStatus::kOk: return "ok";
    case DecodeStatus::kWrongFrameType: return "wrong_frame_type";
    case DecodeStatus::kUnknownId: return "unknown_id";
    case DecodeStatus::kWrongNode: return "wrong_node";
    case DecodeStatus::kWrongDlc: return "wrong_dlc";
    case DecodeStatus::kOutOfRange: return "out_of_range";
  }
  return "unknown";
}

const char* toString(EncodeStatus status) noexcept {
  switch (status) {
    case EncodeStatus::kOk: return "ok";
    case EncodeStatus::kSaturated: return "saturated";
    case EncodeStatus::kWrongNode: return "wrong_node";
    case EncodeStatus::kOutOfRange: return "out_of_range";
  }
  return "unknown";
}

const char* toString(NmtCommand command) noexcept {
  switch (command) {
    case NmtCommand::kStart: return "start";
    case NmtCommand::kStop: return "stop";
    case NmtCommand::kEnterPreOperational: return "enter_pre_operational";
    case NmtCommand::kResetNode: return "reset_node";
    case NmtCommand::kResetCommunication: return "reset_communication";
  }
  return "unknown";
}

const char* toString(NmtState state) noexcept {
  switch (state) {
    case NmtState::kBootUp: return "boot_up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre_operational";
  }
  return "unknown";
}

// ---- NMT, SYNC, heartbeat, EMCY ------------------------------------------------------------

EncodeStatus encodeNmt(NmtCommand command, std::uint8_t node, CanFrame& out) noexcept {
  if (node > kMaxNode) return EncodeStatus::kWrongNode;
  if (!isNmtCommand(static_cast<std::uint8_t>(command))) return EncodeStatus::kOutOfRange;
  start(out, kCobNmt, 2, false);
  out.data[0] = static_cast<std::uint8_t>(command);
  out.data[1] = node;
  return EncodeStatus::kOk;
}

void encodeSync(CanFrame& out) noexcept { start(out, kCobSync, 0, false); }

EncodeStatus encodeSync(std::uint8_t counter, CanFrame& out) noexcept {
  if (counter < 1 || counter > kSyncCounterMax) return EncodeStatus::kOutOfRange;
  start(out, kCobSync, 1, false);
  out.data[0] = counter;
  return EncodeStatus::kOk;
}

EncodeStatus encodeHeartbeat(std::uint8_t node, NmtState state, CanFrame& out) noexcept {
  if (!isNodeId(node)) return EncodeStatus::kWrongNode;
  if (!isNmtState(static_cast<std::uint8_t>(state))) return EncodeStatus::kOutOfRange;
  start(out, kCobHeartbeatBase + node, 1, false);
  out.data[0] = static_cast<std::uint8_t>(state);
  return EncodeStatus::kOk;
}

EncodeStatus encodeEmcy(std::uint8_t node, const Emcy& emcy, CanFrame& out) noexcept {
  if (!isNodeId(node)) return EncodeStatus::kWrongNode;
  start(out, kCobEmcyBase + node, 8, false);
  putU16(out.data.data(), emcy.error_code);
  out.data[2] = emcy.error_register;
  for (std::size_t i = 0; i < 5; ++i) out.data[3 + i] = emcy.manufacturer[i];
  return EncodeStatus::kOk;
}

DecodeStatus decodeNmt(const CanFrame& f, Nmt& out) noexcept {
  if (!isClassicDataFrame(f)) return DecodeStatus::kWrongFrameType;
  if (f.id != kCobNmt) return DecodeStatus::kUnknownId;
  if (f.len != 2) return DecodeStatus::kWrongDlc;
  if (!isNmtCommand(f.data[0]) || f.data[1] > kMaxNode) return DecodeStatus::kOutOfRange;
  out = {static_cast<NmtCommand>(f.data[0]), f.data[1]};
  return DecodeStatus::kOk;
}

DecodeStatus decodeSync(const CanFrame& f, Sync& out) noexcept {
  if (!isClassicDataFrame(f)) return DecodeStatus::kWrongFrameType;
  if (f.id != kCobSync) return DecodeStatus::kUnknownId;
  if (f.len > 1) return DecodeStatus::kWrongDlc;
  if (f.len == 0) {
    out = {};
    return DecodeStatus::kOk;
  }
  if (f.data[0] < 1 || f.data[0] > kSyncCounterMax) return DecodeStatus::kOutOfRange;
  out = {true, f.data[0]};
  return DecodeStatus::kOk;
}

DecodeStatus decodeHeartbeat(const CanFrame& f, std::uint8_t node, NmtState& out) noexcept {
  const DecodeStatus s = check(f, false, kCobHeartbeatBase, node, 1);
  if (s != DecodeStatus::kOk) return s;
  if (!isNmtState(f.data[0])) return DecodeStatus::kOutOfRange;
  out = static_cast<NmtState>(f.data[0]);
  return DecodeStatus::kOk;
}

DecodeStatus decodeEmcy(const CanFrame& f, std::uint8_t node, Emcy& out) noexcept {
  const DecodeStatus s = check(f, false, kCobEmcyBase, node, 8);
  if (s != DecodeStatus::kOk) return s;
  Emcy e;
  e.error_code = getU16(f.data.data());
  e.error_register = f.data[2];
  for (std::size_t i = 0; i < 5; ++i) e.manufacturer[i] = f.data[3 + i];
  out = e;
  return DecodeStatus::kOk;
}

void applyEmcy(const Emcy& emcy, DriveFeedback& fb) noexcept { fb.error_code = emcy.isReset() ? 0 : emcy.error_code; }

// ---- CiA 402 state machine -----------------------------------------------------------------

PowerState powerState(std::uint16_t sw) noexcept {
  switch (sw & 0x004Fu) {
    case 0x0000: return PowerState::kNotReadyToSwitchOn;
    case 0x0040: return PowerState::kSwitchOnDisabled;
    case 0x000F: return PowerState::kFaultReactionActive;
    case 0x0008: return PowerState::kFault;
    default: break;
  }
  switch (sw & 0x006Fu) {
    case 0x0021: return PowerState::kReadyToSwitchOn;
    case 0x0023: return PowerState::kSwitchedOn;
    case 0x0027: return PowerState::kOperationEnabled;
    case 0x0007: return PowerState::kQuickStopActive;
    default: break;
  }
  return PowerState::kUnknown;
}

const char* toString(PowerState state) noexcept {
  switch (state) {
    case PowerState::kUnknown: return "unknown";
    case PowerState::kNotReadyToSwitchOn: return "not_ready_to_switch_on";
    case PowerState::kSwitchOnDisabled: return "switch_on_disabled";
    case PowerState::kReadyToSwitchOn: return "ready_to_switch_on";
    case PowerState::kSwitchedOn: return "switched_on";
    case PowerState::kOperationEnabled: return "operation_enabled";
    case PowerState::kQuickStopActive: return "quick_stop_active";
    case PowerState::kFaultReactionActive: return "fault_reaction_active";
    case PowerState::kFault: return "fault";
  }
  return "unknown";
}

std::uint16_t controlwordTowardsEnabled(PowerState state) noexcept {
  switch (state) {
    case PowerState::kSwitchOnDisabled: return controlword::kCmdShutdown;
    case PowerState::kReadyToSwitchOn: return controlword::kCmdSwitchOn;
    case PowerState::kSwitchedOn:
    case PowerState::kOperationEnabled: return controlword::kCmdEnableOperation;
    case PowerState::kQuickStopActive:
    case PowerState::kNotReadyToSwitchOn:
    case PowerState::kFaultReactionActive:
    case PowerState::kFault:
    case PowerState::kUnknown: break;
  }
  return controlword::kCmdDisableVoltage;
}

bool FaultResetEdge::step(bool request) noexcept {
  const bool bit = request && last_ != Last::kUnknown;
  last_ = bit ? Last::kHigh : Last::kLow;
  return bit;
}

// ---- scaling -------------------------------------------------------------------------------

DriveScale::DriveScale(const DriveScaling& s) : s_(s) {
  if (s.counts_per_rev < 1 || s.counts_per_rev > (1u << 29))
    badKey("counts_per_rev", std::to_string(s.counts_per_rev), "[1, 536870912]");
  if (s.velocity_unit != VelocityUnit::kCountsPerSecond && s.velocity_unit != VelocityUnit::kMotorRpm)
    badKey("velocity_unit", std::to_string(static_cast<int>(s.velocity_unit)), "{counts_per_s (0), motor_rpm (1)}");
  if (s.rated_torque_mNm < 1 || s.rated_torque_mNm > 10'000'000u)
    badKey("rated_torque_mNm", std::to_string(s.rated_torque_mNm), "[1, 10000000]");
  if (!(s.gear_ratio >= 1.0 && s.gear_ratio <= 1000.0)) badKey("gear_ratio", std::to_string(s.gear_ratio), "[1, 1000]");
  if (s.max_torque_permille < 1 || s.max_torque_permille > 32767)
    badKey("max_torque_permille", std::to_string(s.max_torque_permille), "[1, 32767]");

  rad_per_count_ = kTwoPi / static_cast<double>(s.counts_per_rev);
  rad_s_per_unit_ = s.velocity_unit == VelocityUnit::kCountsPerSecond ? rad_per_count_ : kTwoPi / 60.0 / s.gear_ratio;
  nm_per_permille_ = static_cast<double>(s.rated_torque_mNm) * 1e-6 * s.gear_ratio;
  constexpr double kI32 = 2147483647.0;
  r_.position_rad = kI32 * rad_per_count_;
  r_.position_lsb_rad = rad_per_count_;
  r_.velocity_rad_s = kI32 * rad_s_per_unit_;
  r_.velocity_lsb_rad_s = rad_s_per_unit_;
  r_.torque_command_Nm = s.max_torque_permille * nm_per_permille_;
  r_.torque_feedback_Nm = 32767.0 * nm_per_permille_;
  r_.torque_lsb_Nm = nm_per_permille_;
}

EncodeStatus DriveScale::torquePermille(double torque_Nm, std::int16_t& out) const noexcept {
  if (!std::isfinite(torque_Nm)) return EncodeStatus::kOutOfRange;
  const double lim = s_.max_torque_permille;
  const double p = std::nearbyint(torque_Nm / nm_per_permille_);
  if (p > lim) {
    out = static_cast<std::int16_t>(s_.max_torque_permille);
    return EncodeStatus::kSaturated;
  }
  if (p < -lim) {
    out = static_cast<std::int16_t>(-static_cast<int>(s_.max_torque_permille));
    return EncodeStatus::kSaturated;
  }
  out = static_cast<std::int16_t>(p);
  return EncodeStatus::kOk;
}

EncodeStatus DriveScale::positionCounts(double position_rad, std::int32_t& out) const noexcept {
  return toInt(position_rad / rad_per_count_, out);
}
EncodeStatus DriveScale::velocityUnits(double velocity_rad_s, std::int32_t& out) const noexcept {
  return toInt(velocity_rad_s / rad_s_per_unit_, out);
}
EncodeStatus DriveScale::torqueFeedbackPermille(double torque_Nm, std::int16_t& out) const noexcept {
  return toInt(torque_Nm / nm_per_permille_, out);
}

void DriveScale::apply(const Tpdo1& pdo, DriveFeedback& fb) const noexcept {
  fb.statusword = pdo.statusword;
  fb.position_rad = positionRad(pdo.position_counts);
}
void DriveScale::apply(const Tpdo2& pdo, DriveFeedback& fb) const noexcept {
  fb.velocity_rad_s = velocityRadS(pdo.velocity);
  fb.torque_Nm = torqueNm(pdo.torque_permille);
  fb.torque_valid = s_.torque_measured;
}
void DriveScale::apply(const FdFeedbackAxis& a, DriveFeedback& fb) const noexcept {
  fb.statusword = a.statusword;
  fb.position_rad = positionRad(a.position_counts);
  fb.torque_Nm = torqueNm(a.torque_permille);
  fb.torque_valid = s_.torque_measured;
}

// ---- classic PDOs --------------------------------------------------------------------------

EncodeStatus encodeRpdo1(std::uint8_t node, const Rpdo1& pdo, CanFrame& out) noexcept {
  if (!isNodeId(node)) return EncodeStatus::kWrongNode;
  if ((pdo.digital_outputs & ~kOutputBrake) != 0) return EncodeStatus::kOutOfRange;
  start(out, kCobRpdo1Base + node, kRpdo1Len, false);
  putRpdo1(out.data.data(), pdo);
  return EncodeStatus::kOk;
}

EncodeStatus encodeTpdo1(std::uint8_t node, const Tpdo1& pdo, CanFrame& out) noexcept {
  if (!isNodeId(node)) return EncodeStatus::kWrongNode;
  start(out, kCobTpdo1Base + node, kTpdo1Len, false);
  putU16(out.data.data(), pdo.statusword);
  putI32(out.data.data() + 2, pdo.position_counts);
  return EncodeStatus::kOk;
}

EncodeStatus encodeTpdo2(std::uint8_t node, const Tpdo2& pdo, CanFrame& out) noexcept {
  if (!isNodeId(node)) return EncodeStatus::kWrongNode;
  start(out, kCobTpdo2Base + node, kTpdo2Len, false);
  putI32(out.data.data(), pdo.velocity);
  putI16(out.data.data() + 4, pdo.torque_permille);
  return EncodeStatus::kOk;
}

DecodeStatus decodeRpdo1(const CanFrame& f, std::uint8_t node, Rpdo1& out) noexcept {
  const DecodeStatus s = check(f, false, kCobRpdo1Base, node, kRpdo1Len);
  if (s != DecodeStatus::kOk) return s;
  if ((f.data[4] & ~kOutputBrake) != 0) return DecodeStatus::kOutOfRange;
  out = getRpdo1(f.data.data());
  return DecodeStatus::kOk;
}

DecodeStatus decodeTpdo1(const CanFrame& f, std::uint8_t node, Tpdo1& out) noexcept {
  const DecodeStatus s = check(f, false, kCobTpdo1Base, node, kTpdo1Len);
  if (s != DecodeStatus::kOk) return s;
  out = {getU16(f.data.data()), getI32(f.data.data() + 2)};
  return DecodeStatus::kOk;
}

DecodeStatus decodeTpdo2(const CanFrame& f, std::uint8_t node, Tpdo2& out) noexcept {
  const DecodeStatus s = check(f, false, kCobTpdo2Base, node, kTpdo2Len);
  if (s != DecodeStatus::kOk) return s;
  out = {getI32(f.data.data()), getI16(f.data.data() + 4)};
  return DecodeStatus::kOk;
}

DecodeStatus decodeTpdo1(const CanFrame& f, std::uint8_t node, const DriveScale& scale, DriveFeedback& fb) noexcept {
  Tpdo1 p;
  const DecodeStatus s = decodeTpdo1(f, node, p);
  if (s == DecodeStatus::kOk) scale.apply(p, fb);
  return s;
}

DecodeStatus decodeTpdo2(const CanFrame& f, std::uint8_t node, const DriveScale& scale, DriveFeedback& fb) noexcept {
  Tpdo2 p;
  const DecodeStatus s = decodeTpdo2(f, node, p);
  if (s == DecodeStatus::kOk) scale.apply(p, fb);
  return s;
}

// ---- CAN FD aggregate ----------------------------------------------------------------------

const char* toString(BusLayout layout) noexcept {
  switch (layout) {
    case BusLayout::kClassic: return "classic";
    case BusLayout::kFdAggregate: return "fd_aggregate";
  }
  return "unknown";
}

static_assert(kMaxDrives * kFdCommandSlotLen <= kFdCommandLen);
static_assert(kMaxDrives * kFdFeedbackSlotLen <= kFdFeedbackLen);

EncodeStatus encodeFdCommand(const FdCommand& slots, CanFrame& out) noexcept {
  for (const Rpdo1& r : slots)
    if ((r.digital_outputs & ~kOutputBrake) != 0) return EncodeStatus::kOutOfRange;
  start(out, kCobFdCommand, kFdCommandLen, true);
  for (std::size_t j = 0; j < slots.size(); ++j) putRpdo1(out.data.data() + kFdCommandSlotLen * j, slots[j]);
  return EncodeStatus::kOk;
}

DecodeStatus decodeFdCommand(const CanFrame& f, FdCommand& out) noexcept {
  if (!isFdDataFrame(f)) return DecodeStatus::kWrongFrameType;
  if (f.id != kCobFdCommand) return DecodeStatus::kUnknownId;
  if (f.len != kFdCommandLen) return DecodeStatus::kWrongDlc;
  for (std::size_t j = 0; j < out.size(); ++j)
    if ((f.data[kFdCommandSlotLen * j + 4] & ~kOutputBrake) != 0) return DecodeStatus::kOutOfRange;
  for (std::size_t i = kFdCommandSlotLen * out.size(); i < kFdCommandLen; ++i)
    if (f.data[i] != 0) return DecodeStatus::kOutOfRange;
  for (std::size_t j = 0; j < out.size(); ++j) out[j] = getRpdo1(f.data.data() + kFdCommandSlotLen * j);
  return DecodeStatus::kOk;
}

EncodeStatus encodeFdFeedback(std::uint8_t node, const FdFeedback& axes, CanFrame& out) noexcept {
  if (!isNodeId(node)) return EncodeStatus::kWrongNode;
  start(out, kCobTpdo1Base + node, kFdFeedbackLen, true);
  for (std::size_t j = 0; j < axes.size(); ++j) {
    std::uint8_t* p = out.data.data() + kFdFeedbackSlotLen * j;
    putU16(p, axes[j].statusword);
    putI32(p + 2, axes[j].position_counts);
    putI16(p + 6, axes[j].torque_permille);
  }
  return EncodeStatus::kOk;
}

DecodeStatus decodeFdFeedback(const CanFrame& f, std::uint8_t node, FdFeedback& out) noexcept {
  const DecodeStatus s = check(f, true, kCobTpdo1Base, node, kFdFeedbackLen);
  if (s != DecodeStatus::kOk) return s;
  for (std::size_t j = 0; j < out.size(); ++j) {
    const std::uint8_t* p = f.data.data() + kFdFeedbackSlotLen * j;
    out[j] = {getU16(p), getI32(p + 2), getI16(p + 6)};
  }
  return DecodeStatus::kOk;
}

double fdVelocityRadS(const DriveScale& scale, std::int32_t previous_counts, std::int32_t counts, std::int64_t syncs,
                      double period_s) noexcept {
  if (syncs <= 0 || !(period_s > 0.0)) return 0.0;
  const std::int64_t delta = static_cast<std::int64_t>(counts) - static_cast<std::int64_t>(previous_counts);
  return static_cast<double>(delta) * scale.positionRad(1) / (static_cast<double>(syncs) * period_s);
}

// ---- master side ---------------------------------------------------------------------------

EncodeStatus DriveCommander::command(const DriveCommand& cmd, std::uint16_t statusword, const DriveScale& scale,
                                     Rpdo1& out) noexcept {
  const PowerState state = powerState(statusword);
  const bool reset_bit = edge_.step(cmd.fault_reset && state == PowerState::kFault);
  Rpdo1 r;
  r.digital_outputs = cmd.brake ? kOutputBrake : 0;
  EncodeStatus status = EncodeStatus::kOk;
  if (state == PowerState::kFault) {
    r.controlword = reset_bit ? controlword::kCmdFaultReset : controlword::kCmdDisableVoltage;
  } else if (cmd.enable) {
    r.controlword = controlwordTowardsEnabled(state);
    if (state == PowerState::kOperationEnabled) {
      std::int16_t p = 0;
      status = scale.torquePermille(cmd.torque_Nm, p);
      if (status == EncodeStatus::kOutOfRange) {
        r.controlword = controlword::kCmdDisableVoltage;
        p = 0;
      }
      r.target_torque_permille = p;
    }
  }
  out = r;
  return status;
}

// ---- candump text --------------------------------------------------------------------------

namespace {

constexpr char kHex[] = "0123456789ABCDEF";

int nibble(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

// Writes into buf[0..size) and tracks whether everything fit.
struct Writer {
  char* buf;
  std::size_t size;
  std::size_t n = 0;
  bool ok = true;
  void put(char c) noexcept {
    if (n + 1 < size) {
      buf[n++] = c;
    } else {
      ok = false;
    }
  }
  void hex(std::uint32_t v, int digits) noexcept {
    for (int i = digits - 1; i >= 0; --i) put(kHex[(v >> (4 * i)) & 0xFu]);
  }
  void dec(std::uint64_t v, int min_digits) noexcept {
    char tmp[20];
    int k = 0;
    do {
      tmp[k++] = static_cast<char>('0' + v % 10);
      v /= 10;
    } while (v != 0);
    for (int i = k; i < min_digits; ++i) put('0');
    while (k > 0) put(tmp[--k]);
  }
  std::size_t finish() noexcept {
    if (size == 0) return 0;
    if (!ok) {
      buf[0] = '\0';
      return 0;
    }
    buf[n] = '\0';
    return n;
  }
};

void writeFrame(Writer& w, const CanFrame& f) noexcept {
  if (f.id & kCanErrFlag) {
    w.hex(f.id & (kCanEffMask | kCanErrFlag), 8);
  } else if (f.id & kCanEffFlag) {
    w.hex(f.id & kCanEffMask, 8);
  } else {
    w.hex(f.id & kCanSffMask, 3);
  }
  w.put('#');
  const std::uint8_t max = f.fd ? kFdMaxLen : kClassicMaxLen;
  const std::uint8_t len = f.len > max ? max : f.len;
  if (!f.fd && (f.id & kCanRtrFlag)) {
    w.put('R');
    if (f.len > 0 && f.len <= kClassicMaxLen) w.put(static_cast<char>('0' + f.len));
    return;
  }
  if (f.fd) {
    w.put('#');
    w.put(kHex[f.flags & 0xFu]);
  }
  for (std::size_t i = 0; i < len; ++i) w.hex(f.data[i], 2);
}

bool isSpace(char c) noexcept { return c == ' ' || c == '\t'; }

}  // namespace

std::size_t formatCandump(const CanFrame& frame, char* buf, std::size_t size) noexcept {
  Writer w{buf, size};
  writeFrame(w, frame);
  return w.finish();
}

std::size_t formatCandumpLog(const CanFrame& frame, std::uint64_t sec, std::uint32_t usec, std::string_view iface,
                             char* buf, std::size_t size) noexcept {
  Writer w{buf, size};
  if (usec > 999999) w.ok = false;
  w.put('(');
  w.dec(sec, 10);
  w.put('.');
  w.dec(usec, 6);
  w.put(')');
  w.put(' ');
  for (char c : iface) w.put(c);
  w.put(' ');
  writeFrame(w, frame);
  return w.finish();
}

std::string formatCandump(const CanFrame& frame) {
  char buf[kCandumpFrameTextMax];
  const std::size_t n = formatCandump(frame, buf, sizeof buf);
  return std::string(buf, n);
}

const char* toString(ParseStatus status) noexcept {
  switch (status) {
    case ParseStatus::kOk: return "ok";
    case ParseStatus::kBadTimestamp: return "bad_timestamp";
    case ParseStatus::kBadInterface: return "bad_interface";
    case ParseStatus::kBadId: return "bad_id";
    case ParseStatus::kBadData: return "bad_data";
    case ParseStatus::kBadLength: return "bad_length";
    case ParseStatus::kTrailing: return "trailing";
  }
  return "unknown";
}

ParseStatus parseCandumpFrame(std::string_view s, CanFrame& out) noexcept {
  CanFrame f;
  std::size_t i = 0;
  std::uint32_t id = 0;
  std::size_t digits = 0;
  while (i < s.size() && s[i] != '#') {
    const int v = nibble(s[i]);
    if (v < 0 || digits == 8) return ParseStatus::kBadId;
    id = (id << 4) | static_cast<std::uint32_t>(v);
    ++digits;
    ++i;
  }
  if (i == s.size()) return ParseStatus::kBadId;  // no '#'
  if (digits == 3) {
    f.id = id;  // at most 0xFFF; 11-bit identifiers only
    if (id > kCanSffMask) return ParseStatus::kBadId;
  } else if (digits == 8) {
    if (id & kCanErrFlag) {
      if (id & ~(kCanEffMask | kCanErrFlag)) return ParseStatus::kBadId;
      f.id = id;
    } else {
      if (id > kCanEffMask) return ParseStatus::kBadId;
      f.id = id | kCanEffFlag;
    }
  } else {
    return ParseStatus::kBadId;
  }
  ++i;  // past '#'

  if (i < s.size() && (s[i] == 'R' || s[i] == 'r')) {
    if (f.id & kCanErrFlag) return ParseStatus::kBadData;
    f.id |= kCanRtrFlag;
    ++i;
    if (i < s.size()) {
      const int v = nibble(s[i]);
      if (v < 0) return ParseStatus::kBadData;
      if (v > kClassicMaxLen) return ParseStatus::kBadLength;
      f.len = static_cast<std::uint8_t>(v);
      ++i;
    }
    if (i != s.size()) return ParseStatus::kBadData;
    out = f;
    return ParseStatus::kOk;
  }

  std::uint8_t max = kClassicMaxLen;
  if (i < s.size() && s[i] == '#') {
    if (f.id & kCanErrFlag) return ParseStatus::kBadData;
    f.fd = true;
    max = kFdMaxLen;
    ++i;
    if (i == s.size()) return ParseStatus::kBadData;
    const int v = nibble(s[i]);
    if (v < 0) return ParseStatus::kBadData;
    f.flags = static_cast<std::uint8_t>(v);
    ++i;
  }
  std::size_t len = 0;
  bool after_byte = false;
  while (i < s.size()) {
    if (s[i] == '.') {
      if (!after_byte) return ParseStatus::kBadData;  // no leading or double separator
      after_byte = false;
      ++i;
      continue;
    }
    if (i + 1 >= s.size()) return ParseStatus::kBadData;  // odd number of digits
    const int hi = nibble(s[i]);
    const int lo = nibble(s[i + 1]);
    if (hi < 0 || lo < 0) return ParseStatus::kBadData;
    if (len == max) return ParseStatus::kBadLength;
    f.data[len++] = static_cast<std::uint8_t>((hi << 4) | lo);
    after_byte = true;
    i += 2;
  }
  if (len > 0 && !after_byte) return ParseStatus::kBadData;  // trailing separator
  f.len = static_cast<std::uint8_t>(len);
  if (f.fd && !isFdLength(f.len)) return ParseStatus::kBadLength;
  out = f;
  return ParseStatus::kOk;
}

ParseStatus parseCandumpLine(std::string_view line, CanFrame& out, CandumpMeta* meta) noexcept {
  if (!line.empty() && line.back() == '\n') line.remove_suffix(1);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  CandumpMeta m;
  std::size_t i = 0;
  if (!line.empty() && line[0] == '(') {
    i = 1;
    std::uint64_t sec = 0;
    std::size_t digits = 0;
    while (i < line.size() && line[i] >= '0' && line[i] <= '9') {
      if (digits == 19) return ParseStatus::kBadTimestamp;  // keeps sec < 10^19 < 2^64
      sec = sec * 10 + static_cast<std::uint64_t>(line[i] - '0');
      ++digits;
      ++i;
    }
    if (digits == 0 || i == line.size() || line[i] != '.') return ParseStatus::kBadTimestamp;
    ++i;
    std::uint32_t usec = 0;
    for (int k = 0; k < 6; ++k, ++i) {
      if (i == line.size() || line[i] < '0' || line[i] > '9') return ParseStatus::kBadTimestamp;
      usec = usec * 10 + static_cast<std::uint32_t>(line[i] - '0');
    }
    if (i == line.size() || line[i] != ')') return ParseStatus::kBadTimestamp;
    ++i;
    m.has_timestamp = true;
    m.sec = sec;
    m.usec = usec;
    const std::size_t before = i;
    while (i < line.size() && isSpace(line[i])) ++i;
    if (i == before) return ParseStatus::kBadInterface;
    const std::size_t name = i;
    while (i < line.size() && !isSpace(line[i])) ++i;
    if (i == name || i - name > 15) return ParseStatus::kBadInterface;
    m.iface = line.substr(name, i - name);
    const std::size_t gap = i;
    while (i < line.size() && isSpace(line[i])) ++i;
    if (i == gap) return ParseStatus::kBadInterface;  // no frame after the interface
  }
  std::size_t end = i;
  while (end < line.size() && !isSpace(line[end])) ++end;
  const std::string_view text = line.substr(i, end - i);
  std::size_t j = end;
  while (j < line.size() && isSpace(line[j])) ++j;
  if (j < line.size()) {
    if (j == end || j + 1 != line.size() || (line[j] != 'R' && line[j] != 'T' && line[j] != 'D'))
      return ParseStatus::kTrailing;
    m.direction = line[j];
  }
  CanFrame f;
  const ParseStatus s = parseCandumpFrame(text, f);
  if (s != ParseStatus::kOk) return s;
  out = f;
  if (meta != nullptr) *meta = m;
  return ParseStatus::kOk;
}

}  // namespace tdvdc::hal::cia402
