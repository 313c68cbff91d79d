#include "config/device_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "config/firmware_file.hpp"
#include "config/yaml_checked.hpp"
#include "tdvdc/firmware/trajectory.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"

namespace tdvdc::config {

const char* toString(BusBackend b) noexcept { return b == BusBackend::kSocketCan ? "socketcan" : "sim"; }
const char* toString(BusCodec c) noexcept { return c == BusCodec::kCia402 ? "cia402" : "none"; }

namespace {

namespace c4 = hal::cia402;

// The "allowed: ..." part of a hal::budget message (the whole message if it has none).
std::string allowedPart(const std::string& what) {
  const std::size_t p = what.find("allowed: ");
  return p == std::string::npos ? what : what.substr(p + 9);
}

// Reads the keys of a scaling map over `base` (a drive's keys override the section's).
c4::DriveScaling readScaling(const YamlField& f, c4::DriveScaling s) {
  requireKeys(f, {"counts_per_rev", "rated_torque_mNm", "velocity_unit", "gear_ratio", "max_torque_permille", "torque_measured"});
  if (auto k = optionalKey(f, "counts_per_rev")) s.counts_per_rev = static_cast<std::uint32_t>(readInt(*k, 1, 1 << 29));
  if (auto k = optionalKey(f, "rated_torque_mNm")) s.rated_torque_mNm = static_cast<std::uint32_t>(readInt(*k, 1, 10000000));
  if (auto k = optionalKey(f, "velocity_unit")) {
    s.velocity_unit = readChoice(*k, {"counts_per_s", "motor_rpm"}) == "motor_rpm" ? c4::VelocityUnit::kMotorRpm
                                                                                 : c4::VelocityUnit::kCountsPerSecond;
  }
  if (auto k = optionalKey(f, "gear_ratio")) s.gear_ratio = readDouble(*k, NumberRange::closed(1.0, 1000.0));
  if (auto k = optionalKey(f, "max_torque_permille")) s.max_torque_permille = static_cast<std::uint16_t>(readInt(*k, 1, 32767));
  if (auto k = optionalKey(f, "torque_measured")) s.torque_measured = readBool(*k);
  try {
    (void)c4::DriveScale(s);  // the codec's own checks of the combination (ranges it can represent)
  } catch (const std::invalid_argument& e) {
    fail(f, std::string("got ") + writtenValue(f.node) + ": " + e.what(), "a scaling the CiA 402 codec accepts (docs/protocol.md)");
  }
  return s;
}

void parseBus(const YamlField& b, DeviceConfig& c, const DeviceLoadOptions& options) {
  BusConfig& bus = c.bus;
  requireKeys(b, {"backend", "codec", "lockstep", "reply_timeout_s", "layout", "bus_time", "warn_load", "heartbeat",
                    "boot_timeout_s", "tx_drop_fault_cycles", "node_conflict_syncs", "node_conflict_window_syncs",
                    "interfaces", "scaling", "drives", "sync_overflow"});
  std::optional<YamlField> backend_f = optionalKey(b, "backend");
  if (backend_f) bus.backend = readChoice(*backend_f, {"sim", "socketcan"}) == "socketcan" ? BusBackend::kSocketCan : BusBackend::kSim;
  std::optional<YamlField> codec_f = optionalKey(b, "codec");
  if (codec_f) {
    bus.codec = readChoice(*codec_f, {"none", "cia402"}) == "cia402" ? BusCodec::kCia402 : BusCodec::kNone;
    if (bus.backend == BusBackend::kSocketCan && bus.codec == BusCodec::kNone) {
      fail(*codec_f, "got 'none' with backend socketcan, whose wire is always CiA 402",
           "cia402 or no codec key (codec is the in-process backend's; it is kept for --backend sim)");
    }
  }
  if (auto f = optionalKey(b, "lockstep")) bus.lockstep = readBool(*f);
  if (auto f = optionalKey(b, "reply_timeout_s")) bus.reply_timeout_s = readDouble(*f, NumberRange{0.0, 10.0, true, false});
  std::optional<YamlField> layout_f = optionalKey(b, "layout");
  if (layout_f) {
    bus.layout = readChoice(*layout_f, {"classic", "fd_aggregate"}) == "fd_aggregate" ? hal::cia402::BusLayout::kFdAggregate
                                                                                       : hal::cia402::BusLayout::kClassic;
  }
  if (auto f = optionalKey(b, "sync_overflow")) {
    // CiA 301 0x1019: 0 (SYNC without data) or 2..240; 1 and 241..255 are reserved.
    const char* allowed = "0 (SYNC without the counter) or an integer in [2, 240]";
    const double v = readDouble(*f, NumberRange::finite());
    if (v != std::floor(v) || v < 0.0 || v > 255.0) fail(*f, "got " + writtenValue(f->node) + ", not a value of 0x1019 (UNSIGNED8)", allowed);
    if (v == 1.0 || v > hal::cia402::kSyncCounterMax) {
      fail(*f, "got " + writtenValue(f->node) + ", a reserved value of 0x1019 (the synchronous counter overflow value)", allowed);
    }
    bus.sync_overflow = static_cast<int>(v);
  }
  std::optional<YamlField> bus_time_f = optionalKey(b, "bus_time");
  if (bus_time_f) bus.bus_time = readBool(*bus_time_f);
  if (auto f = optionalKey(b, "warn_load")) bus.warn_load = readDouble(*f, NumberRange{0.0, 1.0, true, false});
  if (auto h = optionalKey(b, "heartbeat")) {
    requireKeys(*h, {"master_period_s", "drive_period_s", "consumer_timeout_s", "drive_consumer_timeout_s"});
    if (auto f = optionalKey(*h, "master_period_s")) bus.master_heartbeat_s = readDouble(*f, NumberRange{0.0, 65.535, true, false});
    if (auto f = optionalKey(*h, "drive_period_s")) bus.drive_heartbeat_s = readDouble(*f, NumberRange{0.0, 65.535, true, false});
    bus.heartbeat_timeout_s = 3.0 * bus.drive_heartbeat_s;
    if (auto f = optionalKey(*h, "consumer_timeout_s")) {
      bus.heartbeat_timeout_s = readDouble(*f, NumberRange{0.0, 65.535, true, false});
      if (!(bus.heartbeat_timeout_s > bus.drive_heartbeat_s)) {
        fail(*f, "got " + writtenValue(f->node) + ", not longer than the drive's heartbeat period",
             "a time > heartbeat.drive_period_s = " + formatNumber(bus.drive_heartbeat_s) + " s");
      }
    }
    // The drives' consumer of the master's heartbeat (their 0x1016): the same time both ways
    // unless given.
    bus.drive_consumer_timeout_s = bus.heartbeat_timeout_s;
    std::optional<YamlField> dc_f = optionalKey(*h, "drive_consumer_timeout_s");
    if (dc_f) bus.drive_consumer_timeout_s = readDouble(*dc_f, NumberRange{0.0, 65.535, true, false});
    if (!(bus.drive_consumer_timeout_s > bus.master_heartbeat_s)) {
      const YamlField& at = dc_f ? *dc_f : *h;
      fail(at, "drive_consumer_timeout_s = " + formatNumber(bus.drive_consumer_timeout_s) + " s is not longer than the master's heartbeat period",
           "a time > heartbeat.master_period_s = " + formatNumber(bus.master_heartbeat_s) + " s");
    }
  }
  if (auto f = optionalKey(b, "boot_timeout_s")) bus.boot_timeout_s = readDouble(*f, NumberRange{0.0, 60.0, true, false});
  // The SocketCAN master's own fault thresholds (docs/socketcan.md, "Faults the master finds").
  if (auto f = optionalKey(b, "tx_drop_fault_cycles")) bus.tx_drop_fault_cycles = readInt(*f, 1, 1000000);
  if (auto f = optionalKey(b, "node_conflict_syncs")) bus.node_conflict_syncs = readInt(*f, 1, hal::kMaxNodeConflictSyncs);
  if (auto f = optionalKey(b, "node_conflict_window_syncs")) {
    bus.node_conflict_window_syncs = readInt(*f, 1, 1000000);
    if (bus.node_conflict_window_syncs < bus.node_conflict_syncs) {
      fail(*f, "got " + writtenValue(f->node) + ", fewer SYNCs than node_conflict_syncs = " + std::to_string(bus.node_conflict_syncs),
           "an integer in [node_conflict_syncs, 1000000]");
    }
  }

  // Interfaces.
  std::vector<YamlField> if_fields;
  if (auto f = optionalKey(b, "interfaces")) {
    const std::size_t n = requireSequence(*f);
    if (n < 1 || n > 4) fail(*f, "got " + std::to_string(n) + " interfaces", "1..4 interfaces (hal::kMaxCanInterfaces)");
    for (std::size_t i = 0; i < n; ++i) {
      const YamlField e = element(*f, i);
      requireKeys(e, {"name", "bitrate", "data_bitrate", "fd"});
      BusInterfaceConfig ic;
      const YamlField name = requireKey(e, "name");
      ic.name = readString(name);
      if (ic.name.size() >= 16) fail(name, "got '" + ic.name + "' (" + std::to_string(ic.name.size()) + " characters)", "a Linux interface name of at most 15 characters");
      for (std::size_t k = 0; k < bus.interfaces.size(); ++k) {
        if (bus.interfaces[k].name == ic.name) fail(name, "got '" + ic.name + "', already interfaces[" + std::to_string(k) + "]", "each interface once");
      }
      if (auto k = optionalKey(e, "fd")) ic.fd = readBool(*k);
      if (auto k = optionalKey(e, "bitrate")) {
        ic.bitrate = static_cast<std::uint32_t>(readInt(*k, 0, 1000000));
        try {
          hal::budget::checkNominalBitrate("interface " + ic.name, ic.bitrate);
        } catch (const std::invalid_argument& ex) {
          fail(*k, "got " + writtenValue(k->node) + ", which no CAN controller has", allowedPart(ex.what()));
        }
      }
      if (auto k = optionalKey(e, "data_bitrate")) {
        ic.data_bitrate = static_cast<std::uint32_t>(readInt(*k, 0, 8000000));
        if (!ic.fd && ic.data_bitrate != 0) fail(*k, "got " + writtenValue(k->node) + " on a classic interface (fd: false)", "0 or no key, or fd: true");
        // bitrate 0 (no bit timing: vcan) has no data phase either: data_bitrate 0 is its value,
        // as check-config prints it.
        if (ic.fd && !(ic.bitrate == 0 && ic.data_bitrate == 0)) {
          try {
            hal::budget::checkDataBitrate("interface " + ic.name, ic.data_bitrate, ic.bitrate);
          } catch (const std::invalid_argument& ex) {
            fail(*k, "got " + writtenValue(k->node) + ", not an FD data bit rate for this interface", allowedPart(ex.what()));
          }
        }
      }
      bus.interfaces.push_back(ic);
      if_fields.push_back(e);
    }
  }

  c4::DriveScaling shared{};
  if (auto f = optionalKey(b, "scaling")) shared = readScaling(*f, shared);
  bus.scaling = shared;

  // Drives: every joint exactly once.
  std::optional<YamlField> drives_f = optionalKey(b, "drives");
  if (drives_f) {
    if (bus.interfaces.empty()) fail(*drives_f, "drives without interfaces", "declare bus.interfaces first (each drive names one)");
    const std::size_t n = requireSequence(*drives_f);
    std::array<bool, 6> mapped{};
    for (std::size_t i = 0; i < n; ++i) {
      const YamlField e = element(*drives_f, i);
      requireKeys(e, {"joint", "interface", "node_id", "scaling"});
      const YamlField jf = requireKey(e, "joint");
      const int joint = readInt(jf, 1, 6);
      const auto j = static_cast<std::size_t>(joint - 1);
      if (mapped[j]) fail(jf, "got " + writtenValue(jf.node) + ", already mapped by an earlier entry", "each joint 1..6 exactly once");
      mapped[j] = true;
      BusDriveConfig d;
      const YamlField inf = requireKey(e, "interface");
      const std::string iname = readString(inf);
      d.interface = -1;
      std::string declared;
      for (std::size_t k = 0; k < bus.interfaces.size(); ++k) {
        if (bus.interfaces[k].name == iname) d.interface = static_cast<int>(k);
        declared += (declared.empty() ? "" : ", ") + bus.interfaces[k].name;
      }
      if (d.interface < 0) fail(inf, "got '" + iname + "', which bus.interfaces does not declare", "one of " + declared);
      const YamlField nf = requireKey(e, "node_id");
      d.node_id = static_cast<std::uint8_t>(readInt(nf, 1, 127));
      if (d.node_id == 0x7F) fail(nf, "got " + writtenValue(nf.node) + ", the master's node-ID (its heartbeat 77F)", "1..126");
      for (std::size_t k = 0; k < 6; ++k) {
        if (k != j && mapped[k] && bus.drives[k].interface == d.interface && bus.drives[k].node_id == d.node_id) {
          fail(nf, "got " + writtenValue(nf.node) + ", already joint " + std::to_string(k + 1) + "'s on " + iname,
               "a node-ID unique on its interface");
        }
      }
      d.scaling = shared;
      if (auto sf = optionalKey(e, "scaling")) d.scaling = readScaling(*sf, shared);
      bus.drives[j] = d;
    }
    for (std::size_t j = 0; j < 6; ++j) {
      if (!mapped[j]) fail(*drives_f, "joint " + std::to_string(j + 1) + " is not mapped", "one entry for each joint 1..6");
    }
    bus.has_drives = true;
  }
  if (bus.layout == hal::cia402::BusLayout::kFdAggregate) {
    // One FD command and one FD feedback frame per interface: FD sockets on every interface with drives.
    for (std::size_t i = 0; i < bus.interfaces.size(); ++i) {
      bool has = false;
      for (const BusDriveConfig& d : bus.drives) has = has || d.interface == static_cast<int>(i);
      if (has && !bus.interfaces[i].fd) {
        fail(*layout_f, "got 'fd_aggregate', but interface " + bus.interfaces[i].name + " has fd: false",
             "classic, or fd: true on every interface with drives (vcan: ip link set vcanN mtu 72)");
      }
    }
    if (bus.bus_time) {
      fail(*layout_f, "got 'fd_aggregate' with bus_time: true (the virtual wire times classic frames only)",
           "classic, or bus_time: false");
    }
  }
  if (bus.bus_time) {
    // The simulated drives impose the wire time of each interface's bit rate, in simulated time.
    if (!bus.lockstep) fail(*bus_time_f, "got 'true' with lockstep: false", "false, or lockstep: true (the wire is timed in SYNCs)");
    if (!bus.has_drives) fail(*bus_time_f, "got 'true' without bus.drives", "false, or declare the interfaces and drives");
    for (std::size_t i = 0; i < bus.interfaces.size(); ++i) {
      bool has = false;
      for (const BusDriveConfig& d : bus.drives) has = has || d.interface == static_cast<int>(i);
      if (has && bus.interfaces[i].bitrate == 0) {
        fail(*bus_time_f, "got 'true', but interface " + bus.interfaces[i].name + " has bitrate 0 (no bit timing)",
             "false, or a bitrate on every interface with drives (the wire time it imposes)");
      }
    }
  }
  if (bus.backend == BusBackend::kSocketCan) bus.codec = BusCodec::kCia402;  // the wire's (kept for --backend sim)
  if (bus.backend == BusBackend::kSocketCan && !bus.has_drives) {
    fail(backend_f ? *backend_f : b, "got 'socketcan' without bus.interfaces and bus.drives", "declare the interfaces and the six drives");
  }
  if (bus.codec == BusCodec::kCia402 && !bus.has_drives) {
    fail(*codec_f, "got 'cia402' without bus.drives", "declare the six drives (node-IDs and scaling: the codec's)");
  }

  // The budget of every declared interface.
  const std::vector<hal::budget::InterfaceBudgetInput> in = budgetInputs(c);
  for (std::size_t i = 0; i < in.size(); ++i) {
    hal::budget::BudgetRow row;
    try {
      row = hal::budget::budgetFor(in[i], bus.warn_load);
    } catch (const std::invalid_argument& ex) {
      fail(if_fields[i], std::string("the bus budget refuses it: ") + ex.what(), "a configuration hal::budget accepts");
    }
    char load[160];
    std::snprintf(load, sizeof load, "worst case %.1f us per %.0f us cycle = %.1f %% load", row.bus_time_s * 1e6, row.period_s * 1e6,
                  row.load * 100.0);
    // With bus_time the simulated drives impose the wire time: an over-subscribed bus is then a
    // run to watch fail (stale answers), not a file to refuse.
    if (row.verdict == hal::budget::Verdict::kInfeasible && bus.bus_time) {
      bus.warnings.push_back(c.source_path + ": warning: bus interface " + in[i].name + ": " + load +
                             " > 100 %: infeasible; bus_time: true lets it run (its answers will miss their cycles)");
    }
    if (row.verdict == hal::budget::Verdict::kInfeasible && options.refuse_over_budget && !bus.bus_time) {
      fail(if_fields[i], "interface " + in[i].name + ": " + load + " > 100 % (tdvdc budget prints the frames)",
           "a load <= 100 %: a higher bit rate, fewer drives on this interface, or a longer period");
    }
    if (row.verdict == hal::budget::Verdict::kWarn) {
      char w[64];
      std::snprintf(w, sizeof w, "%.0f %%", bus.warn_load * 100.0);
      bus.warnings.push_back(c.source_path + ": warning: bus interface " + in[i].name + ": " + load + " > bus.warn_load " + w);
    }
  }
}


}  // namespace

std::vector<hal::budget::InterfaceBudgetInput> budgetInputs(const DeviceConfig& c) {
  std::vector<hal::budget::InterfaceBudgetInput> out;
  const BusConfig& bus = c.bus;
  for (std::size_t i = 0; i < bus.interfaces.size(); ++i) {
    const BusInterfaceConfig& ic = bus.interfaces[i];
    hal::budget::InterfaceBudgetInput in;
    in.name = ic.name;
    in.kind = ic.fd ? hal::budget::BusKind::kFd : hal::budget::BusKind::kClassic;
    in.nominal_bps = ic.bitrate;
    in.data_bps = ic.fd ? ic.data_bitrate : 0;
    if (bus.has_drives) {
      for (const BusDriveConfig& d : bus.drives) {
        if (d.interface == static_cast<int>(i)) in.drive_nodes.push_back(d.node_id);
      }
    }
    in.period_s = c.firmware.period_s;
    in.master_heartbeat_s = bus.master_heartbeat_s;
    in.drive_heartbeat_s = bus.drive_heartbeat_s;
    in.layout = bus.layout;
    in.sync_counter = bus.sync_overflow != 0;  // SYNC with the counter byte: 10 bits more per cycle
    out.push_back(in);
  }
  return out;
}

void overrideBus(DeviceConfig& c, BusBackend backend, BusCodec codec) {
  if ((backend == BusBackend::kSocketCan || codec == BusCodec::kCia402) && !c.bus.has_drives) {
    throw ConfigError(c.source_path + ": bus: --backend " + toString(backend) + " --codec " + toString(codec) +
                      " needs bus.interfaces and bus.drives, which the file does not declare");
  }
  if (backend == BusBackend::kSocketCan && codec == BusCodec::kNone) {
    throw ConfigError(c.source_path + ": bus: --codec none with --backend socketcan: the wire is always CiA 402");
  }
  c.bus.backend = backend;
  c.bus.codec = codec;
}


void readDeviceSections(const YamlField& root, DeviceConfig& c, const DeviceLoadOptions& options) {
  const std::vector<std::string> listed = c.firmware.controllers.names();
  std::string controller = "td_vdc";
  if (auto f = optionalKey(root, "controller")) {
    controller = readChoice(*f, {"td_vdc", "smc_pflc", "ctc", "pd_g"});
    if (std::find(listed.begin(), listed.end(), controller) == listed.end()) {
      std::string all;
      for (const auto& l : listed) all += (all.empty() ? "" : ", ") + l;
      fail(*f, "got '" + controller + "', which the firmware's controllers section does not list",
           "a controller it lists: " + all);
    }
  } else if (std::find(listed.begin(), listed.end(), controller) == listed.end()) {
    fail(requireKey(root, "controllers"), "does not list the default controller td_vdc", "td_vdc, or name the controller (key controller)");
  }
  c.controller = *fw::controllerFromName(controller);

  if (auto b = optionalKey(root, "bus")) parseBus(*b, c, options);

  // The gains are tuned for the firmware's period (and simulated drives step it): the executive
  // runs at that period, and a different one is refused rather than silently mixed.
  fw::FirmwareConfig& fwc = c.firmware;
  fwc.executive.period_s = fwc.period_s;
  if (auto ex = optionalKey(root, "executive")) {
    requireKeys(*ex, {"period_s", "overrun_fault_cycles", "watchdog_periods"});
    if (auto f = optionalKey(*ex, "period_s")) {
      const double p = readDouble(*f, NumberRange::positive());
      if (p != fwc.period_s) {
        fail(*f, "got " + writtenValue(f->node) + ", not the firmware's period",
             "period_s = " + formatNumber(fwc.period_s) + " s (the gains use it, and simulated drives step it)");
      }
    }
    if (auto f = optionalKey(*ex, "overrun_fault_cycles")) fwc.executive.overrun_fault_cycles = readInt(*f, 1, 1000000);
    if (auto f = optionalKey(*ex, "watchdog_periods")) fwc.executive.watchdog_periods = readInt(*f, 2, 1000000);
  }

  if (auto rt = optionalKey(root, "rt")) {
    requireKeys(*rt, {"mode", "fifo_priority", "cpu", "lock_memory"});
    if (auto f = optionalKey(*rt, "mode")) fwc.rt.enforce = readChoice(*f, {"enforce", "permissive"}) == "enforce";
    if (auto f = optionalKey(*rt, "fifo_priority")) fwc.rt.fifo_priority = readInt(*f, 0, 99);
    if (auto f = optionalKey(*rt, "cpu")) fwc.rt.cpu = readInt(*f, -1, 1023);
    if (auto f = optionalKey(*rt, "lock_memory")) fwc.rt.lock_memory = readBool(*f);
  }

  if (auto t = optionalKey(root, "telemetry")) {
    requireKeys(*t, {"csv", "tdlog", "progress_s"});
    if (auto f = optionalKey(*t, "csv")) c.telemetry.csv_path = readString(*f);
    if (auto f = optionalKey(*t, "tdlog")) c.telemetry.tdlog_path = readString(*f);
    if (auto f = optionalKey(*t, "progress_s")) c.telemetry.progress_s = readDouble(*f, NumberRange::closed(0.0, 3600.0));
    if (!c.telemetry.csv_path.empty() && c.telemetry.csv_path == c.telemetry.tdlog_path) {
      fail(requireKey(*t, "tdlog"), "got the same file as csv", "two different files");
    }
  }
  if (auto f = optionalKey(root, "flight_recorder_dir")) c.flight_recorder_dir = readString(*f);
}

const std::vector<std::string> kDeviceSectionKeys = {"controller", "bus", "executive", "rt", "telemetry", "flight_recorder_dir"};

DeviceConfig parseDeviceConfig(const std::string& yaml_text, const std::string& source_name, const std::string& base_dir,
                               const DeviceLoadOptions& options) {
  const YamlField root = parseYamlText(yaml_text, source_name);
  std::vector<std::string> keys = {"name", "description"};
  keys.insert(keys.end(), kFirmwareKeys.begin(), kFirmwareKeys.end());
  keys.insert(keys.end(), kDeviceSectionKeys.begin(), kDeviceSectionKeys.end());
  requireKeys(root, keys);
  DeviceConfig c;
  c.source_path = source_name;
  c.name = readString(requireKey(root, "name"));
  if (auto f = optionalKey(root, "description")) c.description = readString(*f);
  c.firmware = readFirmwareSections(root, base_dir, FirmwareSource::kDevice);
  c.path = readTaskPath(requireKey(root, "trajectory"), c.firmware);
  readDeviceSections(root, c, options);
  return c;
}

DeviceConfig loadDeviceConfig(const std::string& path, const DeviceLoadOptions& options) {
  const ConfigFileText file = readConfigFile(path);  // a missing file is reported here, malformed YAML by the parse
  return parseDeviceConfig(file.text, path, file.base_dir, options);
}

double pathEndTime_s(const fw::TaskPath& path) {
  return fw::makePath(path).endTime();
}

}  // namespace tdvdc::config
