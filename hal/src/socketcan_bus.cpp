#include "tdvdc/hal/socketcan_bus.hpp"
#include "tdvdc/hal/posix_util.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <stdexcept>

namespace tdvdc::hal {

namespace c4 = cia402;

static_assert(c4::kCanEffFlag == CAN_EFF_FLAG && c4::kCanRtrFlag == CAN_RTR_FLAG && c4::kCanErrFlag == CAN_ERR_FLAG);
static_assert(c4::kCanSffMask == CAN_SFF_MASK && c4::kCanEffMask == CAN_EFF_MASK);
static_assert(sizeof(c4::CanFrame) == CANFD_MTU);
static_assert(offsetof(canfd_frame, len) == offsetof(c4::CanFrame, len) &&
              offsetof(canfd_frame, flags) == offsetof(c4::CanFrame, flags) &&
              offsetof(canfd_frame, data) == offsetof(c4::CanFrame, data));

namespace {

std::int64_t nowNs(clockid_t clock) noexcept { return clockNow_ns(clock); }

constexpr std::uint64_t kNoSync = ~std::uint64_t{0};

// A send / receive error that says the interface is gone or down (vcan set down: ENETDOWN; the
// interface deleted: ENODEV, then ENXIO on the unbound socket).
bool linkError(int e) noexcept { return e == ENETDOWN || e == ENODEV || e == ENXIO; }

}  // namespace

SocketCanConfig::SocketCanConfig() {
  for (int j = 0; j < kMaxDrives; ++j) drives[static_cast<std::size_t>(j)].node = static_cast<std::uint8_t>(j + 1);
}

SocketCanBus::SocketCanBus(SocketCanConfig config) : config_(std::move(config)) {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("socketcan: " + what); };
  if (config_.interfaces.empty() || config_.interfaces.size() > static_cast<std::size_t>(kMaxCanInterfaces)) {
    fail("interfaces: " + std::to_string(config_.interfaces.size()) + " given, 1.." +
         std::to_string(kMaxCanInterfaces) + " allowed");
  }
  n_if_ = static_cast<int>(config_.interfaces.size());
  for (int i = 0; i < n_if_; ++i) {
    const std::string& name = config_.interfaces[static_cast<std::size_t>(i)].name;
    if (name.empty() || name.size() >= IFNAMSIZ) {
      fail("interfaces[" + std::to_string(i) + "].name = '" + name + "': 1.." + std::to_string(IFNAMSIZ - 1) +
           " characters allowed");
    }
  }
  if (!(config_.period_s > 0.0) || !(config_.reply_timeout_s > 0.0) || !(config_.heartbeat_period_s > 0.0) ||
      !(config_.boot_timeout_s > 0.0)) {
    fail("period_s, reply_timeout_s, heartbeat_period_s and boot_timeout_s must be > 0");
  }
  if (!c4::isNodeId(config_.master_node)) fail("master_node = " + std::to_string(config_.master_node) + ": 1..127");
  if (!(config_.heartbeat_timeout_s > 0.0)) {
    fail("heartbeat_timeout_s = " + std::to_string(config_.heartbeat_timeout_s) + ": > 0 s allowed");
  }
  if (config_.tx_drop_fault_cycles < 1) {
    fail("tx_drop_fault_cycles = " + std::to_string(config_.tx_drop_fault_cycles) + ": >= 1 allowed");
  }
  if (config_.node_conflict_syncs < 1 || config_.node_conflict_syncs > kMaxNodeConflictSyncs) {
    fail("node_conflict_syncs = " + std::to_string(config_.node_conflict_syncs) + ": 1.." +
         std::to_string(kMaxNodeConflictSyncs) + " allowed");
  }
  if (config_.node_conflict_window_syncs < config_.node_conflict_syncs) {
    fail("node_conflict_window_syncs = " + std::to_string(config_.node_conflict_window_syncs) +
         ": >= node_conflict_syncs = " + std::to_string(config_.node_conflict_syncs) + " allowed");
  }
  if (config_.sync_overflow != 0 && (config_.sync_overflow < 2 || config_.sync_overflow > c4::kSyncCounterMax)) {
    fail("sync_overflow = " + std::to_string(config_.sync_overflow) + ": 0 (no SYNC counter) or 2.." +
         std::to_string(c4::kSyncCounterMax) + " allowed (CiA 301 0x1019)");
  }
  heartbeat_timeout_ns_ = static_cast<std::int64_t>(config_.heartbeat_timeout_s * 1e9);
  for (auto& m : drive_of_) m.fill(-1);
  for (int j = 0; j < kMaxDrives; ++j) {
    const SocketCanDrive& d = config_.drives[static_cast<std::size_t>(j)];
    const std::string key = "drives[" + std::to_string(j) + "]";
    if (d.interface < 0 || d.interface >= n_if_) {
      fail(key + ".interface = " + std::to_string(d.interface) + ": 0.." + std::to_string(n_if_ - 1) + " allowed");
    }
    if (!c4::isNodeId(d.node) || d.node == config_.master_node) {
      fail(key + ".node = " + std::to_string(d.node) + ": 1..127 and not the master's");
    }
    auto& slot = drive_of_[static_cast<std::size_t>(d.interface)][d.node];
    if (slot >= 0) fail(key + ".node = " + std::to_string(d.node) + ": already drive " + std::to_string(slot));
    slot = static_cast<std::int8_t>(j);
    scale_.emplace_back(d.scaling);  // throws std::invalid_argument naming the scaling key
    auto& g = fd_node_[static_cast<std::size_t>(d.interface)];
    if (g == 0) g = d.node;  // the FD feedback's producer: the interface's first drive
  }
  if (config_.layout == c4::BusLayout::kFdAggregate) {
    for (int i = 0; i < n_if_; ++i) {
      if (fd_node_[static_cast<std::size_t>(i)] != 0 && !config_.interfaces[static_cast<std::size_t>(i)].fd) {
        fail("layout = fd_aggregate: interfaces[" + std::to_string(i) + "] (" + config_.interfaces[static_cast<std::size_t>(i)].name +
             ") has drives and fd = false; allowed: fd = true on every interface with drives, or layout classic");
      }
    }
  }
}

SocketCanBus::~SocketCanBus() {
  // The nodes stop with their master: NMT stop (000#0200, all nodes) on every interface we ran.
  if (running_) {
    for (int i = 0; i < n_if_; ++i) {
      cia402::CanFrame f;
      if (cia402::encodeNmt(cia402::NmtCommand::kStop, 0, f) == cia402::EncodeStatus::kOk) (void)send(i, f);
    }
  }
  closeAll();
}

void SocketCanBus::closeAll() noexcept {
  for (int& fd : fd_) {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
  running_ = false;
}

std::string SocketCanBus::driveName(int j) const {
  const SocketCanDrive& d = config_.drives[static_cast<std::size_t>(j)];
  return "drive " + std::to_string(j) + " (joint " + std::to_string(j + 1) + ", node " + std::to_string(d.node) +
         " on " + config_.interfaces[static_cast<std::size_t>(d.interface)].name + ")";
}

// ---- set-up ---------------------------------------------------------------------------------

void SocketCanBus::sendOrThrow(int i, const c4::CanFrame& frame, const char* what) {
  if (!send(i, frame)) {
    throw std::runtime_error("socketcan: " + config_.interfaces[static_cast<std::size_t>(i)].name + ": sending " +
                             what + " failed: " + errnoText(errno));
  }
}

void SocketCanBus::waitFor(const char* what, bool (SocketCanBus::*done)(int) const, double timeout_s) {
  const std::int64_t deadline = nowNs(CLOCK_MONOTONIC) + static_cast<std::int64_t>(timeout_s * 1e9);
  for (;;) {
    bool all = true;
    for (int j = 0; j < kMaxDrives; ++j) all = all && (this->*done)(j);
    if (all) return;
    const std::int64_t left = deadline - nowNs(CLOCK_MONOTONIC);
    if (left <= 0) break;
    std::array<pollfd, kMaxCanInterfaces> p{};
    for (int i = 0; i < n_if_; ++i) p[static_cast<std::size_t>(i)] = {fd_[static_cast<std::size_t>(i)], POLLIN, 0};
    const timespec ts{static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
    if (::ppoll(p.data(), static_cast<nfds_t>(n_if_), &ts, nullptr) < 0 && errno != EINTR) {
      throw std::runtime_error("socketcan: ppoll while waiting for " + std::string(what) + ": " + errnoText(errno));
    }
    for (int i = 0; i < n_if_; ++i) {
      if (drain(i, Phase::kSetup) == Rx::kSocketError) {
        throw std::runtime_error("socketcan: " + config_.interfaces[static_cast<std::size_t>(i)].name +
                                 ": receive failed while waiting for " + what + ": " + errnoText(errno));
      }
    }
  }
  std::string missing;
  for (int j = 0; j < kMaxDrives; ++j) {
    if (!(this->*done)(j)) missing += (missing.empty() ? "" : ", ") + driveName(j);
  }
  throw std::runtime_error("socketcan: no " + std::string(what) + " within " + std::to_string(timeout_s) +
                           " s from " + missing);
}

void SocketCanBus::start(BusFeedback& first) {
  closeAll();
  for (int i = 0; i < n_if_; ++i) {
    const SocketCanInterface& itf = config_.interfaces[static_cast<std::size_t>(i)];
    const std::string where = "socketcan: interface " + itf.name + ": ";
    const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (s < 0) {
      const int e = errno;
      throw std::runtime_error(where + "socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: " + errnoText(e) +
                               (e == EAFNOSUPPORT ? ": this kernel has no CAN" : ""));
    }
    fd_[static_cast<std::size_t>(i)] = s;
    const unsigned idx = ::if_nametoindex(itf.name.c_str());
    if (idx == 0) throw std::runtime_error(where + "no such interface (if_nametoindex: " + errnoText(errno) + ")");
    // The transmit queue must hold one cycle's frames (an RPDO per drive, the SYNC, a heartbeat):
    // a shorter one drops set-points every cycle (ENOBUFS). 0 is a queueless device (vcan).
    {
      int frames = 2;
      for (const SocketCanDrive& d : config_.drives) frames += d.interface == i ? 1 : 0;
      const std::string path = "/sys/class/net/" + itf.name + "/tx_queue_len";
      std::FILE* f = std::fopen(path.c_str(), "r");
      long len = -1;
      if (f != nullptr) {
        if (std::fscanf(f, "%ld", &len) != 1) len = -1;
        std::fclose(f);
      }
      if (len < 0) throw std::runtime_error(where + "cannot read " + path + " (is /sys mounted?)");
      tx_queue_len_[static_cast<std::size_t>(i)] = len;
      if (len > 0 && len < frames) {
        throw std::runtime_error(where + "txqueuelen " + std::to_string(len) + " is shorter than one cycle's " +
                                 std::to_string(frames) + " frames: ip link set " + itf.name + " txqueuelen " +
                                 std::to_string(std::max(frames, 16)) + " (docs/deployment.md, CAN)");
      }
    }
    const auto opt = [&](int level, int name, const void* v, socklen_t n, const char* what) {
      if (::setsockopt(s, level, name, v, n) != 0) throw std::runtime_error(where + what + " failed: " + errnoText(errno));
    };
    if (itf.fd) {
      const int on = 1;
      opt(SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on, "CAN_RAW_FD_FRAMES (is the interface's MTU 72?)");
    }
    // Receive only our drives' objects: TPDO1, TPDO2, EMCY, heartbeat (11-bit data frames).
    std::vector<can_filter> filters;
    for (int j = 0; j < kMaxDrives; ++j) {
      const SocketCanDrive& d = config_.drives[static_cast<std::size_t>(j)];
      if (d.interface != i) continue;
      if (config_.layout == c4::BusLayout::kClassic) {
        for (std::uint32_t base : {c4::kCobTpdo1Base, c4::kCobTpdo2Base}) {
          filters.push_back({base + d.node, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG});
        }
      }
      for (std::uint32_t base : {c4::kCobEmcyBase, c4::kCobHeartbeatBase}) {
        filters.push_back({base + d.node, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG});
      }
    }
    // FD layout: the one feedback frame of this interface, 180 + its first drive's node.
    if (config_.layout == c4::BusLayout::kFdAggregate && fd_node_[static_cast<std::size_t>(i)] != 0) {
      filters.push_back({c4::kCobTpdo1Base + fd_node_[static_cast<std::size_t>(i)], CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG});
    }
    if (filters.empty()) {
      opt(SOL_CAN_RAW, CAN_RAW_FILTER, nullptr, 0, "CAN_RAW_FILTER");
    } else {
      opt(SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(), static_cast<socklen_t>(filters.size() * sizeof(can_filter)),
          "CAN_RAW_FILTER");
    }
    const can_err_mask_t err_mask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_BUSOFF |
                                    CAN_ERR_BUSERROR | CAN_ERR_RESTARTED;
    opt(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask, "CAN_RAW_ERR_FILTER");
    const int on = 1;
    opt(SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on, "SO_TIMESTAMPNS");
    // The kernel's count of frames it dropped for a full receive queue, with the next frame read.
    opt(SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on, "SO_RXQ_OVFL");
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(idx);
    if (::bind(s, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      throw std::runtime_error(where + "bind failed: " + errnoText(errno));
    }
  }
  counters_ = {};
  drive_counters_ = {};
  if_state_ = {};
  passive_raised_.fill(false);
  tx_drop_raised_.fill(false);
  stats_ = {};
  event_head_ = 0;
  event_count_ = 0;
  sync_ = 0;
  got1_.fill(false);
  got2_.fill(false);
  withheld_.fill(false);
  owed1_.fill(false);
  owed2_.fill(false);
  expected_.fill(false);
  last_late_sync_.fill(kNoSync);
  sync_counter_ = 0;
  booted_.fill(false);
  hb_state_.fill(c4::NmtState::kBootUp);
  hb_ns_.fill(0);
  hb_timed_out_.fill(false);
  rx_stamp_ns_.fill(0);
  conflict_next_.fill(0);
  last_conflict_sync_.fill(kNoSync);
  conflict_raised_.fill(false);
  for (auto& r : conflict_syncs_) r.fill(kNoSync);
  last_cw_.fill(c4::controlword::kCmdDisableVoltage);
  for (auto& c : commander_) c.reset();
  published_ = {};
  staged_ = {};
  staged_stamp_ns_.fill(0);
  staged_counts_.fill(0);
  published_counts_.fill(0);
  published_sync_.fill(0);
  has_published_counts_.fill(false);

  // NMT reset communication of all nodes, then each drive's boot-up.
  c4::CanFrame f;
  (void)c4::encodeNmt(c4::NmtCommand::kResetCommunication, 0, f);
  for (int i = 0; i < n_if_; ++i) sendOrThrow(i, f, "NMT reset communication (000#8200)");
  waitFor("boot-up (70n#00)", &SocketCanBus::bootedUp, config_.boot_timeout_s);
  // The master's heartbeat (pre-operational), NMT start, each drive's operational heartbeat; then
  // the set-up SYNC and each drive's answer to it, its first feedback. Synchronous TPDOs
  // (transmission type 1..240, CiA 301) are sent only after a SYNC, so a real drive has nothing
  // to say before it (docs/protocol.md, "Start-up sequence"). No RPDO precedes it: the drives
  // apply their power-on values (controlword 0: they stay in switch on disabled).
  (void)c4::encodeHeartbeat(config_.master_node, c4::NmtState::kPreOperational, f);
  for (int i = 0; i < n_if_; ++i) sendOrThrow(i, f, "the master's heartbeat");
  (void)c4::encodeNmt(c4::NmtCommand::kStart, 0, f);
  for (int i = 0; i < n_if_; ++i) sendOrThrow(i, f, "NMT start (000#0100)");
  waitFor("operational heartbeat (70n#05)", &SocketCanBus::operational, config_.boot_timeout_s);
  encodeNextSync(f);
  for (int i = 0; i < n_if_; ++i) sendOrThrow(i, f, "the set-up SYNC (080)");
  waitFor("answer (TPDO1 180+n and TPDO2 280+n) to the set-up SYNC", &SocketCanBus::hasFirstFeedback,
          config_.reply_timeout_s);
  const std::int64_t real_now = nowNs(CLOCK_REALTIME);
  for (int j = 0; j < kMaxDrives; ++j) publish(j, real_now);
  (void)c4::encodeHeartbeat(config_.master_node, c4::NmtState::kOperational, f);
  for (int i = 0; i < n_if_; ++i) sendOrThrow(i, f, "the master's heartbeat");
  last_master_hb_ns_ = nowNs(CLOCK_MONOTONIC);
  for (auto& d : published_.drive) {
    d.sequence = 1;
    d.sample_age_s = 0.0;
  }
  // The error frames and link errors of the set-up (counted) raise nothing: the run starts clean.
  for (int i = 0; i < n_if_; ++i) if_state_[static_cast<std::size_t>(i)] = {};
  passive_raised_.fill(false);
  published_.cycle = 0;
  published_.time_s = static_cast<double>(nowNs(CLOCK_MONOTONIC)) * 1e-9;
  first = published_;
  running_ = true;
}

// ---- the real-time path ---------------------------------------------------------------------

const char* toString(CanBusState state) noexcept {
  switch (state) {
    case CanBusState::kErrorActive: return "error_active";
    case CanBusState::kErrorWarning: return "error_warning";
    case CanBusState::kErrorPassive: return "error_passive";
    case CanBusState::kBusOff: return "bus_off";
  }
  return "unknown";
}

void SocketCanBus::raise(fw::FaultCode code, int j) noexcept {
  if (!running_) return;  // set-up problems are start()'s exceptions, not events
  if (event_count_ == kMaxPendingEvents) {
    ++stats_.events_lost;
    return;
  }
  events_[static_cast<std::size_t>((event_head_ + event_count_) % kMaxPendingEvents)] = {code, j, sync_};
  ++event_count_;
  ++stats_.events_raised;
}

void SocketCanBus::raiseInterface(fw::FaultCode code, int i) noexcept {
  for (int j = 0; j < kMaxDrives; ++j) {
    if (config_.drives[static_cast<std::size_t>(j)].interface == i) raise(code, j);
  }
}

int SocketCanBus::takeEvents(fw::FaultEvent* out, int capacity) noexcept {
  int n = 0;
  while (n < capacity && event_count_ > 0) {
    out[n++] = events_[static_cast<std::size_t>(event_head_)];
    event_head_ = (event_head_ + 1) % kMaxPendingEvents;
    --event_count_;
  }
  return n;
}

void SocketCanBus::restartConsumers(int i) noexcept {
  // The interface is back: each drive gets a whole consumer timeout to be heard again.
  const std::int64_t now = nowNs(CLOCK_MONOTONIC);
  for (int j = 0; j < kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (config_.drives[k].interface != i) continue;
    hb_ns_[k] = now;
    hb_timed_out_[k] = false;
  }
}

void SocketCanBus::linkDown(int i) noexcept {
  SocketCanInterfaceState& st = if_state_[static_cast<std::size_t>(i)];
  if (!st.link_up) return;  // once per outage
  st.link_up = false;
  ++counters_[static_cast<std::size_t>(i)].link_down;
  raiseInterface(fw::FaultCode::kLinkDown, i);
}

void SocketCanBus::linkUp(int i) noexcept {
  SocketCanInterfaceState& st = if_state_[static_cast<std::size_t>(i)];
  if (st.link_up) return;
  st.link_up = true;
  restartConsumers(i);
}

void SocketCanBus::leaveBusOff(int i) noexcept {
  SocketCanInterfaceState& st = if_state_[static_cast<std::size_t>(i)];
  passive_raised_[static_cast<std::size_t>(i)] = false;
  if (st.bus != CanBusState::kBusOff) {
    st.bus = CanBusState::kErrorActive;
    return;
  }
  st.bus = CanBusState::kErrorActive;
  restartConsumers(i);
}

void SocketCanBus::conflictEvidence(int j, std::uint64_t sync) noexcept {
  const auto k = static_cast<std::size_t>(j);
  if (last_conflict_sync_[k] == sync) return;  // one piece of evidence per SYNC
  const auto window = static_cast<std::uint64_t>(config_.node_conflict_window_syncs);
  // A conflict that has been quiet for a whole window is over: the next one is raised again.
  if (conflict_raised_[k] && last_conflict_sync_[k] != kNoSync && sync > last_conflict_sync_[k] + window) {
    conflict_raised_[k] = false;
  }
  last_conflict_sync_[k] = sync;
  auto& ring = conflict_syncs_[k];
  ring[static_cast<std::size_t>(conflict_next_[k])] = sync;
  conflict_next_[k] = (conflict_next_[k] + 1) % kMaxNodeConflictSyncs;
  int within = 0;
  for (const std::uint64_t s : ring) {
    if (s != kNoSync && s + window > sync) ++within;
  }
  if (within >= config_.node_conflict_syncs && !conflict_raised_[k]) {
    conflict_raised_[k] = true;
    ++drive_counters_[k].node_id_conflicts;
    ++counters_[static_cast<std::size_t>(config_.drives[k].interface)].node_id_conflicts;
    raise(fw::FaultCode::kNodeIdConflict, j);
  }
}

bool SocketCanBus::send(int i, const c4::CanFrame& frame) noexcept {
  const auto ii = static_cast<std::size_t>(i);
  SocketCanCounters& c = counters_[ii];
  ssize_t n = 0;
  if (frame.fd) {
    canfd_frame out{};
    out.can_id = frame.id;
    out.len = frame.len;
    out.flags = frame.flags;
    std::memcpy(out.data, frame.data.data(), frame.len);
    n = ::send(fd_[ii], &out, sizeof out, MSG_DONTWAIT);
  } else {
    can_frame out{};
    out.can_id = frame.id;
    out.len = frame.len;
    std::memcpy(out.data, frame.data.data(), frame.len);
    n = ::send(fd_[ii], &out, sizeof out, MSG_DONTWAIT);
  }
  if (n > 0) {
    ++c.frames_sent;
    linkUp(i);  // a frame went out: the link is up (the kernel tells the socket only about "down")
    return true;
  }
  const int e = errno;
  if (e == ENOBUFS || e == EAGAIN) {
    ++c.tx_dropped;  // the queue is full: counted, never spin-retried
    dropped_now_[ii] = true;
  } else if (linkError(e)) {
    ++c.link_errors;
    linkDown(i);
  } else {
    ++c.tx_errors;
  }
  errno = e;  // for start()'s message
  return false;
}

SocketCanBus::Rx SocketCanBus::drain(int i, Phase phase) noexcept {
  const auto ii = static_cast<std::size_t>(i);
  SocketCanCounters& c = counters_[ii];
  Rx result = Rx::kNone;
  for (;;) {
    c4::CanFrame frame;
    iovec iov{&frame, sizeof frame};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t))];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_[ii], &msg, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) return result;
      if (errno == EINTR) continue;
      if (linkError(errno)) {
        // The socket's pending error (POLLERR), reported once the queue is empty: the interface
        // went down. Nothing is left to read.
        ++c.link_errors;
        linkDown(i);
        return result;
      }
      ++c.rx_errors;
      return Rx::kSocketError;
    }
    ++c.frames_received;
    std::int64_t stamp = 0;
    for (cmsghdr* h = CMSG_FIRSTHDR(&msg); h != nullptr; h = CMSG_NXTHDR(&msg, h)) {
      if (h->cmsg_level != SOL_SOCKET) continue;
      if (h->cmsg_type == SCM_TIMESTAMPNS) {
        timespec ts{};
        std::memcpy(&ts, CMSG_DATA(h), sizeof ts);
        stamp = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      } else if (h->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t dropped = 0;  // the socket's total so far
        std::memcpy(&dropped, CMSG_DATA(h), sizeof dropped);
        c.rx_overflows = dropped;
      }
    }
    if (n != CAN_MTU && n != CANFD_MTU) {
      ++c.bad_frames;
      ++c.wrong_dlc;
      continue;
    }
    frame.fd = n == CANFD_MTU;
    if (!frame.fd) frame.flags = 0;
    frame.reserved = 0;
    // A classic frame's length field is the DLC (the kernel allows 0..8; len8_dlc aside).
    if (frame.len > (frame.fd ? c4::kFdMaxLen : c4::kClassicMaxLen)) {
      ++c.bad_frames;
      ++c.wrong_dlc;
      continue;
    }
    if ((frame.id & c4::kCanErrFlag) != 0) {
      handleErrorFrame(i, frame);
      continue;
    }
    handle(i, frame, stamp, phase);
  }
}

void SocketCanBus::handleErrorFrame(int i, const c4::CanFrame& frame) noexcept {
  const auto ii = static_cast<std::size_t>(i);
  SocketCanCounters& c = counters_[ii];
  SocketCanInterfaceState& st = if_state_[ii];
  ++c.error_frames;
  if ((frame.id & CAN_ERR_CNT) != 0) {
    st.tx_error_count = frame.data[6];
    st.rx_error_count = frame.data[7];
  }
  if ((frame.id & CAN_ERR_RESTARTED) != 0) {
    ++c.restarts;
    leaveBusOff(i);  // the controller is back on the bus, error active
  }
  if ((frame.id & CAN_ERR_CRTL) != 0) {
    const std::uint8_t d1 = frame.data[1];
    if ((d1 & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0) {
      ++c.error_passive;
      if (st.bus != CanBusState::kBusOff) st.bus = CanBusState::kErrorPassive;
      if (!passive_raised_[ii]) {  // once per passive episode
        passive_raised_[ii] = true;
        raiseInterface(fw::FaultCode::kBusErrorPassive, i);
      }
    } else if ((d1 & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0) {
      ++c.error_warning;
      if (st.bus == CanBusState::kErrorActive) st.bus = CanBusState::kErrorWarning;
    }
    if ((d1 & CAN_ERR_CRTL_ACTIVE) != 0 && st.bus != CanBusState::kBusOff) {
      st.bus = CanBusState::kErrorActive;
      passive_raised_[ii] = false;
    }
  }
  if ((frame.id & CAN_ERR_BUSOFF) != 0) {
    ++c.bus_off;
    if (st.bus != CanBusState::kBusOff) {  // once per outage
      st.bus = CanBusState::kBusOff;
      raiseInterface(fw::FaultCode::kBusOff, i);
    }
  }
}

void SocketCanBus::handleTpdo(int i, int j, const c4::CanFrame& frame, std::uint8_t node, bool one,
                              std::int64_t stamp_ns, Phase phase) noexcept {
  const auto ii = static_cast<std::size_t>(i);
  const auto k = static_cast<std::size_t>(j);
  SocketCanCounters& c = counters_[ii];
  c4::Tpdo1 p1;
  c4::Tpdo2 p2;
  const c4::DecodeStatus st = one ? c4::decodeTpdo1(frame, node, p1) : c4::decodeTpdo2(frame, node, p2);
  if (st != c4::DecodeStatus::kOk || (one && c4::powerState(p1.statusword) == c4::PowerState::kUnknown)) {
    // Never applied; a statusword in no CiA 402 state is a value the protocol does not define.
    ++c.bad_frames;
    if (st == c4::DecodeStatus::kWrongDlc) ++c.wrong_dlc;
    if (st == c4::DecodeStatus::kOutOfRange || st == c4::DecodeStatus::kOk) ++c.out_of_range;
    return;
  }
  // A valid TPDO of ours: frames flow on this interface, whatever an error frame said.
  if (if_state_[ii].bus == CanBusState::kBusOff && running_) leaveBusOff(i);
  takeObject(i, j, one, frame.data.data(), frame.len, stamp_ns, phase, [&] {
    if (one) {
      scale_[k].apply(p1, staged_[k]);
      staged_stamp_ns_[k] = stamp_ns;
    } else {
      scale_[k].apply(p2, staged_[k]);
    }
  });
}

void SocketCanBus::handleFdFeedback(int i, const c4::CanFrame& frame, std::int64_t stamp_ns, Phase phase) noexcept {
  const auto ii = static_cast<std::size_t>(i);
  SocketCanCounters& c = counters_[ii];
  c4::FdFeedback axes;
  c4::DecodeStatus st = c4::decodeFdFeedback(frame, fd_node_[ii], axes);
  for (int j = 0; j < kMaxDrives && st == c4::DecodeStatus::kOk; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (config_.drives[k].interface == i && c4::powerState(axes[k].statusword) == c4::PowerState::kUnknown) {
      st = c4::DecodeStatus::kOutOfRange;  // one axis in no CiA 402 state: the frame is refused whole
    }
  }
  if (st != c4::DecodeStatus::kOk) {
    ++c.bad_frames;
    if (st == c4::DecodeStatus::kWrongDlc) ++c.wrong_dlc;
    if (st == c4::DecodeStatus::kOutOfRange) ++c.out_of_range;
    return;
  }
  if (if_state_[ii].bus == CanBusState::kBusOff && running_) leaveBusOff(i);
  // Each axis of ours is drive j's answer, TPDO1 and TPDO2 at once (its 8 bytes tell a duplicate
  // from a conflicting twin).
  for (int j = 0; j < kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (config_.drives[k].interface != i) continue;
    takeObject(i, j, true, frame.data.data() + c4::kFdFeedbackSlotLen * k, c4::kFdFeedbackSlotLen, stamp_ns, phase, [&] {
      scale_[k].apply(axes[k], staged_[k]);
      staged_counts_[k] = axes[k].position_counts;
      staged_stamp_ns_[k] = stamp_ns;
    });
    got2_[k] = got1_[k];
    owed2_[k] = false;
  }
}

template <typename Apply>
void SocketCanBus::takeObject(int i, int j, bool one, const std::uint8_t* bytes, std::uint8_t len, std::int64_t stamp_ns,
                              Phase phase, const Apply& apply) noexcept {
  (void)stamp_ns;
  const auto ii = static_cast<std::size_t>(i);
  const auto k = static_cast<std::size_t>(j);
  SocketCanCounters& c = counters_[ii];
  SocketCanDriveCounters& dc = drive_counters_[k];
  // In lockstep, what is read before this cycle's SYNC answers the previous one.
  const bool late = phase == Phase::kBeforeSync && config_.lockstep && running_;
  bool& got = one ? got1_[k] : got2_[k];
  bool& owed = one ? owed1_[k] : owed2_[k];
  Payload& acc = one ? acc1_[k] : acc2_[k];
  const auto accept = [&] {
    got = true;
    acc.len = len;
    std::memcpy(acc.data.data(), bytes, len);
    apply();
  };
  if (got && owed && !late && phase == Phase::kAfterSync) {
    // The second frame of this object in this wait from a drive that owed the previous SYNC's:
    // a node answers each SYNC once and in order, so the first was that late reply (never this
    // SYNC's sample) and this one answers this SYNC. Not a twin.
    owed = false;
    lateReply(j, sync_ - 1);
    accept();
    return;
  }
  if (got) {
    // A second frame of this object for one SYNC: one node sends one. The first one stays.
    if (acc.len == len && std::memcmp(acc.data.data(), bytes, len) == 0) {
      ++c.duplicate_tpdos;
      ++dc.duplicate_tpdos;
      return;
    }
    ++c.conflicting_tpdos;
    ++dc.conflicting_tpdos;
    // Which of the two is the drive's cannot be known: this SYNC's sample is not published (when
    // it still can be: not for the previous SYNC's, already out).
    if (!late) withheld_[k] = true;
    if (running_) conflictEvidence(j, late ? sync_ - 1 : sync_);
    return;
  }
  if (late) {
    ++c.rx_late;  // the drive answered the previous SYNC after the wait: stale, not this sample
    ++dc.rx_late;
    lateReply(j, sync_ - 1);
    owed = false;  // it came: this cycle's first frame of the object is this SYNC's
    return;
  }
  accept();
}

void SocketCanBus::handle(int i, const c4::CanFrame& frame, std::int64_t stamp_ns, Phase phase) noexcept {
  SocketCanCounters& c = counters_[static_cast<std::size_t>(i)];
  const c4::CobInfo info = c4::classify(frame);
  const int j = info.node != 0 ? drive_of_[static_cast<std::size_t>(i)][info.node] : -1;
  if (j < 0) {
    ++c.bad_frames;
    return;
  }
  const auto k = static_cast<std::size_t>(j);
  switch (info.kind) {
    case c4::FrameKind::kTpdo1:
    case c4::FrameKind::kTpdo2:
      if (config_.layout == c4::BusLayout::kFdAggregate) {
        // 180 + g is the interface's FD feedback; per-drive TPDOs are not this layout's.
        if (info.kind == c4::FrameKind::kTpdo1 && info.node == fd_node_[static_cast<std::size_t>(i)]) {
          handleFdFeedback(i, frame, stamp_ns, phase);
        } else {
          ++c.bad_frames;
        }
        return;
      }
      handleTpdo(i, j, frame, info.node, info.kind == c4::FrameKind::kTpdo1, stamp_ns, phase);
      return;
    case c4::FrameKind::kEmcy: {
      c4::Emcy e;
      const c4::DecodeStatus st = c4::decodeEmcy(frame, info.node, e);
      if (st != c4::DecodeStatus::kOk) {
        ++c.bad_frames;
        if (st == c4::DecodeStatus::kWrongDlc) ++c.wrong_dlc;
        return;
      }
      c4::applyEmcy(e, published_.drive[k]);  // held until the reset EMCY: not per SYNC
      ++c.emcy;
      return;
    }
    case c4::FrameKind::kHeartbeat: {
      c4::NmtState s{};
      const c4::DecodeStatus st = c4::decodeHeartbeat(frame, info.node, s);
      if (st != c4::DecodeStatus::kOk) {
        ++c.bad_frames;
        if (st == c4::DecodeStatus::kWrongDlc) ++c.wrong_dlc;
        if (st == c4::DecodeStatus::kOutOfRange) ++c.out_of_range;
        return;
      }
      if (s == c4::NmtState::kBootUp) {
        if (running_) {
          // The drive reset: its CiA 402 state and its enable are gone. Raised per boot-up.
          ++c.unexpected_bootups;
          ++drive_counters_[k].unexpected_bootups;
          raise(fw::FaultCode::kUnexpectedBootUp, j);
        }
        booted_[k] = true;
      } else if (running_) {
        ++c.heartbeats;
        // A node that left operational sends no PDOs: its feedback goes stale (detector c).
        if (s != c4::NmtState::kOperational) ++c.heartbeat_not_operational;
      }
      hb_state_[k] = s;
      hb_ns_[k] = nowNs(CLOCK_MONOTONIC);  // when read: a master that stalled does not blame its drives
      hb_timed_out_[k] = false;
      return;
    }
    default: ++c.bad_frames; return;
  }
}

void SocketCanBus::encodeNextSync(c4::CanFrame& f) noexcept {
  if (config_.sync_overflow == 0) {
    c4::encodeSync(f);
    return;
  }
  // 1, 2, ..., sync_overflow, 1, ...: one count per SYNC produced, sent or not (a SYNC the
  // kernel refused is a gap the drives see, as a lost one).
  sync_counter_ = sync_counter_ == 0 || sync_counter_ >= config_.sync_overflow ? std::uint8_t{1}
                                                                                : static_cast<std::uint8_t>(sync_counter_ + 1);
  (void)c4::encodeSync(sync_counter_, f);
}

void SocketCanBus::lateReply(int j, std::uint64_t sync) noexcept {
  const auto k = static_cast<std::size_t>(j);
  if (last_late_sync_[k] == sync) return;  // one late reply per SYNC, whatever its frames
  last_late_sync_[k] = sync;
  ++drive_counters_[k].late_replies;
  ++counters_[static_cast<std::size_t>(config_.drives[k].interface)].late_replies;
}

void SocketCanBus::publish(int j, std::int64_t realtime_now_ns) noexcept {
  const auto k = static_cast<std::size_t>(j);
  DriveFeedback& d = published_.drive[k];
  const DriveFeedback& s = staged_[k];
  d.position_rad = s.position_rad;
  d.velocity_rad_s = s.velocity_rad_s;
  d.torque_Nm = s.torque_Nm;
  d.torque_valid = s.torque_valid;
  d.statusword = s.statusword;
  if (config_.layout == c4::BusLayout::kFdAggregate) {
    // The FD feedback has no velocity: the position difference since the last published sample.
    d.velocity_rad_s = has_published_counts_[k]
                           ? c4::fdVelocityRadS(scale_[k], published_counts_[k], staged_counts_[k],
                                                static_cast<std::int64_t>(sync_ - published_sync_[k]), config_.period_s)
                           : 0.0;
    published_counts_[k] = staged_counts_[k];
    published_sync_[k] = sync_;
    has_published_counts_[k] = true;
  }
  ++d.sequence;
  rx_stamp_ns_[k] = staged_stamp_ns_[k];
  // From the kernel's receive stamp of TPDO1 (CLOCK_REALTIME, like the clock read here) to now.
  d.sample_age_s = rx_stamp_ns_[k] > 0 ? static_cast<double>(realtime_now_ns - rx_stamp_ns_[k]) * 1e-9 : 0.0;
}

CycleStatus SocketCanBus::cycle(const BusCommands& commands, BusFeedback& feedback) noexcept {
  if (!running_) return CycleStatus::kBusError;
  sync_ = stats_.cycles + 1;
  bool socket_error = false;
  std::uint64_t tx_errors_before = 0;
  for (int i = 0; i < n_if_; ++i) tx_errors_before += counters_[static_cast<std::size_t>(i)].tx_errors;
  dropped_now_.fill(false);
  const auto resetAnswers = [this] {
    got1_.fill(false);
    got2_.fill(false);
    withheld_.fill(false);
  };
  // 1. Whatever arrived since the last cycle: EMCY, heartbeats, error frames, and (lockstep) TPDOs
  // of the previous SYNC: late ones dropped, twins of the accepted ones counted. Without lockstep
  // the answers read now, to the previous SYNC, are this cycle's sample.
  if (!config_.lockstep) resetAnswers();
  for (int i = 0; i < n_if_; ++i) socket_error = drain(i, Phase::kBeforeSync) == Rx::kSocketError || socket_error;
  if (config_.lockstep) resetAnswers();
  // 2. Each drive's RPDO1 from its command and its last statusword, then one SYNC per interface.
  c4::CanFrame f;
  c4::FdCommand slots{};
  for (int j = 0; j < kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    c4::Rpdo1 r;
    (void)commander_[k].command(commands.drive[k], published_.drive[k].statusword, scale_[k], r);
    last_cw_[k] = r.controlword;
    if (config_.layout == c4::BusLayout::kFdAggregate) {
      slots[k] = r;
      continue;
    }
    (void)c4::encodeRpdo1(config_.drives[k].node, r, f);
    (void)send(config_.drives[k].interface, f);
  }
  if (config_.layout == c4::BusLayout::kFdAggregate) {
    // One FD command per interface with drives, each drive's slot filled (the others' slots are
    // the power-on values: disable voltage, no torque, brake bit 0; their drives are elsewhere).
    for (int i = 0; i < n_if_; ++i) {
      if (fd_node_[static_cast<std::size_t>(i)] == 0) continue;
      c4::FdCommand mine{};
      for (int j = 0; j < kMaxDrives; ++j) {
        if (config_.drives[static_cast<std::size_t>(j)].interface == i) mine[static_cast<std::size_t>(j)] = slots[static_cast<std::size_t>(j)];
      }
      (void)c4::encodeFdCommand(mine, f);
      (void)send(i, f);
    }
  }
  const std::int64_t now = nowNs(CLOCK_MONOTONIC);
  const bool heartbeat_due = now - last_master_hb_ns_ >= static_cast<std::int64_t>(config_.heartbeat_period_s * 1e9);
  std::array<bool, kMaxCanInterfaces> synced{};
  c4::CanFrame sync_frame;
  encodeNextSync(sync_frame);
  for (int i = 0; i < n_if_; ++i) {
    synced[static_cast<std::size_t>(i)] = send(i, sync_frame);
    if (heartbeat_due) {
      (void)c4::encodeHeartbeat(config_.master_node, c4::NmtState::kOperational, f);
      (void)send(i, f);
    }
  }
  if (heartbeat_due) last_master_hb_ns_ = now;
  // 3. Lockstep: wait for the TPDO1 + TPDO2 of this SYNC of every drive that can answer (its
  // interface's SYNC went out and it is not bus-off), up to the reply timeout. A drive that owes
  // the previous SYNC's answer is waited for until a second frame of each owed object (the first
  // was the late reply) or the timeout (then its one frame answers this SYNC: it skipped the last).
  if (config_.lockstep) {
    const std::int64_t deadline = now + static_cast<std::int64_t>(config_.reply_timeout_s * 1e9);
    for (;;) {
      bool all = true;
      for (int j = 0; j < kMaxDrives; ++j) {
        const auto k = static_cast<std::size_t>(j);
        const auto i = static_cast<std::size_t>(config_.drives[k].interface);
        expected_[k] = synced[i] && if_state_[i].link_up && if_state_[i].bus != CanBusState::kBusOff;
        all = all && (!expected_[k] || (got1_[k] && got2_[k] && !owed1_[k] && !owed2_[k]));
      }
      if (all || socket_error) break;
      const std::int64_t left = deadline - nowNs(CLOCK_MONOTONIC);
      if (left <= 0) break;
      std::array<pollfd, kMaxCanInterfaces> p{};
      for (int i = 0; i < n_if_; ++i) p[static_cast<std::size_t>(i)] = {fd_[static_cast<std::size_t>(i)], POLLIN, 0};
      const timespec ts{static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
      const int pr = ::ppoll(p.data(), static_cast<nfds_t>(n_if_), &ts, nullptr);
      if (pr < 0 && errno != EINTR) {
        socket_error = true;
        break;
      }
      for (int i = 0; i < n_if_; ++i) {
        const short rev = p[static_cast<std::size_t>(i)].revents;
        if ((rev & POLLNVAL) != 0) socket_error = true;
        if ((rev & POLLHUP) != 0) {
          ++counters_[static_cast<std::size_t>(i)].link_errors;
          linkDown(i);
        }
        // POLLERR: the socket's pending error, which the next recvmsg reports (and clears).
        if ((rev & (POLLIN | POLLERR)) == 0) continue;
        socket_error = drain(i, Phase::kAfterSync) == Rx::kSocketError || socket_error;
      }
    }
  }
  // 4. Freshness: the sequence advances only for the drives that answered (both TPDOs, no
  // differing twin); the others keep their last published sample.
  const std::int64_t real_now = nowNs(CLOCK_REALTIME);
  bool partial = false;
  for (int j = 0; j < kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    // What this SYNC's wait did not bring may still come (a late reply): owed in the next cycle.
    owed1_[k] = config_.lockstep && expected_[k] && !got1_[k];
    owed2_[k] = config_.lockstep && expected_[k] && !got2_[k];
    if (got1_[k] && got2_[k] && !withheld_[k]) {
      publish(j, real_now);
    } else {
      partial = true;
      published_.drive[k].sample_age_s += config_.period_s;
      if (withheld_[k]) {
        ++counters_[static_cast<std::size_t>(config_.drives[k].interface)].withheld_samples;
        ++drive_counters_[k].withheld_samples;
      }
    }
  }
  // 5. The findings judged per cycle: transmit drops, heartbeat consumers. Not on an interface
  // that is down or bus-off: that cause is raised already.
  const std::int64_t mono_now = nowNs(CLOCK_MONOTONIC);
  for (int i = 0; i < n_if_; ++i) {
    const auto ii = static_cast<std::size_t>(i);
    SocketCanInterfaceState& st = if_state_[ii];
    const bool judged = st.link_up && st.bus != CanBusState::kBusOff;
    if (!dropped_now_[ii] || !judged) {
      st.tx_drop_cycles = 0;
      tx_drop_raised_[ii] = false;
    } else if (++st.tx_drop_cycles >= config_.tx_drop_fault_cycles && !tx_drop_raised_[ii]) {
      tx_drop_raised_[ii] = true;  // once per run of consecutive cycles with drops
      ++counters_[ii].tx_drop_faults;
      raiseInterface(fw::FaultCode::kTransmitDropped, i);
    }
  }
  for (int j = 0; j < kMaxDrives; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const auto i = static_cast<std::size_t>(config_.drives[k].interface);
    if (!if_state_[i].link_up || if_state_[i].bus == CanBusState::kBusOff || hb_ns_[k] == 0) continue;
    const std::int64_t age = mono_now - hb_ns_[k];
    SocketCanDriveCounters& dc = drive_counters_[k];
    dc.max_heartbeat_age_ns = std::max(dc.max_heartbeat_age_ns, age);
    if (age > heartbeat_timeout_ns_ && !hb_timed_out_[k]) {
      hb_timed_out_[k] = true;  // once, until the drive's next heartbeat
      ++dc.heartbeat_timeouts;
      ++counters_[i].heartbeat_timeouts;
      raise(fw::FaultCode::kHeartbeatTimeout, j);
    }
  }
  ++published_.cycle;
  published_.time_s = static_cast<double>(mono_now) * 1e-9;
  feedback = published_;
  ++stats_.cycles;
  std::uint64_t tx_errors_after = 0;
  for (int i = 0; i < n_if_; ++i) tx_errors_after += counters_[static_cast<std::size_t>(i)].tx_errors;
  const bool tx_error = tx_errors_after != tx_errors_before;
  if (socket_error || tx_error) {
    ++stats_.bus_error_cycles;
    return CycleStatus::kBusError;
  }
  if (partial) {
    ++stats_.partial_cycles;
    return CycleStatus::kPartial;
  }
  return CycleStatus::kOk;
}

}  // namespace tdvdc::hal
