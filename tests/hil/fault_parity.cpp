// HIL (ctest hil_fault_parity, under run_on_vcan.sh): every fault kind injected over the bus is
// detected by the same detector, with the same latency in cycles, and handled the same (the same
// mode sequence) as in process (issue 11, "Faults"). For each kind x joint, the run file's
// scenario with that one fault runs twice, both in simulated time through the executive
// (app::RtRun on a hal::SimClock, as `tdvdc run --simulated-cycles`):
//   in process   backend sim, codec cia402 (sim::Cia402LoopbackBus)
//   over the bus backend socketcan (hal::SocketCanBus) against sim::CanDriveServer (a thread,
//                its own sockets, as `tdvdc drives`) on the run file's vcans, lockstep
// and the first confirmed fault (code, joint, cycle) and the mode sequence are compared. The
// bus-only kinds (heartbeat_stop, link_down, drive_reset) have no in-process peer: their rows
// show the bus's detection, checked against the code the master must raise. Prints the table
// (and writes it as Markdown with --markdown FILE); exits 1 on any mismatch. docs/socketcan.md,
// "The fault parity table".
//
// usage: fault_parity RUNFILE [--joints 4,5,6] [--kinds k1,k2|all] [--at-s 0.3] [--after 30]
//                     [--max-after 3000] [--max-after-heartbeat 10000] [--detector-d]
//                     [--in-process-only] [--markdown FILE]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "config/run_file.hpp"
#include "hil_runs.hpp"
#include "tdvdc/firmware/fault_codes.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"

namespace {

using namespace tdvdc;
using tdvdc_hil::Outcome;
using tdvdc_hil::runCase;
using tdvdc_hil::runOverBus;
using tdvdc_hil::modesText;

struct Case {
  sim::FaultKind kind = sim::FaultKind::kActuatorDeadReported;
  int joint = 4;
  // The code the master must raise for a bus-only kind (no in-process peer to compare with).
  fw::FaultCode expect = fw::FaultCode::kNone;
};

sim::FaultKind kindOf(const std::string& name) {
  for (sim::FaultKind k : {sim::FaultKind::kActuatorDeadReported, sim::FaultKind::kActuatorDeadSilent,
                           sim::FaultKind::kDriveSilent, sim::FaultKind::kEncoderFrozen, sim::FaultKind::kTorqueCapped,
                           sim::FaultKind::kDriveTrip, sim::FaultKind::kDriveNotEnabled, sim::FaultKind::kBusOff,
                           sim::FaultKind::kEmcy, sim::FaultKind::kHeartbeatStop, sim::FaultKind::kLinkDown,
                           sim::FaultKind::kDriveReset}) {
    if (name == sim::toString(k)) return k;
  }
  throw std::invalid_argument("--kinds: unknown kind '" + name + "'");
}

// The interface index of a joint (1-based) in the run file's bus section.
int interfaceOf(const config::RunConfig& c, int joint) { return c.bus.drives[static_cast<std::size_t>(joint - 1)].interface; }

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string x;
  while (std::getline(in, x, ',')) {
    if (!x.empty()) out.push_back(x);
  }
  return out;
}

std::string codeText(const Outcome& o) {
  if (!o.ran) return "error";
  if (o.code == fw::FaultCode::kNone) return "none";
  char b[64];
  std::snprintf(b, sizeof b, "%s 0x%03x", fw::faultName(o.code), static_cast<unsigned>(o.code));
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s RUNFILE [--joints 4,5,6] [--kinds k1,k2|all] [--at-s 0.3] [--after 30] "
                         "[--max-after 3000] [--max-after-heartbeat 10000] [--detector-d] [--in-process-only] [--markdown FILE]\n", argv[0]);
    return 2;
  }
  const std::string run_file = argv[1];
  std::vector<int> joints{4, 5, 6};
  std::vector<std::string> kinds = {"actuator_dead_reported", "actuator_dead_silent", "drive_silent", "encoder_frozen",
                                    "torque_capped", "drive_trip", "drive_not_enabled", "emcy", "bus_off",
                                    "heartbeat_stop", "drive_reset", "link_down"};
  double at_s = 0.3;
  long after = 30;
  long max_after = 3000;
  // The master judges heartbeats by the wall clock (bus.heartbeat.consumer_timeout_s): in
  // lockstep under UML that is hundreds of cycles.
  long max_after_heartbeat = 10000;
  bool in_process_only = false;
  bool detector_d = false;
  std::string markdown;
  for (int a = 2; a < argc; ++a) {
    const std::string k = argv[a];
    const auto value = [&]() -> std::string {
      if (a + 1 >= argc) throw std::invalid_argument(k + ": missing value");
      return argv[++a];
    };
    if (k == "--joints") {
      joints.clear();
      for (const std::string& j : split(value())) joints.push_back(std::stoi(j));
    } else if (k == "--kinds") {
      const std::string v = value();
      if (v != "all") kinds = split(v);
    } else if (k == "--at-s") {
      at_s = std::stod(value());
    } else if (k == "--after") {
      after = std::stol(value());
    } else if (k == "--max-after") {
      max_after = std::stol(value());
    } else if (k == "--max-after-heartbeat") {
      max_after_heartbeat = std::stol(value());
    } else if (k == "--detector-d") {
      detector_d = true;
    } else if (k == "--in-process-only") {
      in_process_only = true;
    } else if (k == "--markdown") {
      markdown = value();
    } else {
      std::fprintf(stderr, "fault_parity: unknown option %s\n", k.c_str());
      return 2;
    }
  }

  const config::RunConfig base = config::loadRunConfig(run_file);
  const double period_s = base.firmware.period_s;
  std::vector<Case> cases;
  for (const std::string& name : kinds) {
    const sim::FaultKind kind = kindOf(name);
    // Whole-bus and whole-interface kinds: one row (bus_off: the whole bus; link_down: the
    // first listed joint's interface).
    const bool one_row = kind == sim::FaultKind::kBusOff || kind == sim::FaultKind::kLinkDown;
    for (int j : joints) {
      Case c;
      c.kind = kind;
      c.joint = j;
      if (kind == sim::FaultKind::kHeartbeatStop) c.expect = fw::FaultCode::kHeartbeatTimeout;
      if (kind == sim::FaultKind::kDriveReset) c.expect = fw::FaultCode::kUnexpectedBootUp;
      if (kind == sim::FaultKind::kLinkDown) c.expect = fw::FaultCode::kLinkDown;
      cases.push_back(c);
      if (one_row) break;
    }
  }

  const long fault_cycle = static_cast<long>(std::llround(at_s / period_s));
  std::printf("fault_parity: %s, scenario %s, %zu cases, fault at %.3f s (cycle %ld), runs end %ld cycles after the first "
              "confirmed fault (at most %ld after the fault); detector d %s\n",
              run_file.c_str(), base.scenario_name.c_str(), cases.size(), at_s, fault_cycle, after, max_after,
              detector_d || base.firmware.monitor.actuator_effectiveness ? "on" : "off (the scenario's)");
  std::fflush(stdout);

  struct Row {
    Case c;
    Outcome in, bus;
    bool ok = true;
    std::string why;
    std::string note;  // bus-only: the first confirmed fault when it is another one
  };
  std::vector<Row> rows;
  const auto t_all = std::chrono::steady_clock::now();
  for (const Case& k : cases) {
    Row r;
    r.c = k;
    config::RunConfig c = base;
    if (detector_d) c.firmware.monitor.actuator_effectiveness = true;  // detector d with its probe
    sim::FaultSpec f;
    f.joint = k.joint;
    f.kind = k.kind;
    f.at_s = at_s;
    if (k.kind == sim::FaultKind::kTorqueCapped) f.torque_fraction = 0.3;
    if (k.kind == sim::FaultKind::kEmcy) f.error_code = 0x2310;  // CiA 402: continuous over-current
    c.faults = {f};
    const long limit = fault_cycle + (k.kind == sim::FaultKind::kHeartbeatStop ? max_after_heartbeat : max_after);
    const bool bus_only = sim::isBusOnly(k.kind);
    long n_bus = limit;
    long after_bus = after;
    if (!bus_only) {
      config::RunConfig ci = c;
      config::overrideBus(ci, config::BusBackend::kSim, config::BusCodec::kCia402);
      r.in = runCase(ci, limit, after);
      n_bus = r.in.cycles;  // the same number of cycles over the bus
      after_bus = -1;
    }
    if (!in_process_only) r.bus = runOverBus(c, n_bus, after_bus);
    // Judge.
    const auto fail = [&](const std::string& why) {
      r.ok = false;
      r.why += (r.why.empty() ? "" : "; ") + why;
    };
    if (!bus_only && !r.in.ran) fail("in process: " + r.in.error);
    if (!in_process_only && !r.bus.ran) fail("over the bus: " + r.bus.error);
    if (!bus_only && !in_process_only && r.in.ran && r.bus.ran) {
      if (r.in.code != r.bus.code || r.in.joint != r.bus.joint) fail("a different first fault");
      if (r.in.detect_cycle != r.bus.detect_cycle) fail("a different detection cycle");
      if (r.in.modes != r.bus.modes) fail("a different mode sequence");
    }
    if (bus_only && !in_process_only && r.bus.ran) {
      // The master's own code for it must be confirmed on the joint (on a joint of the
      // interface, for link_down), whatever else the same cycle confirms first.
      const tdvdc_hil::Confirmed* hit = nullptr;
      for (const tdvdc_hil::Confirmed& x : r.bus.faults) {
        const bool joint_ok = k.kind == sim::FaultKind::kLinkDown ? interfaceOf(base, x.joint) == interfaceOf(base, k.joint)
                                                                   : x.joint == k.joint;
        if (x.code == k.expect && joint_ok) {
          hit = &x;
          break;
        }
      }
      if (hit == nullptr) {
        fail(std::string("expected ") + fw::faultName(k.expect) + " (needs the master's bus fault events)");
      } else {
        const tdvdc_hil::Confirmed& first = r.bus.faults[0];
        if (first.code != hit->code || first.joint != hit->joint) {
          char b[160];
          std::snprintf(b, sizeof b, "first %s 0x%03x on joint %d at latency %ld", fw::faultName(first.code),
                        static_cast<unsigned>(first.code), first.joint, first.cycle - fault_cycle);
          r.note = b;
        }
        r.bus.code = hit->code;
        r.bus.joint = hit->joint;
        r.bus.detect_cycle = hit->cycle;
      }
      if (!r.bus.faults.empty() && r.bus.faults[0].cycle < fault_cycle) fail("confirmed before the fault");
    }
    if (!bus_only && r.in.ran && r.in.detect_cycle >= 0 && r.in.detect_cycle < fault_cycle) fail("confirmed before the fault (in process)");
    const Outcome& shown = bus_only ? r.bus : r.in;
    std::printf("  %-22s j%d  in process: %-34s %6s  | bus: %-34s %6s  %6.1f s  %s%s\n", sim::toString(k.kind), k.joint,
                bus_only ? "(bus only)" : codeText(r.in).c_str(),
                bus_only || r.in.detect_cycle < 0 ? "-" : std::to_string(r.in.detect_cycle - fault_cycle).c_str(),
                in_process_only ? "(not run)" : codeText(r.bus).c_str(),
                in_process_only || r.bus.detect_cycle < 0 ? "-" : std::to_string(r.bus.detect_cycle - fault_cycle).c_str(),
                r.bus.wall_s, r.ok ? "ok" : "MISMATCH: ", r.why.c_str());
    std::printf("      modes %s%s%s%s%s\n", modesText(shown).c_str(), shown.also.empty() ? "" : "; also ", shown.also.c_str(),
                r.note.empty() ? "" : "; ", r.note.c_str());
    if (!r.ok && !bus_only && !in_process_only) {
      std::printf("      bus modes %s; bus also %s\n", modesText(r.bus).c_str(), r.bus.also.c_str());
    }
    std::fflush(stdout);
    rows.push_back(r);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_all).count();

  // The table (Markdown), as docs/socketcan.md shows it.
  std::ostringstream t;
  t << "| kind | joint | first confirmed fault | detector | latency in process [cycles] | latency over the bus [cycles] | reaction (modes, cycles after the fault) | same |\n";
  t << "|---|---|---|---|---|---|---|---|\n";
  int mismatches = 0;
  for (const Row& r : rows) {
    const bool bus_only = sim::isBusOnly(r.c.kind);
    const Outcome& shown = bus_only || !r.bus.ran ? r.bus : r.in;
    const Outcome& primary = bus_only ? r.bus : r.in;
    std::string joint = std::to_string(r.c.joint);
    if (r.c.kind == sim::FaultKind::kBusOff) joint = "all";
    if (r.c.kind == sim::FaultKind::kLinkDown) joint = std::to_string(r.c.joint) + "'s interface";
    // The monitor's detector letter; the master's own findings (takeEvents) have none.
    std::string det = primary.code == fw::FaultCode::kNone ? "-" : fw::faultDetector(primary.code);
    if (primary.code != fw::FaultCode::kNone && det == "-") det = "master";
    const auto lat = [&](const Outcome& o, bool na, const char* why) -> std::string {
      if (na) return why;
      if (!o.ran) return "not run";
      return o.detect_cycle < 0 ? "none" : std::to_string(o.detect_cycle - fault_cycle);
    };
    std::string code = codeText(primary);
    if (primary.code != fw::FaultCode::kNone) code += ", joint " + std::to_string(primary.joint);
    if (!r.note.empty()) code += " (" + r.note + ")";
    t << "| " << sim::toString(r.c.kind) << " | " << joint << " | " << code << " | " << det << " | "
      << lat(r.in, bus_only, "(bus only)") << " | " << lat(r.bus, in_process_only, "not run") << " | "
      << tdvdc_hil::modesFrom(shown.ran ? shown : primary, fault_cycle) << " | "
      << (r.ok ? (bus_only ? "bus only: as expected" : "yes") : "NO: " + r.why) << " |\n";
    if (!r.ok) ++mismatches;
  }
  std::printf("\n%s\n", t.str().c_str());
  std::printf("fault_parity: %zu cases, %d mismatches, %.1f s wall\n", rows.size(), mismatches, wall);
  if (!markdown.empty()) {
    std::ofstream(markdown) << t.str();
  }
  if (mismatches > 0) {
    std::printf("fault_parity: FAILED\n");
    return 1;
  }
  std::printf("fault_parity: PASSED\n");
  return 0;
}
