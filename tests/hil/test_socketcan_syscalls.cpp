// HIL (ctest hil_socketcan_syscalls, under run_on_vcan.sh): hal::SocketCanBus::cycle, the
// real-time path of the SocketCAN master, makes only the send / receive system calls and
// allocates nothing (issue 11: "a system-call test with an allow-list"). docs/hil.md.
//
// The master runs in a forked child, so that a seccomp filter installed there filters the
// master's calls only; the simulated CiA 402 drive server (sim::CanDriveServer) serves it on vcan0
// from a thread of the parent. The child sets up and boots the drives (start(), allowed to do
// anything), runs the CiA 402 enable handshake, then installs a filter that allows
//   sendto (glibc's send() on x86-64 and arm64), recvmsg, ppoll,
//   clock_gettime only where it is a real system call (a probe decides: under User-mode Linux the
//   vDSO's clock_gettime makes the system call; on a normal kernel it never enters the kernel),
//   exit, exit_group, rt_sigreturn (the harness's own way out),
// and traps everything else (SECCOMP_RET_TRAP: SIGSYS, whose handler reports the call's number
// through shared memory and ends the child). Then it runs kCycles cycles under the filter with an
// allocation counter armed: the master's heartbeat falls due many times (period 5 ms), the drives'
// heartbeats arrive (10 ms), one drive trips (EMCY + fault statusword) and is reset by a
// fault-reset edge (EMCY 0000), so every branch of the receive path and the commander runs.
#include <gtest/gtest.h>

#include <linux/filter.h>
#include <linux/seccomp.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstddef>
#include <cstdio>
#include <thread>

#include "alloc_counter.hpp"
#include "socketcan_test_util.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

namespace c4 = hal::cia402;

constexpr int kWarmupCycles = 20;   // the enable handshake (3 hops) and a few steady cycles
constexpr int kCycles = 2000;       // under the filter
constexpr int kTripAt = 300;        // drive 2 trips (server side, cycles from the start)
constexpr int kResetFrom = 700;     // fault reset requested for 5 cycles (a rising edge of bit 7)
constexpr double kMasterHeartbeat_s = 0.005;
constexpr double kDriveHeartbeat_s = 0.01;

// Written by the child, read by the parent after waitpid.
struct Shared {
  long stage;            // 0 set-up, 1 filter installed, 2 cycles done
  long clock_syscall;    // from the probe: clock_gettime is a system call here, allow it
  long trapped;          // the first system call trapped (-1: none)
  long trapped_stage;
  long cycles_ok, cycles_partial, cycles_bus_error;
  long allocations, frees;
  long frames_sent, frames_received, emcy, heartbeats_rx, tx_dropped, bad_frames, rx_late;
  long master_heartbeats;  // frames sent beyond 6 RPDO1 + 1 SYNC per cycle
  long saw_fault, saw_reenabled;
  char setup_error[512];
};
volatile Shared* g_shared = nullptr;

void onSigsys(int, siginfo_t* info, void*) {
  if (g_shared != nullptr && g_shared->trapped < 0) {
    g_shared->trapped = info->si_syscall;
    g_shared->trapped_stage = g_shared->stage;
  }
  syscall(SYS_exit_group, 3);  // allowed by the filter
}

bool installFilter(bool allow_clock_gettime, bool allow_io) {
  // Loads the number, then one ALLOW per listed call, else TRAP.
  std::vector<sock_filter> f;
  f.push_back(BPF_STMT(BPF_LD | BPF_W | BPF_ABS, static_cast<unsigned>(offsetof(seccomp_data, nr))));
  std::vector<unsigned> allowed{SYS_exit_group, SYS_exit, SYS_rt_sigreturn};
  if (allow_io) {
    allowed.insert(allowed.end(), {SYS_sendto, SYS_recvmsg, SYS_ppoll});
#ifdef SYS_send
    allowed.push_back(SYS_send);
#endif
  }
  if (allow_clock_gettime) allowed.push_back(SYS_clock_gettime);
  for (unsigned nr : allowed) {
    f.push_back(BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, nr, 0, 1));
    f.push_back(BPF_STMT(BPF_RET | BPF_K, SECCOMP_RET_ALLOW));
  }
  f.push_back(BPF_STMT(BPF_RET | BPF_K, SECCOMP_RET_TRAP));
  sock_fprog prog{static_cast<unsigned short>(f.size()), f.data()};
  if (prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0) return false;
  return syscall(SYS_seccomp, SECCOMP_SET_MODE_FILTER, 0, &prog) == 0;
}

void* sharedPage() {
  void* p = mmap(nullptr, 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  return p == MAP_FAILED ? nullptr : p;
}

// Does clock_gettime enter the kernel here? A child with a filter that traps everything but the
// exits reads both clocks the master reads. Returns 1 (a system call), 0 (vDSO only), -1 (the
// probe failed).
int clockGettimeIsSyscall() {
  auto* s = static_cast<Shared*>(sharedPage());
  if (s == nullptr) return -1;
  s->stage = 1;
  s->trapped = -1;
  const pid_t pid = fork();
  if (pid == 0) {
    g_shared = s;
    struct sigaction sa {};
    sa.sa_sigaction = onSigsys;
    sa.sa_flags = SA_SIGINFO;
    sigaction(SIGSYS, &sa, nullptr);
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);  // resolve the vDSO symbol before the filter
    if (!installFilter(false, false)) syscall(SYS_exit_group, 4);
    clock_gettime(CLOCK_MONOTONIC, &ts);
    clock_gettime(CLOCK_REALTIME, &ts);
    syscall(SYS_exit_group, 0);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  const int r = !WIFEXITED(status) || WEXITSTATUS(status) == 4 ? -1
                : s->trapped == SYS_clock_gettime              ? 1
                : s->trapped < 0 && WEXITSTATUS(status) == 0   ? 0
                                                               : -1;
  munmap(s, 4096);
  return r;
}

sim::Cia402DriveConfig driveConfig() {
  sim::Cia402DriveConfig c;
  for (std::size_t j = 0; j < 6; ++j) {
    c.scaling[j].counts_per_rev = 1u << 20;
    c.scaling[j].rated_torque_mNm = j < 3 ? 50000 : 10000;
    c.scaling[j].max_torque_permille = j < 3 ? 7000 : 6000;
  }
  return c;
}

// The child: the master. Never returns (exit_group, no atexit handlers, no destructors: the
// filter would trap munmap / close).
// The layout under test (set before the fork; the child inherits it).
c4::BusLayout g_layout = c4::BusLayout::kClassic;
// Per cycle: frames the master sends besides its heartbeat (6 RPDO1 + SYNC, or FD command +
// SYNC) and the answers it reads (TPDO1 + TPDO2 per drive, or one FD feedback).
long framesOutPerCycle() { return g_layout == c4::BusLayout::kFdAggregate ? 2L : 7L; }
long framesInPerCycle() { return g_layout == c4::BusLayout::kFdAggregate ? 1L : 12L; }

[[noreturn]] void runMaster(volatile Shared* s, int ready_fd, const sim::Cia402DriveConfig& dcfg, const fw::JointVec& g) {
  g_shared = s;
  const auto setupFail = [&](const char* what) {
    std::snprintf(const_cast<char*>(s->setup_error), sizeof s->setup_error, "%s", what);
    syscall(SYS_exit_group, 5);
    __builtin_unreachable();
  };
  char byte = 0;
  if (read(ready_fd, &byte, 1) != 1 || byte != 'r') setupFail("the drive server did not come up");
  hal::SocketCanConfig mc;
  mc.interfaces = {hal::SocketCanInterface{"vcan0", g_layout == c4::BusLayout::kFdAggregate}};
  mc.layout = g_layout;
  for (std::size_t j = 0; j < 6; ++j) {
    mc.drives[j].node = dcfg.nodes[j];
    mc.drives[j].scaling = dcfg.scaling[j];
  }
  // Not a timing test: generous, so that a loaded host (UML's round trip reached 0.34 s once at
  // load 7, docs/benchmarks.md) cannot turn a cycle into kPartial.
  mc.reply_timeout_s = 2.0;
  mc.boot_timeout_s = 5.0;
  mc.heartbeat_period_s = kMasterHeartbeat_s;
  auto* bus = new hal::SocketCanBus(mc);  // never freed: the child leaves by exit_group
  auto* fb = new hal::BusFeedback();
  auto* cmd = new hal::BusCommands();
  try {
    bus->start(*fb);
  } catch (const std::exception& e) {
    setupFail(e.what());
  }
  for (int j = 0; j < 6; ++j) {
    cmd->drive[static_cast<std::size_t>(j)].torque_Nm = g[j];
    cmd->drive[static_cast<std::size_t>(j)].enable = true;
  }
  for (int k = 0; k < kWarmupCycles; ++k) (void)bus->cycle(*cmd, *fb);
  for (const auto& d : fb->drive) {
    if (c4::powerState(d.statusword) != c4::PowerState::kOperationEnabled) setupFail("a drive is not enabled after the warm-up");
  }
  const hal::SocketCanCounters before = bus->counters(0);
  struct sigaction sa {};
  sa.sa_sigaction = onSigsys;
  sa.sa_flags = SA_SIGINFO;
  sigaction(SIGSYS, &sa, nullptr);
  if (!installFilter(s->clock_syscall != 0, true)) setupFail("could not install the seccomp filter");
  s->stage = 1;
  const test::CountAllocations counting;  // armed from here on (this thread); on the stack: no allocation
  long ok = 0, partial = 0, bus_error = 0, saw_fault = 0, saw_reenabled = 0;
  for (int k = kWarmupCycles; k < kWarmupCycles + kCycles; ++k) {
    cmd->drive[1].fault_reset = k >= kResetFrom && k < kResetFrom + 5;
    const hal::CycleStatus st = bus->cycle(*cmd, *fb);
    ok += st == hal::CycleStatus::kOk;
    partial += st == hal::CycleStatus::kPartial;
    bus_error += st == hal::CycleStatus::kBusError;
    const c4::PowerState p = c4::powerState(fb->drive[1].statusword);
    if (p == c4::PowerState::kFault) saw_fault = 1;
    if (saw_fault != 0 && k > kResetFrom && p == c4::PowerState::kOperationEnabled) saw_reenabled = 1;
  }
  s->stage = 2;
  s->allocations = counting.allocations();
  s->frees = counting.frees();
  const hal::SocketCanCounters& after = bus->counters(0);
  s->cycles_ok = ok;
  s->cycles_partial = partial;
  s->cycles_bus_error = bus_error;
  s->frames_sent = static_cast<long>(after.frames_sent - before.frames_sent);
  s->frames_received = static_cast<long>(after.frames_received - before.frames_received);
  s->emcy = static_cast<long>(after.emcy - before.emcy);
  s->heartbeats_rx = static_cast<long>(after.heartbeats - before.heartbeats);
  s->tx_dropped = static_cast<long>(after.tx_dropped - before.tx_dropped);
  s->bad_frames = static_cast<long>(after.bad_frames - before.bad_frames);
  s->rx_late = static_cast<long>(after.rx_late - before.rx_late);
  s->master_heartbeats = s->frames_sent - framesOutPerCycle() * kCycles;
  s->saw_fault = saw_fault;
  s->saw_reenabled = saw_reenabled;
  syscall(SYS_exit_group, 0);
  __builtin_unreachable();
}

void checkCycle(c4::BusLayout layout) {
  g_layout = layout;
  const std::string why = tdvdc_hil::why_no_vcan("vcan0");
  ASSERT_EQ(why, "") << why;
  const int clock_syscall = clockGettimeIsSyscall();
  ASSERT_GE(clock_syscall, 0) << "the clock_gettime probe failed (seccomp not available?)";
  std::printf("clock_gettime: %s\n", clock_syscall == 1 ? "a system call here (no working vDSO, e.g. User-mode Linux): allowed"
                                                        : "served by the vDSO, no system call: not allowed");

  const fw::RobotModel model = test::cb3Model();
  const fw::Chain chain = fw::makeChain(model);
  fw::JointVec g;
  fw::gravityTorques(chain, test::loadedPose(), g);
  sim::Cia402DriveConfig dcfg = driveConfig();
  dcfg.layout = layout;

  auto* s = static_cast<Shared*>(sharedPage());
  ASSERT_NE(s, nullptr);
  s->stage = 0;
  s->clock_syscall = clock_syscall;
  s->trapped = -1;
  s->trapped_stage = -1;
  s->setup_error[0] = '\0';
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  // Forked before the server's thread exists: the child is a copy of a single-threaded process.
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(ready[1]);
    runMaster(s, ready[0], dcfg, g);
  }
  close(ready[0]);

  // The parent: the drive server (its own socket, its own process: not filtered).
  sim::SimOptions o = sim::SimOptions::realistic();
  sim::FaultSpec trip;
  trip.joint = 2;
  trip.kind = sim::FaultKind::kDriveTrip;
  trip.at_cycle = kTripAt;
  o.faults.push_back(trip);
  sim::SimulatedDrives drives(model, o);
  drives.setInitialState(test::loadedPose(), fw::JointVec::Zero());
  sim::CanDriveServerConfig sc{"vcan0", layout == c4::BusLayout::kFdAggregate, dcfg, kDriveHeartbeat_s};
  sim::CanDriveServer server(drives, sc);
  std::atomic<bool> stop{false};
  bool served = false;
  std::thread th([&] { served = server.serve(stop); });
  // The child reads EOF (and fails its set-up) if the byte cannot be written.
  const bool sent = write(ready[1], "r", 1) == 1;
  close(ready[1]);
  int status = 0;
  const pid_t w = waitpid(pid, &status, 0);
  stop = true;
  th.join();
  ASSERT_TRUE(sent);
  ASSERT_EQ(w, pid);
  EXPECT_TRUE(served);
  ASSERT_TRUE(WIFEXITED(status)) << "the master child died by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  const int rc = WEXITSTATUS(status);
  ASSERT_NE(rc, 5) << "set-up failed: " << s->setup_error;
  EXPECT_EQ(s->trapped, -1) << "SocketCanBus::cycle made system call number " << s->trapped
                            << " (asm/unistd_64.h), not on the allow-list (stage " << s->trapped_stage << ")";
  ASSERT_EQ(rc, 0);
  EXPECT_EQ(s->stage, 2);
  EXPECT_EQ(s->allocations, 0) << "allocations during " << kCycles << " cycles";
  EXPECT_EQ(s->frees, 0);
  // The window did what it was meant to: every cycle answered, the master's heartbeat was due in
  // some, the drives' heartbeats and both EMCYs (the trip, its reset) came in, nothing dropped.
  EXPECT_EQ(s->cycles_ok, kCycles);
  EXPECT_EQ(s->cycles_partial + s->cycles_bus_error, 0);
  EXPECT_GE(s->master_heartbeats, 1) << "no cycle with the master's heartbeat due";
  EXPECT_GE(s->heartbeats_rx, 1) << "no drive heartbeat received in the window";
  EXPECT_EQ(s->emcy, 2) << "the trip's EMCY and its reset";
  EXPECT_EQ(s->saw_fault, 1);
  EXPECT_EQ(s->saw_reenabled, 1) << "drive 2 back in operation enabled after the fault-reset edge";
  EXPECT_EQ(s->tx_dropped + s->bad_frames + s->rx_late, 0);
  EXPECT_EQ(s->frames_received, framesInPerCycle() * kCycles + s->emcy + s->heartbeats_rx);
  std::printf("layout %s, under the filter: %d cycles, %ld frames sent (%ld master heartbeats), %ld received (%ld drive "
              "heartbeats, %ld EMCY), %ld allocations; drive server: %llu SYNCs\n",
              c4::toString(layout), kCycles, s->frames_sent, s->master_heartbeats, s->frames_received, s->heartbeats_rx, s->emcy,
              s->allocations, static_cast<unsigned long long>(server.counters().syncs));
  munmap(s, 4096);
}

TEST(SocketCanSyscalls, CycleMakesOnlySendReceivePollCallsAndAllocatesNothing) { checkCycle(c4::BusLayout::kClassic); }

// The CAN FD aggregate layout's cycle: one FD command (canfd_frame through the same send), one FD
// feedback per cycle; the same allow-list and no allocation.
TEST(SocketCanSyscalls, TheFdAggregateCycleMakesOnlySendReceivePollCallsAndAllocatesNothing) {
  checkCycle(c4::BusLayout::kFdAggregate);
}

}  // namespace
}  // namespace tdvdc
