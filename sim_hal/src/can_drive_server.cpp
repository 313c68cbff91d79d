#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "tdvdc/hal/bus_budget.hpp"
#include "tdvdc/hal/posix_util.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <stdexcept>
#include <utility>
#include <vector>

namespace tdvdc::sim {

namespace c4 = hal::cia402;
using c4::PowerState;

namespace {

std::array<c4::DriveScale, hal::kMaxDrives> makeScales(const Cia402DriveConfig& config) {
  return [&]<std::size_t... I>(std::index_sequence<I...>) {
    return std::array<c4::DriveScale, hal::kMaxDrives>{c4::DriveScale(config.scaling[I])...};
  }(std::make_index_sequence<hal::kMaxDrives>{});
}

std::int64_t monotonicNs() noexcept { return hal::clockNow_ns(CLOCK_MONOTONIC); }
using hal::errnoText;

// A value into an integer object, saturated at the type's range (a simulated plant can leave it).
template <typename T>
T saturate(double v) noexcept {
  if (!std::isfinite(v)) return 0;
  const double lo = static_cast<double>(std::numeric_limits<T>::min());
  const double hi = static_cast<double>(std::numeric_limits<T>::max());
  return static_cast<T>(std::clamp(std::round(v), lo, hi));
}

}  // namespace

std::uint16_t statuswordOf(PowerState state) noexcept {
  switch (state) {
    case PowerState::kSwitchOnDisabled: return 0x0040;
    case PowerState::kReadyToSwitchOn: return 0x0031;
    case PowerState::kSwitchedOn: return 0x0033;
    case PowerState::kOperationEnabled: return 0x0037;
    case PowerState::kQuickStopActive: return 0x0017;
    case PowerState::kFaultReactionActive: return 0x001F;
    case PowerState::kFault: return 0x0008;
    case PowerState::kNotReadyToSwitchOn:
    case PowerState::kUnknown: return 0x0000;
  }
  return 0x0000;
}

PowerState nextPowerState(PowerState s, std::uint16_t cw) noexcept {
  namespace cwd = c4::controlword;
  const bool disable_voltage = (cw & cwd::kEnableVoltage) == 0;                          // x x 0 x
  const bool quick_stop = !disable_voltage && (cw & cwd::kQuickStopInactive) == 0;        // x 0 1 x
  const bool shutdown = (cw & 0x0087u) == 0x0006u;                                        // 0 1 1 0
  const bool switch_on = (cw & 0x008Fu) == 0x0007u;                                       // 0 1 1 1
  const bool enable_op = (cw & 0x008Fu) == 0x000Fu;                                       // 1 1 1 1
  switch (s) {
    case PowerState::kSwitchOnDisabled:
      return shutdown ? PowerState::kReadyToSwitchOn : s;  // 2
    case PowerState::kReadyToSwitchOn:
      if (disable_voltage || quick_stop) return PowerState::kSwitchOnDisabled;  // 7
      return (switch_on || enable_op) ? PowerState::kSwitchedOn : s;            // 3 (one hop per SYNC)
    case PowerState::kSwitchedOn:
      if (disable_voltage || quick_stop) return PowerState::kSwitchOnDisabled;  // 10
      if (shutdown) return PowerState::kReadyToSwitchOn;                        // 6
      return enable_op ? PowerState::kOperationEnabled : s;                     // 4
    case PowerState::kOperationEnabled:
      if (disable_voltage) return PowerState::kSwitchOnDisabled;                // 9
      if (quick_stop) return PowerState::kQuickStopActive;                      // 11
      if (shutdown) return PowerState::kReadyToSwitchOn;                        // 8
      return switch_on ? PowerState::kSwitchedOn : s;                           // 5
    case PowerState::kQuickStopActive:
      if (disable_voltage) return PowerState::kSwitchOnDisabled;                // 12
      return enable_op ? PowerState::kOperationEnabled : s;                     // 16
    case PowerState::kNotReadyToSwitchOn: return PowerState::kSwitchOnDisabled;  // 1
    case PowerState::kFaultReactionActive:
    case PowerState::kFault:
    case PowerState::kUnknown: return s;
  }
  return s;
}

// ---- Cia402DriveSide ------------------------------------------------------------------------

Cia402DriveSide::Cia402DriveSide(const Cia402DriveConfig& config) : config_(config), scale_(makeScales(config)) {
  std::array<bool, kMaxBusInterfaces> used{};
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const std::uint8_t n = config_.nodes[k];
    const int itf = config_.interface[k];
    if (itf >= kMaxBusInterfaces) {
      throw std::invalid_argument("cia402 drives: interface[" + std::to_string(j) + "] = " + std::to_string(itf) + ": 0.." +
                                  std::to_string(kMaxBusInterfaces - 1));
    }
    used[static_cast<std::size_t>(itf)] = true;
    if (!c4::isNodeId(n)) throw std::invalid_argument("cia402 drives: nodes[" + std::to_string(j) + "] = " + std::to_string(n) + ": 1..127");
    for (int i = 0; i < j; ++i) {
      if (config_.nodes[static_cast<std::size_t>(i)] == n && config_.interface[static_cast<std::size_t>(i)] == itf) {
        throw std::invalid_argument("cia402 drives: nodes[" + std::to_string(j) + "] = " + std::to_string(n) +
                                    ": already nodes[" + std::to_string(i) + "] on interface " + std::to_string(itf));
      }
    }
  }
  for (int j = hal::kMaxDrives - 1; j >= 0; --j) fd_producer_[config_.interface[static_cast<std::size_t>(j)]] = j;
  const BusTimeConfig& bt = config_.bus_time;
  if (bt.enabled && config_.layout == c4::BusLayout::kFdAggregate) {
    throw std::invalid_argument("cia402 drives: bus_time with layout fd_aggregate: the virtual wire times classic frames only");
  }
  if (bt.enabled) {
    if (!(bt.period_s > 0.0) || !(bt.master_heartbeat_s >= 0.0) || !(bt.drive_heartbeat_s >= 0.0)) {
      throw std::invalid_argument("cia402 drives: bus_time: period_s > 0 and heartbeat periods >= 0 required");
    }
    // Payload lengths of the master's frames, as the codec encodes them.
    c4::CanFrame f;
    (void)c4::encodeRpdo1(1, c4::Rpdo1{}, f);
    const std::uint8_t rpdo_len = f.len;
    if (bt.sync_counter) {
      (void)c4::encodeSync(1, f);
    } else {
      c4::encodeSync(f);
    }
    const std::uint8_t sync_len = f.len;
    for (int i = 0; i < kMaxBusInterfaces; ++i) {
      const auto ii = static_cast<std::size_t>(i);
      if (!used[ii]) continue;
      const std::uint32_t bps = bt.bitrate_bps[ii];
      if (bps == 0) {
        throw std::invalid_argument("cia402 drives: bus_time: interface " + std::to_string(i) +
                                    " has bit rate 0; allowed: the interface's nominal bit rate (bus-time mode imposes it)");
      }
      hal::budget::checkNominalBitrate("bus_time: interface " + std::to_string(i), bps);  // throws naming it
      for (std::uint32_t len = 0; len <= 8; ++len) {
        frame_time_s_[ii][len] = static_cast<double>(hal::budget::classicFrameBits(len)) / static_cast<double>(bps);
      }
      int drives_here = 0;
      for (std::uint8_t d : config_.interface) drives_here += d == i ? 1 : 0;
      double t = drives_here * frame_time_s_[ii][rpdo_len] + frame_time_s_[ii][sync_len];
      // Heartbeats (1 byte) amortised over their periods, as the bus budget counts them.
      if (bt.master_heartbeat_s > 0.0) t += bt.period_s / bt.master_heartbeat_s * frame_time_s_[ii][1];
      if (bt.drive_heartbeat_s > 0.0) t += drives_here * bt.period_s / bt.drive_heartbeat_s * frame_time_s_[ii][1];
      master_time_s_[ii] = t;
    }
  }
  state_.fill(PowerState::kSwitchOnDisabled);
  link_lost_syncs_.fill(-1);
}

void Cia402DriveSide::reset(const hal::BusFeedback& sample) noexcept {
  // No RPDO received yet: the mapped objects at their power-on values (controlword 0, the brake
  // output on), which the set-up SYNC applies (a drive in switch on disabled, braked).
  c4::Rpdo1 power_on{};
  power_on.digital_outputs = c4::kOutputBrake;
  rpdo_.fill(power_on);
  state_.fill(PowerState::kSwitchOnDisabled);
  for (auto& h : hops_) h.fill(0);
  link_lost_syncs_.fill(-1);
  hb_fault_.fill(false);
  last_reset_bit_.fill(false);
  commands_ = {};
  sample_ = sample;
  for (int j = 0; j < hal::kMaxDrives; ++j) sent_error_[static_cast<std::size_t>(j)] = sample.drive[static_cast<std::size_t>(j)].error_code;
  syncs_ = 0;
  bus_syncs_ = 0;
  setup_sync_ = true;
  wire_free_s_.fill(0.0);
  backlog_s_.fill(0.0);
  late_.fill(0);
}

int Cia402DriveSide::driveOf(int interface, std::uint8_t node) const noexcept {
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (config_.nodes[k] == node && config_.interface[k] == interface) return j;
  }
  return -1;
}

void Cia402DriveSide::resetDrive(int drive) noexcept {
  const auto k = static_cast<std::size_t>(drive);
  if (state_[k] != PowerState::kSwitchOnDisabled) ++hops_[k][static_cast<std::size_t>(PowerState::kSwitchOnDisabled)];
  state_[k] = PowerState::kSwitchOnDisabled;
  // After a reset the drive's outputs are at their power-on values: the spring-applied brake's
  // "set brake" output on (0x60FE:01 bit 0), controlword 0 (disable voltage).
  rpdo_[k] = c4::Rpdo1{};
  rpdo_[k].digital_outputs = c4::kOutputBrake;
  hb_fault_[k] = false;
  last_reset_bit_[k] = false;
}

bool Cia402DriveSide::masterHeartbeatLost(int drive, c4::CanFrame& emcy) noexcept {
  const auto k = static_cast<std::size_t>(drive);
  if (hb_fault_[k]) return false;
  hb_fault_[k] = true;
  if (state_[k] != PowerState::kFault) ++hops_[k][static_cast<std::size_t>(PowerState::kFault)];
  state_[k] = PowerState::kFault;
  // Sent at once (an EMCY is event-driven), not at the next SYNC; register bit 4: communication.
  c4::Emcy e;
  e.error_code = kEmcyHeartbeatLost;
  e.error_register = 0x11;
  (void)c4::encodeEmcy(config_.nodes[k], e, emcy);
  sent_error_[k] = kEmcyHeartbeatLost;
  return true;
}

void Cia402DriveSide::loseLink(int drive) noexcept {
  int& n = link_lost_syncs_[static_cast<std::size_t>(drive)];
  if (n < 0) n = 0;
}

void Cia402DriveSide::objectsOf(int j, c4::Tpdo1& t1, c4::Tpdo2& t2) const noexcept {
  const auto k = static_cast<std::size_t>(j);
  const hal::DriveFeedback& fb = sample_.drive[k];
  const c4::DriveScale& sc = scale_[k];
  const double rad_per_count = 2.0 * 3.14159265358979323846 / sc.scaling().counts_per_rev;
  t1.statusword = statuswordOf(state_[k]);
  t1.position_counts = saturate<std::int32_t>(fb.position_rad / rad_per_count);
  std::int32_t v = 0;
  if (sc.velocityUnits(fb.velocity_rad_s, v) != c4::EncodeStatus::kOk) v = saturate<std::int32_t>(fb.velocity_rad_s / rad_per_count);
  t2.velocity = v;
  const double nm_per_permille = sc.torqueNm(1);
  t2.torque_permille = fb.torque_valid ? saturate<std::int16_t>(fb.torque_Nm / nm_per_permille) : 0;
}

int Cia402DriveSide::framesOf(int j, Frames& out, int n) const noexcept {
  const auto k = static_cast<std::size_t>(j);
  c4::Tpdo1 t1;
  c4::Tpdo2 t2;
  objectsOf(j, t1, t2);
  DriveFrame& a = out[static_cast<std::size_t>(n)];
  DriveFrame& b = out[static_cast<std::size_t>(n + 1)];
  (void)c4::encodeTpdo1(config_.nodes[k], t1, a.frame);
  (void)c4::encodeTpdo2(config_.nodes[k], t2, b.frame);
  a.drive = j;
  b.drive = j;
  return n + 2;
}

int Cia402DriveSide::sync(SimulatedDrives& drives, Frames& out, hal::CycleStatus& status) noexcept {
  // The set-up SYNC (the first after reset() / armSetupSync()) has no bus-time window: the
  // master waits its reply timeout for it on an idle wire; the cyclic SYNCs count from 0 after it.
  const bool setup = setup_sync_;
  setup_sync_ = false;
  const std::uint64_t k_sync = bus_syncs_;
  if (!setup) ++bus_syncs_;
  const int link_timeout = drives.options().drive_silent_timeout_cycles;
  // 1. The latched controlwords act at this SYNC: one hop of each state machine.
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const c4::Rpdo1& r = rpdo_[k];
    const bool reset_bit = (r.controlword & c4::controlword::kFaultResetBit) != 0;
    const bool reset_edge = reset_bit && !last_reset_bit_[k];
    last_reset_bit_[k] = reset_bit;
    // The heartbeat fault is latched until a fault-reset edge (transition 15).
    if (hb_fault_[k] && reset_edge) hb_fault_[k] = false;
    const PowerState before = state_[k];
    state_[k] = nextPowerState(before, r.controlword);
    if (state_[k] != before) ++hops_[k][static_cast<std::size_t>(state_[k])];
    hal::DriveCommand& cmd = commands_.drive[k];
    cmd.enable = state_[k] == PowerState::kOperationEnabled;
    cmd.torque_Nm = scale_[k].torqueNm(r.target_torque_permille);
    cmd.brake = (r.digital_outputs & c4::kOutputBrake) != 0;
    cmd.fault_reset = reset_bit;
    // A drive without its link holds the last RPDO, then its own link timeout: torque off, brake.
    int& lost = link_lost_syncs_[k];
    if (lost >= 0 && ++lost > link_timeout) cmd = hal::DriveCommand{0.0, false, false, true};
    // The master's heartbeat lost: the fault reaction, whatever the RPDO asks (disabled, braked).
    if (hb_fault_[k]) cmd = hal::DriveCommand{0.0, false, reset_bit, true};
  }
  // 2. Exactly one plant step (lockstep).
  std::array<std::uint32_t, hal::kMaxDrives> seq{};
  for (int j = 0; j < hal::kMaxDrives; ++j) seq[static_cast<std::size_t>(j)] = sample_.drive[static_cast<std::size_t>(j)].sequence;
  status = drives.cycle(commands_, sample_);
  // The simulated bus is off (the simulated drives report it as data since they are a DriveBus
  // of their own): the drive side's callers send the error frame / raise bus_off.
  if (drives.busOff()) status = hal::CycleStatus::kBusError;
  ++syncs_;
  // 3. The new sample: fault latch into the state machine, EMCY on a change, TPDO1, TPDO2 (FD
  // layout: one feedback frame per interface after the EMCYs).
  const bool fd = config_.layout == c4::BusLayout::kFdAggregate;
  std::array<bool, kMaxBusInterfaces> fd_fresh{true, true, true, true};
  int n = 0;
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const hal::DriveFeedback& fb = sample_.drive[k];
    if (hal::statusword::isFault(fb.statusword) || hb_fault_[k]) {
      if (state_[k] != PowerState::kFault) ++hops_[k][static_cast<std::size_t>(PowerState::kFault)];
      state_[k] = PowerState::kFault;
    } else if (state_[k] == PowerState::kFault) {
      state_[k] = PowerState::kSwitchOnDisabled;  // 15: the reset edge cleared the latch
      ++hops_[k][static_cast<std::size_t>(state_[k])];
    }
    if (fb.sequence == seq[k]) {  // a silent drive sends nothing
      fd_fresh[config_.interface[k]] = false;
      continue;
    }
    const std::uint16_t error_code = hb_fault_[k] ? kEmcyHeartbeatLost : fb.error_code;
    if (error_code != sent_error_[k]) {
      c4::Emcy e;
      e.error_code = error_code;
      e.error_register = error_code != 0 ? 0x01 : 0x00;
      DriveFrame& d = out[static_cast<std::size_t>(n++)];
      (void)c4::encodeEmcy(config_.nodes[k], e, d.frame);
      d.drive = j;
      sent_error_[k] = error_code;
    }
    if (!fd) n = framesOf(j, out, n);
  }
  if (fd) {
    for (int i = 0; i < kMaxBusInterfaces; ++i) {
      const int g = fd_producer_[static_cast<std::size_t>(i)];
      if (g < 0 || !fd_fresh[static_cast<std::size_t>(i)]) continue;
      c4::FdFeedback axes{};
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        if (config_.interface[static_cast<std::size_t>(j)] != i) continue;
        c4::Tpdo1 t1;
        c4::Tpdo2 t2;
        objectsOf(j, t1, t2);
        axes[static_cast<std::size_t>(j)] = {t1.statusword, t1.position_counts, t2.torque_permille};
      }
      DriveFrame& d = out[static_cast<std::size_t>(n++)];
      (void)c4::encodeFdFeedback(config_.nodes[static_cast<std::size_t>(g)], axes, d.frame);
      d.drive = g;
    }
  }
  return config_.bus_time.enabled && !setup ? applyBusTime(k_sync, out, n) : n;
}

int Cia402DriveSide::applyBusTime(std::uint64_t k, Frames& out, int n) noexcept {
  const double T = config_.bus_time.period_s;
  const double t_sync = static_cast<double>(k) * T;
  // The window ends where the next cycle starts; the slack absorbs rounding in k * T.
  const double deadline = t_sync + T * (1.0 + 1e-9);
  std::array<double, kMaxFramesPerSync> end_s{};
  std::array<int, kMaxFramesPerSync> order{};
  for (int i = 0; i < kMaxBusInterfaces; ++i) {
    const auto ii = static_cast<std::size_t>(i);
    if (master_time_s_[ii] <= 0.0) continue;  // no drive here
    // This interface's answers in CAN arbitration order (lower identifier first); stable.
    int m = 0;
    for (int f = 0; f < n; ++f) {
      if (config_.interface[static_cast<std::size_t>(out[static_cast<std::size_t>(f)].drive)] != i) continue;
      int p = m++;
      while (p > 0 && out[static_cast<std::size_t>(order[static_cast<std::size_t>(p - 1)])].frame.id >
                          out[static_cast<std::size_t>(f)].frame.id) {
        order[static_cast<std::size_t>(p)] = order[static_cast<std::size_t>(p - 1)];
        --p;
      }
      order[static_cast<std::size_t>(p)] = f;
    }
    double t = std::max(wire_free_s_[ii], t_sync) + master_time_s_[ii];
    for (int q = 0; q < m; ++q) {
      const int f = order[static_cast<std::size_t>(q)];
      t += frame_time_s_[ii][std::min<std::size_t>(out[static_cast<std::size_t>(f)].frame.len, 8)];
      end_s[static_cast<std::size_t>(f)] = t;
    }
    wire_free_s_[ii] = t;
    backlog_s_[ii] = std::max(0.0, t - deadline);
  }
  int kept = 0;
  for (int f = 0; f < n; ++f) {
    const DriveFrame& d = out[static_cast<std::size_t>(f)];
    if (end_s[static_cast<std::size_t>(f)] > deadline) {
      ++late_[static_cast<std::size_t>(d.drive)];
      continue;
    }
    if (kept != f) out[static_cast<std::size_t>(kept)] = d;
    ++kept;
  }
  return kept;
}

// ---- CanDriveServer -------------------------------------------------------------------------

namespace {

// The link of `name` up or down (SIOCSIFFLAGS through any socket; needs CAP_NET_ADMIN). 0 or errno.
int setLinkUp(int fd, const std::string& name, bool up) noexcept {
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, name.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd, SIOCGIFFLAGS, &ifr) != 0) return errno;
  if (up) {
    ifr.ifr_flags = static_cast<short>(ifr.ifr_flags | IFF_UP);
  } else {
    ifr.ifr_flags = static_cast<short>(ifr.ifr_flags & ~IFF_UP);
  }
  if (::ioctl(fd, SIOCSIFFLAGS, &ifr) != 0) return errno;
  return 0;
}

// The send / receive errors of an interface that is down or gone.
bool linkErrno(int e) noexcept { return e == ENETDOWN || e == ENODEV || e == ENXIO; }

}  // namespace

CanDriveServer::CanDriveServer(SimulatedDrives& drives, CanDriveServerConfig config)
    : drives_(drives), config_(std::move(config)), side_(config_.drives) {
  if (config_.interfaces.empty()) config_.interfaces.push_back(CanDriveInterface{config_.interface, config_.fd});
  n_ports_ = static_cast<int>(config_.interfaces.size());
  if (n_ports_ < 1 || n_ports_ > kMaxBusInterfaces) {
    throw std::invalid_argument("can drive server: interfaces: " + std::to_string(n_ports_) + " given, 1.." +
                                std::to_string(kMaxBusInterfaces) + " allowed");
  }
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const int i = config_.drives.interface[static_cast<std::size_t>(j)];
    if (i >= n_ports_) {
      throw std::invalid_argument("can drive server: drive " + std::to_string(j) + " on interface " + std::to_string(i) +
                                  ": only " + std::to_string(n_ports_) + " interfaces given");
    }
    ports_[static_cast<std::size_t>(i)].used = true;
  }
  const auto closeAll = [this] {
    for (Port& p : ports_) {
      if (p.fd >= 0) ::close(p.fd);
      p.fd = -1;
    }
  };
  for (int i = 0; i < n_ports_; ++i) {
    Port& p = ports_[static_cast<std::size_t>(i)];
    const CanDriveInterface& itf = config_.interfaces[static_cast<std::size_t>(i)];
    p.name = itf.name;
    if (!p.used) continue;
    const std::string where = "can drive server: interface " + itf.name + ": ";
    p.fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (p.fd < 0) {
      const int e = errno;
      closeAll();
      throw std::runtime_error(where + "socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: " + errnoText(e) +
                               (e == EAFNOSUPPORT ? ": this kernel has no CAN" : ""));
    }
    const auto fail = [&](const std::string& what) {
      const int e = errno;
      closeAll();
      throw std::runtime_error(where + what + ": " + errnoText(e));
    };
    const unsigned idx = ::if_nametoindex(itf.name.c_str());
    if (idx == 0) fail("no such interface (if_nametoindex)");
    p.ifindex = static_cast<int>(idx);
    if (itf.fd) {
      const int on = 1;
      if (::setsockopt(p.fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0) fail("CAN_RAW_FD_FRAMES");
    }
    // NMT, SYNC, the RPDO1s of this interface's drives, the master's heartbeat (any node: 0x700..0x77F).
    std::vector<can_filter> f;
    const canid_t exact = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    f.push_back({c4::kCobNmt, exact});
    f.push_back({c4::kCobSync, exact});
    for (int j = 0; j < hal::kMaxDrives; ++j) {
      if (config_.drives.interface[static_cast<std::size_t>(j)] == i) {
        f.push_back({c4::kCobRpdo1Base + config_.drives.nodes[static_cast<std::size_t>(j)], exact});
      }
    }
    if (config_.drives.layout == c4::BusLayout::kFdAggregate) f.push_back({c4::kCobFdCommand, exact});
    f.push_back({c4::kCobHeartbeatBase, 0x780u | CAN_EFF_FLAG | CAN_RTR_FLAG});
    if (::setsockopt(p.fd, SOL_CAN_RAW, CAN_RAW_FILTER, f.data(), static_cast<socklen_t>(f.size() * sizeof(can_filter))) != 0) {
      fail("CAN_RAW_FILTER");
    }
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = p.ifindex;
    if (::bind(p.fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) fail("bind");
    p.alive = true;
  }
  if (!(config_.master_heartbeat_timeout_s >= 0.0)) {
    closeAll();
    throw std::invalid_argument("can drive server: master_heartbeat_timeout_s = " +
                                std::to_string(config_.master_heartbeat_timeout_s) + ": >= 0 s allowed (0: not consumed)");
  }
  for (Port& p : ports_) p.master_hb = HeartbeatConsumer(static_cast<std::int64_t>(config_.master_heartbeat_timeout_s * 1e9));
  nmt_.fill(c4::NmtState::kBootUp);
  heartbeat_stopped_.fill(false);
  for (const FaultSpec& f : drives_.options().faults) {
    if (!isBusOnly(f.kind)) continue;
    bus_faults_.push_back(BusFault{f.kind, f.joint - 1, faultStartCycle(f, drives_.periodSeconds()), false});
  }
  hal::BusFeedback first;
  drives_.start(first);
  side_.reset(first);
}

CanDriveServer::~CanDriveServer() {
  for (Port& p : ports_) {
    if (p.set_down && p.fd >= 0) (void)setLinkUp(p.fd, p.name, true);
    if (p.fd >= 0) ::close(p.fd);
  }
}

void CanDriveServer::queue(int interface, const c4::CanFrame& frame) noexcept {
  Port& p = ports_[static_cast<std::size_t>(interface)];
  if (!p.alive) {
    ++counters_.tx_dropped;
    return;
  }
  if (p.out_n == kBatch) flush(interface);
  p.out[static_cast<std::size_t>(p.out_n++)] = frame;
}

void CanDriveServer::flush(int interface) noexcept {
  Port& p = ports_[static_cast<std::size_t>(interface)];
  const int n = p.out_n;
  p.out_n = 0;
  if (n == 0) return;
  if (!p.alive) {
    counters_.tx_dropped += static_cast<std::uint64_t>(n);
    return;
  }
  // One sendmmsg for the whole batch: under UML every system call is a round trip to the host.
  std::array<canfd_frame, kBatch> buf{};
  std::array<iovec, kBatch> iov{};
  std::array<mmsghdr, kBatch> msg{};
  for (int i = 0; i < n; ++i) {
    const auto ii = static_cast<std::size_t>(i);
    const c4::CanFrame& f = p.out[ii];
    buf[ii].can_id = f.id;
    buf[ii].len = std::min<std::uint8_t>(f.len, f.fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN);
    buf[ii].flags = f.fd ? f.flags : 0;
    std::memcpy(buf[ii].data, f.data.data(), buf[ii].len);
    // A classic frame is written as struct can_frame (CAN_MTU bytes), an FD frame as canfd_frame.
    iov[ii] = {&buf[ii], f.fd ? sizeof(canfd_frame) : sizeof(can_frame)};
    msg[ii].msg_hdr.msg_iov = &iov[ii];
    msg[ii].msg_hdr.msg_iovlen = 1;
  }
  int sent = 0;
  while (sent < n) {
    const int r = ::sendmmsg(p.fd, msg.data() + sent, static_cast<unsigned>(n - sent), MSG_DONTWAIT);
    if (r > 0) {
      sent += r;
      continue;
    }
    if (r < 0 && errno == EINTR) continue;
    const int e = errno;
    counters_.tx_dropped += static_cast<std::uint64_t>(n - sent);  // ENOBUFS / EAGAIN: not retried
    if (r < 0 && linkErrno(e)) linkLost(interface);
    break;
  }
  counters_.frames_sent += static_cast<std::uint64_t>(sent);
}

void CanDriveServer::flushAll() noexcept {
  for (int i = 0; i < n_ports_; ++i) flush(i);
}

void CanDriveServer::sendHeartbeats() noexcept {
  c4::CanFrame f;
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (nmt_[k] == c4::NmtState::kBootUp || heartbeat_stopped_[k]) continue;
    (void)c4::encodeHeartbeat(config_.drives.nodes[k], nmt_[k], f);
    queue(config_.drives.interface[k], f);
  }
  flushAll();
}

bool CanDriveServer::drain(int i) noexcept {
  Port& p = ports_[static_cast<std::size_t>(i)];
  for (;;) {
    // Frames read earlier behind a SYNC first, in order; nothing after this round's SYNC.
    while (p.held_next < p.held_n) {
      if (p.sync_pending || !p.alive) return true;
      handle(i, p.held[static_cast<std::size_t>(p.held_next++)]);
    }
    if (p.sync_pending || !p.alive) return true;
    std::array<canfd_frame, kBatch> in{};
    std::array<iovec, kBatch> iov{};
    std::array<mmsghdr, kBatch> msg{};
    for (std::size_t m = 0; m < static_cast<std::size_t>(kBatch); ++m) {
      iov[m] = {&in[m], sizeof(canfd_frame)};
      msg[m].msg_hdr.msg_iov = &iov[m];
      msg[m].msg_hdr.msg_iovlen = 1;
    }
    const int r = ::recvmmsg(p.fd, msg.data(), kBatch, MSG_DONTWAIT, nullptr);
    if (r < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
      if (errno == EINTR) continue;
      if (linkErrno(errno)) {
        linkLost(i);  // the socket's pending error: the interface went down
        return true;
      }
      return false;
    }
    p.held_n = 0;
    p.held_next = 0;
    for (int m = 0; m < r; ++m) {
      const auto mm = static_cast<std::size_t>(m);
      ++counters_.frames_received;
      const unsigned len = msg[mm].msg_len;
      if (len != CAN_MTU && len != CANFD_MTU) {
        ++counters_.bad_frames;
        continue;
      }
      c4::CanFrame& f = p.held[static_cast<std::size_t>(p.held_n++)];
      f = c4::CanFrame{};
      f.id = in[mm].can_id;
      f.len = std::min<std::uint8_t>(in[mm].len, c4::kFdMaxLen);
      f.fd = len == CANFD_MTU;
      f.flags = f.fd ? in[mm].flags : 0;
      std::memcpy(f.data.data(), in[mm].data, f.len);
    }
  }
}

void CanDriveServer::handleNmt(int i, const c4::CanFrame& frame) noexcept {
  c4::Nmt m;
  if (c4::decodeNmt(frame, m) != c4::DecodeStatus::kOk) {
    ++counters_.bad_frames;
    return;
  }
  ++counters_.nmt;
  std::array<bool, hal::kMaxDrives> target{};
  bool any = false;
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    target[k] = config_.drives.interface[k] == i && (m.node == 0 || config_.drives.nodes[k] == m.node);
    any = any || target[k];
  }
  if (!any) return;
  c4::CanFrame f;
  const auto heartbeatNow = [&] {
    for (int j = 0; j < hal::kMaxDrives; ++j) {
      const auto k = static_cast<std::size_t>(j);
      if (!target[k] || heartbeat_stopped_[k]) continue;
      (void)c4::encodeHeartbeat(config_.drives.nodes[k], nmt_[k], f);
      queue(i, f);
    }
  };
  switch (m.command) {
    case c4::NmtCommand::kResetNode:
    case c4::NmtCommand::kResetCommunication: {
      if (m.command == c4::NmtCommand::kResetNode) {
        // The one simulated plant behind every node restarts with its application.
        hal::BusFeedback first;
        drives_.start(first);
        side_.reset(first);
      }
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        const auto k = static_cast<std::size_t>(j);
        if (!target[k]) continue;
        (void)c4::encodeHeartbeat(config_.drives.nodes[k], c4::NmtState::kBootUp, f);
        queue(i, f);
        nmt_[k] = c4::NmtState::kPreOperational;
      }
      // The consumers restart with the communication: armed again by the master's next heartbeat.
      ports_[static_cast<std::size_t>(i)].master_hb.disarm();
      next_heartbeat_ns_ = monotonicNs() + static_cast<std::int64_t>(config_.heartbeat_period_s * 1e9);
      break;
    }
    case c4::NmtCommand::kStart: {
      std::array<bool, hal::kMaxDrives> entered{};
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        const auto k = static_cast<std::size_t>(j);
        if (!target[k]) continue;
        entered[k] = nmt_[k] != c4::NmtState::kOperational;
        nmt_[k] = c4::NmtState::kOperational;
      }
      heartbeatNow();  // the state change at once
      // As a real drive with synchronous TPDOs (transmission type 1): nothing until a SYNC. The
      // master's set-up SYNC that follows is answered like any other (one plant step, as
      // Cia402LoopbackBus::start does), without a bus-time window; the SYNC counter restarts.
      if (std::any_of(entered.begin(), entered.end(), [](bool e) { return e; })) {
        side_.armSetupSync();
        ports_[static_cast<std::size_t>(i)].last_sync_counter = 0;
      }
      break;
    }
    case c4::NmtCommand::kStop:
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        if (target[static_cast<std::size_t>(j)]) nmt_[static_cast<std::size_t>(j)] = c4::NmtState::kStopped;
      }
      nmt_stop_seen_ = true;
      heartbeatNow();
      break;
    case c4::NmtCommand::kEnterPreOperational:
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        if (target[static_cast<std::size_t>(j)]) nmt_[static_cast<std::size_t>(j)] = c4::NmtState::kPreOperational;
      }
      heartbeatNow();
      break;
  }
  flush(i);
}

void CanDriveServer::handle(int i, const c4::CanFrame& frame) noexcept {
  const c4::CobInfo info = c4::classify(frame);
  switch (info.kind) {
    case c4::FrameKind::kNmt: handleNmt(i, frame); return;
    case c4::FrameKind::kSync: {
      c4::Sync s;
      if (c4::decodeSync(frame, s) != c4::DecodeStatus::kOk) break;
      // PDOs only in operational: a SYNC counts on an interface with an operational node.
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        const auto k = static_cast<std::size_t>(j);
        if (config_.drives.interface[k] == i && nmt_[k] == c4::NmtState::kOperational) {
          Port& p = ports_[static_cast<std::size_t>(i)];
          p.sync_pending = true;
          checkSyncCounter(p, s);
          return;
        }
      }
      return;
    }
    case c4::FrameKind::kFdCommand: {
      c4::FdCommand cmd;
      if (config_.drives.layout != c4::BusLayout::kFdAggregate || c4::decodeFdCommand(frame, cmd) != c4::DecodeStatus::kOk) break;
      // Each drive of this interface maps its own slot (the others are dummy entries).
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        const auto k = static_cast<std::size_t>(j);
        if (config_.drives.interface[k] != i || nmt_[k] != c4::NmtState::kOperational) continue;
        side_.latchRpdo(j, cmd[k]);
        ++counters_.rpdos;
      }
      return;
    }
    case c4::FrameKind::kRpdo1: {
      const int j = side_.driveOf(i, info.node);
      c4::Rpdo1 r;
      if (j < 0 || c4::decodeRpdo1(frame, info.node, r) != c4::DecodeStatus::kOk) break;
      if (nmt_[static_cast<std::size_t>(j)] != c4::NmtState::kOperational) return;
      side_.latchRpdo(j, r);
      ++counters_.rpdos;
      return;
    }
    case c4::FrameKind::kHeartbeat: {
      c4::NmtState st{};
      if (info.node != config_.master_node || c4::decodeHeartbeat(frame, info.node, st) != c4::DecodeStatus::kOk) break;
      ++counters_.master_heartbeats;
      // A boot-up is not a heartbeat: it does not arm the consumer (CiA 301).
      if (st != c4::NmtState::kBootUp) ports_[static_cast<std::size_t>(i)].master_hb.heard(monotonicNs());
      return;
    }
    default: break;
  }
  ++counters_.bad_frames;
}

void CanDriveServer::checkSyncCounter(Port& p, const c4::Sync& s) noexcept {
  // CiA 301: with 0x1019 = 0 a SYNC has no data (else EMCY 0x8240, unexpected SYNC data length);
  // with 2..240 each SYNC carries the counter, 1 first, +1 per SYNC, 1 again after the overflow
  // value. A drive sees a lost SYNC as a gap; the master's TPDOs never carry the counter.
  const std::uint8_t overflow = config_.sync_overflow;
  if (overflow == 0) {
    if (s.has_counter) ++counters_.sync_counter_errors;
    return;
  }
  const std::uint8_t expected = p.last_sync_counter == 0 || p.last_sync_counter >= overflow
                                    ? std::uint8_t{1}
                                    : static_cast<std::uint8_t>(p.last_sync_counter + 1);
  if (!s.has_counter || s.counter != expected) ++counters_.sync_counter_errors;
  p.last_sync_counter = s.has_counter ? s.counter : 0;
  counters_.last_sync_counter = p.last_sync_counter;
}

void CanDriveServer::releaseDelayed() noexcept {
  // Queued before anything else the drives send now: a node's frames keep their order.
  for (int q = 0; q < delayed_n_; ++q) {
    const DriveFrame& d = delayed_[static_cast<std::size_t>(q)];
    queue(config_.drives.interface[static_cast<std::size_t>(d.drive)], d.frame);
  }
  delayed_n_ = 0;
}

void CanDriveServer::checkMasterHeartbeat(std::int64_t now_ns) noexcept {
  for (int i = 0; i < n_ports_; ++i) {
    Port& p = ports_[static_cast<std::size_t>(i)];
    if (!p.alive || !p.master_hb.expired(now_ns)) continue;
    ++counters_.master_heartbeat_timeouts;
    counters_.master_heartbeat_age_at_timeout_ns = p.master_hb.ageAtExpiry_ns();
    counters_.syncs_at_master_heartbeat_timeout = counters_.syncs;
    c4::CanFrame emcy;
    for (int j = 0; j < hal::kMaxDrives; ++j) {
      const auto k = static_cast<std::size_t>(j);
      if (config_.drives.interface[k] != i) continue;
      // A stopped node (NMT stop) or one still booting has no power stage to react with.
      if (nmt_[k] != c4::NmtState::kOperational && nmt_[k] != c4::NmtState::kPreOperational) continue;
      if (!side_.masterHeartbeatLost(j, emcy)) continue;
      ++counters_.heartbeat_fault_reactions;
      queue(i, emcy);
    }
    flush(i);
  }
}

bool CanDriveServer::roundComplete() const noexcept {
  bool any = false;
  for (int i = 0; i < n_ports_; ++i) {
    const Port& p = ports_[static_cast<std::size_t>(i)];
    if (!p.alive) continue;
    bool operational = false;
    for (int j = 0; j < hal::kMaxDrives; ++j) {
      const auto k = static_cast<std::size_t>(j);
      operational = operational || (config_.drives.interface[k] == i && nmt_[k] == c4::NmtState::kOperational);
    }
    if (!operational) continue;
    if (!p.sync_pending) return false;
    any = true;
  }
  return any;
}

void CanDriveServer::applyBusFaults(std::int64_t cycle) noexcept {
  for (BusFault& f : bus_faults_) {
    if (f.applied || cycle < f.at_cycle) continue;
    f.applied = true;
    const auto k = static_cast<std::size_t>(f.drive);
    const int i = config_.drives.interface[k];
    switch (f.kind) {
      case FaultKind::kHeartbeatStop:
        heartbeat_stopped_[k] = true;
        ++counters_.heartbeats_stopped;
        break;
      case FaultKind::kDriveReset: {
        // The node resets: its boot-up, then pre-operational (no PDOs) and switch on disabled.
        c4::CanFrame b;
        (void)c4::encodeHeartbeat(config_.drives.nodes[k], c4::NmtState::kBootUp, b);
        queue(i, b);
        nmt_[k] = c4::NmtState::kPreOperational;
        side_.resetDrive(f.drive);
        ++counters_.drive_resets;
        break;
      }
      case FaultKind::kLinkDown: break;  // after this round's answers (syncRound)
      default: break;
    }
  }
}

void CanDriveServer::setLinkDown(int i) noexcept {
  Port& p = ports_[static_cast<std::size_t>(i)];
  if (!p.alive) return;
  flush(i);
  const int e = setLinkUp(p.fd, p.name, false);
  if (e != 0) {
    ++counters_.link_errors;
    counters_.link_errno = e;
    return;
  }
  ++counters_.links_set_down;
  p.set_down = true;
  linkLost(i);
}

void CanDriveServer::linkLost(int i) noexcept {
  Port& p = ports_[static_cast<std::size_t>(i)];
  if (!p.alive) return;
  if (!p.set_down) ++counters_.links_lost;
  p.alive = false;
  p.sync_pending = false;
  p.held_n = 0;
  p.held_next = 0;
  p.out_n = 0;
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    if (config_.drives.interface[static_cast<std::size_t>(j)] == i) side_.loseLink(j);
  }
}

void CanDriveServer::syncRound() noexcept {
  const std::int64_t t = monotonicNs();
  if (last_sync_ns_ != 0) sync_interval_.add(t - last_sync_ns_);
  last_sync_ns_ = t;
  // The consumer judged at the SYNC too, not only between reads: a SYNC that arrives after a
  // silence longer than the consumer time finds the drives in their fault reaction, whatever
  // the scheduling of this thread was.
  checkMasterHeartbeat(t);
  const auto cycle = static_cast<std::int64_t>(drives_.cycleCount());  // the plant cycle this SYNC starts
  applyBusFaults(cycle);
  std::array<bool, kMaxBusInterfaces> going_down{};
  for (BusFault& f : bus_faults_) {
    if (f.kind != FaultKind::kLinkDown || !f.applied || f.done) continue;
    f.done = true;
    going_down[config_.drives.interface[static_cast<std::size_t>(f.drive)]] = true;
  }
  hal::CycleStatus status = hal::CycleStatus::kOk;
  const std::uint64_t round = counters_.syncs;  // 0: the set-up SYNC
  releaseDelayed();  // a held answer goes out before this SYNC's answers (it lost arbitration)
  const int n = side_.sync(drives_, frames_, status);
  ++counters_.syncs;
  for (Port& p : ports_) p.sync_pending = false;
  if (status == hal::CycleStatus::kBusError) {
    // The simulated bus is off: say so the way a controller does, with an error frame.
    c4::CanFrame err;
    err.id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
    err.len = CAN_ERR_DLC;
    for (int i = 0; i < n_ports_; ++i) {
      if (ports_[static_cast<std::size_t>(i)].alive) queue(i, err);
    }
  } else {
    for (int q = 0; q < n; ++q) {
      const DriveFrame& d = frames_[static_cast<std::size_t>(q)];
      const auto k = static_cast<std::size_t>(d.drive);
      const int i = config_.drives.interface[k];
      if (nmt_[k] != c4::NmtState::kOperational) continue;  // a reset node sends no PDOs
      if (going_down[static_cast<std::size_t>(i)]) continue;  // its link is lost at this SYNC
      bool delay = false;
      for (const CanReplyDelay& r : config_.reply_delays) delay = delay || (r.drive == d.drive && r.sync == round);
      if (delay && delayed_n_ < static_cast<int>(delayed_.size())) {
        if (delayed_n_ == 0) {
          double delay_s = 0.0;
          for (const CanReplyDelay& r : config_.reply_delays) {
            if (r.drive == d.drive && r.sync == round) delay_s = r.delay_s;
          }
          release_ns_ = t + static_cast<std::int64_t>(delay_s * 1e9);
        }
        delayed_[static_cast<std::size_t>(delayed_n_++)] = d;
        ++counters_.delayed_frames;
        continue;
      }
      queue(i, d.frame);
    }
  }
  flushAll();
  std::uint64_t late = 0;
  for (int j = 0; j < hal::kMaxDrives; ++j) late += side_.lateFrames(j);
  counters_.late_frames = late;
  // link_down: the interface's drives do not answer this SYNC and its link goes down after the
  // other interfaces' answers have gone out, so that the master, still waiting for the missing
  // answers, sees the link loss in this cycle whatever the scheduling.
  for (int i = 0; i < n_ports_; ++i) {
    if (going_down[static_cast<std::size_t>(i)]) setLinkDown(i);
  }
}

bool CanDriveServer::finished() const noexcept {
  bool any_alive = false;
  bool all_stopped = true;
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (!ports_[config_.drives.interface[k]].alive) continue;
    any_alive = true;
    all_stopped = all_stopped && nmt_[k] == c4::NmtState::kStopped;
  }
  if (!any_alive) return true;  // every interface is down: nothing left to serve
  return config_.return_on_nmt_stop && nmt_stop_seen_ && all_stopped;
}

bool CanDriveServer::serve(const std::atomic<bool>& stop) {
  const auto period_ns = static_cast<std::int64_t>(config_.heartbeat_period_s * 1e9);
  next_heartbeat_ns_ = monotonicNs() + period_ns;
  while (!stop.load(std::memory_order_relaxed)) {
    const std::int64_t now = monotonicNs();
    checkMasterHeartbeat(now);
    if (now >= next_heartbeat_ns_) {
      sendHeartbeats();
      next_heartbeat_ns_ = now + period_ns;
    }
    std::array<pollfd, kMaxBusInterfaces> pfd{};
    std::array<int, kMaxBusInterfaces> which{};
    nfds_t np = 0;
    bool held = false;
    for (int i = 0; i < n_ports_; ++i) {
      const Port& p = ports_[static_cast<std::size_t>(i)];
      if (!p.alive || p.sync_pending) continue;
      held = held || p.held_next < p.held_n;
      pfd[np] = {p.fd, POLLIN, 0};
      which[np++] = i;
    }
    if (np == 0 && finished()) return true;
    if (delayed_n_ > 0 && now >= release_ns_) {
      releaseDelayed();
      flushAll();
    }
    std::int64_t until = next_heartbeat_ns_;
    if (delayed_n_ > 0) until = std::min(until, release_ns_);
    const std::int64_t wait = held ? 0 : std::clamp<std::int64_t>(until - now, 0, 10'000'000);
    const timespec ts{0, static_cast<long>(wait)};
    if (::ppoll(pfd.data(), np, &ts, nullptr) < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    for (nfds_t q = 0; q < np; ++q) {
      const Port& p = ports_[static_cast<std::size_t>(which[q])];
      if (pfd[q].revents == 0 && p.held_next >= p.held_n) continue;
      if (!drain(which[q])) return false;
    }
    if (roundComplete()) {
      syncRound();
      if (config_.max_syncs != 0 && counters_.syncs >= config_.max_syncs) return true;
    }
    if (finished()) return true;
  }
  return true;
}

// ---- Cia402LoopbackBus ----------------------------------------------------------------------

Cia402LoopbackBus::Cia402LoopbackBus(SimulatedDrives& drives, const Cia402DriveConfig& config)
    : drives_(drives), side_(config), scale_(makeScales(config)) {}

Cia402LoopbackBus::Cia402LoopbackBus(std::unique_ptr<SimulatedDrives> drives, const Cia402DriveConfig& config)
    : owned_(std::move(drives)), drives_(*owned_), side_(config), scale_(makeScales(config)) {}

void Cia402LoopbackBus::receive(int n) noexcept {
  for (int i = 0; i < n; ++i) {
    const c4::CanFrame& f = frames_[static_cast<std::size_t>(i)].frame;
    const c4::CobInfo info = c4::classify(f);
    const int j = frames_[static_cast<std::size_t>(i)].drive;
    if (j < 0) continue;
    const auto k = static_cast<std::size_t>(j);
    hal::DriveFeedback& fb = published_.drive[k];
    if (info.kind == c4::FrameKind::kTpdo1 && side_.config().layout == c4::BusLayout::kFdAggregate) {
      // As the master: the interface's FD feedback, every drive on it, the velocity rebuilt.
      const int itf = side_.config().interface[k];
      c4::FdFeedback axes;
      if (c4::decodeFdFeedback(f, info.node, axes) != c4::DecodeStatus::kOk) continue;
      for (int d = 0; d < hal::kMaxDrives; ++d) {
        const auto q = static_cast<std::size_t>(d);
        if (side_.config().interface[q] != itf) continue;
        hal::DriveFeedback& fd = published_.drive[q];
        scale_[q].apply(axes[q], fd);
        fd.velocity_rad_s = fd_has_counts_[q] ? c4::fdVelocityRadS(scale_[q], fd_counts_[q], axes[q].position_counts,
                                                                    static_cast<std::int64_t>(rx_sync_ - fd_sync_[q]),
                                                                    drives_.periodSeconds())
                                              : 0.0;
        fd_counts_[q] = axes[q].position_counts;
        fd_sync_[q] = rx_sync_;
        fd_has_counts_[q] = true;
        got1_[q] = true;
        got2_[q] = true;
      }
    } else if (info.kind == c4::FrameKind::kTpdo1) {
      got1_[k] = c4::decodeTpdo1(f, info.node, scale_[k], fb) == c4::DecodeStatus::kOk;
    } else if (info.kind == c4::FrameKind::kTpdo2) {
      got2_[k] = c4::decodeTpdo2(f, info.node, scale_[k], fb) == c4::DecodeStatus::kOk;
    } else if (info.kind == c4::FrameKind::kEmcy) {
      c4::Emcy e;
      if (c4::decodeEmcy(f, info.node, e) == c4::DecodeStatus::kOk) c4::applyEmcy(e, fb);
    }
  }
}

void Cia402LoopbackBus::start(hal::BusFeedback& first) {
  hal::BusFeedback sample;
  drives_.start(sample);
  side_.reset(sample);
  for (auto& c : commander_) c.reset();
  published_ = {};
  got1_.fill(false);
  got2_.fill(false);
  fd_has_counts_.fill(false);
  rx_sync_ = 0;
  bus_off_ = false;
  event_count_ = 0;
  // The master's set-up SYNC (hal::SocketCanBus::start): the drives' first TPDOs answer it, and
  // it steps the plant once, as the drive server does; no RPDO yet (the power-on values).
  hal::CycleStatus status = hal::CycleStatus::kOk;
  const int n = side_.sync(drives_, frames_, status);
  if (status != hal::CycleStatus::kBusError) receive(n);
  std::string missing;
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    if (!got1_[static_cast<std::size_t>(j)] || !got2_[static_cast<std::size_t>(j)]) {
      missing += (missing.empty() ? "drive " : ", drive ") + std::to_string(j) + " (joint " + std::to_string(j + 1) + ")";
    }
  }
  if (!missing.empty()) {
    // As the master over CAN: a drive that does not answer the set-up SYNC is a set-up error.
    throw std::runtime_error("cia402 loopback: no answer (TPDO1 and TPDO2) to the set-up SYNC from " + missing);
  }
  for (auto& d : published_.drive) {
    d.sequence = 1;
    d.sample_age_s = 0.0;
  }
  published_.cycle = 0;
  published_.time_s = 0.0;
  first = published_;
}

hal::CycleStatus Cia402LoopbackBus::cycle(const hal::BusCommands& commands, hal::BusFeedback& feedback) noexcept {
  c4::CanFrame f;
  const bool fd = side_.config().layout == c4::BusLayout::kFdAggregate;
  c4::FdCommand slots{};
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    c4::Rpdo1 r;
    (void)commander_[k].command(commands.drive[k], published_.drive[k].statusword, scale_[k], r);
    if (fd) {
      slots[k] = r;
      continue;
    }
    const std::uint8_t node = side_.config().nodes[k];
    c4::Rpdo1 wire;
    if (c4::encodeRpdo1(node, r, f) == c4::EncodeStatus::kOk && c4::decodeRpdo1(f, node, wire) == c4::DecodeStatus::kOk) {
      side_.latchRpdo(j, wire);
    }
  }
  if (fd) {
    // One FD command per interface, as the master sends it; each drive takes its slot.
    for (int i = 0; i < kMaxBusInterfaces; ++i) {
      if (side_.fdProducer(i) < 0) continue;
      c4::FdCommand mine{};
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        if (side_.config().interface[static_cast<std::size_t>(j)] == i) mine[static_cast<std::size_t>(j)] = slots[static_cast<std::size_t>(j)];
      }
      c4::FdCommand wire;
      if (c4::encodeFdCommand(mine, f) != c4::EncodeStatus::kOk || c4::decodeFdCommand(f, wire) != c4::DecodeStatus::kOk) continue;
      for (int j = 0; j < hal::kMaxDrives; ++j) {
        if (side_.config().interface[static_cast<std::size_t>(j)] == i) side_.latchRpdo(j, wire[static_cast<std::size_t>(j)]);
      }
    }
  }
  rx_sync_ = published_.cycle + 1;
  got1_.fill(false);
  got2_.fill(false);
  hal::CycleStatus status = hal::CycleStatus::kOk;
  const int n = side_.sync(drives_, frames_, status);
  if (status == hal::CycleStatus::kBusError) {
    // The master's reading of the server's CAN_ERR_BUSOFF error frame (hal::SocketCanBus):
    // bus_off on the interface's joints (the simulated bus-off is the whole bus), once per outage.
    if (!bus_off_) {
      for (int j = 0; j < hal::kMaxDrives && event_count_ < hal::kMaxDrives; ++j) {
        events_[static_cast<std::size_t>(event_count_++)] = {fw::FaultCode::kBusOff, j, published_.cycle + 1};
      }
    }
    bus_off_ = true;
    status = hal::CycleStatus::kOk;  // no answer: kPartial below
  } else {
    receive(n);
    if (n > 0) bus_off_ = false;  // frames flow again
  }
  bool partial = false;
  for (int j = 0; j < hal::kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    hal::DriveFeedback& d = published_.drive[k];
    if (got1_[k] && got2_[k]) {
      ++d.sequence;
      d.sample_age_s = 0.0;
    } else {
      partial = true;
      d.sample_age_s += drives_.periodSeconds();
    }
  }
  ++published_.cycle;
  published_.time_s = static_cast<double>(published_.cycle) * drives_.periodSeconds();
  feedback = published_;
  return partial ? hal::CycleStatus::kPartial : hal::CycleStatus::kOk;
}

int Cia402LoopbackBus::takeEvents(fw::FaultEvent* out, int capacity) noexcept {
  const int n = std::min(capacity, event_count_);
  for (int i = 0; i < n; ++i) out[i] = events_[static_cast<std::size_t>(i)];
  // The rest (capacity short) move up and wait for the next call.
  for (int i = n; i < event_count_; ++i) events_[static_cast<std::size_t>(i - n)] = events_[static_cast<std::size_t>(i)];
  event_count_ -= n;
  return n;
}

}  // namespace tdvdc::sim
