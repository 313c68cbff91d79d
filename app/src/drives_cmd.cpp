#include "drives_cmd.hpp"

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <stdexcept>

#include "config/config_error.hpp"
#include "firmware_loop.hpp"
#include "tdvdc/hal/posix_util.hpp"

namespace tdvdc::app {

namespace {

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free);
extern "C" void onStopSignal(int) { g_stop.store(true); }  // a lock-free store: async-signal-safe

}  // namespace

sim::CanDriveServerConfig driveServerConfig(const config::RunConfig& c) {
  if (c.bus.backend != config::BusBackend::kSocketCan) {
    throw config::ConfigError(c.source_path + ": bus.backend: got '" + toString(c.bus.backend) +
                              "'; tdvdc drives serves a socketcan run file's drives (allowed: backend socketcan)");
  }
  sim::CanDriveServerConfig sc;
  sc.interfaces.clear();
  for (const config::BusInterfaceConfig& i : c.bus.interfaces) sc.interfaces.push_back(sim::CanDriveInterface{i.name, i.fd});
  sc.drives = cia402DriveConfig(c.bus, c.firmware.period_s);
  sc.heartbeat_period_s = c.bus.drive_heartbeat_s;
  sc.return_on_nmt_stop = true;
  sc.sync_overflow = static_cast<std::uint8_t>(c.bus.sync_overflow);
  sc.master_heartbeat_timeout_s = c.bus.drive_consumer_timeout_s;  // the drives consume the master's heartbeat
  return sc;
}

int serveDrives(const config::RunConfig& c, std::uint64_t max_syncs) {
  sim::CanDriveServerConfig sc = driveServerConfig(c);
  sc.max_syncs = max_syncs;
  const std::unique_ptr<sim::SimulatedDrives> drives = makeSimulatedDrives(c.scenario(), c.controller, true);
  sim::CanDriveServer server(*drives, sc);  // throws naming the interface

  g_stop.store(false);
  void (*prev_int)(int) = std::signal(SIGINT, onStopSignal);
  void (*prev_term)(int) = std::signal(SIGTERM, onStopSignal);
  std::printf("drives: serving scenario %s, 6 drives (", c.scenario_name.c_str());
  for (std::size_t j = 0; j < hal::kMaxDrives; ++j) {
    std::printf("%snode %u on %s", j == 0 ? "" : ", ", static_cast<unsigned>(sc.drives.nodes[j]),
                sc.interfaces[sc.drives.interface[j]].name.c_str());
  }
  std::printf("), lockstep (one plant step per SYNC round)%s%s; until SIGINT / SIGTERM or NMT stop\n",
              sc.drives.bus_time.enabled ? ", bus time (the interfaces' bit rates)" : "",
              sc.drives.layout == hal::cia402::BusLayout::kFdAggregate ? ", CAN FD aggregate layout" : "");
  for (const sim::FaultSpec& f : drives->options().faults) {
    if (!sim::isBusOnly(f.kind)) continue;
    std::printf("drives: bus fault %s on joint %d at cycle %lld\n", sim::toString(f.kind), f.joint,
                static_cast<long long>(sim::faultStartCycle(f, drives->periodSeconds())));
  }
  std::fflush(stdout);
  const auto t0 = std::chrono::steady_clock::now();
  const bool ok = server.serve(g_stop);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::signal(SIGINT, prev_int == SIG_ERR ? SIG_DFL : prev_int);
  std::signal(SIGTERM, prev_term == SIG_ERR ? SIG_DFL : prev_term);

  const sim::CanDriveServerCounters& k = server.counters();
  const char* why = !ok                                                          ? "socket error"
                    : g_stop.load()                                              ? "signal"
                    : max_syncs != 0 && k.syncs >= max_syncs                     ? "--cycles reached"
                    : k.links_set_down + k.links_lost >= sc.interfaces.size()    ? "every interface down"
                                                                                 : "NMT stop";
  std::printf("drives: stopped (%s) after %.3f s: %llu SYNCs served (= plant steps), %llu RPDOs, %llu NMT, "
              "%llu frames received, %llu sent, %llu dropped, %llu bad, %llu late (bus time)\n",
              why, wall, static_cast<unsigned long long>(k.syncs), static_cast<unsigned long long>(k.rpdos),
              static_cast<unsigned long long>(k.nmt), static_cast<unsigned long long>(k.frames_received),
              static_cast<unsigned long long>(k.frames_sent), static_cast<unsigned long long>(k.tx_dropped),
              static_cast<unsigned long long>(k.bad_frames), static_cast<unsigned long long>(k.late_frames));
  if (k.heartbeats_stopped + k.drive_resets + k.links_set_down + k.link_errors + k.links_lost > 0) {
    const std::string link_error = k.link_errors == 0 ? "" : ", setting a link down failed: " + hal::errnoText(k.link_errno);
    std::printf("drives: bus faults: %llu heartbeats stopped, %llu drive resets, %llu links set down, %llu links lost%s\n",
                static_cast<unsigned long long>(k.heartbeats_stopped), static_cast<unsigned long long>(k.drive_resets),
                static_cast<unsigned long long>(k.links_set_down), static_cast<unsigned long long>(k.links_lost),
                link_error.c_str());
  }
  // The SYNC counter (bus.sync_overflow) and the drives' consumer of the master's heartbeat.
  std::printf("drives: sync_overflow %u, sync_counter_errors %llu, last SYNC counter %u; master heartbeat consumer %.3f s: "
              "%llu timeouts, %llu drives braked\n",
              static_cast<unsigned>(sc.sync_overflow), static_cast<unsigned long long>(k.sync_counter_errors),
              static_cast<unsigned>(k.last_sync_counter), sc.master_heartbeat_timeout_s,
              static_cast<unsigned long long>(k.master_heartbeat_timeouts),
              static_cast<unsigned long long>(k.heartbeat_fault_reactions));
  const fw::TimingStats& si = server.syncInterval();
  std::printf("drives: SYNC to SYNC (the master's whole cycle) [us]: p50 %.0f, p99 %.0f, max %.0f over %llu intervals\n",
              static_cast<double>(si.percentile_ns(50)) * 1e-3, static_cast<double>(si.percentile_ns(99)) * 1e-3,
              static_cast<double>(si.max_ns()) * 1e-3, static_cast<unsigned long long>(si.count()));
  return ok ? 0 : 1;
}

int printBudget(const config::DeviceConfig& c) {
  if (c.bus.interfaces.empty()) {
    throw config::ConfigError(c.source_path + ": bus.interfaces: none declared; tdvdc budget needs the bus section's interfaces and drives");
  }
  return hal::budget::runBudget(config::budgetInputs(c), c.bus.warn_load, stdout);
}

}  // namespace tdvdc::app
