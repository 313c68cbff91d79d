// HIL: the faults the SocketCAN master finds itself (hal::SocketCanBus::takeEvents) and bad
// traffic, on real vcans (docs/socketcan.md, "Faults the master finds" and "Bad traffic"). The
// simulated drive server (sim::CanDriveServer, used as it is) runs in threads; frames are injected
// by this test's own raw sockets, by a second node answering SYNCs with a drive's ID, and by
// can-utils (cansend, cangen), with `ip link` and `tc` for the link and the transmit queue.
// Where one interface is used, an in-process "codec: cia402" bus gets the same commands: it is
// what the drives sent, and every sample the master publishes must be either exactly it or the
// last one published. Run under tests/hil/run_on_vcan.sh --vcan 2 (as root: ip link, tc).
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "lockstep_fixture.hpp"
#include "socketcan_test_util.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "test_support.hpp"

extern char** environ;

namespace tdvdc {
namespace {

namespace c4 = hal::cia402;
using test::commandAt;
using test::driveConfig;
using fw::FaultCode;

bool sameValues(const hal::DriveFeedback& x, const hal::DriveFeedback& y) {
  return x.position_rad == y.position_rad && x.velocity_rad_s == y.velocity_rad_s && x.torque_Nm == y.torque_Nm &&
         x.torque_valid == y.torque_valid && x.statusword == y.statusword && x.error_code == y.error_code;
}

c4::CanFrame frame(const char* text) {
  c4::CanFrame f;
  const c4::ParseStatus st = c4::parseCandumpFrame(text, f);
  EXPECT_EQ(st, c4::ParseStatus::kOk) << text;
  return f;
}

std::string text(const c4::CanFrame& f) {
  char b[160];
  return c4::formatCandump(f, b, sizeof b) > 0 ? std::string(b) : std::string("?");
}

// A shell command in the guest (ip, tc, cansend); its exit status must be 0.
::testing::AssertionResult shell(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  if (rc == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "'" << cmd << "' exited with " << rc;
}

// A raw socket of this test on one interface: sends frames (as another node would) and, through
// a second socket that sees all traffic, waits until the frame is on the bus: the kernel hands a
// frame to every receiving socket in the same pass, so the master has it in its queue then.
class Injector {
 public:
  explicit Injector(const char* ifname) : name_(ifname) {
    std::string why;
    tx_ = tdvdc_hil::open_raw(ifname, why, {false, true});
    EXPECT_TRUE(tx_.ok()) << why;
    rx_ = tdvdc_hil::open_raw(ifname, why, {false, true});
    EXPECT_TRUE(rx_.ok()) << why;
    const can_err_mask_t all = CAN_ERR_MASK;
    EXPECT_EQ(::setsockopt(rx_.get(), SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &all, sizeof all), 0);
  }
  // Our own sender.
  ::testing::AssertionResult send(const c4::CanFrame& f) {
    flush();
    can_frame out{};
    out.can_id = f.id;
    out.len = f.len;
    std::memcpy(out.data, f.data.data(), f.len);
    if (::write(tx_.get(), &out, sizeof out) != static_cast<ssize_t>(sizeof out)) {
      return ::testing::AssertionFailure() << "write " << text(f) << ": " << tdvdc_hil::errno_text(errno);
    }
    return seen(f);
  }
  ::testing::AssertionResult send(const char* t) { return send(frame(t)); }
  // can-utils' cansend.
  ::testing::AssertionResult cansend(const char* t) {
    flush();
    ::testing::AssertionResult r = shell(std::string("cansend ") + name_ + " " + t);
    if (!r) return r;
    return seen(frame(t));
  }

 private:
  void flush() {
    can_frame in{};
    while (::recv(rx_.get(), &in, sizeof in, MSG_DONTWAIT) > 0) {
    }
  }
  ::testing::AssertionResult seen(const c4::CanFrame& f) {
    const std::int64_t until = tdvdc_hil::now_ns(CLOCK_MONOTONIC) + 2'000'000'000;
    while (tdvdc_hil::now_ns(CLOCK_MONOTONIC) < until) {
      if (!tdvdc_hil::wait_readable(rx_.get(), 100)) continue;
      can_frame in{};
      while (::recv(rx_.get(), &in, sizeof in, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof in)) {
        // RTR frames carry a DLC but no data.
        const bool rtr = (in.can_id & CAN_RTR_FLAG) != 0;
        if (in.can_id == f.id && in.len == f.len && (rtr || std::memcmp(in.data, f.data.data(), f.len) == 0)) {
          return ::testing::AssertionSuccess();
        }
      }
    }
    return ::testing::AssertionFailure() << text(f) << " not seen on " << name_ << " within 2 s";
  }
  std::string name_;
  tdvdc_hil::Fd tx_;
  tdvdc_hil::Fd rx_;
};

// A program in the background (cangen), stopped (SIGTERM, by its pid) when this goes.
class Background {
 public:
  explicit Background(std::vector<std::string> argv) {
    std::vector<char*> a;
    for (std::string& s : argv) a.push_back(s.data());
    a.push_back(nullptr);
    const int rc = ::posix_spawnp(&pid_, a[0], nullptr, nullptr, a.data(), environ);
    EXPECT_EQ(rc, 0) << "posix_spawnp " << argv[0] << ": " << tdvdc_hil::errno_text(rc);
    if (rc != 0) pid_ = -1;
  }
  ~Background() { stop(); }
  Background(const Background&) = delete;
  Background& operator=(const Background&) = delete;
  // True if it was still running (it must not have ended by itself).
  bool stop() {
    if (pid_ <= 0) return false;
    int status = 0;
    const bool running = ::waitpid(pid_, &status, WNOHANG) == 0;
    if (running) {
      ::kill(pid_, SIGTERM);
      ::waitpid(pid_, &status, 0);
    }
    pid_ = -1;
    return running;
  }

 private:
  pid_t pid_ = -1;
};

// A second node with drive `node`'s ID: answers every SYNC with a TPDO1 of its own (operation
// enabled, a position the drive does not have).
class SecondNode {
 public:
  SecondNode(const char* ifname, std::uint8_t node) : node_(node) {
    std::string why;
    fd_ = tdvdc_hil::open_raw(ifname, why, {false, true});
    EXPECT_TRUE(fd_.ok()) << why;
    const can_filter sync{c4::kCobSync, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
    EXPECT_EQ(::setsockopt(fd_.get(), SOL_CAN_RAW, CAN_RAW_FILTER, &sync, sizeof sync), 0);
    thread_ = std::thread([this] { run(); });
  }
  ~SecondNode() {
    stop_ = true;
    thread_.join();
  }
  std::uint64_t answers() const { return answers_; }

 private:
  void run() {
    while (!stop_) {
      if (!tdvdc_hil::wait_readable(fd_.get(), 10)) continue;
      can_frame in{};
      while (::recv(fd_.get(), &in, sizeof in, MSG_DONTWAIT) > 0) {
        can_frame out{};
        out.can_id = c4::kCobTpdo1Base + node_;
        out.len = 6;
        const std::int32_t pos = 0x01000000 + static_cast<std::int32_t>(answers_);
        out.data[0] = 0x37;
        std::memcpy(out.data + 2, &pos, 4);
        if (::write(fd_.get(), &out, sizeof out) == static_cast<ssize_t>(sizeof out)) ++answers_;
      }
    }
  }
  std::uint8_t node_;
  tdvdc_hil::Fd fd_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> answers_{0};
  std::thread thread_;
};

// Captures one identifier's frames as they pass (the genuine TPDOs, to replay them later).
class Capture {
 public:
  Capture(const char* ifname, std::uint32_t id) {
    std::string why;
    fd_ = tdvdc_hil::open_raw(ifname, why, {false, true});
    EXPECT_TRUE(fd_.ok()) << why;
    const can_filter f{id, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
    EXPECT_EQ(::setsockopt(fd_.get(), SOL_CAN_RAW, CAN_RAW_FILTER, &f, sizeof f), 0);
  }
  void drain() {
    can_frame in{};
    while (::recv(fd_.get(), &in, sizeof in, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof in)) {
      c4::CanFrame f;
      f.id = in.can_id;
      f.len = in.len;
      std::memcpy(f.data.data(), in.data, in.len);
      frames.push_back(f);
    }
  }
  // What came since the last drain (our own injections, between cycles) is not the drive's.
  void discard() {
    can_frame in{};
    while (::recv(fd_.get(), &in, sizeof in, MSG_DONTWAIT) > 0) {
    }
  }
  std::vector<c4::CanFrame> frames;

 private:
  tdvdc_hil::Fd fd_;
};

struct RigOptions {
  // false: all six drives on vcan0, node j+1, with the in-process codec bus as the reference.
  // true: joints 1-3 on vcan0, 4-6 on vcan1 (nodes j+1), one drive server per interface.
  bool two_interfaces = false;
  double heartbeat_vcan1_s = 0.1;  // the vcan1 server's heartbeat period (long: heartbeats stop)
  // The master's heartbeat consumer. Generous by default: under UML on a loaded machine the
  // whole guest stalls for up to ~0.3 s (docs/socketcan.md), and the drives' heartbeats with it.
  double heartbeat_timeout_s = 2.0;
  double reply_timeout_s = 0.5;    // generous: UML (docs/hil.md); a late reply is kPartial, not a hang
  int sync_overflow = 0;           // the SYNC counter (0x1019) on the master and the server(s)
  std::vector<sim::CanReplyDelay> reply_delays{};  // the vcan0 server's
};

struct TakenEvent {
  fw::FaultEvent event;
  int step = 0;  // the test's cycle index after which it was taken
};

// The master, the drive server thread(s) and (one interface) the in-process reference.
class Rig {
 public:
  explicit Rig(const RigOptions& o) : o_(o), model_(test::cb3Model()) {
    const fw::Chain chain = fw::makeChain(model_);
    fw::gravityTorques(chain, test::loadedPose(), g_);
    const sim::Cia402DriveConfig dcfg = driveConfig();
    const int n_servers = o.two_interfaces ? 2 : 1;
    for (int s = 0; s < n_servers; ++s) {
      auto d = std::make_unique<sim::SimulatedDrives>(model_, simOptions());
      d->setInitialState(test::loadedPose(), fw::JointVec::Zero());
      sim::CanDriveServerConfig sc{s == 0 ? "vcan0" : "vcan1", false, dcfg, s == 0 ? 0.1 : o.heartbeat_vcan1_s};
      sc.sync_overflow = static_cast<std::uint8_t>(o.sync_overflow);
      if (s == 0) sc.reply_delays = o.reply_delays;
      servers_.push_back(std::make_unique<sim::CanDriveServer>(*d, sc));
      drives_.push_back(std::move(d));
    }
    for (auto& s : servers_) {
      sim::CanDriveServer* p = s.get();
      threads_.emplace_back([this, p] { (void)p->serve(stop_); });
    }
    hal::SocketCanConfig c;
    c.interfaces = {hal::SocketCanInterface{"vcan0", false}};
    if (o.two_interfaces) c.interfaces.push_back(hal::SocketCanInterface{"vcan1", false});
    for (std::size_t j = 0; j < 6; ++j) {
      c.drives[j].interface = o.two_interfaces && j >= 3 ? 1 : 0;
      c.drives[j].node = dcfg.nodes[j];
      c.drives[j].scaling = dcfg.scaling[j];
    }
    c.reply_timeout_s = o.reply_timeout_s;
    c.sync_overflow = o.sync_overflow;
    c.heartbeat_timeout_s = o.heartbeat_timeout_s;
    c.boot_timeout_s = 5.0;
    bus_ = std::make_unique<hal::SocketCanBus>(c);
    if (!o.two_interfaces) {
      ref_drives_ = std::make_unique<sim::SimulatedDrives>(model_, simOptions());
      ref_drives_->setInitialState(test::loadedPose(), fw::JointVec::Zero());
      ref_ = std::make_unique<sim::Cia402LoopbackBus>(*ref_drives_, dcfg);
    }
    bus_->start(fb_);
    if (ref_) ref_->start(ref_fb_);
    t0_ns_ = tdvdc_hil::now_ns(CLOCK_MONOTONIC);
  }
  ~Rig() {
    bus_.reset();  // its NMT stop first
    stop_ = true;
    for (std::thread& t : threads_) t.join();
  }
  Rig(const Rig&) = delete;
  Rig& operator=(const Rig&) = delete;

  // One cycle of the master (and the reference), then the events, as ControlLoop::read takes
  // them; and, with the reference, the check that no published sample is corrupted.
  hal::CycleStatus step() {
    const hal::BusCommands cmd = commandAt(k_, g_);
    const hal::BusFeedback before = fb_;
    const hal::CycleStatus s = bus_->cycle(cmd, fb_);
    ++statuses_[static_cast<std::size_t>(s)];
    std::array<fw::FaultEvent, 64> ev{};
    const int n = bus_->takeEvents(ev.data(), static_cast<int>(ev.size()));
    for (int i = 0; i < n; ++i) events.push_back({ev[static_cast<std::size_t>(i)], k_});
    if (ref_) {
      (void)ref_->cycle(cmd, ref_fb_);
      for (std::size_t j = 0; j < 6; ++j) {
        const hal::DriveFeedback& now = fb_.drive[j];
        const hal::DriveFeedback& was = before.drive[j];
        if (now.sequence == was.sequence + 1) {
          ++fresh[j];
          if (!sameValues(now, ref_fb_.drive[j])) ++corrupted[j];  // not what the drive sent
        } else if (now.sequence == was.sequence) {
          ++held[j];
          if (!sameValues(now, was)) ++corrupted[j];  // held, but changed
        } else {
          ++corrupted[j];
        }
      }
    }
    ++k_;
    return s;
  }
  void steps(int n) {
    for (int i = 0; i < n; ++i) (void)step();
  }
  // Cycles until `events` has at least `count` entries or `timeout_s` of wall time passed;
  // whether it has.
  bool stepUntilEvents(std::size_t count, double timeout_s = kArrival_s) {
    return stepUntil([&] { return events.size() >= count; }, timeout_s);
  }
  // Cycles until done() holds (checked before each cycle) or `timeout_s` of wall time passed;
  // whether it held. For what arrives by the vcan's and the drive servers' own timing (frames of
  // another socket or process, the answers of a drive the master did not wait for): a number of
  // cycles is no bound for that. The timeout is generous and never the thing asserted.
  template <class Done>
  bool stepUntil(Done done, double timeout_s = kArrival_s) {
    const std::int64_t until = tdvdc_hil::now_ns(CLOCK_MONOTONIC) + static_cast<std::int64_t>(timeout_s * 1e9);
    for (;;) {
      if (done()) return true;
      if (tdvdc_hil::now_ns(CLOCK_MONOTONIC) >= until) return false;
      (void)step();
    }
  }
  static constexpr double kArrival_s = 10.0;
  void stepFor(double wall_s) {
    const std::int64_t until = tdvdc_hil::now_ns(CLOCK_MONOTONIC) + static_cast<std::int64_t>(wall_s * 1e9);
    while (tdvdc_hil::now_ns(CLOCK_MONOTONIC) < until) (void)step();
  }

  hal::SocketCanBus& bus() { return *bus_; }
  const sim::CanDriveServer& server(int i) const { return *servers_[static_cast<std::size_t>(i)]; }
  const hal::BusFeedback& feedback() const { return fb_; }
  int cycles() const { return k_; }
  std::uint64_t statusCount(hal::CycleStatus s) const { return statuses_[static_cast<std::size_t>(s)]; }
  double secondsSinceStart() const { return static_cast<double>(tdvdc_hil::now_ns(CLOCK_MONOTONIC) - t0_ns_) * 1e-9; }
  std::uint64_t totalCorrupted() const {
    std::uint64_t n = 0;
    for (auto c : corrupted) n += c;
    return n;
  }

  std::vector<TakenEvent> events;
  std::array<std::uint64_t, 6> fresh{};
  std::array<std::uint64_t, 6> held{};
  std::array<std::uint64_t, 6> corrupted{};

 private:
  static sim::SimOptions simOptions() {
    sim::SimOptions o = sim::SimOptions::realistic();
    o.transport_delay_cycles = 1;
    return o;
  }

  RigOptions o_;
  fw::RobotModel model_;
  fw::JointVec g_;
  std::vector<std::unique_ptr<sim::SimulatedDrives>> drives_;
  std::vector<std::unique_ptr<sim::CanDriveServer>> servers_;
  std::vector<std::thread> threads_;
  std::atomic<bool> stop_{false};
  std::unique_ptr<hal::SocketCanBus> bus_;
  std::unique_ptr<sim::SimulatedDrives> ref_drives_;
  std::unique_ptr<sim::Cia402LoopbackBus> ref_;
  hal::BusFeedback fb_;
  hal::BusFeedback ref_fb_;
  std::array<std::uint64_t, 3> statuses_{};
  int k_ = 0;
  std::int64_t t0_ns_ = 0;
};

// The events of `code`, as the list of joints (0-based), in order.
std::vector<int> jointsOf(const std::vector<TakenEvent>& ev, FaultCode code) {
  std::vector<int> out;
  for (const TakenEvent& e : ev) {
    if (e.event.code == code) out.push_back(e.event.joint);
  }
  return out;
}

std::string describe(const std::vector<TakenEvent>& ev) {
  std::string s;
  for (const TakenEvent& e : ev) {
    s += std::string(fw::faultName(e.event.code)) + " j" + std::to_string(e.event.joint) + " @" + std::to_string(e.step) + "; ";
  }
  return s.empty() ? "none" : s;
}

const std::vector<int> kVcan0{0, 1, 2};
const std::vector<int> kVcan1{3, 4, 5};
const std::vector<int> kAll{0, 1, 2, 3, 4, 5};

class SocketCanFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* i : {"vcan0", "vcan1"}) {
      const std::string why = tdvdc_hil::why_no_vcan(i);
      ASSERT_EQ(why, "") << why << " (this test needs vcan0 and vcan1: run_on_vcan.sh --vcan 2)";
    }
  }
};

TEST_F(SocketCanFaults, TheBusCodesAreSafeStopsAndErrorPassiveAWarning) {
  // What the mode machine does with each code the master raises (fault_codes.hpp, mode_machine.cpp).
  for (FaultCode c : {FaultCode::kBusOff, FaultCode::kLinkDown, FaultCode::kTransmitDropped, FaultCode::kNodeIdConflict,
                      FaultCode::kUnexpectedBootUp, FaultCode::kHeartbeatTimeout}) {
    EXPECT_EQ(fw::faultReaction(c), fw::FaultReaction::kSafeStop) << fw::faultName(c);
  }
  EXPECT_EQ(fw::faultReaction(FaultCode::kBusErrorPassive), fw::FaultReaction::kNone);
  for (FaultCode c : {FaultCode::kBusOff, FaultCode::kLinkDown, FaultCode::kNodeIdConflict, FaultCode::kUnexpectedBootUp,
                      FaultCode::kHeartbeatTimeout}) {
    EXPECT_TRUE(fw::makesUnobservable(c)) << fw::faultName(c);
  }
}

TEST_F(SocketCanFaults, AFaultFreeRunRaisesNothingAndPublishesExactlyWhatTheDrivesSent) {
  Rig rig(RigOptions{});
  rig.steps(1000);
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kOk), 1000u);
  EXPECT_TRUE(rig.events.empty()) << describe(rig.events);
  EXPECT_EQ(rig.totalCorrupted(), 0u);
  for (std::size_t j = 0; j < 6; ++j) EXPECT_EQ(rig.fresh[j], 1000u) << "drive " << j;
  const hal::SocketCanCounters& c = rig.bus().counters(0);
  EXPECT_EQ(c.bad_frames + c.rx_late + c.duplicate_tpdos + c.conflicting_tpdos + c.withheld_samples + c.error_frames +
                c.link_errors + c.tx_dropped + c.rx_overflows + c.unexpected_bootups + c.heartbeat_timeouts,
            0u);
  EXPECT_GT(c.heartbeats, 0u);
  std::int64_t max_age = 0;
  for (int j = 0; j < 6; ++j) max_age = std::max(max_age, rig.bus().driveCounters(j).max_heartbeat_age_ns);
  EXPECT_LT(max_age, static_cast<std::int64_t>(2e9)) << "the consumer timeout";
  std::printf("[ faults ] fault-free: %d cycles in %.2f s, %llu heartbeats, oldest heartbeat %.1f ms (producer 100 ms)\n",
              rig.cycles(), rig.secondsSinceStart(), static_cast<unsigned long long>(c.heartbeats),
              static_cast<double>(max_age) * 1e-6);
}

TEST_F(SocketCanFaults, ErrorFramesRaiseOnTheJointsOfTheirInterfaceOnlyOncePerEpisode) {
  Rig rig(RigOptions{true});
  Injector vcan1("vcan1");
  rig.steps(10);
  // Warning: counted, no event.
  ASSERT_TRUE(vcan1.cansend("20000004#0008000000000000"));  // CAN_ERR_CRTL, TX warning
  rig.steps(2);
  EXPECT_EQ(rig.bus().counters(1).error_warning, 1u);
  EXPECT_EQ(rig.bus().interfaceState(1).bus, hal::CanBusState::kErrorWarning);
  EXPECT_TRUE(rig.events.empty()) << describe(rig.events);
  // Error-passive twice: one bus_error_passive on each joint of vcan1.
  ASSERT_TRUE(vcan1.cansend("20000004#0010000000000000"));   // RX passive
  rig.steps(2);
  ASSERT_TRUE(vcan1.send("20000204#0020000000008805"));     // TX passive, with the counters (CAN_ERR_CNT)
  rig.steps(2);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kBusErrorPassive), kVcan1) << describe(rig.events);
  EXPECT_EQ(rig.bus().counters(1).error_passive, 2u);
  EXPECT_EQ(rig.bus().interfaceState(1).bus, hal::CanBusState::kErrorPassive);
  EXPECT_EQ(rig.bus().interfaceState(1).tx_error_count, 0x88);
  EXPECT_EQ(rig.bus().interfaceState(1).rx_error_count, 0x05);
  // Back to error active, then passive again: a new episode, raised again.
  ASSERT_TRUE(vcan1.send("20000004#0040000000000000"));
  rig.steps(2);
  EXPECT_EQ(rig.bus().interfaceState(1).bus, hal::CanBusState::kErrorActive);
  ASSERT_TRUE(vcan1.send("20000004#0010000000000000"));
  rig.steps(2);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kBusErrorPassive), (std::vector<int>{3, 4, 5, 3, 4, 5}));
  const std::size_t before = rig.events.size();
  // Bus-off twice: one bus_off on each joint of vcan1; the cycle is partial, never kBusError, and
  // vcan0's drives go on answering.
  const std::uint32_t seq0 = rig.feedback().drive[0].sequence;
  ASSERT_TRUE(vcan1.cansend("20000040#0000000000000000"));
  ASSERT_TRUE(vcan1.send("20000040#0000000000000000"));
  // The master reads them before the SYNC and does not wait for vcan1's drives; on vcan (no real
  // bus-off) their answers come all the same, and the first valid one ends the bus-off state.
  rig.steps(1);
  EXPECT_EQ(rig.feedback().drive[0].sequence, seq0 + 1);
  std::vector<TakenEvent> after(rig.events.begin() + static_cast<long>(before), rig.events.end());
  EXPECT_EQ(jointsOf(after, FaultCode::kBusOff), kVcan1) << describe(after);
  EXPECT_EQ(after.size(), 3u) << describe(after);
  EXPECT_EQ(rig.bus().counters(1).bus_off, 2u);
  EXPECT_EQ(rig.bus().counters(0).error_frames, 0u) << "vcan0 saw none of it";
  // The drives on vcan1 still answer (vcan has no real bus-off): their next valid TPDO ends the
  // bus-off state; CAN_ERR_RESTARTED is counted; a new bus-off is a new outage. The master does
  // not wait for those answers, so they come when vcan1's server gets to them: waited for.
  ASSERT_TRUE(rig.stepUntil([&] { return rig.bus().interfaceState(1).bus == hal::CanBusState::kErrorActive; }))
      << "no valid TPDO of vcan1's drives ended its bus-off within " << Rig::kArrival_s << " s (state "
      << static_cast<int>(rig.bus().interfaceState(1).bus) << ")";
  ASSERT_TRUE(vcan1.cansend("20000100#0000000000000000"));
  rig.steps(2);
  EXPECT_EQ(rig.bus().counters(1).restarts, 1u);
  ASSERT_TRUE(vcan1.cansend("20000040#0000000000000000"));
  rig.steps(2);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kBusOff), (std::vector<int>{3, 4, 5, 3, 4, 5})) << describe(rig.events);
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kBusError), 0u);
  EXPECT_EQ(rig.bus().stats().bus_error_cycles, 0u);
  for (const TakenEvent& e : rig.events) {
    EXPECT_TRUE(e.event.code == FaultCode::kBusErrorPassive || e.event.code == FaultCode::kBusOff) << describe(rig.events);
    EXPECT_EQ(e.event.cycle, static_cast<std::uint64_t>(e.step + 1)) << "stamped with the cycle that found it";
  }
}

TEST_F(SocketCanFaults, LinkDownRaisesOnceOnItsJointsAndTheOtherInterfaceRunsOn) {
  RigOptions o{true};
  o.heartbeat_timeout_s = 1.0;
  Rig rig(o);
  rig.steps(20);
  const hal::BusFeedback up = rig.feedback();
  ASSERT_TRUE(shell("ip link set vcan1 down"));
  rig.steps(5);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kLinkDown), kVcan1) << describe(rig.events);
  EXPECT_FALSE(rig.bus().interfaceState(1).link_up);
  // Down for longer than the heartbeat consumer timeout: still link_down only (its cause).
  const std::uint32_t seq0 = rig.feedback().drive[0].sequence;
  const int k0 = rig.cycles();
  rig.stepFor(1.3);
  EXPECT_EQ(rig.events.size(), 3u) << describe(rig.events);
  EXPECT_EQ(rig.feedback().drive[0].sequence, seq0 + static_cast<std::uint32_t>(rig.cycles() - k0)) << "vcan0 runs on";
  for (std::size_t j = 3; j < 6; ++j) {
    EXPECT_TRUE(sameValues(rig.feedback().drive[j], up.drive[j])) << "the last sample of drive " << j << " is held";
    EXPECT_LE(rig.feedback().drive[j].sequence, up.drive[j].sequence + 1);
  }
  EXPECT_GT(rig.bus().counters(1).link_errors, 0u);
  EXPECT_EQ(rig.bus().counters(1).link_down, 1u);
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kBusError), 0u);
  // Up again: the link is up at the next frame sent. The drive server on vcan1 ended on the
  // ENETDOWN it read, so its drives are silent: after the consumer timeout, heartbeat_timeout.
  ASSERT_TRUE(shell("ip link set vcan1 up"));
  rig.steps(2);
  EXPECT_TRUE(rig.bus().interfaceState(1).link_up);
  ASSERT_TRUE(rig.stepUntilEvents(6)) << "no heartbeat_timeout of vcan1's drives within " << Rig::kArrival_s
                                        << " s: " << describe(rig.events);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kHeartbeatTimeout), kVcan1) << describe(rig.events);
  rig.steps(10);
  EXPECT_EQ(rig.events.size(), 6u) << describe(rig.events);
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kBusError), 0u);
}

TEST_F(SocketCanFaults, TransmitDropsRaiseTransmitDroppedOnlyPastTheThreshold) {
  Rig rig(RigOptions{true});
  EXPECT_EQ(rig.bus().config().tx_drop_fault_cycles, 3);
  rig.steps(10);
  // A transmit queue that takes nothing: every send on vcan1 fails with ENOBUFS.
  const char* drop = "tc qdisc add dev vcan1 root pfifo limit 0";
  const char* undrop = "tc qdisc del dev vcan1 root";
  ASSERT_TRUE(shell(drop));
  rig.steps(2);  // below the threshold: counted only
  ASSERT_TRUE(shell(undrop));
  rig.steps(3);
  EXPECT_GE(rig.bus().counters(1).tx_dropped, 2u * 4u) << "3 RPDO1 + SYNC per cycle";
  EXPECT_EQ(rig.bus().counters(0).tx_dropped, 0u);
  EXPECT_TRUE(rig.events.empty()) << describe(rig.events);
  EXPECT_EQ(rig.bus().interfaceState(1).tx_drop_cycles, 0);
  ASSERT_TRUE(shell(drop));
  const std::uint32_t seq0 = rig.feedback().drive[0].sequence;
  rig.steps(8);  // 3 and more: raised once
  EXPECT_EQ(rig.feedback().drive[0].sequence, seq0 + 8) << "vcan0 runs on";
  EXPECT_GE(rig.bus().interfaceState(1).tx_drop_cycles, 8);
  ASSERT_TRUE(shell(undrop));
  rig.steps(3);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kTransmitDropped), kVcan1) << describe(rig.events);
  EXPECT_EQ(rig.events.size(), 3u) << describe(rig.events);
  EXPECT_EQ(rig.bus().counters(1).tx_drop_faults, 1u);
  EXPECT_EQ(rig.bus().interfaceState(1).tx_drop_cycles, 0);
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kBusError), 0u);
}

TEST_F(SocketCanFaults, TheHeartbeatConsumerTimesOutPerDriveOncePerSilence) {
  // vcan1's server sends its heartbeats at NMT start, then not for 30 s.
  RigOptions o{true};
  o.heartbeat_vcan1_s = 30.0;
  o.heartbeat_timeout_s = 0.5;
  Rig rig(o);
  const std::int64_t heard_ns = rig.bus().lastHeartbeat_ns(3);  // drive 4's operational heartbeat, in start()
  ASSERT_GT(heard_ns, 0);
  ASSERT_TRUE(rig.stepUntilEvents(3)) << "no heartbeat_timeout within " << Rig::kArrival_s << " s: " << describe(rig.events);
  const double at_s = static_cast<double>(tdvdc_hil::now_ns(CLOCK_MONOTONIC) - heard_ns) * 1e-9;
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kHeartbeatTimeout), kVcan1) << describe(rig.events);
  EXPECT_GE(at_s, 0.5) << "not before the consumer timeout";
  rig.steps(20);
  EXPECT_EQ(rig.events.size(), 3u) << describe(rig.events);
  // Drive 4 heard again (its heartbeat, injected): it is re-armed and times out again alone.
  Injector vcan1("vcan1");
  ASSERT_TRUE(vcan1.send("704#05"));
  rig.steps(2);
  ASSERT_TRUE(rig.stepUntilEvents(4)) << "drive 4 re-armed by its heartbeat did not time out again within "
                                      << Rig::kArrival_s << " s: " << describe(rig.events);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kHeartbeatTimeout), (std::vector<int>{3, 4, 5, 3})) << describe(rig.events);
  EXPECT_EQ(rig.bus().driveCounters(3).heartbeat_timeouts, 2u);
  EXPECT_EQ(rig.bus().driveCounters(0).heartbeat_timeouts, 0u);
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kOk), static_cast<std::uint64_t>(rig.cycles())) << "the PDOs flow";
  std::printf("[ faults ] heartbeat_timeout raised %.3f s after the drive's last heartbeat (consumer timeout 0.5 s)\n", at_s);
}

TEST_F(SocketCanFaults, AnUnexpectedBootUpIsRaisedOnItsJointPerOccurrence) {
  Rig rig(RigOptions{});
  Injector vcan0("vcan0");
  rig.steps(10);
  ASSERT_TRUE(vcan0.cansend("703#00"));
  rig.steps(5);
  ASSERT_TRUE(vcan0.send("703#00"));
  rig.steps(5);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kUnexpectedBootUp), (std::vector<int>{2, 2})) << describe(rig.events);
  EXPECT_EQ(rig.events.size(), 2u);
  EXPECT_EQ(rig.bus().driveCounters(2).unexpected_bootups, 2u);
  EXPECT_EQ(rig.totalCorrupted(), 0u);
}

TEST_F(SocketCanFaults, ASecondNodeWithADrivesIdRaisesNodeIdConflictAndNoCorruptSampleIsPublished) {
  Rig rig(RigOptions{});
  rig.steps(20);  // enabled: a withheld sample no longer changes the enable handshake
  {
    SecondNode impostor("vcan0", 3);
    rig.steps(300);
    EXPECT_GT(impostor.answers(), 250u);
  }
  rig.steps(20);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kNodeIdConflict), (std::vector<int>{2})) << describe(rig.events);
  EXPECT_EQ(rig.events.size(), 1u) << describe(rig.events);
  EXPECT_EQ(rig.totalCorrupted(), 0u) << "drive 3: " << rig.corrupted[2];
  const hal::SocketCanDriveCounters& d = rig.bus().driveCounters(2);
  EXPECT_GT(d.conflicting_tpdos, 250u);
  for (std::size_t j : {0u, 1u, 3u, 4u, 5u}) EXPECT_EQ(rig.held[j], 0u) << "drive " << j << " is not touched";
  EXPECT_EQ(rig.held[2], d.withheld_samples);
  std::printf("[ faults ] second node on node 3: %llu conflicting TPDOs, %llu of 340 samples withheld, "
              "%llu published (all the drive's own), node_id_conflict at cycle %d\n",
              static_cast<unsigned long long>(d.conflicting_tpdos), static_cast<unsigned long long>(d.withheld_samples),
              static_cast<unsigned long long>(rig.fresh[2]), rig.events.empty() ? -1 : rig.events[0].step);
}

// Bad traffic, one kind after another, injected between cycles (deterministic): each counted and
// ignored, and the published feedback always exactly what the drives sent.
TEST_F(SocketCanFaults, BadFramesBetweenCyclesAreCountedAndIgnored) {
  Rig rig(RigOptions{});
  Injector vcan0("vcan0");
  Capture tpdo1_of_2("vcan0", 0x182);
  Capture tpdo2_of_2("vcan0", 0x282);
  const auto run = [&](int n) {
    for (int i = 0; i < n; ++i) {
      tpdo1_of_2.discard();
      tpdo2_of_2.discard();
      ASSERT_EQ(rig.step(), hal::CycleStatus::kOk) << "cycle " << rig.cycles();
      tpdo1_of_2.drain();
      tpdo2_of_2.drain();
    }
  };
  const hal::SocketCanCounters& c = rig.bus().counters(0);
  run(20);
  // Wrong DLC (cansend): TPDO1, TPDO2, heartbeat, EMCY of our drives.
  for (const char* f : {"182#11", "282#0102030405060708", "702#0505", "082#00"}) ASSERT_TRUE(vcan0.cansend(f));
  run(2);
  EXPECT_EQ(c.wrong_dlc, 4u);
  EXPECT_EQ(c.bad_frames, 4u);
  // Out of range (cansend): heartbeat states 0x42 and 0x85 (toggle bit), a statusword in no state.
  for (const char* f : {"702#42", "702#85", "182#010000000000"}) ASSERT_TRUE(vcan0.cansend(f));
  run(2);
  EXPECT_EQ(c.out_of_range, 3u);
  EXPECT_EQ(c.bad_frames, 7u);
  // Unknown identifiers (cansend): a node that is not ours, a foreign object, a 29-bit frame with
  // our 11 bits, a remote request for our TPDO1: the kernel's filter never gives them to us.
  const std::uint64_t received = c.frames_received;
  const std::uint64_t heartbeats = c.heartbeats;
  for (const char* f : {"187#370000000000", "123#DEADBEEF", "00000182#370000000000", "182#R6"}) ASSERT_TRUE(vcan0.cansend(f));
  run(2);
  EXPECT_EQ(c.bad_frames, 7u);
  EXPECT_EQ(c.frames_received - received, 2u * 12u + (c.heartbeats - heartbeats)) << "only the drives' frames reach us";
  // Error frame of a warning (cansend): counted.
  ASSERT_TRUE(vcan0.cansend("20000004#0004000000000000"));
  run(2);
  EXPECT_EQ(c.error_warning, 1u);
  // A duplicate (our sender): the drive's last TPDO1, again, before the next SYNC.
  ASSERT_FALSE(tpdo1_of_2.frames.empty());
  ASSERT_TRUE(vcan0.send(tpdo1_of_2.frames.back()));
  run(2);
  EXPECT_EQ(c.duplicate_tpdos, 1u);
  // Stale (our sender): a TPDO1 of 10 or more SYNCs ago; out of order: an older TPDO2, then an
  // older TPDO1 still. Each differs from what the drive sent for the last SYNC (at this encoder
  // resolution a slow joint's frame can repeat itself: that would be a duplicate). One SYNC of
  // conflict evidence each time, never 3 within 100 SYNCs: no event.
  const auto older = [](const Capture& cap, std::size_t age) {
    const std::vector<c4::CanFrame>& v = cap.frames;
    EXPECT_GT(v.size(), age + 1);
    for (std::size_t i = v.size() - 1 - age; i-- > 0;) {
      if (!c4::sameFrame(v[i], v.back())) return v[i];
    }
    ADD_FAILURE() << "no older frame differs from the last";
    return v.back();
  };
  const auto stale = [&] { ASSERT_TRUE(vcan0.send(older(tpdo1_of_2, 10))); };
  const auto out_of_order = [&] {
    ASSERT_TRUE(vcan0.send(older(tpdo2_of_2, 5)));
    ASSERT_TRUE(vcan0.send(older(tpdo1_of_2, 30)));
  };
  stale();
  run(110);
  out_of_order();
  run(110);
  stale();
  run(10);
  EXPECT_EQ(c.conflicting_tpdos, 4u) << "duplicates " << c.duplicate_tpdos << ", late " << c.rx_late;
  EXPECT_EQ(c.duplicate_tpdos, 1u);
  EXPECT_TRUE(rig.events.empty()) << describe(rig.events);
  // Three SYNCs of it within 100: the node-ID conflict on joint 2.
  stale();
  run(1);
  out_of_order();
  run(1);
  stale();
  run(3);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kNodeIdConflict), (std::vector<int>{1})) << describe(rig.events);
  EXPECT_EQ(rig.events.size(), 1u);
  EXPECT_EQ(c.withheld_samples, 0u) << "all came between cycles: no sample was in doubt";
  EXPECT_EQ(c.rx_late, 0u);
  EXPECT_EQ(rig.totalCorrupted(), 0u);
  for (std::size_t j = 0; j < 6; ++j) EXPECT_EQ(rig.held[j], 0u);
}

// can-utils' cangen at full rate while the master and the drives run: a foreign identifier is
// ignored (the filter; the pair stays identical to the reference cycle by cycle), a drive's own
// identifier is a node-ID conflict on that joint, and no sample the flood wrote is published.
TEST_F(SocketCanFaults, AFloodAtFullRateNeverCorruptsTheFeedback) {
  RigOptions o;
  o.reply_timeout_s = 2.0;
  Rig rig(o);
  rig.steps(20);
  const auto t0 = std::chrono::steady_clock::now();
  rig.steps(200);
  const double quiet_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / 200.0;
  double foreign_ms = 0.0;
  {
    Background flood({"cangen", "vcan0", "-g", "0", "-i", "-I", "123", "-L", "8"});
    const auto t1 = std::chrono::steady_clock::now();
    rig.steps(200);
    foreign_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count() / 200.0;
    EXPECT_TRUE(flood.stop()) << "cangen ended by itself";
  }
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kOk), 420u);
  EXPECT_TRUE(rig.events.empty()) << describe(rig.events);
  EXPECT_EQ(rig.totalCorrupted(), 0u);
  EXPECT_EQ(rig.bus().counters(0).bad_frames, 0u) << "filtered by the kernel";
  {
    Background flood({"cangen", "vcan0", "-g", "0", "-i", "-I", "183", "-L", "6"});
    rig.steps(200);
    EXPECT_TRUE(flood.stop()) << "cangen ended by itself";
  }
  rig.steps(20);
  EXPECT_EQ(jointsOf(rig.events, FaultCode::kNodeIdConflict), (std::vector<int>{2})) << describe(rig.events);
  EXPECT_EQ(rig.events.size(), 1u) << describe(rig.events);
  // Under this flood the master's receive queue overflows (rx_overflows): some of every drive's
  // answers are lost (held samples, kPartial), none is replaced.
  EXPECT_EQ(rig.totalCorrupted(), 0u) << "drive 3: " << rig.corrupted[2];
  const hal::SocketCanCounters& c = rig.bus().counters(0);
  std::uint64_t held_others = 0;
  for (std::size_t j : {0u, 1u, 3u, 4u, 5u}) held_others += rig.held[j];
  if (held_others > 0) {
    EXPECT_GT(c.rx_overflows, 0u) << "held samples of other drives without a lost frame";
  }
  std::printf("[ faults ] cycle %.2f ms quiet, %.2f ms under a foreign flood (cangen -g 0 -I 123); flood of 183: "
              "%llu bad (random statusword), %llu conflicting, %llu late, %llu samples of drive 3 withheld of 200, "
              "%llu kernel receive-queue drops (%llu samples of the other drives held)\n",
              quiet_ms, foreign_ms, static_cast<unsigned long long>(c.bad_frames),
              static_cast<unsigned long long>(c.conflicting_tpdos), static_cast<unsigned long long>(c.rx_late),
              static_cast<unsigned long long>(rig.held[2]), static_cast<unsigned long long>(c.rx_overflows),
              static_cast<unsigned long long>(held_others));
}

// A late reply (docs/socketcan.md, "Late replies"): drive 3's answers to one SYNC held past the
// reply timeout, (a) until just before its answers to the next SYNC (as a TPDO that lost
// arbitration to that SYNC: both sets then arrive in the next cycle's wait), (b) 0.7 s, arriving
// while the master is between cycles, before it sends the next SYNC. Each: that cycle is kPartial
// with drive 3's sample held, the late set is counted (late_replies) and never published, the
// next cycle's sample is the drive's answer to its own SYNC (the reference's), no twin, no event.
TEST_F(SocketCanFaults, ALateReplyIsCountedAndNeverTakenAsTheNextCyclesAnswer) {
  RigOptions o;
  o.sync_overflow = 240;
  o.reply_delays = {sim::CanReplyDelay{2, 11, 30.0}, sim::CanReplyDelay{2, 23, 0.7}};  // rounds 11, 23: cycles 10, 22
  Rig rig(o);
  rig.steps(10);
  EXPECT_EQ(rig.step(), hal::CycleStatus::kPartial) << "cycle 10: drive 3's reply held";
  EXPECT_EQ(rig.held[2], 1u);
  EXPECT_EQ(rig.step(), hal::CycleStatus::kOk) << "cycle 11: both sets of drive 3, the second published";
  EXPECT_EQ(rig.bus().driveCounters(2).late_replies, 1u);
  EXPECT_EQ(rig.bus().counters(0).rx_late, 0u) << "(a) came after the next SYNC";
  rig.steps(10);
  Capture tpdo1_of_3("vcan0", 0x183);
  Capture tpdo2_of_3("vcan0", 0x283);
  EXPECT_EQ(rig.step(), hal::CycleStatus::kPartial) << "cycle 22: drive 3's reply held 0.7 s";
  // The held set comes when the server sends it, by its own clock: the next SYNC goes out once
  // both frames are on the bus (the kernel hands a frame to every socket in the same pass, so the
  // master has them queued then), not after a guessed sleep.
  const std::int64_t until = tdvdc_hil::now_ns(CLOCK_MONOTONIC) + static_cast<std::int64_t>(Rig::kArrival_s * 1e9);
  for (;;) {
    tpdo1_of_3.drain();
    tpdo2_of_3.drain();
    if (!tpdo1_of_3.frames.empty() && !tpdo2_of_3.frames.empty()) break;
    ASSERT_LT(tdvdc_hil::now_ns(CLOCK_MONOTONIC), until) << "drive 3's held reply to cycle 22 (TPDO1 "
        << tpdo1_of_3.frames.size() << ", TPDO2 " << tpdo2_of_3.frames.size() << " seen) did not come within "
        << Rig::kArrival_s << " s";
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(tpdo1_of_3.frames.size(), 1u);
  EXPECT_EQ(tpdo2_of_3.frames.size(), 1u);
  EXPECT_EQ(rig.step(), hal::CycleStatus::kOk) << "cycle 23";
  rig.steps(5);
  const hal::SocketCanCounters& c = rig.bus().counters(0);
  const hal::SocketCanDriveCounters& d = rig.bus().driveCounters(2);
  EXPECT_EQ(d.late_replies, 2u);
  EXPECT_EQ(c.late_replies, 2u);
  EXPECT_EQ(d.rx_late, 2u) << "(b): its TPDO1 and TPDO2, read before the next SYNC";
  EXPECT_EQ(c.duplicate_tpdos + c.conflicting_tpdos + c.withheld_samples, 0u) << "a late reply is not a twin";
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kPartial), 2u);
  EXPECT_EQ(rig.statusCount(hal::CycleStatus::kOk), static_cast<std::uint64_t>(rig.cycles() - 2));
  EXPECT_EQ(rig.held[2], 2u);
  EXPECT_EQ(rig.totalCorrupted(), 0u) << "a late set published as the next cycle's sample";
  EXPECT_TRUE(rig.events.empty()) << describe(rig.events);
  EXPECT_EQ(rig.server(0).counters().delayed_frames, 4u);
  EXPECT_EQ(rig.server(0).counters().sync_counter_errors, 0u);
  for (std::size_t j : {0u, 1u, 3u, 4u, 5u}) EXPECT_EQ(rig.held[j], 0u) << "drive " << j + 1;
  std::printf("[ faults ] late replies of drive 3: %llu (%llu frames read before the next SYNC); %d cycles, "
              "%llu fresh and %llu held samples of drive 3, 0 corrupted\n",
              static_cast<unsigned long long>(d.late_replies), static_cast<unsigned long long>(d.rx_late), rig.cycles(),
              static_cast<unsigned long long>(rig.fresh[2]), static_cast<unsigned long long>(rig.held[2]));
}

}  // namespace
}  // namespace tdvdc
