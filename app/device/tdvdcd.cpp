// tdvdcd: the program a controller box runs (docs/deployment.md). It reads one device file
// (docs/device_format.md), brings up the CiA 402 drives over SocketCAN, and runs the device loop
// at wall-clock rate until SIGTERM / SIGINT; then it brings the arm to a controlled stop, latched
// at rest (drives disabled, brakes engaged), and exits 0. It links no simulator: firmware, hal and
// the firmware's configuration only (the configure fails otherwise).
//
//   tdvdcd DEVICE_FILE [--cycles N] [--csv F] [--tdlog F]   run (--cycles: a bounded test run)
//   tdvdcd DEVICE_FILE --simulated-cycles N ...              N cycles in simulated time (tests: with
//                                                            lockstep drives, a reproducible run)
//   tdvdcd --check DEVICE_FILE                               validate it, print the resolution
//   exit: 0 ok; 1 the run failed (a stop that did not latch in time, a file not written);
//         2 bad input (usage, a device or model file refused)
#include <cstdio>
#include <exception>
#include <string>

#include "cli.hpp"
#include "config/config_error.hpp"
#include "config/device_file.hpp"
#include "config_print.hpp"
#include "device_loop.hpp"
#include "rt_run.hpp"

namespace tdvdc {
namespace {

int runDevice(const std::string& file, std::uint64_t cycles, std::uint64_t simulated_cycles, const CLI::App& cli,
              const std::string& csv, const std::string& tdlog) {
  config::DeviceConfig device = config::loadDeviceConfig(file);
  for (const std::string& w : device.bus.warnings) std::fprintf(stderr, "%s\n", w.c_str());
  if (cli.count("--csv") > 0) device.telemetry.csv_path = csv;
  if (cli.count("--tdlog") > 0) device.telemetry.tdlog_path = tdlog;
  const double horizon_s = config::pathEndTime_s(device.path);
  const app::LoopFactory make_loop = [&device, horizon_s](const app::DeviceLoopOptions& options, fw::MonotonicClock&) {
    app::DeviceLoopOptions o = options;
    o.horizon_s = horizon_s;
    fw::FirmwareConfig firmware = device.firmware;
    app::applyBusResolution(firmware, device.bus);
    return std::make_unique<app::DeviceLoop>(firmware, device.path, app::makeDeviceBus(device), o);
  };
  app::RealtimeOptions ro;
  ro.cycles = cycles;
  const app::RtRunSummary summary =
      simulated_cycles > 0 ? app::runSimulated(device, make_loop, simulated_cycles) : app::runRealtime(device, make_loop, ro);
  std::fputs(app::formatSummary(summary).c_str(), stdout);
  if (!summary.telemetry_error.empty() || !summary.flight_error.empty()) return app::kExitFailed;
  if (summary.stop_requested && !summary.stopped_at_rest) return app::kExitFailed;
  return app::kExitOk;
}

int run(int argc, char** argv) {
  CLI::App cli("tdvdcd: the TD-VDC controller on its CiA 402 drives over SocketCAN, until SIGTERM / SIGINT", "tdvdcd");
  app::configureApp(cli);
  std::string file, check, csv, tdlog;
  double cycles = 0, simulated_cycles = 0;
  bool version = false;
  cli.add_option("DEVICE_FILE", file, "the device file (docs/device_format.md)")->type_name("");
  cli.add_option("--check", check, "validate a device file completely and print it resolved; exit 0, or 2")->type_name("FILE");
  cli.add_option("--cycles", cycles, "stop after N cycles, 1..1e12 (a bounded test run; default: until SIGTERM / SIGINT)")
      ->type_name("N")
      ->check(app::wholeNumberIn(1, 1e12));
  cli.add_option("--simulated-cycles", simulated_cycles,
                 "run N cycles in simulated time, 1..1e9: the clock advances one period a cycle, no real-time set-up "
                 "(tests; as tdvdc run --simulated-cycles)")
      ->type_name("N")
      ->check(app::wholeNumberIn(1, 1e9))
      ->excludes("--cycles");
  cli.add_option("--csv", csv, "telemetry CSV instead of the device file's telemetry.csv ('' for none)")->type_name("F");
  cli.add_option("--tdlog", tdlog, "binary telemetry log instead of the device file's telemetry.tdlog ('' for none)")->type_name("F");
  cli.add_flag("--version", version, "print the version and the source's git commit");
  cli.footer("Exit codes: 0 ok (stopped at rest, or N cycles done); 1 the run failed (the arm did not latch at rest\n"
             "in time, a file could not be written); 2 bad input (usage, a device or model file refused).\n"
             "docs/deployment.md puts it on a box; docs/cli.md has every option.");
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app::reportParseError(cli, e);
  }
  if (version) {
    std::printf("tdvdcd %s (%s)\n", TDVDC_VERSION, TDVDC_GIT_COMMIT);
    return app::kExitOk;
  }
  if (!check.empty()) {
    if (!file.empty()) throw app::UsageError("give DEVICE_FILE or --check FILE, not both");
    const config::DeviceConfig device = config::loadDeviceConfig(check);
    for (const std::string& w : device.bus.warnings) std::fprintf(stderr, "%s\n", w.c_str());
    app::Printer p(stdout);
    p.comment("tdvdcd --check: " + check + ": a valid device file (docs/device_format.md), resolved with its defaults");
    app::printDevice(p, device);
    return app::kExitOk;
  }
  if (file.empty()) throw app::UsageError("a device file is required (tdvdcd DEVICE_FILE, or tdvdcd --check FILE); --help lists the options");
  return runDevice(file, static_cast<std::uint64_t>(cycles), static_cast<std::uint64_t>(simulated_cycles), cli, csv, tdlog);
}

}  // namespace
}  // namespace tdvdc

int main(int argc, char** argv) {
  using namespace tdvdc;
  try {
    return run(argc, argv);
  } catch (const app::UsageError& e) {
    std::fprintf(stderr, "tdvdcd: %s\n", e.what());
    return app::kExitBadInput;
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "tdvdcd: error: %s\n", e.what());
    return app::kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tdvdcd: error: %s\n", e.what());
    return app::kExitFailed;
  }
}
