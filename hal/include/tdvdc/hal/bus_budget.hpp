// The CAN bus budget: worst-case bus time per control cycle of each CAN
// interface, from the frame set of docs/protocol.md (the codec's lengths, cia402_codec.hpp) and
// the interface's bit rates. Pure functions over plain structs, independent of the configuration
// files (the run file's `bus` section is turned into InterfaceBudgetInput elsewhere). Set-up side:
// these allocate and throw; nothing here is for the real-time path.
//
// Frame lengths, 11-bit identifiers, including the 3-bit intermission (docs/can_bus_time.md §1,
// docs/deployment.md "CAN"):
//   classic, worst case (Davis, Burns, Bril, Lukkien 2007, eq. (3), g = 34):
//       8s + 47 + floor((34 + 8s - 1) / 4)  =  55 + 10 s
//   CAN FD, ISO 11898-1:2015 (with the stuff count), worst case, p payload bytes:
//       arbitration phase, nominal rate:  17 (SOF .. BRS) + 3 dynamic stuff bits + 12 (ACK, ACK
//                                         delimiter, EOF, intermission)              = 32 bits
//       data phase, data rate:            ESI + DLC (5) + 8p + the remaining dynamic stuff bits
//                                         (floor((22 + 8p - 1) / 4) - 3 = 2 + 2p) + stuff count (4)
//                                         + CRC (17 for p <= 16, 21 above) + fixed stuff bits
//                                         (6 / 7) + CRC delimiter (1)   = 35 + 10p (p <= 16),
//                                                                          40 + 10p (p > 16)
//   This is Bordoloi & Samii's (RTSS 2014) split (32 bits at the nominal rate) with the ISO
//   frame: their data phase, 28 + 5 ceil((p - 16) / 64) + 10p, is the Bosch CAN FD 1.0 frame
//   (no stuff count) and leaves out the 2 dynamic stuff bits of the control field; ours is 7
//   bits longer and equals Linux's can_frame_bits(fd, sff, worst case) (include/linux/can/length.h)
//   in total: 67 + 10p bits (p <= 16), 72 + 10p (p > 16).
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "tdvdc/hal/cia402_codec.hpp"

namespace tdvdc::hal::budget {

// ---------------------------------------------------------------------------------------------
// Frame lengths (11-bit identifiers)

// Worst-case bits on the wire of a classic data frame with `payload_bytes` (0..8), intermission
// included: 55 + 10 * payload_bytes. Throws std::invalid_argument above 8.
[[nodiscard]] std::uint32_t classicFrameBits(std::uint32_t payload_bytes);
// Without any stuff bit (the best case): 47 + 8 * payload_bytes.
[[nodiscard]] std::uint32_t classicFrameBitsNoStuffing(std::uint32_t payload_bytes);
// The exact bits of one particular classic frame (11- or 29-bit, data or remote; flags as in
// CanFrame::id): the CRC-15 over SOF .. data, then the stuff bits actually inserted from SOF to
// the end of the CRC sequence, plus CRC delimiter, ACK slot, ACK delimiter, EOF, intermission.
// What `canbusload -e` counts. Throws std::invalid_argument for an FD or error frame or len > 8.
[[nodiscard]] std::uint32_t classicFrameBitsExact(const cia402::CanFrame& frame);

// A CAN FD frame's worst case, split by phase (ISO 11898-1:2015, 11-bit identifier, BRS set).
struct FdFrameBits {
  std::uint32_t nominal = 0;  // bits at the nominal (arbitration) rate: 32
  std::uint32_t data = 0;     // bits at the data rate: 35 + 10p (p <= 16), 40 + 10p (p > 16)
  [[nodiscard]] std::uint32_t total() const noexcept { return nominal + data; }
};
// payload_bytes must be an FD length (0..8, 12, 16, 20, 24, 32, 48, 64), else std::invalid_argument.
[[nodiscard]] FdFrameBits fdFrameBits(std::uint32_t payload_bytes);
// Worst-case duration [s] of an FD frame with bit-rate switch: nominal / nominal_bps + data / data_bps.
// Bit rates are checked like the interface's (checkNominalBitrate / checkDataBitrate).
[[nodiscard]] double fdFrameTime_s(std::uint32_t payload_bytes, std::uint32_t nominal_bps, std::uint32_t data_bps);

// ---------------------------------------------------------------------------------------------
// Bit rates a CAN controller has

// Classic CAN / the FD arbitration phase: the CiA 301 table (CiA 102 bit timing), bit/s.
inline constexpr std::uint32_t kNominalBitrates[] = {10'000, 20'000, 50'000, 125'000, 250'000, 500'000, 800'000, 1'000'000};
// The FD data phase, bit/s (see docs/deployment.md "CAN" for the choice; 10 Mbit/s is left out).
inline constexpr std::uint32_t kDataBitrates[] = {1'000'000, 2'000'000, 4'000'000, 5'000'000, 8'000'000};
// Throw std::invalid_argument naming the key, the value and the allowed set, e.g.
// "bus budget: interface can0: bitrate = 300000 is not a CAN bit rate; allowed: 10000, ... (0: no bit timing, vcan)".
void checkNominalBitrate(const std::string& where, std::uint32_t bps);
void checkDataBitrate(const std::string& where, std::uint32_t data_bps, std::uint32_t nominal_bps);

// ---------------------------------------------------------------------------------------------
// One interface's budget

enum class BusKind : std::uint8_t { kClassic, kFd };
[[nodiscard]] const char* toString(BusKind kind) noexcept;  // "classic", "fd"

struct InterfaceBudgetInput {
  std::string name;                        // "can0"
  BusKind kind = BusKind::kClassic;
  std::uint32_t nominal_bps = 1'000'000;   // classic bit rate / FD arbitration rate; 0: no bit timing (vcan): "n/a"
  std::uint32_t data_bps = 0;              // FD data rate; must be 0 on a classic bus
  std::vector<std::uint8_t> drive_nodes;   // node-IDs of the drives on this interface (1..127, distinct)
  std::uint8_t master_node = 0x7F;         // the master's node-ID (its heartbeat 700 + node)
  double period_s = 1e-4;                  // control period
  bool sync = true;                        // the master sends SYNC on this interface (once per cycle)
  bool sync_counter = false;               // SYNC with the counter byte (DLC 1, 0x1019 != 0)
  double master_heartbeat_s = 0.1;         // the master's heartbeat period on this interface; 0: none
  double drive_heartbeat_s = 0.1;          // each drive's heartbeat period (0x1017); 0: none
  cia402::BusLayout layout = cia402::BusLayout::kClassic;
  // Classic layout on an FD bus only: send the per-drive PDOs as FD frames with bit-rate switch
  // (same payloads). A what-if: the codec's decoders expect classic PDOs (docs/protocol.md).
  bool pdo_as_fd = false;
};

enum class Verdict : std::uint8_t {
  kOk,             // load <= warn threshold
  kWarn,           // warn threshold < load <= 1
  kInfeasible,     // load > 1: the frame set does not fit the period
  kNotApplicable,  // no bit timing (vcan, bit rate 0)
};
[[nodiscard]] const char* toString(Verdict verdict) noexcept;  // "ok", "warn", "infeasible", "n/a"

// One kind of frame in the cycle's set.
struct FrameCost {
  std::string what;            // "SYNC", "RPDO1", "TPDO1", "TPDO2", "FD command", "FD feedback", "heartbeat"
  std::uint32_t cob_id = 0;
  std::uint32_t payload = 0;   // bytes
  bool fd = false;             // FD frame with bit-rate switch
  std::uint32_t nominal_bits = 0;  // worst case, at the nominal rate (all of a classic frame)
  std::uint32_t data_bits = 0;     // worst case, at the data rate (FD)
  double per_cycle = 1.0;      // frames per cycle: 1, or period / heartbeat period
  double time_s = 0.0;         // worst-case duration of one frame (0 without bit timing)
};

struct BudgetRow {
  std::string name;
  BusKind kind = BusKind::kClassic;
  cia402::BusLayout layout = cia402::BusLayout::kClassic;
  bool pdo_as_fd = false;
  std::uint32_t nominal_bps = 0;
  std::uint32_t data_bps = 0;
  std::size_t drives = 0;
  double period_s = 0.0;
  std::vector<FrameCost> frames;
  double frames_per_cycle = 0.0;  // sum of per_cycle (heartbeats amortised: fractional)
  double bits_per_cycle = 0.0;    // worst case, nominal + data bits
  double bus_time_s = 0.0;        // worst case per cycle (0 for n/a)
  double load = 0.0;              // bus_time_s / period_s (0 for n/a)
  double max_rate_hz = 0.0;       // highest loop rate with load <= 1 (0 for n/a)
  double max_rate_warn_hz = 0.0;  // highest loop rate with load <= warn threshold
  double warn_threshold = 0.70;
  Verdict verdict = Verdict::kNotApplicable;
};

inline constexpr double kDefaultWarnThreshold = 0.70;

// Validates the input (std::invalid_argument naming key, value and allowed range/set) and
// computes the row. warn_threshold in (0, 1].
[[nodiscard]] BudgetRow budgetFor(const InterfaceBudgetInput& in, double warn_threshold = kDefaultWarnThreshold);

// The highest loop rate [Hz] at which the interface's worst-case load stays <= load_limit. The
// bus time per cycle is A + B*T (A: per-cycle frames, B: heartbeat bus time per second), so
// f_max = (load_limit - B) / A. 0 without bit timing or when the heartbeats alone exceed the limit.
[[nodiscard]] double maxLoopRate_Hz(const InterfaceBudgetInput& in, double load_limit);

// The table, one line per interface: interface, bus, drives, layout, period, frames per cycle,
// worst-case µs per cycle, load %, verdict; then the frame breakdown of each interface.
[[nodiscard]] std::string formatBudgetTable(const std::vector<BudgetRow>& rows);

// For `tdvdc budget`: computes every row, prints formatBudgetTable to `out` and returns 0 when no
// interface is infeasible (ok, warn or n/a), 1 otherwise. Invalid input throws
// std::invalid_argument (as budgetFor), before anything is printed.
int runBudget(const std::vector<InterfaceBudgetInput>& interfaces, double warn_threshold, std::FILE* out);

}  // namespace tdvdc::hal::budget
