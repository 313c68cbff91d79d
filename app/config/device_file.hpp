// Device files (docs/devices/*.yaml, format in docs/device_format.md): what a controller box is
// configured with, and all that `tdvdcd` reads: the firmware sections (models.nominal, gains, task,
// estimator, fault monitor, reactions, feasibility), the task source (today a path of waypoints:
// trajectory), the controller, the bus, the executive and its real-time set-up, telemetry and the
// flight recorder. No plant, no experiment, no duration: a box runs until it is stopped. The host's
// run files (run_file.hpp) add a simulated plant and an experiment to a device file.
// This library (tdvdc_config) links the firmware, hal and yaml-cpp only: a box loads its
// configuration without the simulator. Loaded and validated completely before anything starts.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "tdvdc/firmware/firmware_config.hpp"
#include "tdvdc/hal/bus_budget.hpp"
#include "tdvdc/hal/cia402_codec.hpp"

namespace tdvdc::config {

// Which drives the loop talks to (key bus.backend): the in-process simulated drives, or CiA 402
// drives over SocketCAN (hal::SocketCanBus; docs/socketcan.md).
enum class BusBackend : std::uint8_t { kSim, kSocketCan };
// The in-process backend's transport (key bus.codec): none (the simulated drives' values as they
// are) or cia402 (sim::Cia402LoopbackBus: every frame through the wire's encode / decode).
enum class BusCodec : std::uint8_t { kNone, kCia402 };
[[nodiscard]] const char* toString(BusBackend backend) noexcept;  // "sim", "socketcan"
[[nodiscard]] const char* toString(BusCodec codec) noexcept;      // "none", "cia402"

// One CAN interface of the bus section (bus.interfaces[i]).
struct BusInterfaceConfig {
  std::string name;                // e.g. can0, vcan0
  std::uint32_t bitrate = 0;       // nominal bit/s; 0: no bit timing (vcan), budget "n/a"
  std::uint32_t data_bitrate = 0;  // FD data phase bit/s (fd only; 0 on a classic bus)
  bool fd = false;                 // CAN FD controller (CAN_RAW_FD_FRAMES)
};

// The drive of one joint (bus.drives[i], stored by joint).
struct BusDriveConfig {
  int interface = 0;              // index into BusConfig::interfaces
  std::uint8_t node_id = 1;       // 1..127, unique per interface
  hal::cia402::DriveScaling scaling{};
};

// The bus section of a device file, or of a run file inline (docs/device_format.md, "The bus section").
struct BusConfig {
  BusBackend backend = BusBackend::kSim;
  BusCodec codec = BusCodec::kNone;
  bool lockstep = true;
  // Bus-time mode (docs/socketcan.md, "Bus time"): the simulated drives' answers keep the wire
  // time of each interface's bit rate (a frame that misses its cycle is not delivered).
  bool bus_time = false;
  double reply_timeout_s = 5e-4;
  hal::cia402::BusLayout layout = hal::cia402::BusLayout::kClassic;
  double warn_load = hal::budget::kDefaultWarnThreshold;
  double master_heartbeat_s = 0.1;  // the master's heartbeat producer period
  double drive_heartbeat_s = 0.1;   // each drive's heartbeat producer period (0x1017)
  double heartbeat_timeout_s = 0.3; // consumer timeout (0x1016): the master raises heartbeat_timeout
  // The drives' consumer of the master's heartbeat (their 0x1016; the drive server's): default
  // heartbeat_timeout_s. On its expiry each drive brakes and reports EMCY 0x8130.
  double drive_consumer_timeout_s = 0.3;
  // The drives' 0x1019 (hal::SocketCanConfig::sync_overflow): 0 SYNC without data, 2..240 with the counter.
  int sync_overflow = 0;
  double boot_timeout_s = 2.0;
  int tx_drop_fault_cycles = 3;        // hal::SocketCanConfig's, same meaning and defaults
  int node_conflict_syncs = 3;
  int node_conflict_window_syncs = 100;
  // Declared interfaces and the six drives (drives[j] is joint j+1); has_drives false when the
  // section has no drives (allowed for backend sim with codec none only).
  std::vector<BusInterfaceConfig> interfaces;
  std::array<BusDriveConfig, 6> drives{};
  bool has_drives = false;
  // The section's own scaling (bus.scaling), which each drive's keys override (tdvdc check-config
  // prints it).
  hal::cia402::DriveScaling scaling{};
  // Budget warnings (load above warn_load), one line each; the programs print them at load.
  std::vector<std::string> warnings;
};

struct RunTelemetryConfig {
  std::string csv_path;    // empty: no CSV
  std::string tdlog_path;  // empty: no tdlog
  double progress_s = 0.0;  // record time between progress lines on stderr; 0: none
};

// Everything a box is configured with.
struct DeviceConfig {
  std::string source_path;  // the file it was loaded from (a run file's, for a RunConfig)
  std::string name;
  std::string description;
  // The firmware, with the executive and rt sections (executive.period_s is period_s).
  fw::FirmwareConfig firmware;
  fw::TaskPath path;  // the task source: the path the arm follows from its start
  fw::ControllerKind controller = fw::ControllerKind::kTdVdc;
  BusConfig bus;
  RunTelemetryConfig telemetry;
  std::string flight_recorder_dir;  // empty: the recorder runs, nothing is written
};

struct DeviceLoadOptions {
  // false: a bus over its budget is not refused (tdvdc budget prints the table and exits 1).
  bool refuse_over_budget = true;
};

// Throws ConfigError naming the file, line, key, value and what is allowed. Model paths are
// relative to the device file's directory; output paths (telemetry, flight_recorder_dir) are used
// as written (relative ones against the current directory).
DeviceConfig loadDeviceConfig(const std::string& path, const DeviceLoadOptions& options = {});
DeviceConfig parseDeviceConfig(const std::string& yaml_text, const std::string& source_name, const std::string& base_dir,
                               const DeviceLoadOptions& options = {});

// The bus budget's input for each declared interface (hal::budget), from the bus section and the
// firmware's period.
[[nodiscard]] std::vector<hal::budget::InterfaceBudgetInput> budgetInputs(const DeviceConfig& config);

// A command-line override of bus.backend / bus.codec (tdvdc run --backend / --codec): throws
// ConfigError naming the file when the result needs what the section does not declare
// (socketcan: interfaces and drives; codec cia402: drives).
void overrideBus(DeviceConfig& config, BusBackend backend, BusCodec codec);

// The top-level keys of a device file beside the firmware sections (firmware_file.hpp).
extern const std::vector<std::string> kDeviceSectionKeys;
struct YamlField;
// Reads those sections of `root` into c (c.firmware already read: the controller must be listed,
// the executive runs at its period). A host run file without a device file carries them inline and
// reads them here too.
void readDeviceSections(const YamlField& root, DeviceConfig& c, const DeviceLoadOptions& options);

// The path's end time (its repeats included): the feasibility tables'
// reach on a box, which runs until it is stopped.
[[nodiscard]] double pathEndTime_s(const fw::TaskPath& path);

}  // namespace tdvdc::config
