// `tdvdc decode LOG [--config RUNFILE] [--csv | --json]`: a `candump -l` / `-L` log read frame by
// frame and printed decoded per docs/protocol.md ("Reading a capture"): time, interface, COB-ID,
// kind and node, the fields in engineering units. Every frame goes through the one CiA 402 codec
// (hal/include/tdvdc/hal/cia402_codec.hpp: parseCandumpLine, classify, decode*, DriveScale); this
// file only names and prints what the codec returns.
//
// Set-up / tool code: allocates, throws on a file it cannot read; never on the real-time path.
#pragma once

#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/run_file.hpp"
#include "tdvdc/hal/cia402_codec.hpp"

namespace tdvdc::app {

// One drive the decoder knows: where it is and how its fields scale.
struct DecodeDrive {
  std::string interface;  // empty: any interface (the defaults)
  std::uint8_t node = 1;
  int joint = 1;          // 1-based
  hal::cia402::DriveScaling scaling{};
};

struct DecodeSetup {
  std::vector<DecodeDrive> drives;
  std::uint8_t master_node = 0x7F;  // its heartbeat 77F is labelled "master"
  std::string source;               // "defaults" or the run file's path (for messages)
};
// The documented defaults (docs/protocol.md): joints 1..6 at nodes 1..6 on any interface, the
// default DriveScaling (2^20 counts per revolution, counts/s, 1000 mN.m rated, gear 1).
DecodeSetup defaultDecodeSetup();
// The run file's bus section: each joint's interface, node-ID and scaling.
DecodeSetup decodeSetupFrom(const config::RunConfig& run);

// One decoded item: a frame, or one slot of a CAN FD aggregate frame. Empty optionals / strings
// are fields the frame does not carry.
struct DecodedFrame {
  std::size_t line = 0;      // 1-based line of the log
  std::string time;          // "1699999999.123456" as in the log; empty for a bare frame
  std::string interface;
  char direction = 0;        // R / T / D when the log line has one (candump -x)
  std::string id;            // "181", "12345678" (29-bit), as candump prints it
  std::string frame;         // the frame in candump's compact format
  std::string kind;          // the codec's toString(FrameKind): "tpdo1", "heartbeat", ...; "error_frame"
  int node = -1;             // -1: none (NMT, SYNC, unknown)
  int joint = -1;            // 1-based; -1: not a configured drive
  // "ok"; the codec's DecodeStatus text ("wrong_dlc", ...) for a frame it refuses; "not_decoded"
  // for objects outside the cyclic protocol (SDO, LSS, TIME, PDOs 2-4 of the master); "unknown_id".
  std::string status;
  std::string note;          // "master", "fault reset edge", "node not configured: raw values only", ...
  // RPDO1 / FD command slot
  std::optional<std::uint16_t> controlword;
  std::string command;       // "shutdown", "switch_on", "enable_operation", "disable_voltage", "quick_stop", "fault_reset"
  std::optional<std::int16_t> target_torque_permille;
  std::optional<double> target_torque_Nm;
  std::optional<bool> brake;
  // TPDO1 / TPDO2 / FD feedback slot
  std::optional<std::uint16_t> statusword;
  std::string state;         // the codec's toString(PowerState)
  std::optional<std::int32_t> position_counts;
  std::optional<double> position_rad;
  std::optional<std::int32_t> velocity;  // 0x606C raw (counts/s or rpm: velocity_unit)
  std::string velocity_unit;
  std::optional<double> velocity_rad_s;
  std::optional<std::int16_t> torque_permille;
  std::optional<double> torque_Nm;
  // EMCY
  std::optional<std::uint16_t> emcy_code;
  std::optional<std::uint8_t> emcy_register;
  std::string emcy_manufacturer;  // 5 bytes, hex
  std::string emcy_meaning;
  // NMT / heartbeat / SYNC
  std::string nmt_command;
  std::optional<int> nmt_target;  // 0 = all nodes
  std::string nmt_state;
  std::optional<int> sync_counter;
  // error frames: the classes of <linux/can/error.h> set in the identifier
  std::string error_classes;
};

// Decodes a log line by line; keeps the state that reading by hand needs across frames (the last
// controlword per node, to tell a fault-reset edge from a held bit).
class CaptureDecoder {
 public:
  explicit CaptureDecoder(DecodeSetup setup);
  // One log line (1-based `line`). Blank lines give nothing. A line that is not a candump frame
  // returns false with `error` saying what is wrong (the codec's ParseStatus and the text); a
  // frame the codec refuses is not an error: it comes back with its status.
  bool decodeLine(std::string_view text, std::size_t line, std::vector<DecodedFrame>& out, std::string& error);
  // Interfaces seen in the log that the run file does not declare (matched by node alone when the
  // run file has one interface).
  [[nodiscard]] const std::vector<std::string>& unmatchedInterfaces() const noexcept { return unmatched_; }

 private:
  struct Drive {
    DecodeDrive cfg;
    hal::cia402::DriveScale scale;
    std::optional<std::uint16_t> last_controlword;
  };
  Drive* find(std::string_view interface, std::uint8_t node);
  void decodeFrame(const hal::cia402::CanFrame& f, DecodedFrame base, std::vector<DecodedFrame>& out);

  DecodeSetup setup_;
  std::vector<Drive> drives_;
  std::vector<std::string> interfaces_;  // the run file's (empty for the defaults)
  std::vector<std::string> unmatched_;
};

enum class DecodeFormat : std::uint8_t { kText, kCsv, kJson };

// The CSV's header (one row per DecodedFrame, the columns in DecodedFrame's order) and a row.
std::string decodeCsvHeader();
std::string decodeCsvRow(const DecodedFrame& d);
// One JSON object on one line (JSON Lines), only the fields the frame carries.
std::string decodeJsonLine(const DecodedFrame& d);
// The human-readable line.
std::string decodeTextLine(const DecodedFrame& d);

// The command: decodes `log_path` ("-": stdin) to `out`; bad lines are reported on `err` with their
// line number (the first 20; then a count) and make the exit status 1; the rest is still decoded.
// Throws std::runtime_error when the file cannot be read.
int runDecode(const std::string& log_path, const DecodeSetup& setup, DecodeFormat format, std::FILE* out,
              std::FILE* err);

}  // namespace tdvdc::app
