// tdvdc: the command-line program. Every command is a CLI11 subcommand registered by one add*()
// function below (its options, their checks and help, and the runner that does the work);
// `tdvdc --help`, `tdvdc help [COMMAND]` and `tdvdc COMMAND --help` print them. docs/cli.md has
// every command, its options and the exit codes: 0 ok, 1 the run failed, 2 bad input (usage, or a
// configuration / scenario / model file refused: every config::ConfigError).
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
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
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
#include "progress.hpp"
#include "report.hpp"
#include "robustness.hpp"
#include "host_run.hpp"
#include "check_config.hpp"
#include "runner.hpp"
#include "soak.hpp"
#include "tde_margin_check.hpp"
#include "telemetry_log.hpp"
#include "tune.hpp"
#include "tdvdc/sim_hal/mjcf.hpp"

#ifndef TDVDC_VERSION
#define TDVDC_VERSION "unknown"
#endif
#ifndef TDVDC_GIT_COMMIT
#define TDVDC_GIT_COMMIT "unknown"
#endif

namespace {

namespace app = tdvdc::app;
namespace config = tdvdc::config;

const std::string kDataDir = TDVDC_DATA_DIR;

// One command: its CLI11 subcommand and what runs when it was given (after a clean parse).
struct Command {
  CLI::App* cli = nullptr;
  std::function<int()> run;
};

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

std::string joined(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out.append(out.empty() ? "" : ", ").append(s);
  return out;
}

// The TDE margin check of a loaded scenario (docs/controller.md "Stability margin"): warnings on
// stderr, never a refusal.
const config::Scenario& warnTdeMargin(const config::Scenario& s) {
  for (const std::string& w : app::checkTdeMargin(s).warnings) std::fprintf(stderr, "tdvdc: %s\n", w.c_str());
  return s;
}

// --quiet: no progress line (there is none either when stderr is not a terminal).
CLI::Option* addQuiet(CLI::App* c, bool& quiet) {
  return c->add_flag("--quiet", quiet, "no progress line on stderr (none is printed when stderr is not a terminal)");
}

// ---- demo ---------------------------------------------------------------------------------------

Command addDemo(CLI::App& top) {
  auto o = std::make_shared<app::DemoOptions>();
  o->plant_model_path = kDataDir + "/models/ur10_cb3.yaml";
  o->nominal_model_path = kDataDir + "/models/ur10_paper_table1.yaml";
  auto sensing = std::make_shared<std::string>("ideal");
  auto joint = std::make_shared<double>(o->fault_joint);
  CLI::App* c = top.add_subcommand(
      "demo", "simulated UR10 holding a pose; one joint's actuator dies (no fault handling)");
  c->footer("PD + gravity compensation holds a pose under gravity; joint N's actuator dies at S seconds.");
  c->add_option("--plant-model", o->plant_model_path, app::withDefault("model file of the simulated plant", "docs/models/ur10_cb3.yaml"))
      ->type_name("F");
  c->add_option("--nominal-model", o->nominal_model_path,
                app::withDefault("model file the controller uses", "docs/models/ur10_paper_table1.yaml"))
      ->type_name("F");
  c->add_option("--sensing", *sensing, app::withDefault("ideal or realistic sensors", *sensing))
      ->type_name("ideal|realistic")
      ->check(app::oneOf({"ideal", "realistic"}));
  c->add_option("--duration", o->duration_s, app::withDefault("simulated seconds, 0..3600", o->duration_s))
      ->type_name("S")
      ->check(app::numberIn(0.0, 3600.0));
  c->add_option("--fault-time", o->fault_time_s, app::withDefault("when the actuator dies, simulated s, 0..3600", o->fault_time_s))
      ->type_name("S")
      ->check(app::numberIn(0.0, 3600.0));
  c->add_option("--fault-joint", *joint, app::withDefault("the joint whose actuator dies, 1..6", *joint))
      ->type_name("N")
      ->check(app::wholeNumberIn(1, 6));
  return {c, [o, sensing, joint] {
            o->realistic = *sensing == "realistic";
            o->fault_joint = static_cast<int>(*joint);
            return app::runDemo(*o);
          }};
}

// ---- scenario -----------------------------------------------------------------------------------

struct ScenarioArgs {
  std::string file, out, controllers;
  bool no_plots = false, quiet = false, json = false;
};

// Runs the given controllers of a scenario, in parallel over the machine's cores.
std::vector<app::RunResult> runAll(const config::Scenario& s, const std::vector<std::string>& names, bool quiet) {
  std::vector<app::RunResult> results(names.size());
  app::Progress progress("scenario " + s.name, names.size(), "controllers", app::Progress::wanted(quiet));
  app::parallelFor(names.size(), [&](std::size_t i) {
    try {
      results[i] = app::runController(s, names[i]);
    } catch (const std::exception& e) {
      progress.tick();
      throw std::runtime_error("controller " + names[i] + ": " + e.what());
    }
    progress.tick();
  });
  return results;
}

int runScenario(const ScenarioArgs& a, bool controllers_given) {
  const config::Scenario s = config::loadScenario(a.file);
  warnTdeMargin(s);
  const std::vector<std::string> listed = s.firmware.controllers.names();
  std::vector<std::string> names = listed;
  if (controllers_given) {
    names = splitList(a.controllers);
    for (const std::string& n : names) {
      if (std::find(listed.begin(), listed.end(), n) == listed.end()) {
        throw app::UsageError("scenario: --controllers: '" + n + "' is not listed in " + a.file + " (listed: " + joined(listed) + ")");
      }
    }
  }
  std::filesystem::create_directories(a.out);
  const auto wall0 = std::chrono::steady_clock::now();
  const std::vector<app::RunResult> results = runAll(s, names, a.quiet);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const std::string results_path = a.out + "/results.json";
  if (!a.json) app::printTable(s, results);
  app::writeResultsJson(s, results, results_path);
  for (const auto& r : results) app::writeSeriesCsv(r, a.out + "/" + r.controller + ".csv");
  if (a.json) {  // stdout: results.json's document, nothing else; the notes below go to stderr
    std::ifstream in(results_path);
    std::ostringstream text;
    text << in.rdbuf();
    if (!in) throw std::runtime_error("cannot read back " + results_path);
    std::fputs(text.str().c_str(), stdout);
  }
  FILE* const notes = a.json ? stderr : stdout;
  std::fprintf(notes, "\n%zu controllers x %.1f s simulated in %.2f s wall (%.1fx real time); wrote %s/results.json and CSVs\n",
               results.size(), s.experiment.duration_s, wall, static_cast<double>(results.size()) * s.experiment.duration_s / wall,
               a.out.c_str());
  bool plots_ok = true;
  if (!a.no_plots) {
    plots_ok = app::writePlots(s, results, a.out);
    if (plots_ok) std::fprintf(notes, "plots: %s/<controller>_{joint_errors,cartesian,torques}.png, cartesian_error_all.png\n", a.out.c_str());
  }
  return plots_ok ? app::kExitOk : app::kExitFailed;
}

Command addScenario(CLI::App& top) {
  auto a = std::make_shared<ScenarioArgs>();
  CLI::App* c = top.add_subcommand(
      "scenario", "the main job: a scenario's controllers in simulated time, table and results.json");
  c->footer("Runs the scenario's controllers in parallel in simulated time; prints a table like the paper's\n"
            "Table 2 and writes DIR/results.json, DIR/<controller>.csv and plots (docs/results_format.md).");
  c->add_option("FILE", a->file, "the scenario file (docs/scenario_format.md)")->type_name("")->required();
  c->add_option("--out", a->out, "output directory (created)")->type_name("DIR")->required();
  CLI::Option* controllers =
      c->add_option("--controllers", a->controllers, "comma-separated controllers to run (default: all the scenario lists)")
          ->type_name("a,b,...");
  c->add_flag("--no-plots", a->no_plots, "write no gnuplot figures");
  addQuiet(c, a->quiet);
  c->add_flag("--json", a->json, "print results.json's document on stdout instead of the table (notes go to stderr)");
  return {c, [a, controllers] { return runScenario(*a, controllers->count() > 0); }};
}

// ---- fault-matrix, tune ---------------------------------------------------------------------------

Command addFaultMatrix(CLI::App& top) {
  auto o = std::make_shared<app::FaultMatrixOptions>();
  auto file = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  CLI::App* c = top.add_subcommand(
      "fault-matrix", "every joint x fault kind x fault time through the fault monitor and mode machine");
  c->footer("Every joint x fault kind x 3 fault times, with and without torque feedback, plus fault-free\n"
            "runs (182 cases), detected by the fault monitor and handled by the mode machine, in simulated\n"
            "time; prints the table and writes DIR/fault_matrix.json (docs/fault_monitor.md, docs/modes.md).");
  c->add_option("--scenario", *file, "the scenario file whose trajectory and plant the cases use")->type_name("FILE")->required();
  c->add_option("--out", o->out_dir, "output directory (created)")->type_name("DIR")->required();
  addQuiet(c, *quiet);
  c->add_flag("--json", o->json, "print fault_matrix.json's document on stdout instead of the table (the summary line goes to stderr)");
  return {c, [o, file, quiet] {
            const config::Scenario s = config::loadScenario(*file);
            warnTdeMargin(s);
            if (!s.firmware.controllers.td_vdc) {
              throw config::ConfigError(*file + ": controllers: fault-matrix runs td_vdc, which the scenario does not list");
            }
            o->progress = app::Progress::wanted(*quiet);
            return app::runFaultMatrix(s, *o);
          }};
}

Command addTune(CLI::App& top) {
  auto o = std::make_shared<app::TuneOptions>();
  auto file = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  auto family = std::make_shared<std::string>();
  CLI::App* c = top.add_subcommand("tune", "the gain sweep behind a scenario's gains (docs/tuning.md)");
  c->footer("Prints the candidates ranked and writes DIR/tuning_<controller>.json; exit 1 if no candidate is finite\n"
            "(with --family: if the best candidate's ranking member is not finite).");
  CLI::Option* scenario_opt = c->add_option("--scenario", *file, "the scenario file")->type_name("FILE");
  CLI::Option* family_opt =
      c->add_option("--family", *family, "a robustness family: rank each candidate by its worst member (docs/tuning.md)")
          ->type_name("FILE");
  scenario_opt->excludes(family_opt);
  CLI::Option* members_opt =
      c->add_option("--members", o->members, "with --family: the family's first N members only (default: all)")
          ->type_name("N")
          ->check(app::wholeNumberIn(1, 100000));
  CLI::Option* list_opt =
      c->add_option("--member-list", o->member_list,
                    "with --family: these members only, as robustness --members takes them (indices, ranges a-b, mNN names)")
          ->type_name("LIST");
  members_opt->excludes(list_opt);
  CLI::Option* quantile_opt =
      c->add_option("--quantile", o->quantile, "with --family: rank by the q-quantile member, q in (0, 1] (default 1: the worst)")
          ->type_name("Q")
          ->check(app::numberAboveUpTo(0.0, 1.0));
  CLI::Option* fraction_opt =
      c->add_option("--within-limits-fraction", o->within_limits_fraction,
                    "with --family: the fraction of members a candidate must run settled within the torque limits to rank "
                    "before those that do not, in (0, 1] (default 0.95)")
          ->type_name("F")
          ->check(app::numberAboveUpTo(0.0, 1.0));
  c->add_option("--jobs", o->jobs, "worker threads (default 0: one per core)")->type_name("N")->check(app::wholeNumberIn(0, 1024));
  c->add_option("--controller", o->controller, "the controller to tune")
      ->type_name("td_vdc|smc_pflc|ctc|pd_g")
      ->required()
      ->check(app::oneOf({"td_vdc", "smc_pflc", "ctc", "pd_g"}));
  c->add_option("--out", o->out_dir, "output directory (created)")->type_name("DIR")->required();
  addQuiet(c, *quiet);
  return {c, [o, file, family, quiet, scenario_opt, family_opt, members_opt, list_opt, quantile_opt, fraction_opt] {
            o->progress = app::Progress::wanted(*quiet);
            if (family_opt->count() > 0) return app::runFamilyTune(app::loadFamily(*family), *o);
            if (scenario_opt->count() == 0) throw app::UsageError("tune: give --scenario FILE or --family FILE (one of them)");
            if (members_opt->count() > 0 || list_opt->count() > 0 || quantile_opt->count() > 0 || fraction_opt->count() > 0) {
              throw app::UsageError(std::string("tune: ") +
                                    (members_opt->count() > 0       ? "--members"
                                     : list_opt->count() > 0        ? "--member-list"
                                     : quantile_opt->count() > 0    ? "--quantile"
                                                                    : "--within-limits-fraction") +
                                    " is for --family only; allowed with --scenario: --controller, --out, --jobs, --quiet");
            }
            const config::Scenario s = config::loadScenario(*file);
            warnTdeMargin(s);
            const std::vector<std::string> listed = s.firmware.controllers.names();
            if (std::find(listed.begin(), listed.end(), o->controller) == listed.end()) {
              throw app::UsageError("tune: --controller: '" + o->controller + "' is not listed in " + *file + " (listed: " +
                                    joined(listed) + ")");
            }
            return app::runTune(s, *o);
          }};
}

Command addSoak(CLI::App& top) {
  auto o = std::make_shared<app::SoakOptions>();
  auto file = std::make_shared<std::string>();
  CLI::App* c = top.add_subcommand("soak", "fault-free segments in simulated time: false detections per hour");
  c->footer("Runs the scenario without its faults, as the fault matrix's fault-free case (every detector, d with\n"
            "its probe, the mode machine), in segments across cores, each with its own noise seed and payload;\n"
            "prints the summary and writes DIR/soak.json; exit 1 on any false detection (docs/fault_monitor.md, \"Soak\").");
  c->add_option("--scenario", *file, "the scenario file")->type_name("FILE")->required();
  c->add_option("--hours", o->hours, "simulated hours to cover (default 10)")->type_name("H")->check(app::numberIn(1e-6, 1000.0));
  c->add_option("--segment-s", o->segment_s, "one segment's simulated seconds (default 0: the scenario's duration_s)")
      ->type_name("S")
      ->check(app::numberIn(0.0, 3600.0));
  c->add_option("--out", o->out_dir, "output directory (created)")->type_name("DIR")->required();
  auto quiet = std::make_shared<bool>(false);
  c->add_flag("--quiet", *quiet, "no progress lines on stderr (one every 5 % of the segments otherwise)");
  return {c, [o, file, quiet] {
            o->progress = !*quiet;
            return app::runSoakCommand(warnTdeMargin(config::loadScenario(*file)), *o);
          }};
}

Command addCheckConfig(CLI::App& top) {
  auto file = std::make_shared<std::string>();
  CLI::App* c = top.add_subcommand("check-config", "validate a run file or scenario completely without running it");
  c->footer("Loads FILE as `run` or `scenario` would (every model it names, the bus section and its budget),\n"
            "starts nothing, prints the resolved configuration with the defaults filled in; exit 0, or 2 with\n"
            "the refusal (file, line, key, value, what is allowed) on stderr (docs/cli.md \"check-config\").");
  c->add_option("FILE", *file, "a run file (docs/run_format.md) or a scenario (docs/scenario_format.md)")->type_name("")->required();
  return {c, [file] { return app::runCheckConfig(*file, stdout, stderr); }};
}

Command addRobustness(CLI::App& top) {
  auto o = std::make_shared<app::RobustnessOptions>();
  auto file = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  CLI::App* c = top.add_subcommand("robustness", "every controller on every member of a robustness family");
  c->footer("Draws the family's members from its seed (docs/scenario_format.md \"Robustness family\"), runs every\n"
            "listed controller on each across cores, prints the table and the per-controller summary and writes\n"
            "DIR/robustness.json (docs/results_format.md); exit 1 if a run threw.");
  c->add_option("--family", *file, "the family file, e.g. docs/scenarios/robustness_family.yaml")->type_name("FILE")->required();
  c->add_option("--out", o->out_dir, "output directory (created)")->type_name("DIR")->required();
  addQuiet(c, *quiet);
  c->add_flag("--json", o->json, "print robustness.json's document on stdout instead of the table (notes go to stderr)");
  c->add_option("--controllers", o->controllers, "comma-separated controllers to run (default: all the family lists)")
      ->type_name("a,b,...");
  c->add_option("--members", o->members,
                "comma-separated members to run: indices (0-based), ranges a-b, names mNN or full (default: all)")
      ->type_name("LIST");
  c->add_flag("--series", o->series, "also write DIR/<member>/<controller>.csv (every 10th cycle, results_format.md)");
  c->add_option("--jobs", o->jobs, "worker threads (default 0: one per core)")->type_name("N")->check(app::wholeNumberIn(0, 1024));
  return {c, [o, file, quiet] {
            const app::RobustnessFamily f = app::loadFamily(*file);
            o->progress = app::Progress::wanted(*quiet);
            return app::runRobustness(f, *o);
          }};
}

// ---- mjcf, faults, log2csv -------------------------------------------------------------------------

Command addMjcf(CLI::App& top) {
  auto model = std::make_shared<std::string>(kDataDir + "/models/ur10_cb3.yaml");
  CLI::App* c = top.add_subcommand("mjcf", "print the MuJoCo model (MJCF XML) generated from a model file");
  c->add_option("--model", *model, app::withDefault("the model file", "docs/models/ur10_cb3.yaml"))->type_name("F");
  return {c, [model] {
            const auto m = config::loadRobotModel(*model);
            std::fputs(tdvdc::sim::makeMjcf(m, tdvdc::sim::MjcfOptions{}).c_str(), stdout);
            return app::kExitOk;
          }};
}

Command addFaults(CLI::App& top) {
  CLI::App* c = top.add_subcommand("faults", "print the fault-code table as markdown (docs/faults.md is this output)");
  return {c, [] {
            std::fputs(app::faultsMarkdown().c_str(), stdout);
            return app::kExitOk;
          }};
}

Command addLog2csv(CLI::App& top) {
  auto in = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  CLI::App* c = top.add_subcommand("log2csv", "convert a binary telemetry log (tdlog) to CSV (docs/telemetry.md)");
  c->add_option("IN.tdlog", *in, "the telemetry log")->type_name("")->required();
  c->add_option("OUT.csv", *out, "the CSV to write")->type_name("")->required();
  return {c, [in, out] { return app::convertTdlogToCsv(*in, *out); }};
}

// ---- run, drives, budget ------------------------------------------------------------------------

struct RunArgs {
  std::string config, csv, tdlog, backend, codec;
  double simulated_cycles = 0;
};

int runRun(const RunArgs& a, const CLI::App& c) {
  config::RunConfig rc = config::loadRunConfig(a.config);
  warnTdeMargin(rc.scenario());
  const bool backend_given = c.count("--backend") > 0, codec_given = c.count("--codec") > 0;
  if (backend_given || codec_given) {
    config::BusBackend backend = rc.bus.backend;
    config::BusCodec codec = rc.bus.codec;
    if (backend_given) {
      backend = a.backend == "sim" ? config::BusBackend::kSim : config::BusBackend::kSocketCan;
      if (backend == config::BusBackend::kSocketCan) codec = config::BusCodec::kCia402;
    }
    if (codec_given) codec = a.codec == "none" ? config::BusCodec::kNone : config::BusCodec::kCia402;
    config::overrideBus(rc, backend, codec);
  }
  for (const std::string& w : rc.bus.warnings) std::fprintf(stderr, "%s\n", w.c_str());
  if (c.count("--csv") > 0) rc.telemetry.csv_path = a.csv;
  if (c.count("--tdlog") > 0) rc.telemetry.tdlog_path = a.tdlog;
  const app::RtRunSummary summary = c.count("--simulated-cycles") > 0
                                        ? app::runSimulated(rc, static_cast<std::uint64_t>(a.simulated_cycles))
                                        : app::runRealtime(rc);
  std::fputs(app::formatSummary(summary).c_str(), stdout);
  return summary.telemetry_error.empty() && summary.flight_error.empty() ? app::kExitOk : app::kExitFailed;
}

Command addRun(CLI::App& top) {
  auto a = std::make_shared<RunArgs>();
  CLI::App* c = top.add_subcommand(
      "run", "the controller through the real-time executive against a run file's drives");
  c->footer("At wall-clock rate (docs/run_format.md, docs/executive.md); with --simulated-cycles, N cycles in\n"
            "simulated time instead (no real-time set-up). Exit 1 if the telemetry or a flight recording\n"
            "could not be written.");
  c->add_option("--config", a->config, "the run file")->type_name("FILE")->required();
  c->add_option("--simulated-cycles", a->simulated_cycles, "run N control cycles in simulated time, 1..1e9 (default: wall clock)")
      ->type_name("N")
      ->check(app::wholeNumberIn(1, 1e9));
  c->add_option("--csv", a->csv, "telemetry CSV to write instead of the run file's telemetry.csv ('' for none)")->type_name("F");
  c->add_option("--tdlog", a->tdlog, "binary telemetry log instead of the run file's telemetry.tdlog ('' for none)")->type_name("F");
  c->add_option("--backend", a->backend, "override bus.backend (socketcan implies codec cia402)")
      ->type_name("sim|socketcan")
      ->check(app::oneOf({"sim", "socketcan"}));
  c->add_option("--codec", a->codec, "override bus.codec")->type_name("none|cia402")->check(app::oneOf({"none", "cia402"}));
  return {c, [a, c] { return runRun(*a, *c); }};
}

Command addDrives(CLI::App& top) {
  auto file = std::make_shared<std::string>();
  auto cycles = std::make_shared<double>(0);
  CLI::App* c = top.add_subcommand(
      "drives", "serve a run file's simulated drives as CiA 402 nodes on its CAN interfaces");
  c->footer("Lockstep, until SIGINT / SIGTERM, the master's NMT stop or N SYNCs (docs/socketcan.md).\n"
            "A run file whose bus.backend is sim is refused (exit 2).");
  c->add_option("--config", *file, "the run file (bus.backend socketcan)")->type_name("FILE")->required();
  c->add_option("--cycles", *cycles, "stop after N SYNCs, 1..1e12 (default: no limit)")->type_name("N")->check(app::wholeNumberIn(1, 1e12));
  return {c, [file, cycles] {
            const config::RunConfig rc = config::loadRunConfig(*file);
            for (const std::string& w : rc.bus.warnings) std::fprintf(stderr, "%s\n", w.c_str());
            return app::serveDrives(rc, static_cast<std::uint64_t>(*cycles));
          }};
}

Command addBudget(CLI::App& top) {
  auto file = std::make_shared<std::string>();
  CLI::App* c = top.add_subcommand("budget", "the CAN bus budget of a device or run file's interfaces");
  c->footer("Exit 0 feasible, 1 an interface over 100 %, 2 bad input (docs/device_format.md).");
  c->add_option("FILE", *file, "the device file (or a run file)")->type_name("")->required();
  return {c, [file] {
            config::RunLoadOptions lo;
            lo.refuse_over_budget = false;  // the budget is what we print; over 100 % is exit 1, not a refusal
            const config::DeviceConfig rc = config::loadDeviceOrRunConfig(*file, lo);
            try {
              return app::printBudget(rc);
            } catch (const std::exception& e) {
              throw app::UsageError(e.what());  // a bus the budget cannot be computed for: bad input
            }
          }};
}

// ---- decode, csvdiff ----------------------------------------------------------------------------

Command addDecode(CLI::App& top) {
  auto log = std::make_shared<std::string>();
  auto file = std::make_shared<std::string>();
  auto csv = std::make_shared<bool>(false);
  auto json = std::make_shared<bool>(false);
  CLI::App* c = top.add_subcommand(
      "decode", "a candump log decoded per docs/protocol.md in engineering units");
  c->footer("A candump -l / -L log; scaling from the run file's bus section, else the defaults.\n"
            "Exit 1 if a line could not be decoded.");
  c->add_option("LOG", *log, "the candump log ('-': stdin)")->type_name("")->required();
  CLI::Option* cfg = c->add_option("--config", *file, "run file whose bus section gives the nodes and scaling")->type_name("FILE");
  CLI::Option* as_csv = c->add_flag("--csv", *csv, "one CSV row per frame");
  CLI::Option* as_json = c->add_flag("--json", *json, "one JSON object per frame (JSON Lines)");
  as_csv->excludes(as_json);
  return {c, [log, file, csv, json, cfg] {
            const app::DecodeFormat format = *csv ? app::DecodeFormat::kCsv : *json ? app::DecodeFormat::kJson : app::DecodeFormat::kText;
            config::RunLoadOptions lo;
            lo.refuse_over_budget = false;  // only the scaling is read: an over-budget bus still decodes
            const app::DecodeSetup setup =
                cfg->count() > 0 ? app::decodeSetupFrom(config::loadRunConfig(*file, lo)) : app::defaultDecodeSetup();
            return app::runDecode(*log, setup, format, stdout, stderr);
          }};
}

Command addCsvdiff(CLI::App& top) {
  auto a = std::make_shared<std::string>();
  auto b = std::make_shared<std::string>();
  auto tolerance = std::make_shared<double>(0.0);
  auto all = std::make_shared<bool>(false);
  CLI::App* c = top.add_subcommand("csvdiff", "per-column max difference of two telemetry CSVs");
  c->footer("Exit 0 if every |a - b| <= X, 1 beyond it or if a file cannot be read or compared.");
  c->add_option("A.csv", *a, "first CSV")->type_name("")->required();
  c->add_option("B.csv", *b, "second CSV (same header)")->type_name("")->required();
  c->add_option("--tolerance", *tolerance, app::withDefault("allowed |a - b| in each column's unit, >= 0", *tolerance))
      ->type_name("X")
      ->check(app::numberIn(0.0, 1e300));
  c->add_flag("--all", *all, "print every column, not only those that differ");
  return {c, [a, b, tolerance, all] { return app::runCsvDiff(*a, *b, *tolerance, *all); }};
}

// ---- the program ----------------------------------------------------------------------------------

std::string versionText() {
  return std::string("tdvdc ") + TDVDC_VERSION + " (git " + TDVDC_GIT_COMMIT + ")";
}

// The program's own help (top.help() would give that of the parsed subcommand, `help`).
std::string topHelp(const CLI::App& top) { return top.get_formatter()->make_help(&top, "tdvdc", CLI::AppFormatMode::Normal); }

int run(int argc, char** argv) {
  CLI::App top("tdvdc: TD-VDC controller firmware for a UR10-class arm, its simulator and tools", "tdvdc");
  app::configureApp(top);
  top.set_version_flag("--version", versionText(), "print the version and git commit, and exit");
  top.require_subcommand(0, 1);
  // Each command is one add*() here; a new one (check-config, soak) is one more line.
  std::vector<Command> commands = {
      addDemo(top),   addScenario(top), addFaultMatrix(top), addSoak(top), addRobustness(top), addTune(top), addCheckConfig(top),   addMjcf(top),   addFaults(top),
      addLog2csv(top), addRun(top),     addDrives(top),      addBudget(top), addDecode(top), addCsvdiff(top),
  };
  std::string topic;
  CLI::App* help = top.add_subcommand("help", "this text, or with COMMAND that command's options");
  help->add_option("COMMAND", topic, "a command")->type_name("");
  // After the commands: a subcommand inherits its parent's footer when it is added.
  top.footer("Run 'tdvdc COMMAND --help' (or 'tdvdc help COMMAND') for a command's options.\n"
             "Exit codes: 0 ok; 1 the run failed (diverged, infeasible, a fault in a run that must be\n"
             "fault-free, an I/O error); 2 bad input (usage; a configuration, scenario or model file\n"
             "refused). docs/cli.md has every command.");
  try {
    top.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app::reportParseError(top, e);
  }
  if (help->parsed()) {
    if (topic.empty()) {
      std::fputs(topHelp(top).c_str(), stdout);
      return app::kExitOk;
    }
    for (const Command& c : commands) {
      if (c.cli->get_name() == topic) {
        std::fputs(c.cli->help("tdvdc").c_str(), stdout);
        return app::kExitOk;
      }
    }
    std::string names;
    for (const Command& c : commands) names.append(names.empty() ? "" : ", ").append(c.cli->get_name());
    std::fprintf(stderr, "tdvdc help: unknown command '%s'; commands: %s\n", topic.c_str(), names.c_str());
    return app::kExitBadInput;
  }
  for (const Command& c : commands) {
    if (c.cli->parsed()) return c.run();
  }
  std::fputs(topHelp(top).c_str(), stdout);  // no command: the usage, and "bad input"
  return app::kExitBadInput;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const app::UsageError& e) {
    std::fprintf(stderr, "tdvdc: %s\n", e.what());
    return app::kExitBadInput;
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "tdvdc: error: %s\n", e.what());
    return app::kExitBadInput;  // a configuration, scenario or model file refused (docs/cli.md)
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tdvdc: error: %s\n", e.what());
    return app::kExitFailed;
  }
}
