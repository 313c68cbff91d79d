// HIL plumbing check: raw SocketCAN on a real vcan (run it under tests/hil/run_on_vcan.sh, which
// gives native vcan or User-mode Linux; docs/hil.md). Everything the CiA 402 backend will rely on:
// two raw sockets on vcan0, CAN FD frames, non-blocking I/O, error frames, receive filters, kernel
// receive timestamps and their clock, and ENOBUFS / EAGAIN on a stalled bus, counted, not retried.
// Outside vcan every test FAILS (never skips) saying why.
#include <gtest/gtest.h>

#include <linux/can/error.h>
#include <linux/errqueue.h>
#include <linux/net_tstamp.h>
#include <sys/socket.h>

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>

#include "socketcan_test_util.hpp"

namespace {

using tdvdc_hil::Fd;
using tdvdc_hil::errno_text;
using tdvdc_hil::now_ns;
using tdvdc_hil::to_ns;

constexpr const char* kIf = "vcan0";

struct Received {
  canfd_frame frame{};
  ssize_t bytes = 0;                  // CAN_MTU (classic) or CANFD_MTU (FD)
  std::optional<timespec> tstamping;  // SCM_TIMESTAMPING, software stamp (ts[0])
  std::optional<timespec> tstampns;   // SCM_TIMESTAMPNS
};

// One frame within timeout_ms, with whatever kernel timestamps the socket asked for; nullopt on
// timeout. Failures of recvmsg itself are test failures. The default is for a frame that must
// come: generous, since a loaded User-mode Linux guest stalls for a while now and then; a frame
// that must not come is waited for briefly, by the caller.
constexpr int kArrival_ms = 10000;
std::optional<Received> receive(int fd, int timeout_ms = kArrival_ms) {
  if (!tdvdc_hil::wait_readable(fd, timeout_ms)) return std::nullopt;
  Received r;
  iovec iov{&r.frame, sizeof r.frame};
  alignas(cmsghdr) std::array<char, 512> control{};
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control.data();
  msg.msg_controllen = control.size();
  r.bytes = ::recvmsg(fd, &msg, 0);
  if (r.bytes < 0) {
    ADD_FAILURE() << "recvmsg: " << errno_text(errno);
    return std::nullopt;
  }
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPING) {
      scm_timestamping ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      r.tstamping = ts.ts[0];
    } else if (c->cmsg_type == SCM_TIMESTAMPNS) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      r.tstampns = ts;
    }
  }
  return r;
}

can_frame classic(canid_t id, std::initializer_list<std::uint8_t> data) {
  can_frame f{};
  f.can_id = id;
  f.len = static_cast<std::uint8_t>(data.size());
  std::copy(data.begin(), data.end(), f.data);
  return f;
}

canfd_frame fd_frame(canid_t id, std::uint8_t len, std::uint8_t first) {
  canfd_frame f{};
  f.can_id = id;
  f.len = len;
  f.flags = CANFD_BRS;
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(first + i);
  return f;
}

// tc, for the stalled-bus case: a "plug" qdisc holds every frame sent on vcan0 (nothing on the
// bus acknowledges them) until released. Needs CAP_NET_ADMIN, which run_on_vcan.sh gives (root
// in a private network namespace, or root inside User-mode Linux).
bool tc(const std::string& args) {
  const std::string cmd = "tc qdisc " + args + " 2>&1";
  const int rc = std::system(cmd.c_str());
  if (rc != 0) ADD_FAILURE() << "'" << cmd << "' failed (status " << rc << "): needs iproute2 and root on the vcan's network namespace";
  return rc == 0;
}
// A fresh plug qdisc (a new one starts plugged; "replace" on a released one would stay released).
bool plug(int limit_bytes) {
  (void)std::system("tc qdisc del dev vcan0 root 2>/dev/null");
  return tc("add dev vcan0 root plug limit " + std::to_string(limit_bytes));
}

class Vcan : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = tdvdc_hil::why_no_vcan(kIf);
    ASSERT_TRUE(why.empty()) << why;
    a_ = open(why_);
    ASSERT_TRUE(a_.ok()) << why_;
    b_ = open(why_);
    ASSERT_TRUE(b_.ok()) << why_;
  }
  Fd open(std::string& why, tdvdc_hil::OpenOptions o = {}) { return tdvdc_hil::open_raw(kIf, why, o); }

  std::string why_;
  Fd a_, b_;  // both with CAN FD frames on, non-blocking
};

TEST_F(Vcan, ClassicAndFdFramesGoFromOneSocketToTheOther) {
  const can_frame c = classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF});
  ASSERT_EQ(::write(a_.get(), &c, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);
  const canfd_frame f = fd_frame(0x124, 12, 0x11);
  ASSERT_EQ(::write(a_.get(), &f, CANFD_MTU), static_cast<ssize_t>(CANFD_MTU)) << errno_text(errno);

  auto r1 = receive(b_.get());
  ASSERT_TRUE(r1) << "no classic frame within 1 s";
  EXPECT_EQ(r1->bytes, static_cast<ssize_t>(CAN_MTU));  // a classic frame stays classic on an FD socket
  EXPECT_EQ(r1->frame.can_id, 0x123u);
  EXPECT_EQ(r1->frame.len, 4);
  EXPECT_EQ(std::memcmp(r1->frame.data, c.data, 4), 0);

  auto r2 = receive(b_.get());
  ASSERT_TRUE(r2) << "no CAN FD frame within 1 s";
  EXPECT_EQ(r2->bytes, static_cast<ssize_t>(CANFD_MTU));
  EXPECT_EQ(r2->frame.can_id, 0x124u);
  EXPECT_EQ(r2->frame.len, 12);
  EXPECT_TRUE(r2->frame.flags & CANFD_BRS);
  EXPECT_EQ(std::memcmp(r2->frame.data, f.data, 12), 0);

  // Non-blocking: nothing more to read is EAGAIN at once, and the sender does not get its own
  // frames back (CAN_RAW_RECV_OWN_MSGS is off by default).
  canfd_frame none{};
  EXPECT_EQ(::read(b_.get(), &none, sizeof none), -1);
  EXPECT_EQ(errno, EAGAIN) << errno_text(errno);
  EXPECT_EQ(::read(a_.get(), &none, sizeof none), -1);
  EXPECT_EQ(errno, EAGAIN) << errno_text(errno);
}

TEST_F(Vcan, SocketWithoutFdFramesNeitherSendsNorReceivesFd) {
  Fd classic_only = open(why_, {.fd_frames = false, .nonblocking = true});
  ASSERT_TRUE(classic_only.ok()) << why_;
  const canfd_frame f = fd_frame(0x130, 16, 0);
  EXPECT_EQ(::write(classic_only.get(), &f, CANFD_MTU), -1);
  EXPECT_EQ(errno, EINVAL) << errno_text(errno);

  ASSERT_EQ(::write(a_.get(), &f, CANFD_MTU), static_cast<ssize_t>(CANFD_MTU)) << errno_text(errno);
  const can_frame c = classic(0x131, {1});
  ASSERT_EQ(::write(a_.get(), &c, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);
  auto r = receive(classic_only.get());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->frame.can_id, 0x131u) << "the FD frame must not reach a socket without CAN_RAW_FD_FRAMES";
  EXPECT_FALSE(receive(classic_only.get(), 50));
}

TEST_F(Vcan, ReceiveFilterPassesOnlyMatchingIds) {
  // Accept 0x200..0x20F only (id/mask, standard frames only: CAN_EFF_FLAG in the mask).
  const can_filter filt{0x200, 0x7F0 | CAN_EFF_FLAG | CAN_RTR_FLAG};
  ASSERT_EQ(::setsockopt(b_.get(), SOL_CAN_RAW, CAN_RAW_FILTER, &filt, sizeof filt), 0) << errno_text(errno);
  for (canid_t id : {0x123u, 0x200u, 0x1FFu, 0x20Fu, 0x210u, 0x200u | CAN_EFF_FLAG}) {
    const can_frame c = classic(id, {static_cast<std::uint8_t>(id)});
    ASSERT_EQ(::write(a_.get(), &c, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);
  }
  auto r1 = receive(b_.get());
  auto r2 = receive(b_.get());
  ASSERT_TRUE(r1 && r2);
  EXPECT_EQ(r1->frame.can_id, 0x200u);
  EXPECT_EQ(r2->frame.can_id, 0x20Fu);
  EXPECT_FALSE(receive(b_.get(), 50)) << "a frame outside the filter got through";
}

TEST_F(Vcan, ErrorFramesReachOnlySocketsThatAskForThem) {
  // Error frames are off unless asked for (CAN_RAW_ERR_FILTER). vcan never makes one itself (no
  // bus, no error counters), but a test can inject one: a frame with CAN_ERR_FLAG is delivered
  // like a received error frame. That is how HIL tests fake bus-off on vcan.
  const can_err_mask_t mask = CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_ACK;
  ASSERT_EQ(::setsockopt(b_.get(), SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask), 0) << errno_text(errno);
  can_err_mask_t got = 0;
  socklen_t len = sizeof got;
  ASSERT_EQ(::getsockopt(b_.get(), SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &got, &len), 0) << errno_text(errno);
  EXPECT_EQ(got, mask);
  Fd no_errors = open(why_);
  ASSERT_TRUE(no_errors.ok()) << why_;

  can_frame busoff{};
  busoff.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  busoff.len = CAN_ERR_DLC;
  ASSERT_EQ(::write(a_.get(), &busoff, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);
  can_frame other{};
  other.can_id = CAN_ERR_FLAG | CAN_ERR_LOSTARB;  // not in b's mask
  other.len = CAN_ERR_DLC;
  ASSERT_EQ(::write(a_.get(), &other, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);

  auto r = receive(b_.get());
  ASSERT_TRUE(r) << "the injected bus-off error frame did not arrive";
  EXPECT_EQ(r->frame.can_id, CAN_ERR_FLAG | CAN_ERR_BUSOFF);
  EXPECT_FALSE(receive(b_.get(), 50)) << "an error class outside CAN_RAW_ERR_FILTER got through";
  EXPECT_FALSE(receive(no_errors.get(), 50)) << "error frame reached a socket without CAN_RAW_ERR_FILTER";
}

// The kernel's receive timestamp (SO_TIMESTAMPING software RX and SO_TIMESTAMPNS) is on
// CLOCK_REALTIME, not CLOCK_MONOTONIC: it lies between CLOCK_REALTIME read before the send and
// after the receive. A loop on CLOCK_MONOTONIC must map it (offset = realtime - monotonic, read
// together), and the mapping jumps when the wall clock is set (NTP step, settimeofday).
TEST_F(Vcan, KernelReceiveTimestampsAreOnClockRealtime) {
  const int tsflags = SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE;
  ASSERT_EQ(::setsockopt(b_.get(), SOL_SOCKET, SO_TIMESTAMPING, &tsflags, sizeof tsflags), 0) << errno_text(errno);
  Fd c = open(why_);
  ASSERT_TRUE(c.ok()) << why_;
  const int on = 1;
  ASSERT_EQ(::setsockopt(c.get(), SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on), 0) << errno_text(errno);

  for (int i = 0; i < 20; ++i) {
    const std::int64_t rt0 = now_ns(CLOCK_REALTIME);
    const std::int64_t mono0 = now_ns(CLOCK_MONOTONIC);
    const can_frame f = classic(0x300, {static_cast<std::uint8_t>(i)});
    ASSERT_EQ(::write(a_.get(), &f, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);
    auto rb = receive(b_.get());
    auto rc = receive(c.get());
    const std::int64_t rt1 = now_ns(CLOCK_REALTIME);
    const std::int64_t mono1 = now_ns(CLOCK_MONOTONIC);
    ASSERT_TRUE(rb && rc);
    ASSERT_TRUE(rb->tstamping) << "no SCM_TIMESTAMPING with SOF_TIMESTAMPING_RX_SOFTWARE";
    ASSERT_TRUE(rc->tstampns) << "no SCM_TIMESTAMPNS with SO_TIMESTAMPNS";
    const std::int64_t t1 = to_ns(*rb->tstamping), t2 = to_ns(*rc->tstampns);
    EXPECT_LE(rt0, t1);
    EXPECT_LE(t1, rt1);
    EXPECT_LE(rt0, t2);
    EXPECT_LE(t2, rt1);
    // Both sockets got the same skb: the same stamp.
    EXPECT_EQ(t1, t2);
    // And not CLOCK_MONOTONIC (whose offset to CLOCK_REALTIME is decades here).
    ASSERT_GT(rt0 - mono0, 1'000'000'000) << "CLOCK_REALTIME within 1 s of CLOCK_MONOTONIC: cannot tell the clocks apart";
    EXPECT_FALSE(t1 >= mono0 && t1 <= mono1);
    if (i == 19) {
      std::printf("receive timestamp on CLOCK_REALTIME: send->stamp %.1f us, stamp->read %.1f us\n",
                  static_cast<double>(t1 - rt0) / 1e3, static_cast<double>(rt1 - t1) / 1e3);
    }
  }
}

// On a stalled bus (nothing acknowledges: drives unpowered, cable off) a real CAN driver stops its
// queue; frames pile up in the qdisc until it is full (ENOBUFS) or the socket's send buffer is
// (EAGAIN on a non-blocking socket). vcan never stalls by itself, so a "plug" qdisc plays the
// stalled bus. The sender counts the failures and drops the frame: no retry.
TEST_F(Vcan, StalledBusGivesEnobufsWhenTheQueueIsFullAndEagainWhenTheSendBufferIs) {
  struct Cleanup {
    ~Cleanup() { (void)std::system("tc qdisc del dev vcan0 root 2>/dev/null"); }
  } cleanup;

  // (1) Queue full: the plug holds 10 classic frames (its limit is in bytes, 16 per classic frame).
  ASSERT_TRUE(plug(160));
  int sent = 0, enobufs = 0, other = 0;
  for (int i = 0; i < 25; ++i) {
    const can_frame f = classic(0x400, {static_cast<std::uint8_t>(i)});
    if (::write(a_.get(), &f, CAN_MTU) == static_cast<ssize_t>(CAN_MTU)) {
      ++sent;
    } else if (errno == ENOBUFS) {
      ++enobufs;  // counted, the frame dropped, the next one goes out: no retry
    } else {
      ++other;
      ADD_FAILURE() << "write on a stalled bus: " << errno_text(errno);
    }
  }
  std::printf("stalled bus, plug limit 10 frames: %d sent, %d ENOBUFS\n", sent, enobufs);
  EXPECT_EQ(sent, 10);
  EXPECT_EQ(enobufs, 15);
  EXPECT_EQ(other, 0);
  // The receiver got exactly the frames the queue took (vcan without echo=1 loops a frame back to
  // local sockets when it is queued; a dropped one reaches nobody). Released, the bus takes frames again.
  ASSERT_TRUE(tc("change dev vcan0 root plug release_indefinite"));
  int got = 0;
  while (got < 10) {
    const auto r = receive(b_.get());
    if (!r) break;
    if (r->frame.can_id == 0x400) ++got;
  }
  EXPECT_EQ(got, 10) << "of the 10 frames queued before the stall ended, these came within " << kArrival_ms << " ms each";
  while (auto r = receive(b_.get(), 200)) {
    if (r->frame.can_id == 0x400) ++got;
  }
  EXPECT_EQ(got, 10) << "more than the queue took";
  const can_frame after = classic(0x401, {1});
  EXPECT_EQ(::write(a_.get(), &after, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);

  // (2) Send buffer full: a large qdisc, the smallest send buffer (the kernel's minimum, a few
  // frames' worth of skbs).
  ASSERT_TRUE(plug(1000000));
  Fd small = open(why_);
  ASSERT_TRUE(small.ok()) << why_;
  const int zero = 0;
  ASSERT_EQ(::setsockopt(small.get(), SOL_SOCKET, SO_SNDBUF, &zero, sizeof zero), 0) << errno_text(errno);
  int sndbuf = 0;
  socklen_t len = sizeof sndbuf;
  ASSERT_EQ(::getsockopt(small.get(), SOL_SOCKET, SO_SNDBUF, &sndbuf, &len), 0);
  int ok = 0, eagain = 0;
  other = 0;
  for (int i = 0; i < 200; ++i) {
    const can_frame f = classic(0x402, {static_cast<std::uint8_t>(i)});
    if (::write(small.get(), &f, CAN_MTU) == static_cast<ssize_t>(CAN_MTU)) {
      ++ok;
    } else if (errno == EAGAIN) {
      ++eagain;  // counted, not retried
    } else {
      ++other;
      ADD_FAILURE() << "write with a full send buffer: " << errno_text(errno);
    }
  }
  std::printf("stalled bus, SO_SNDBUF %d bytes: %d sent, %d EAGAIN\n", sndbuf, ok, eagain);
  EXPECT_GT(ok, 0);
  EXPECT_GT(eagain, 0);
  EXPECT_EQ(ok + eagain, 200);
  EXPECT_EQ(other, 0);
  ASSERT_TRUE(tc("change dev vcan0 root plug release_indefinite"));
  // Once the queue drains the socket is writable again (POLLOUT).
  pollfd p{small.get(), POLLOUT, 0};
  EXPECT_EQ(::poll(&p, 1, kArrival_ms), 1) << "not writable again within " << kArrival_ms << " ms of the release";
  EXPECT_EQ(::write(small.get(), &after, CAN_MTU), static_cast<ssize_t>(CAN_MTU)) << errno_text(errno);
}

}  // namespace
