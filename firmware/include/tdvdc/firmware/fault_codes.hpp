// Fault codes: ONE table (the X-macro below) generates the enum, the names, the groups and
// severities, and docs/faults.md (`tdvdc faults`, checked by a test). Numbers are
// stable: never renumber or reuse one; add new codes at the end of their group.
//
// Groups: 0x1xx bus / communication, 0x2xx drive, 0x3xx estimator / controller, 0x4xx limits.
// Severity: kHard faults change the mode (underactuated, safe stop); kWarning is reported only.
// Every code is raised by something (the bus codes by the SocketCAN backend or the bus adapter).
// Retired numbers, never to be reused: 0x302 unobservable_joint (unobservability comes with the
// stale-feedback, frozen-encoder and encoder-jump codes themselves), 0x401 torque_saturated and
// 0x402 overrun (reported as data: ControlOutput::saturated, the executive's overrun counts and
// TelemetryRecord::overrun). Nothing raised them.
#pragma once

#include <cstdint>

namespace tdvdc::fw {

enum class FaultGroup : std::uint8_t { kBus = 1, kDrive = 2, kEstimator = 3, kLimits = 4 };
enum class Severity : std::uint8_t { kWarning = 0, kHard = 1 };

// X(name, number, group, severity, detector, description)
#define TDVDC_FAULT_CODES(X)                                                                                   \
  X(kNone, 0x000, kBus, kWarning, "-", "no fault")                                                            \
  X(kFeedbackStale, 0x101, kBus, kHard, "c", "no new sample from a drive for K cycles")                      \
  X(kHeartbeatTimeout, 0x102, kBus, kHard, "c",                                                             \
    "a drive's heartbeat did not arrive within its timeout (raised by the SocketCAN backend)")  \
  X(kBootTimeout, 0x103, kBus, kHard, "c", "a drive never appeared within the boot timeout")                 \
  X(kBusError, 0x104, kBus, kHard, "c", "the bus exchange itself failed (bus off, transmit queue full)")     \
  X(kBusErrorPassive, 0x105, kBus, kWarning, "-",                                                          \
    "a CAN controller is error-passive (error counter >= 128): frames still flow, the bus is degraded")    \
  X(kBusOff, 0x106, kBus, kHard, "-", "a CAN controller went bus-off: nothing is sent or received on it")     \
  X(kLinkDown, 0x107, kBus, kHard, "-", "a CAN interface went down (link lost, or set down)")                \
  X(kTransmitDropped, 0x108, kBus, kHard, "-",                                                            \
    "transmit frames dropped (ENOBUFS / EAGAIN) beyond the threshold: set-points are not reaching the drive") \
  X(kNodeIdConflict, 0x109, kBus, kHard, "-", "two nodes answer with the same node ID")                      \
  X(kUnexpectedBootUp, 0x10A, kBus, kHard, "-", "a drive sent a boot-up mid-run: it reset, its state is unknown") \
  X(kDriveReportedFault, 0x201, kDrive, kHard, "a", "the drive reports a fault (CiA 402 statusword bit 3)")   \
  X(kDriveEmcy, 0x202, kDrive, kHard, "a", "the drive sent an EMCY error code")                              \
  X(kTorqueTrackingResidual, 0x203, kDrive, kHard, "b",                                                       \
    "drive-measured torque differs from the command beyond the threshold for N cycles")                      \
  X(kActuatorIneffective, 0x204, kDrive, kHard, "d",                                                          \
    "the joint's acceleration stopped responding to its torque (TDE effectiveness residual)")                 \
  X(kEncoderFrozen, 0x205, kDrive, kHard, "e", "the position reading is frozen while the joint must move")   \
  X(kEncoderJump, 0x206, kDrive, kHard, "e", "the position reading jumped, inconsistent with velocity")      \
  X(kDriveNotEnabled, 0x207, kDrive, kHard, "a",                                                            \
    "the drive is not in operation enabled although commanded, with no fault bit, beyond the enable timeout") \
  X(kTaskInfeasible, 0x301, kEstimator, kHard, "-", "the active joints can no longer hold the Cartesian task") \
  X(kConsecutiveOverruns, 0x403, kLimits, kHard, "-", "K consecutive control cycles overran")                 \
  X(kStopRequested, 0x404, kLimits, kHard, "-",                                                              \
    "the program was asked to stop (SIGTERM / SIGINT): the arm is brought to rest and latched, then it exits")

enum class FaultCode : std::uint16_t {
#define TDVDC_FAULT_ENUM(name, number, group, severity, detector, description) name = number,
  TDVDC_FAULT_CODES(TDVDC_FAULT_ENUM)
#undef TDVDC_FAULT_ENUM
};

// Name ("kFeedbackStale" -> "feedback_stale"), group, severity, detector letter and
// description of a code; constexpr, usable on the real-time path (no allocation).
const char* faultName(FaultCode code) noexcept;
const char* faultDescription(FaultCode code) noexcept;
const char* faultDetector(FaultCode code) noexcept;
FaultGroup faultGroup(FaultCode code) noexcept;
Severity faultSeverity(FaultCode code) noexcept;
const char* groupName(FaultGroup group) noexcept;

// Every code, in table order, for iteration (docs generation, tests).
inline constexpr FaultCode kAllFaultCodes[] = {
#define TDVDC_FAULT_LIST(name, number, group, severity, detector, description) FaultCode::name,
    TDVDC_FAULT_CODES(TDVDC_FAULT_LIST)
#undef TDVDC_FAULT_LIST
};

}  // namespace tdvdc::fw

// ---- Compile-time guarantees on the table ------------------------------------------------------
// A code that is not in the table cannot be raised: FaultCode is an enum class (no implicit
// conversion from an integer), so only the table's enumerators name a fault; a raw number from
// outside (a log, a bus message) must pass isFaultCode() before a static_cast. The checks below
// reject, at compile time, a table with a reused number, a number outside its group's range, a
// missing description or an unknown detector letter.
#include <cstddef>
#include <type_traits>

namespace tdvdc::fw {

// True if `number` is one of the table's codes.
constexpr bool isFaultCode(std::uint16_t number) noexcept {
  for (const FaultCode c : kAllFaultCodes) {
    if (static_cast<std::uint16_t>(c) == number) return true;
  }
  return false;
}

namespace fault_table_check {

struct Row {
  std::uint16_t number;
  FaultGroup group;
  const char* detector;
  const char* description;
};

inline constexpr Row kRows[] = {
#define TDVDC_FAULT_ROW(name, number, group, severity, detector, description) \
  Row{number, FaultGroup::group, detector, description},
    TDVDC_FAULT_CODES(TDVDC_FAULT_ROW)
#undef TDVDC_FAULT_ROW
};

constexpr bool numbersUnique() {
  constexpr std::size_t n = sizeof(kAllFaultCodes) / sizeof(kAllFaultCodes[0]);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      if (static_cast<std::uint16_t>(kAllFaultCodes[i]) == static_cast<std::uint16_t>(kAllFaultCodes[j])) return false;
    }
  }
  return true;
}

constexpr bool numbersInGroupRanges() {
  for (const Row& r : kRows) {
    if (r.number == 0) continue;  // kNone
    const unsigned lo = 0x100u * static_cast<unsigned>(r.group);
    if (r.number < lo || r.number > lo + 0xFFu) return false;
  }
  return true;
}

constexpr bool detectorsKnown() {
  for (const Row& r : kRows) {
    const char d = r.detector[0];
    if (!(d == '-' || (d >= 'a' && d <= 'e')) || r.detector[1] != '\0') return false;
  }
  return true;
}

constexpr bool descriptionsPresent() {
  for (const Row& r : kRows) {
    if (r.description[0] == '\0') return false;
  }
  return true;
}

}  // namespace fault_table_check

static_assert(std::is_enum_v<FaultCode> && !std::is_convertible_v<FaultCode, int> &&
                  !std::is_convertible_v<int, FaultCode>,
              "FaultCode must stay an enum class: no implicit conversion to or from integers");
static_assert(static_cast<std::uint16_t>(FaultCode::kNone) == 0, "kNone must be 0");
static_assert(kAllFaultCodes[0] == FaultCode::kNone, "kNone must be the table's first row");
static_assert(fault_table_check::numbersUnique(), "fault numbers must be unique (never reuse a number)");
static_assert(fault_table_check::numbersInGroupRanges(),
              "each fault number must lie in its group's range 0x100*group .. 0x100*group+0xFF");
static_assert(fault_table_check::detectorsKnown(), "detector must be \"-\" or one letter a..e");
static_assert(fault_table_check::descriptionsPresent(), "every fault code needs a description");

}  // namespace tdvdc::fw
