// tdvdc: the command-line program (kUsage below has every option). Sub-commands:
//   demo          the simulated arm holding a pose under gravity with PD + gravity compensation
//                 while a joint's actuator dies (joint 5 by default; no fault handling)
//   scenario      run every controller a scenario lists in simulated time: the main job
//   fault-matrix  every joint x fault kind x fault time, with and without torque feedback,
//                 through TD-VDC with the fault monitor and the mode machine in simulated time
//   tune          the gain sweep behind a scenario's gains
//   mjcf          print the MuJoCo model generated from a model file
//   faults        print the fault-code table as markdown (docs/faults.md is this output)
//   log2csv       convert a binary telemetry log (tdlog) to CSV
//   run           the controller at wall-clock rate through the executive (or in simulated time)
//   drives        serve a run file's simulated drives as CiA 402 nodes on its CAN interface
//   budget        the CAN bus budget of a run file's interfaces
//   decode        a candump log decoded per docs/protocol.md
//   csvdiff       compare two telemetry CSVs (release vs debug build)
//   help          the usage text
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli.hpp"
#include "config/config_error.hpp"
#include "config/model_file.hpp"
#include "config/run_file.hpp"
#include "config/scenario_file.hpp"
#include "csv_diff.hpp"
#include "decode_cmd.hpp"
#include "demo.hpp"
#include "drives_cmd.hpp"
#include "fault_matrix.hpp"
#include "faults_doc.hpp"
#include "parallel_for.hpp"
#include "report.hpp"
#include "rt_run.hpp"
#include "runner.hpp"
#include "soak.hpp"
#include "telemetry_log.hpp"
#include "tune.hpp"
#include "tdvdc/sim_hal/mjcf.hpp"

namespace {

constexpr const char* kUsage =
    "usage: tdvdc <command> [options]\n"
    "commands:\n"
    "  demo [--plant-model F] [--nominal-model F] [--sensing ideal|realistic] [--duration S]\n"
    "       [--fault-time S] [--fault-joint N]\n"
    "       simulated UR10 holding a pose under gravity; joint N's actuator dies at S seconds\n"
    "  scenario FILE --out DIR [--controllers a,b,...] [--no-plots]\n"
    "       run the scenario's controllers in simulated time; print a table like the paper's\n"
    "       Table 2 and write DIR/results.json, DIR/<controller>.csv and plots\n"
    "  fault-matrix --scenario FILE --out DIR\n"
    "       every joint x fault kind x 3 fault times, with and without torque feedback, plus fault-free\n"
    "       runs, detected by the fault monitor and handled by the mode machine; print the table and write\n"
    "       DIR/fault_matrix.json (docs/fault_monitor.md, docs/modes.md)\n"
    "  soak --scenario FILE --hours H --out DIR [--segment-s S]   fault-free soak; exit 1 on any false detection\n"
    "  tune --scenario FILE --controller NAME --out DIR\n"
    "       the gain sweep behind the scenario gains (docs/tuning.md)\n"
    "  mjcf [--model F]   print the MuJoCo model generated from a model file\n"
    "  faults             print the fault-code table as markdown (docs/faults.md is this output)\n"
    "  log2csv IN.tdlog OUT.csv  convert a binary telemetry log to CSV (docs/telemetry.md)\n"
    "  run --config FILE [--simulated-cycles N] [--csv F] [--tdlog F] [--backend sim|socketcan]\n"
    "      [--codec none|cia402]\n"
    "       the controller at wall-clock rate through the real-time executive against the run\n"
    "       file's drives (docs/run_format.md); with --simulated-cycles, N cycles in simulated\n"
    "       time instead (no real-time set-up); --csv / --tdlog override the run file's telemetry\n"
    "       files ('' for none), --backend / --codec its bus.backend / bus.codec\n"
    "  drives --config FILE [--cycles N]\n"
    "       serve the run file's six simulated drives as CiA 402 nodes on its CAN interface\n"
    "       (lockstep) until SIGINT / SIGTERM, the master's NMT stop or N SYNCs (docs/socketcan.md)\n"
    "  budget FILE        the CAN bus budget of the run file's interfaces; exit 1 when over 100 %\n"
    "  decode LOG [--config FILE] [--csv | --json]\n"
    "       a candump -l / -L log ('-': stdin), each frame decoded per docs/protocol.md in engineering\n"
    "       units (scaling from the run file's bus section, else the defaults); exit 1 on bad lines\n"
    "  csvdiff A.csv B.csv [--tolerance X] [--all]\n"
    "       per-column max difference of two telemetry CSVs; exit 1 beyond X (default 0)\n"
    "  help               this text\n";

const std::string kDataDir = TDVDC_DATA_DIR;

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t comma = s.find(',', start);
    out.push_back(s.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

// Runs the given controllers of a scenario, in parallel over the machine's cores.
std::vector<tdvdc::app::RunResult> runAll(const tdvdc::config::Scenario& s, const std::vector<std::string>& names) {
  std::vector<tdvdc::app::RunResult> results(names.size());
  tdvdc::app::parallelFor(names.size(), [&](std::size_t i) {
    try {
      results[i] = tdvdc::app::runController(s, names[i]);
    } catch (const std::exception& e) {
      throw std::runtime_error("controller " + names[i] + ": " + e.what());
    }
  });
  return results;
}

int runScenario(const std::vector<std::string>& rest) {
  if (rest.empty() || rest[0].rfind("--", 0) == 0) throw tdvdc::app::UsageError("scenario needs a scenario file");
  const std::vector<std::string> opts_args(rest.begin() + 1, rest.end());
  const tdvdc::app::Options opt(opts_args, {"--out", "--controllers"}, {"--no-plots"});
  if (!opt.has("--out")) throw tdvdc::app::UsageError("scenario needs --out DIR");
  const tdvdc::config::Scenario s = tdvdc::config::loadScenario(rest[0]);
  std::vector<std::string> names = s.firmware.controllers.names();
  if (opt.has("--controllers")) {
    names = splitList(opt.get("--controllers", ""));
    for (const std::string& n : names) {
      const auto listed = s.firmware.controllers.names();
      if (std::find(listed.begin(), listed.end(), n) == listed.end()) {
        std::string all;
        for (const auto& l : listed) all += (all.empty() ? "" : ", ") + l;
        throw tdvdc::app::UsageError("option --controllers: '" + n + "' is not listed in " + rest[0] + " (listed: " + all + ")");
      }
    }
  }
  const std::string out = opt.get("--out", "");
  std::filesystem::create_directories(out);
  const auto wall0 = std::chrono::steady_clock::now();
  const std::vector<tdvdc::app::RunResult> results = runAll(s, names);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  tdvdc::app::printTable(s, results);
  tdvdc::app::writeResultsJson(s, results, out + "/results.json");
  for (const auto& r : results) tdvdc::app::writeSeriesCsv(r, out + "/" + r.controller + ".csv");
  std::printf("\n%zu controllers x %.1f s simulated in %.2f s wall (%.1fx real time); wrote %s/results.json and CSVs\n",
              results.size(), s.experiment.duration_s, wall, static_cast<double>(results.size()) * s.experiment.duration_s / wall, out.c_str());
  bool plots_ok = true;
  if (!opt.has("--no-plots")) {
    plots_ok = tdvdc::app::writePlots(s, results, out);
    if (plots_ok) std::printf("plots: %s/<controller>_{joint_errors,cartesian,torques}.png, cartesian_error_all.png\n", out.c_str());
  }
  return plots_ok ? 0 : 1;
}

int run(const std::vector<std::string>& args) {
  if (args.empty() || args[0] == "help" || args[0] == "--help" || args[0] == "-h") {
    std::fputs(kUsage, stdout);
    return args.empty() ? 2 : 0;
  }
  const std::string command = args[0];
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  if (command == "demo") {
    const tdvdc::app::Options opt(rest, {"--plant-model", "--nominal-model", "--sensing", "--duration",
                                         "--fault-time", "--fault-joint"}, {});
    tdvdc::app::DemoOptions d;
    d.plant_model_path = opt.get("--plant-model", kDataDir + "/models/ur10_cb3.yaml");
    d.nominal_model_path = opt.get("--nominal-model", kDataDir + "/models/ur10_paper_table1.yaml");
    const std::string sensing = opt.get("--sensing", "ideal");
    if (sensing != "ideal" && sensing != "realistic") {
      throw tdvdc::app::UsageError("option --sensing = '" + sensing + "': expected ideal or realistic");
    }
    d.realistic = sensing == "realistic";
    d.duration_s = opt.getDouble("--duration", 4.0, 0.0, 3600.0);
    d.fault_time_s = opt.getDouble("--fault-time", 2.0, 0.0, 3600.0);
    const double joint = opt.getDouble("--fault-joint", 5.0, 1.0, 6.0);
    if (joint != static_cast<int>(joint)) {
      throw tdvdc::app::UsageError("option --fault-joint: expected a joint number 1..6");
    }
    d.fault_joint = static_cast<int>(joint);
    return tdvdc::app::runDemo(d);
  }
  if (command == "scenario") return runScenario(rest);
  if (command == "fault-matrix") {
    const tdvdc::app::Options opt(rest, {"--scenario", "--out"}, {});
    for (const char* k : {"--scenario", "--out"}) {
      if (!opt.has(k)) throw tdvdc::app::UsageError(std::string("fault-matrix needs ") + k);
    }
    tdvdc::app::FaultMatrixOptions fm;
    fm.out_dir = opt.get("--out", "");
    return tdvdc::app::runFaultMatrix(tdvdc::config::loadScenario(opt.get("--scenario", "")), fm);
  }
  if (command == "soak") {  // docs/fault_monitor.md, "Soak"
    const tdvdc::app::Options opt(rest, {"--scenario", "--hours", "--out", "--segment-s"}, {});
    if (!opt.has("--scenario") || !opt.has("--out")) throw tdvdc::app::UsageError("soak needs --scenario FILE and --out DIR");
    tdvdc::app::SoakOptions so;
    so.out_dir = opt.get("--out", "");
    so.hours = opt.getDouble("--hours", 10.0, 1e-6, 1000.0);
    so.segment_s = opt.getDouble("--segment-s", 0.0, 0.0, 3600.0);
    so.progress = true;
    return tdvdc::app::runSoakCommand(tdvdc::config::loadScenario(opt.get("--scenario", "")), so);
  }
  if (command == "tune") {
    const tdvdc::app::Options opt(rest, {"--scenario", "--controller", "--out"}, {});
    for (const char* k : {"--scenario", "--controller", "--out"}) {
      if (!opt.has(k)) throw tdvdc::app::UsageError(std::string("tune needs ") + k);
    }
    tdvdc::app::TuneOptions t;
    t.controller = opt.get("--controller", "");
    t.out_dir = opt.get("--out", "");
    return tdvdc::app::runTune(tdvdc::config::loadScenario(opt.get("--scenario", "")), t);
  }
  if (command == "mjcf") {
    const tdvdc::app::Options opt(rest, {"--model"}, {});
    const auto model = tdvdc::config::loadRobotModel(opt.get("--model", kDataDir + "/models/ur10_cb3.yaml"));
    std::fputs(tdvdc::sim::makeMjcf(model, tdvdc::sim::MjcfOptions{}).c_str(), stdout);
    return 0;
  }
  if (command == "faults") {
    const tdvdc::app::Options opt(rest, {}, {});  // no options: anything given is a usage error
    std::fputs(tdvdc::app::faultsMarkdown().c_str(), stdout);
    return 0;
  }
  if (command == "log2csv") {
    if (rest.size() != 2 || rest[0].rfind("--", 0) == 0 || rest[1].rfind("--", 0) == 0) {
      throw tdvdc::app::UsageError("log2csv needs an input .tdlog file and an output .csv file");
    }
    return tdvdc::app::convertTdlogToCsv(rest[0], rest[1]);
  }
  if (command == "run") {
    const tdvdc::app::Options opt(rest, {"--config", "--simulated-cycles", "--csv", "--tdlog", "--backend", "--codec"}, {});
    if (!opt.has("--config")) throw tdvdc::app::UsageError("run needs --config FILE");
    tdvdc::config::RunConfig config = tdvdc::config::loadRunConfig(opt.get("--config", ""));
    if (opt.has("--backend") || opt.has("--codec")) {
      tdvdc::config::BusBackend backend = config.bus.backend;
      tdvdc::config::BusCodec codec = config.bus.codec;
      if (opt.has("--backend")) {
        const std::string b = opt.get("--backend", "");
        if (b != "sim" && b != "socketcan") throw tdvdc::app::UsageError("option --backend = '" + b + "': expected sim or socketcan");
        backend = b == "sim" ? tdvdc::config::BusBackend::kSim : tdvdc::config::BusBackend::kSocketCan;
        if (backend == tdvdc::config::BusBackend::kSocketCan) codec = tdvdc::config::BusCodec::kCia402;
      }
      if (opt.has("--codec")) {
        const std::string k = opt.get("--codec", "");
        if (k != "none" && k != "cia402") throw tdvdc::app::UsageError("option --codec = '" + k + "': expected none or cia402");
        codec = k == "none" ? tdvdc::config::BusCodec::kNone : tdvdc::config::BusCodec::kCia402;
      }
      tdvdc::config::overrideBus(config, backend, codec);
    }
    for (const std::string& w : config.bus.warnings) std::fprintf(stderr, "%s\n", w.c_str());
    if (opt.has("--csv")) config.telemetry.csv_path = opt.get("--csv", "");
    if (opt.has("--tdlog")) config.telemetry.tdlog_path = opt.get("--tdlog", "");
    tdvdc::app::RtRunSummary summary;
    if (opt.has("--simulated-cycles")) {
      const double n = opt.getDouble("--simulated-cycles", 0, 1, 1e9);
      if (n != static_cast<double>(static_cast<long long>(n))) {
        throw tdvdc::app::UsageError("option --simulated-cycles: expected a whole number of cycles");
      }
      summary = tdvdc::app::runSimulated(config, static_cast<std::uint64_t>(n));
    } else {
      summary = tdvdc::app::runRealtime(config);
    }
    std::fputs(tdvdc::app::formatSummary(summary).c_str(), stdout);
    return summary.telemetry_error.empty() && summary.flight_error.empty() ? 0 : 1;
  }
  if (command == "drives") {
    const tdvdc::app::Options opt(rest, {"--config", "--cycles"}, {});
    if (!opt.has("--config")) throw tdvdc::app::UsageError("drives needs --config FILE");
    const double n = opt.getDouble("--cycles", 0, 1, 1e12);
    if (n != static_cast<double>(static_cast<long long>(n))) {
      throw tdvdc::app::UsageError("option --cycles: expected a whole number of SYNCs");
    }
    const tdvdc::config::RunConfig config = tdvdc::config::loadRunConfig(opt.get("--config", ""));
    for (const std::string& w : config.bus.warnings) std::fprintf(stderr, "%s\n", w.c_str());
    return tdvdc::app::serveDrives(config, static_cast<std::uint64_t>(n));
  }
  if (command == "budget") {
    if (rest.size() != 1 || rest[0].rfind("--", 0) == 0) throw tdvdc::app::UsageError("budget needs a run file (and nothing else)");
    tdvdc::config::RunLoadOptions lo;
    lo.refuse_over_budget = false;
    tdvdc::config::RunConfig config;
    try {
      config = tdvdc::config::loadRunConfig(rest[0], lo);
    } catch (const tdvdc::config::ConfigError& e) {
      throw tdvdc::app::UsageError(e.what());  // bad input: exit 2 (1 is "over budget")
    }
    try {
      return tdvdc::app::printBudget(config);
    } catch (const std::exception& e) {
      throw tdvdc::app::UsageError(e.what());
    }
  }
  if (command == "decode") {
    if (rest.empty() || rest[0].rfind("--", 0) == 0) throw tdvdc::app::UsageError("decode needs a candump log file ('-': stdin)");
    const tdvdc::app::Options opt(std::vector<std::string>(rest.begin() + 1, rest.end()), {"--config"}, {"--csv", "--json"});
    if (opt.has("--csv") && opt.has("--json")) throw tdvdc::app::UsageError("decode: --csv or --json, not both");
    const tdvdc::app::DecodeFormat format = opt.has("--csv")    ? tdvdc::app::DecodeFormat::kCsv
                                            : opt.has("--json") ? tdvdc::app::DecodeFormat::kJson
                                                                : tdvdc::app::DecodeFormat::kText;
    tdvdc::config::RunLoadOptions lo;
    lo.refuse_over_budget = false;  // only the scaling is read: an over-budget bus still decodes
    const tdvdc::app::DecodeSetup setup = opt.has("--config")
                                              ? tdvdc::app::decodeSetupFrom(tdvdc::config::loadRunConfig(opt.get("--config", ""), lo))
                                              : tdvdc::app::defaultDecodeSetup();
    return tdvdc::app::runDecode(rest[0], setup, format, stdout, stderr);
  }
  if (command == "csvdiff") {
    if (rest.size() < 2 || rest[0].rfind("--", 0) == 0 || rest[1].rfind("--", 0) == 0) {
      throw tdvdc::app::UsageError("csvdiff needs two CSV files");
    }
    const tdvdc::app::Options opt(std::vector<std::string>(rest.begin() + 2, rest.end()), {"--tolerance"}, {"--all"});
    return tdvdc::app::runCsvDiff(rest[0], rest[1], opt.getDouble("--tolerance", 0.0, 0.0, 1e300), opt.has("--all"));
  }
  throw tdvdc::app::UsageError("unknown command '" + command + "'\n" + kUsage);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const tdvdc::app::UsageError& e) {
    std::fprintf(stderr, "tdvdc: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tdvdc: error: %s\n", e.what());
    return 1;
  }
}
