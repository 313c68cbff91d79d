#include "decode_cmd.hpp"

#include <linux/can/error.h>

#include <algorithm>
#include <cctype>
#include <cinttypes>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <utility>

#include "csv_writer.hpp"
#include "json_out.hpp"

namespace tdvdc::app {

namespace c4 = hal::cia402;

namespace {

std::string hex(unsigned v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

// The CiA 402 device-control command a controlword encodes (bits 7, 3, 2, 1, 0; CiA 402 table
// "device control commands"; docs/protocol.md). 0x0007 is both "switch on" and "disable operation".
const char* commandOf(std::uint16_t cw) {
  namespace w = c4::controlword;
  if ((cw & w::kFaultResetBit) != 0) return "fault_reset";
  if ((cw & w::kEnableVoltage) == 0) return "disable_voltage";                       // x x 0 x
  if ((cw & (w::kQuickStopInactive | w::kEnableVoltage)) == w::kEnableVoltage) return "quick_stop";  // x 0 1 x
  if ((cw & 0x0007u) == 0x0006u) return "shutdown";                                 // x 1 1 0
  if ((cw & w::kEnableOperation) == 0) return "switch_on";                          // 0 1 1 1
  return "enable_operation";                                                        // 1 1 1 1
}

// The EMCY codes docs/protocol.md lists (the CiA 301 / 402 error code table, abridged).
const char* emcyMeaning(std::uint16_t code) {
  if ((code & 0xFF00u) == 0) return "error reset / no error";
  switch (code) {
    case 0x2310: return "output over-current";
    case 0x3210: return "DC-link over-voltage";
    case 0x3220: return "DC-link under-voltage";
    case 0x4310: return "drive temperature";
    case 0x7121: return "motor blocked";
    case 0x7122: return "motor error or commutation malfunction";
    case 0x7305: return "encoder";
    case 0x8130: return "heartbeat lost";
    case 0x8250: return "RPDO timeout";
    case 0x8611: return "following error";
    default: break;
  }
  switch (code >> 12) {
    case 0x1: return "generic";
    case 0x2: return "current";
    case 0x3: return "voltage";
    case 0x4: return "temperature";
    case 0x5: return "device hardware";
    case 0x6: return "device software";
    case 0x7: return "additional modules";
    case 0x8: return "monitoring / communication";
    case 0x9: return "external error";
    case 0xF: return "additional functions";
    case 0xFF: return "device specific";
    default: return "";
  }
}

// The classes of an error frame's identifier (<linux/can/error.h>).
std::string errorClasses(std::uint32_t id) {
  static constexpr std::pair<std::uint32_t, const char*> kClasses[] = {
      {CAN_ERR_TX_TIMEOUT, "tx_timeout"}, {CAN_ERR_LOSTARB, "lost_arbitration"}, {CAN_ERR_CRTL, "controller"},
      {CAN_ERR_PROT, "protocol"},         {CAN_ERR_TRX, "transceiver"},          {CAN_ERR_ACK, "no_ack"},
      {CAN_ERR_BUSOFF, "bus_off"},        {CAN_ERR_BUSERROR, "bus_error"},       {CAN_ERR_RESTARTED, "restarted"},
  };
  std::string s;
  for (const auto& [bit, name] : kClasses) {
    if ((id & bit) != 0) s += (s.empty() ? "" : "+") + std::string(name);
  }
  return s.empty() ? "none" : s;
}

std::string bytesHex(const std::uint8_t* p, std::size_t n) {
  std::string s;
  char buf[4];
  for (std::size_t i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof buf, "%02X", p[i]);
    s += buf;
  }
  return s;
}

std::string idText(const c4::CanFrame& f) {
  char buf[16];
  if ((f.id & (c4::kCanEffFlag | c4::kCanErrFlag)) != 0) {
    std::snprintf(buf, sizeof buf, "%08X", static_cast<unsigned>(f.id & (c4::kCanEffMask | c4::kCanErrFlag)));
  } else {
    std::snprintf(buf, sizeof buf, "%03X", static_cast<unsigned>(f.id & c4::kCanSffMask));
  }
  return buf;
}

const char* velocityUnitName(c4::VelocityUnit u) { return u == c4::VelocityUnit::kMotorRpm ? "rpm" : "counts/s"; }

constexpr const char* kRawOnly = "node not configured: raw values only";

}  // namespace

DecodeSetup defaultDecodeSetup() {
  DecodeSetup s;
  s.source = "the defaults (joints 1-6 at nodes 1-6, 2^20 counts/rev, counts/s, 1000 mN.m rated, gear 1)";
  for (int j = 0; j < 6; ++j) s.drives.push_back({"", static_cast<std::uint8_t>(j + 1), j + 1, c4::DriveScaling{}});
  return s;
}

DecodeSetup decodeSetupFrom(const config::RunConfig& run) {
  const config::BusConfig& bus = run.bus;
  if (!bus.has_drives || bus.interfaces.empty()) {
    throw std::runtime_error(run.source_path + ": bus: no interfaces and drives declared; tdvdc decode --config "
                             "needs the bus section's drives (docs/run_format.md), or no --config for the defaults");
  }
  DecodeSetup s;
  s.source = run.source_path;
  for (std::size_t j = 0; j < bus.drives.size(); ++j) {
    const config::BusDriveConfig& d = bus.drives[j];
    s.drives.push_back({bus.interfaces.at(static_cast<std::size_t>(d.interface)).name, d.node_id, static_cast<int>(j) + 1,
                        d.scaling});
  }
  return s;
}

CaptureDecoder::CaptureDecoder(DecodeSetup setup) : setup_(std::move(setup)) {
  for (const DecodeDrive& d : setup_.drives) {
    drives_.push_back(Drive{d, c4::DriveScale(d.scaling), std::nullopt});  // throws naming a bad scaling key
    if (!d.interface.empty() && std::find(interfaces_.begin(), interfaces_.end(), d.interface) == interfaces_.end()) {
      interfaces_.push_back(d.interface);
    }
  }
}

CaptureDecoder::Drive* CaptureDecoder::find(std::string_view interface, std::uint8_t node) {
  bool any_interface = interfaces_.empty();
  if (!any_interface && std::find(interfaces_.begin(), interfaces_.end(), interface) == interfaces_.end()) {
    // A capture taken on another interface name than the run file's: with one interface in the
    // run file its drives are meant; with several the mapping is ambiguous (raw values only).
    if (std::find(unmatched_.begin(), unmatched_.end(), interface) == unmatched_.end()) {
      unmatched_.emplace_back(interface);
    }
    any_interface = interfaces_.size() == 1;
  }
  for (Drive& d : drives_) {
    if (d.cfg.node == node && (any_interface || d.cfg.interface == interface)) return &d;
  }
  return nullptr;
}

bool CaptureDecoder::decodeLine(std::string_view text, std::size_t line, std::vector<DecodedFrame>& out,
                                std::string& error) {
  if (!text.empty() && text.back() == '\n') text.remove_suffix(1);
  if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
  if (text.find_first_not_of(" \t") == std::string_view::npos) return true;  // blank
  c4::CanFrame f;
  c4::CandumpMeta meta;
  const c4::ParseStatus ps = c4::parseCandumpLine(text, f, &meta);
  if (ps != c4::ParseStatus::kOk) {
    error = std::string(c4::toString(ps)) + ": not a candump log line ((seconds.microseconds) interface ID#DATA): '" +
            std::string(text.substr(0, 120)) + (text.size() > 120 ? "...'" : "'");
    return false;
  }
  DecodedFrame base;
  base.line = line;
  if (meta.has_timestamp) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%" PRIu64 ".%06u", meta.sec, static_cast<unsigned>(meta.usec));
    base.time = buf;
  }
  base.interface = std::string(meta.iface);
  base.direction = meta.direction;
  decodeFrame(f, std::move(base), out);
  return true;
}

void CaptureDecoder::decodeFrame(const c4::CanFrame& f, DecodedFrame base, std::vector<DecodedFrame>& out) {
  base.id = idText(f);
  base.frame = c4::formatCandump(f);
  if ((f.id & c4::kCanErrFlag) != 0) {
    base.kind = "error_frame";
    base.status = "ok";
    base.error_classes = errorClasses(f.id);
    out.push_back(std::move(base));
    return;
  }
  const c4::CobInfo info = c4::classify(f);
  base.kind = c4::toString(info.kind);
  if (info.node != 0) base.node = info.node;
  Drive* drive = info.node != 0 ? find(base.interface, info.node) : nullptr;
  if (drive != nullptr) base.joint = drive->cfg.joint;
  const auto status = [&](c4::DecodeStatus st) {
    base.status = c4::toString(st);
    return st == c4::DecodeStatus::kOk;
  };
  // Rows of a drive's command / feedback, scaled when the drive is configured.
  const auto command = [&](DecodedFrame& r, const c4::Rpdo1& p, Drive* d) {
    r.controlword = p.controlword;
    r.command = commandOf(p.controlword);
    if ((p.controlword & c4::controlword::kHalt) != 0) r.command += "+halt";
    r.target_torque_permille = p.target_torque_permille;
    r.brake = (p.digital_outputs & c4::kOutputBrake) != 0;
    if (d == nullptr) {
      r.note = kRawOnly;
      return;
    }
    r.target_torque_Nm = d->scale.torqueNm(p.target_torque_permille);
    if ((p.controlword & c4::controlword::kFaultResetBit) != 0) {
      r.note = !d->last_controlword ? "bit 7 set, no earlier controlword seen"
               : (*d->last_controlword & c4::controlword::kFaultResetBit) == 0 ? "fault reset edge (bit 7 0 -> 1)"
                                                                              : "bit 7 held (no new edge)";
    }
    d->last_controlword = p.controlword;
  };
  const auto feedback = [&](DecodedFrame& r, const Drive* d, const std::uint16_t* sw, const std::int32_t* pos,
                            const std::int32_t* vel, const std::int16_t* tq) {
    if (sw != nullptr) {
      r.statusword = *sw;
      r.state = c4::toString(c4::powerState(*sw));
    }
    if (pos != nullptr) r.position_counts = *pos;
    if (vel != nullptr) r.velocity = *vel;
    if (tq != nullptr) r.torque_permille = *tq;
    if (d == nullptr) {
      r.note = kRawOnly;
      return;
    }
    if (pos != nullptr) r.position_rad = d->scale.positionRad(*pos);
    if (vel != nullptr) {
      r.velocity_unit = velocityUnitName(d->cfg.scaling.velocity_unit);
      r.velocity_rad_s = d->scale.velocityRadS(*vel);
    }
    if (tq != nullptr) r.torque_Nm = d->scale.torqueNm(*tq);
  };
  // The slot rows of an FD aggregate frame: axis / slot j is joint j+1.
  const auto jointDrive = [&](int joint) -> Drive* {
    for (Drive& d : drives_) {
      if (d.cfg.joint == joint && find(base.interface, d.cfg.node) == &d) return &d;
    }
    return nullptr;
  };

  switch (info.kind) {
    case c4::FrameKind::kNmt: {
      c4::Nmt n;
      if (status(c4::decodeNmt(f, n))) {
        base.nmt_command = c4::toString(n.command);
        base.nmt_target = n.node;
      }
      break;
    }
    case c4::FrameKind::kSync: {
      c4::Sync s;
      if (status(c4::decodeSync(f, s)) && s.has_counter) base.sync_counter = s.counter;
      break;
    }
    case c4::FrameKind::kEmcy: {
      c4::Emcy e;
      if (status(c4::decodeEmcy(f, info.node, e))) {
        base.emcy_code = e.error_code;
        base.emcy_register = e.error_register;
        base.emcy_manufacturer = bytesHex(e.manufacturer.data(), e.manufacturer.size());
        base.emcy_meaning = emcyMeaning(e.error_code);
        if (drive == nullptr) base.note = kRawOnly;
      }
      break;
    }
    case c4::FrameKind::kHeartbeat: {
      c4::NmtState s{};
      if (status(c4::decodeHeartbeat(f, info.node, s))) base.nmt_state = c4::toString(s);
      if (info.node == setup_.master_node) base.note = "master";
      break;
    }
    case c4::FrameKind::kRpdo1: {
      c4::Rpdo1 p;
      if (status(c4::decodeRpdo1(f, info.node, p))) command(base, p, drive);
      break;
    }
    case c4::FrameKind::kTpdo1: {
      if (f.fd) {  // 180+g as CAN FD: the aggregate feedback of all axes of node g
        c4::FdFeedback axes;
        base.kind = "fd_feedback";
        if (!status(c4::decodeFdFeedback(f, info.node, axes))) break;
        base.joint = -1;
        for (std::size_t j = 0; j < axes.size(); ++j) {
          DecodedFrame r = base;
          Drive* d = jointDrive(static_cast<int>(j) + 1);
          r.joint = static_cast<int>(j) + 1;
          feedback(r, d, &axes[j].statusword, &axes[j].position_counts, nullptr, &axes[j].torque_permille);
          if (d == nullptr) r.note = "joint not configured: raw values only";
          out.push_back(std::move(r));
        }
        return;
      }
      c4::Tpdo1 p;
      if (status(c4::decodeTpdo1(f, info.node, p))) feedback(base, drive, &p.statusword, &p.position_counts, nullptr, nullptr);
      break;
    }
    case c4::FrameKind::kTpdo2: {
      c4::Tpdo2 p;
      if (status(c4::decodeTpdo2(f, info.node, p))) feedback(base, drive, nullptr, nullptr, &p.velocity, &p.torque_permille);
      break;
    }
    case c4::FrameKind::kFdCommand: {
      c4::FdCommand slots;
      if (!status(c4::decodeFdCommand(f, slots))) break;
      for (std::size_t j = 0; j < slots.size(); ++j) {
        DecodedFrame r = base;
        Drive* d = jointDrive(static_cast<int>(j) + 1);
        r.joint = static_cast<int>(j) + 1;
        command(r, slots[j], d);
        if (d == nullptr) r.note = "joint not configured: raw values only";
        out.push_back(std::move(r));
      }
      return;
    }
    case c4::FrameKind::kUnknown:
      base.status = "unknown_id";
      break;
    default:  // TIME, SDO, LSS, PDOs 2-4 the cyclic protocol does not map
      base.status = "not_decoded";
      break;
  }
  out.push_back(std::move(base));
}

// ---- output ---------------------------------------------------------------------------------

namespace {

constexpr const char* kColumns[] = {
    "line", "time_s", "interface", "dir", "id", "frame", "kind", "node", "joint", "status",
    "controlword", "command", "target_torque_permille", "target_torque_Nm", "brake",
    "statusword", "state", "position_counts", "position_rad", "velocity", "velocity_unit", "velocity_rad_s",
    "torque_permille", "torque_Nm", "emcy_code", "emcy_register", "emcy_manufacturer", "nmt_command", "nmt_target",
    "nmt_state", "sync_counter", "error_classes", "note",
};

template <class T>
void cell(CsvLine& c, const std::optional<T>& v) {
  if (v) {
    c.number(*v);
  } else {
    c.name("");
  }
}
void hexCell(CsvLine& c, const std::optional<std::uint16_t>& v, int digits) { c.name(v ? hex(*v, digits) : ""); }

}  // namespace

std::string decodeCsvHeader() {
  std::string s;
  CsvLine c(s);
  for (const char* n : kColumns) c.name(n);
  c.end();
  return s;
}

std::string decodeCsvRow(const DecodedFrame& d) {
  std::string s;
  CsvLine c(s);
  c.number(d.line).name(d.time).name(d.interface).name(d.direction != 0 ? std::string(1, d.direction) : "");
  c.name(d.id).name(d.frame).name(d.kind);
  cell(c, d.node >= 0 ? std::optional<int>(d.node) : std::nullopt);
  cell(c, d.joint >= 0 ? std::optional<int>(d.joint) : std::nullopt);
  c.name(d.status);
  hexCell(c, d.controlword, 4);
  c.name(d.command);
  cell(c, d.target_torque_permille);
  cell(c, d.target_torque_Nm);
  cell(c, d.brake ? std::optional<int>(*d.brake ? 1 : 0) : std::nullopt);
  hexCell(c, d.statusword, 4);
  c.name(d.state);
  cell(c, d.position_counts);
  cell(c, d.position_rad);
  cell(c, d.velocity);
  c.name(d.velocity_unit);
  cell(c, d.velocity_rad_s);
  cell(c, d.torque_permille);
  cell(c, d.torque_Nm);
  hexCell(c, d.emcy_code, 4);
  c.name(d.emcy_register ? hex(*d.emcy_register, 2) : "");
  c.name(d.emcy_manufacturer).name(d.nmt_command);
  cell(c, d.nmt_target);
  c.name(d.nmt_state);
  cell(c, d.sync_counter);
  c.name(d.error_classes).name(d.note);
  c.end();
  return s;
}

std::string decodeJsonLine(const DecodedFrame& d) {
  Json j;
  j["line"] = d.line;
  if (!d.time.empty()) j["time_s"] = d.time;  // a string: the log's digits, not a rounded double
  j["interface"] = d.interface;
  if (d.direction != 0) j["dir"] = std::string(1, d.direction);
  j["id"] = d.id;
  j["frame"] = d.frame;
  j["kind"] = d.kind;
  if (d.node >= 0) j["node"] = d.node;
  if (d.joint >= 0) j["joint"] = d.joint;
  j["status"] = d.status;
  const auto opt = [&j](const char* key, const auto& v) {
    if (v) j[key] = *v;
  };
  const auto str = [&j](const char* key, const std::string& v) {
    if (!v.empty()) j[key] = v;
  };
  opt("controlword", d.controlword);
  str("command", d.command);
  opt("target_torque_permille", d.target_torque_permille);
  opt("target_torque_Nm", d.target_torque_Nm);
  opt("brake", d.brake);
  opt("statusword", d.statusword);
  str("state", d.state);
  opt("position_counts", d.position_counts);
  opt("position_rad", d.position_rad);
  opt("velocity", d.velocity);
  str("velocity_unit", d.velocity_unit);
  opt("velocity_rad_s", d.velocity_rad_s);
  opt("torque_permille", d.torque_permille);
  opt("torque_Nm", d.torque_Nm);
  opt("emcy_code", d.emcy_code);
  opt("emcy_register", d.emcy_register);
  str("emcy_manufacturer", d.emcy_manufacturer);
  str("emcy_meaning", d.emcy_meaning);
  str("nmt_command", d.nmt_command);
  opt("nmt_target", d.nmt_target);
  str("nmt_state", d.nmt_state);
  opt("sync_counter", d.sync_counter);
  str("error_classes", d.error_classes);
  str("note", d.note);
  return jsonText(j, -1);
}

std::string decodeTextLine(const DecodedFrame& d) {
  std::string s;
  char buf[160];
  if (!d.time.empty()) s += "(" + d.time + ") ";
  s += d.interface;
  std::snprintf(buf, sizeof buf, "%s%-22s ", d.interface.empty() ? "" : " ", d.frame.c_str());
  s += buf;
  std::string kind = d.kind;
  if (kind != "heartbeat" && kind != "error_frame") std::transform(kind.begin(), kind.end(), kind.begin(), ::toupper);
  if (d.node >= 0) kind += " " + std::to_string(d.node);
  if (d.joint >= 0) kind += " (joint " + std::to_string(d.joint) + ")";
  std::snprintf(buf, sizeof buf, "%-22s", kind.c_str());
  s += buf;
  std::vector<std::string> parts;
  if (d.status != "ok") {
    parts.push_back(d.status == "not_decoded" ? "not decoded (outside the cyclic protocol): " + d.frame
                    : d.status == "unknown_id" ? "unknown identifier"
                                               : "undecodable: " + d.status);
  }
  if (d.controlword) {
    parts.push_back("controlword " + hex(*d.controlword, 4) + " " + d.command);
    std::snprintf(buf, sizeof buf, "target torque %d permille", *d.target_torque_permille);
    std::string t = buf;
    if (d.target_torque_Nm) {
      std::snprintf(buf, sizeof buf, " = %.6g N.m", *d.target_torque_Nm);
      t += buf;
    }
    parts.push_back(t);
    parts.push_back(*d.brake ? "brake applied" : "brake released");
  }
  if (d.statusword) parts.push_back("statusword " + hex(*d.statusword, 4) + " " + d.state);
  if (d.position_counts) {
    std::snprintf(buf, sizeof buf, "position %d counts", *d.position_counts);
    std::string t = buf;
    if (d.position_rad) {
      std::snprintf(buf, sizeof buf, " = %.9g rad", *d.position_rad);
      t += buf;
    }
    parts.push_back(t);
  }
  if (d.velocity) {
    std::snprintf(buf, sizeof buf, "velocity %d", *d.velocity);
    std::string t = buf;
    if (d.velocity_rad_s) {
      std::snprintf(buf, sizeof buf, " %s = %.9g rad/s", d.velocity_unit.c_str(), *d.velocity_rad_s);
      t += buf;
    }
    parts.push_back(t);
  }
  if (d.torque_permille) {
    std::snprintf(buf, sizeof buf, "torque %d permille", *d.torque_permille);
    std::string t = buf;
    if (d.torque_Nm) {
      std::snprintf(buf, sizeof buf, " = %.6g N.m", *d.torque_Nm);
      t += buf;
    }
    parts.push_back(t);
  }
  if (d.emcy_code) {
    parts.push_back("error code " + hex(*d.emcy_code, 4) + (d.emcy_meaning.empty() ? "" : " (" + d.emcy_meaning + ")") +
                    ", register " + hex(*d.emcy_register, 2) + ", manufacturer " + d.emcy_manufacturer);
  }
  if (!d.nmt_command.empty()) {
    parts.push_back(d.nmt_command + (*d.nmt_target == 0 ? ", all nodes" : ", node " + std::to_string(*d.nmt_target)));
  }
  if (!d.nmt_state.empty()) parts.push_back(d.nmt_state);
  if (d.sync_counter) parts.push_back("counter " + std::to_string(*d.sync_counter));
  if (!d.error_classes.empty()) parts.push_back("error classes " + d.error_classes);
  if (!d.note.empty()) parts.push_back("[" + d.note + "]");
  for (std::size_t i = 0; i < parts.size(); ++i) s += (i == 0 ? "" : ", ") + parts[i];
  while (!s.empty() && s.back() == ' ') s.pop_back();
  s += '\n';
  return s;
}

int runDecode(const std::string& log_path, const DecodeSetup& setup, DecodeFormat format, std::FILE* out,
              std::FILE* err) {
  std::ifstream file;
  std::istream* in = &std::cin;
  if (log_path != "-") {
    file.open(log_path);
    if (!file) throw std::runtime_error("decode: cannot read " + log_path);
    in = &file;
  }
  CaptureDecoder decoder(setup);
  if (format == DecodeFormat::kCsv) std::fputs(decodeCsvHeader().c_str(), out);
  if (format == DecodeFormat::kText) std::fprintf(out, "# %s decoded per docs/protocol.md, scaling from %s\n", log_path.c_str(), setup.source.c_str());
  std::string text;
  std::string error;
  std::vector<DecodedFrame> rows;
  std::size_t line = 0, frames = 0, undecodable = 0, bad_lines = 0;
  constexpr std::size_t kBadLinesShown = 20;
  while (std::getline(*in, text)) {
    ++line;
    rows.clear();
    if (!decoder.decodeLine(text, line, rows, error)) {
      if (++bad_lines <= kBadLinesShown) std::fprintf(err, "tdvdc decode: %s:%zu: %s\n", log_path.c_str(), line, error.c_str());
      continue;
    }
    if (!rows.empty()) ++frames;
    if (!rows.empty() && rows.front().status != "ok") ++undecodable;
    for (const DecodedFrame& d : rows) {
      const std::string s = format == DecodeFormat::kCsv    ? decodeCsvRow(d)
                            : format == DecodeFormat::kJson ? decodeJsonLine(d)
                                                            : decodeTextLine(d);
      std::fputs(s.c_str(), out);
    }
  }
  if (in->bad()) throw std::runtime_error("decode: reading " + log_path + " failed");
  if (bad_lines > kBadLinesShown) std::fprintf(err, "tdvdc decode: %s: %zu more bad lines not shown\n", log_path.c_str(), bad_lines - kBadLinesShown);
  std::vector<std::string> declared;
  for (const DecodeDrive& d : setup.drives) {
    if (std::find(declared.begin(), declared.end(), d.interface) == declared.end()) declared.push_back(d.interface);
  }
  for (const std::string& i : decoder.unmatchedInterfaces()) {
    std::fprintf(err, "tdvdc decode: interface %s is not in %s: %s\n", i.c_str(), setup.source.c_str(),
                 declared.size() == 1 ? "its frames decoded with that file's one interface's drives (matched by node-ID)"
                                      : "its drives' frames show raw values only (several interfaces: ambiguous)");
  }
  std::fprintf(err, "tdvdc decode: %s: %zu lines, %zu frames (%zu not decoded or refused by the codec), %zu bad lines\n",
               log_path.c_str(), line, frames, undecodable, bad_lines);
  return bad_lines == 0 ? 0 : 1;
}

}  // namespace tdvdc::app
