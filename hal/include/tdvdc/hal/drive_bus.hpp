// The drive-level hardware-abstraction interface: one synchronous exchange with all joint drives
// per control period, over buffers the caller owns and preallocates. The simulated drives
// (sim_hal/) and the SocketCAN master (CiA 402 cyclic synchronous torque, socketcan_bus.hpp)
// implement it, so the firmware runs unchanged against either.
//
// Contract of DriveBus::cycle (the real-time path):
//   * noexcept, allocates nothing, takes no lock, logs nothing; problems are reported as data
//     (the CycleStatus return value and the per-drive statusword / error code / freshness).
//   * The commands are applied from now over the next control period (zero-order hold).
//   * On return, `feedback` holds the newest sample of each drive, taken at the end of that
//     period. A drive that produced no new sample keeps its previous values, its `sequence` does
//     not advance and its `sample_age_s` grows: freshness travels with the data.
#pragma once

#include <array>
#include <cstdint>

#include "tdvdc/firmware/fault_monitor.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::hal {

inline constexpr int kMaxDrives = fw::kNumJoints;

// CiA 402 statusword (object 0x6041) bits and state patterns used by the firmware.
namespace statusword {
inline constexpr std::uint16_t kReadyToSwitchOn = 1u << 0;
inline constexpr std::uint16_t kSwitchedOn = 1u << 1;
inline constexpr std::uint16_t kOperationEnabled = 1u << 2;
inline constexpr std::uint16_t kFault = 1u << 3;
inline constexpr std::uint16_t kVoltageEnabled = 1u << 4;
inline constexpr std::uint16_t kQuickStopInactive = 1u << 5;
inline constexpr std::uint16_t kSwitchOnDisabled = 1u << 6;
inline constexpr std::uint16_t kWarning = 1u << 7;
// Whole-word values a drive reports in the states the sim models ((sw & mask) == value).
inline constexpr std::uint16_t kStateOperationEnabled = 0x0037;  // 0x0027 + voltage enabled
inline constexpr std::uint16_t kStateSwitchOnDisabled = 0x0040;
inline constexpr std::uint16_t kStateFault = 0x0008;
inline constexpr bool isFault(std::uint16_t sw) { return (sw & 0x004F) == 0x0008; }
inline constexpr bool isOperationEnabled(std::uint16_t sw) { return (sw & 0x006F) == 0x0027; }
}  // namespace statusword

// CiA 301 / 402 error codes (EMCY, object 0x603F) the simulated drives raise.
namespace emcy {
inline constexpr std::uint16_t kNoError = 0x0000;
inline constexpr std::uint16_t kMotorCommutation = 0x7122;  // motor error or commutation malfunction
}  // namespace emcy

struct DriveCommand {
  double torque_Nm = 0.0;   // joint-side torque set-point (CiA 402 target torque, scaled)
  bool enable = false;      // true: operation enabled; false: disable voltage (zero torque)
  bool fault_reset = false; // rising edge clears a latched drive fault (CiA 402 controlword bit 7)
  // Engage the joint's spring-applied holding brake (CiA 402 0x60FE:01 bit 0, "set brake").
  // A disabled drive WITHOUT brake leaves its joint free: the passive joint of the underactuated
  // mode. The brake is also applied by the drive itself when its link times out.
  bool brake = false;
};

struct DriveFeedback {
  double position_rad = 0.0;
  double velocity_rad_s = 0.0;
  double torque_Nm = 0.0;          // drive-measured torque; meaningless unless torque_valid
  bool torque_valid = false;       // the drive provides a torque measurement
  std::uint16_t statusword = statusword::kStateSwitchOnDisabled;
  std::uint16_t error_code = emcy::kNoError;  // last EMCY / 0x603F code, 0 = none
  std::uint32_t sequence = 0;      // advances by one for every new sample
  double sample_age_s = 0.0;       // time from taking the sample to the return of cycle()
};

struct BusCommands {
  std::array<DriveCommand, kMaxDrives> drive{};
};

struct BusFeedback {
  std::array<DriveFeedback, kMaxDrives> drive{};
  std::uint64_t cycle = 0;  // number of completed cycles of this bus
  double time_s = 0.0;      // bus time at the end of the cycle (simulated or monotonic)
};

enum class CycleStatus : std::uint8_t {
  kOk = 0,
  kPartial,  // some drives produced no new sample (see each DriveFeedback::sequence)
  kBusError, // the exchange itself failed (bus off, transmit queue full, ...)
};
// "ok", "partial", "bus_error".
const char* toString(CycleStatus status) noexcept;

class DriveBus {
 public:
  virtual ~DriveBus() = default;
  // Set-up, before the first cycle: bring the drives up and take their first feedback (drives
  // disabled). Throws std::runtime_error naming what failed; not real-time.
  virtual void start(BusFeedback& first) = 0;
  [[nodiscard]] virtual int numDrives() const noexcept = 0;
  [[nodiscard]] virtual double periodSeconds() const noexcept = 0;
  // The cycles between cycle() receiving a command and the drive applying it (the simulated
  // drives' transport delay; a CiA 402 drive applies a synchronous RPDO at the next SYNC). The
  // fault monitor takes it from here: a measured torque answers the command this many cycles old.
  [[nodiscard]] virtual int commandLatencyCycles() const noexcept = 0;
  // How long the last cycle() spent integrating a simulated plant [ns], so that the executive's
  // timing can leave it out; 0 for drives that are not simulated in-process (the default).
  [[nodiscard]] virtual std::int64_t simulationStep_ns() const noexcept { return 0; }
  // One synchronous exchange per control period; see the contract at the top of this file.
  virtual CycleStatus cycle(const BusCommands& commands, BusFeedback& feedback) noexcept = 0;
  // The faults the backend itself found in the last cycle() (bus-off, link down, a node that
  // reset, transmit drops past their threshold, ...), each raised once, on every joint it
  // affects: written to out[0..n), n returned (at most `capacity`; the rest wait for the next
  // call). Real-time like cycle(). A backend that finds none keeps the default.
  virtual int takeEvents(fw::FaultEvent* /*out*/, int /*capacity*/) noexcept { return 0; }
};

}  // namespace tdvdc::hal
