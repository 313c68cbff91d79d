#include "fault_matrix.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "json_out.hpp"
#include "parallel_for.hpp"
#include "progress.hpp"
#include "report.hpp"
#include "runner.hpp"
#include "tdvdc/firmware/fault_codes.hpp"
#include "tdvdc/firmware/mode_machine.hpp"

namespace tdvdc::app {

namespace {

struct Job : FaultCaseSpec {
  RunMetrics m;
  std::string error;
};

std::string detectorOf(const std::string& code_name) {
  for (fw::FaultCode c : fw::kAllFaultCodes) {
    if (code_name == fw::faultName(c)) return fw::faultDetector(c);
  }
  return "-";
}

std::string reactionOf(const RunMetrics& m) {
  if (m.final_mode == "safe_stop" || m.final_mode == "latched") return "safe_stop";
  if (m.final_mode == "underactuated") return "underactuated";
  return "none";
}

// What the firmware did with its first code: the mode machine's reaction to it (fw::faultReaction).
// A passive joint that the feasibility check then cannot spare ends in a stop caused by
// task_infeasible: still the passive reaction, the stop is the check's.
std::string reactionTakenOf(const RunMetrics& m) {
  if (m.detected_at_s < 0.0) return "none";
  for (fw::FaultCode c : fw::kAllFaultCodes) {
    if (m.detected_code == fw::faultName(c)) return fw::reactionName(fw::faultReaction(c));
  }
  return "unknown";
}


FaultCase judge(const Job& c, double period_s, double envelope_m) {
  const RunMetrics& m = c.m;
  FaultCase r;
  r.joint = c.joint;
  r.kind = c.joint > 0 ? sim::toString(c.kind) : "none";
  r.torque_feedback = c.torque_feedback;
  r.t_fault_s = c.t_fault_s;
  r.error = c.error;
  const bool is_fault = c.joint > 0;
  const bool any = m.detected_at_s >= 0.0;
  r.detected = is_fault && any && m.detected_at_s >= c.t_fault_s - 1e-9;
  r.false_detection = any && !r.detected;
  r.detector = any ? detectorOf(m.detected_code) : "-";
  r.detection_latency_cycles = r.detected ? std::lround((m.detected_at_s - c.t_fault_s) / period_s) : -1;
  r.fault_code = m.detected_code;
  r.reaction = reactionOf(m);
  r.fault_class = faultClassOf(r.kind);
  r.expected_codes = codesOfClass(r.fault_class);
  r.isolated_joint = any ? m.detected_joint : 0;
  r.isolation_correct = r.detected && r.isolated_joint == c.joint &&
                        std::find(r.expected_codes.begin(), r.expected_codes.end(), m.detected_code) != r.expected_codes.end();
  // Actuation faults: the joint goes passive. Sensing faults (the joint can no longer be seen) and
  // communication faults: a stop for the fault itself, not one that continues without the joint.
  r.reaction_expected = r.fault_class == "actuation" ? "passive" : r.fault_class == "none" ? "none" : "safe_stop";
  r.reaction_taken = reactionTakenOf(m);
  r.reaction_correct = r.reaction_taken == r.reaction_expected &&
                       (r.reaction_expected != "safe_stop" || (m.stop_started_at_s >= 0.0 && m.stop_cause == m.detected_code));
  r.stop_drift_rad = m.stop_started_at_s >= 0.0 ? m.max_joint_drift_after_stop_rad : -1.0;
  r.post_fault_cart_rmse_m = m.post_fault_cart_rmse_m;
  r.max_cart_err_m = m.post_fault_cart_max_m;
  r.stop_cause = m.stop_cause;
  r.final_mode = m.final_mode;
  r.infeasible_reason = m.infeasible_reason;
  r.drift_after_stop_m = m.max_drift_after_stop_m;
  // A stop counts when the arm is at rest within the 500 ms UR promises for its own stops
  // (measured from the cycle the stop began; braking starts in that cycle).
  r.stop_time_s = m.stop_started_at_s >= 0.0 && m.stopped_at_s >= 0.0 ? m.stopped_at_s - m.stop_started_at_s : -1.0;
  if (!c.error.empty() || !m.finite) {
    r.outcome = "lost";
  } else if (r.reaction == "safe_stop") {
    r.outcome = r.stop_time_s >= 0.0 && r.stop_time_s <= 0.5 + 1e-9 ? "stopped" : "lost";
  } else {
    r.outcome = m.post_fault_cart_max_m <= envelope_m || !is_fault ? "tracking" : "lost";
  }
  return r;
}

}  // namespace

bool writeFaultMatrixPlot(const std::string& scenario_name, const std::vector<FaultCase>& cases, const std::string& out_dir) {
  // The grid's columns: each kind (in the matrix's order) split into its fault times.
  std::vector<std::string> kinds;
  std::vector<double> times;
  for (const FaultCase& c : cases) {
    if (c.joint == 0) continue;
    if (std::find(kinds.begin(), kinds.end(), c.kind) == kinds.end()) kinds.push_back(c.kind);
    if (std::find(times.begin(), times.end(), c.t_fault_s) == times.end()) times.push_back(c.t_fault_s);
  }
  std::sort(times.begin(), times.end());
  const double group = static_cast<double>(times.size()) + 1.0;  // one empty column between kinds
  const auto column = [&](const FaultCase& c) {
    const auto k = std::find(kinds.begin(), kinds.end(), c.kind) - kinds.begin();
    const auto t = std::find(times.begin(), times.end(), c.t_fault_s) - times.begin();
    return static_cast<double>(k) * group + static_cast<double>(t);
  };
  // The final mode, one letter: continued underactuated, safe stop, latched; '-' none.
  const auto modeLetter = [](const std::string& mode) {
    return mode == "underactuated" ? "U" : mode == "safe_stop" ? "S" : mode == "latched" ? "L" : "-";
  };
  const std::string script_path = out_dir + "/fault_matrix.gp";
  {
    std::ofstream g(script_path);
    if (!g) throw std::runtime_error("cannot write " + script_path);
    // Per torque-feedback setting a datablock: x, joint, latency for the colour (missed: NaN),
    // the latency as printed, the mode letter, wrong isolation (1, else NaN: no circle), missed
    // (1, else NaN: no grey cell).
    for (bool tf : {true, false}) {
      g << "$" << (tf ? "with" : "without") << " << EOD\n";
      for (const FaultCase& c : cases) {
        if (c.joint == 0 || c.torque_feedback != tf) continue;
        g << column(c) << " " << c.joint << " "
          << (c.detected ? std::to_string(std::max(1L, c.detection_latency_cycles)) : std::string("NaN")) << " "
          << (c.detected ? std::to_string(c.detection_latency_cycles) : std::string("miss")) << " "
          << modeLetter(c.final_mode) << (c.outcome == "lost" ? "!" : "") << " "
          << (c.detected && !c.isolation_correct ? "1" : "NaN") << " " << (c.detected ? "NaN" : "1") << "\n";
      }
      g << "EOD\n";
    }
    g << "set terminal pngcairo size 1600,900 font ',9' noenhanced\nset output '" << out_dir << "/fault_matrix.png'\n"
      << "set multiplot layout 2,1 title '" << scenario_name
      << ": fault matrix, detection latency [cycles] and final mode (U underactuated, S safe stop, L latched, ! lost); "
         "circled: wrong isolation'\n"
      << "set logscale cb\nset cbrange [1:1000]\nset cblabel 'latency [cycles]'\n"
      << "set palette defined (0 '#1a9850', 1 '#fee08b', 2 '#fc8d59', 3 '#d73027')\n"
      << "set yrange [0.5:6.5]\nset ytics 1\nset ylabel 'joint'\nunset key\nset bmargin 4\n"
      << "set xrange [-0.5:" << static_cast<double>(kinds.size()) * group - 1.5 << "]\n";
    std::string xtics;
    for (std::size_t k = 0; k < kinds.size(); ++k) {
      for (std::size_t t = 0; t < times.size(); ++t) {
        char tic[160];
        std::snprintf(tic, sizeof tic, "%s\"%g s%s\" %g", xtics.empty() ? "" : ", ", times[t],
                      t == times.size() / 2 ? ("\\n" + kinds[k]).c_str() : "",
                      static_cast<double>(k) * group + static_cast<double>(t));
        xtics += tic;
      }
    }
    g << "set xtics (" << xtics << ") scale 0\n";
    for (bool tf : {true, false}) {
      const std::string d = std::string("$") + (tf ? "with" : "without");
      g << "set title '" << (tf ? "with" : "without") << " drive-measured torque'\n"
        << "plot " << d << " using 1:2:(0.48):(0.48):3 with boxxy fc palette fs solid 1.0 noborder, "
        << d << " using 1:2:($7*0+0.48):(0.48) with boxxy fc rgb '#bbbbbb' fs solid 1.0 noborder, "
        << d << " using 1:($2+0.17):4 with labels font ',8', "
        << d << " using 1:($2-0.2):5 with labels font ',8', "
        << d << " using 1:($2+$6*0) with points pt 6 ps 4 lw 2 lc rgb '#0000ff'\n";
    }
    g << "unset multiplot\n";
  }
  const std::string cmd = "gnuplot '" + script_path + "' 2>'" + out_dir + "/fault_matrix_plot.log'";
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "tdvdc: gnuplot failed (see %s/fault_matrix_plot.log); fault_matrix.json is written\n", out_dir.c_str());
    return false;
  }
  return true;
}

std::string faultClassOf(const std::string& kind) {
  if (kind == "actuator_dead_reported" || kind == "actuator_dead_silent" || kind == "torque_capped" ||
      kind == "drive_trip" || kind == "drive_not_enabled") {
    return "actuation";
  }
  if (kind == "encoder_frozen") return "sensing";
  if (kind == "drive_silent" || kind == "bus_off") return "communication";
  if (kind == "none") return "none";
  throw std::invalid_argument("fault-matrix: no fault class for kind '" + kind + "'");
}

std::vector<std::string> codesOfClass(const std::string& fault_class) {
  std::vector<fw::FaultCode> codes;
  using C = fw::FaultCode;
  if (fault_class == "actuation") {
    codes = {C::kDriveReportedFault, C::kDriveEmcy, C::kTorqueTrackingResidual, C::kActuatorIneffective, C::kDriveNotEnabled};
  } else if (fault_class == "sensing") {
    codes = {C::kEncoderFrozen, C::kEncoderJump};
  } else if (fault_class == "communication") {
    codes = {C::kFeedbackStale, C::kHeartbeatTimeout, C::kBusError, C::kBusOff, C::kLinkDown};
  }
  std::vector<std::string> names;
  for (C c : codes) names.emplace_back(fw::faultName(c));
  return names;
}

RunMetrics runFaultCase(const config::Scenario& base, const FaultCaseSpec& c, const std::string& flight_dir) {
  config::Scenario s = base;
  s.firmware.fault_handling = fw::FaultHandling::kMonitor;
  s.firmware.monitor.actuator_effectiveness = true;  // detector d with its probe
  s.plant.sim.torque_feedback = c.torque_feedback;
  s.experiment.faults.clear();
  if (c.joint > 0) {
    sim::FaultSpec f;
    f.joint = c.joint;
    f.kind = c.kind;
    f.at_s = c.t_fault_s;
    f.torque_fraction = 0.3;
    s.experiment.faults.push_back(f);
  }
  return runController(s, "td_vdc", 1000, flight_dir).metrics;
}

std::vector<FaultCase> computeFaultMatrix(const config::Scenario& base, const FaultMatrixOptions& o) {
  if (!base.firmware.controllers.td_vdc) throw std::invalid_argument("fault-matrix: the scenario must list td_vdc");
  std::vector<Job> jobs;
  for (bool tf : {true, false}) {
    Job clean;
    clean.torque_feedback = tf;
    jobs.push_back(clean);
    for (int j = 1; j <= fw::kNumJoints; ++j) {
      for (sim::FaultKind k : {sim::FaultKind::kActuatorDeadReported, sim::FaultKind::kActuatorDeadSilent,
                               sim::FaultKind::kDriveSilent, sim::FaultKind::kEncoderFrozen, sim::FaultKind::kTorqueCapped}) {
        for (double t : o.fault_times_s) {
          Job c;
          c.joint = j;
          c.kind = k;
          c.torque_feedback = tf;
          c.t_fault_s = t;
          jobs.push_back(c);
        }
      }
    }
  }
  Progress progress("fault-matrix", jobs.size(), "cases", o.progress);
  parallelFor(jobs.size(), [&](std::size_t i) {
    Job& c = jobs[i];
    try {
      c.m = runFaultCase(base, c);
    } catch (const std::exception& e) {
      c.error = e.what();
    }
    progress.tick();
  });
  std::vector<FaultCase> cases;
  cases.reserve(jobs.size());
  for (const Job& j : jobs) cases.push_back(judge(j, base.firmware.period_s, o.envelope_m));
  return cases;
}

FaultMatrixSummary summarize(const std::vector<FaultCase>& cases) {
  FaultMatrixSummary s;
  s.cases = static_cast<int>(cases.size());
  for (const FaultCase& c : cases) {
    if (c.joint > 0) ++s.faults;
    if (c.detected) ++s.detected;
    if (c.false_detection) ++s.false_detections;
    if (c.outcome == "lost") ++s.lost;
    if (c.joint > 0 && c.isolation_correct) ++s.isolated_correctly;
    if (c.joint > 0 && c.detected && !c.isolation_correct) ++s.isolated_wrongly;
    if (c.joint > 0 && !c.detected) ++s.missed;
    if (!c.reaction_correct) ++s.reactions_wrong;
  }
  return s;
}

int runFaultMatrix(const config::Scenario& base, const FaultMatrixOptions& o) {
  const std::vector<FaultCase> cases = computeFaultMatrix(base, o);
  std::filesystem::create_directories(o.out_dir);
  const std::string path = o.out_dir + "/fault_matrix.json";
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  // With json, stdout carries the JSON document only; the closing summary line goes to stderr.
  FILE* const text = o.json ? nullptr : stdout;
  if (text != nullptr) std::fprintf(text, "%5s %-24s %6s %7s %8s %8s %-26s %5s %-9s %-10s %-10s %-9s %11s %11s %9s %10s %-16s\n", "joint", "kind",
              "torque", "t_f [s]", "detected", "latency", "code", "on", "isolation", "expected", "reaction", "outcome",
              "post [mm]", "max [mm]", "stop [s]", "drift[rad]", "infeasible");
  Json json_cases = Json::array();
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const FaultCase& c = cases[i];
    const char* isolation = c.joint == 0 ? "-" : !c.detected ? "missed" : c.isolation_correct ? "correct" : "WRONG";
    const std::string taken = c.reaction_correct ? c.reaction_taken : c.reaction_taken + "(!)";
    if (text != nullptr) std::fprintf(text, "%5d %-24s %6s %7.2f %8s %8ld %-26s %5d %-9s %-10s %-10s %-9s %11s %11s %9.3f %10.4f %-16s\n", c.joint,
                c.kind.c_str(), c.torque_feedback ? "yes" : "no", c.t_fault_s, c.detected ? "yes" : "no",
                c.detection_latency_cycles, c.fault_code.c_str(), c.isolated_joint, isolation,
                c.reaction_expected.c_str(), taken.c_str(), c.outcome.c_str(),
                millimetresOrDash(c.post_fault_cart_rmse_m, 4).c_str(), millimetresOrDash(c.max_cart_err_m, 4).c_str(),
                c.stop_time_s, c.stop_drift_rad, c.infeasible_reason.c_str());
    if (text != nullptr && !c.error.empty()) std::fprintf(text, "      error: %s\n", c.error.c_str());
    json_cases.push_back({
        {"joint", c.joint},
        {"kind", c.kind},
        {"torque_feedback", c.torque_feedback},
        {"t_fault_s", jsonNumber(c.t_fault_s)},
        {"detected", c.detected},
        {"detector", c.detected ? c.detector : "-"},
        {"detection_latency_cycles", c.detection_latency_cycles},
        {"fault_code", c.fault_code},
        {"reaction", c.reaction},
        {"outcome", c.outcome},
        {"post_fault_cart_rmse_m", jsonNumber(c.post_fault_cart_rmse_m)},
        {"max_cart_err_m", jsonNumber(c.max_cart_err_m)},
        {"stop_cause", c.stop_cause},
        {"final_mode", c.final_mode},
        {"infeasible_reason", c.infeasible_reason},
        {"stop_time_s", c.stop_time_s >= 0.0 ? jsonNumber(c.stop_time_s) : Json(nullptr)},
        {"drift_after_stop_m", jsonNumber(c.drift_after_stop_m)},
        {"isolated_joint", c.isolated_joint},
        {"fault_class", c.fault_class},
        {"expected_codes", c.expected_codes},
        {"isolation_correct", c.isolation_correct},
        {"reaction_expected", c.reaction_expected},
        {"reaction_taken", c.reaction_taken},
        {"reaction_correct", c.reaction_correct},
        {"stop_drift_rad", c.stop_drift_rad >= 0.0 ? jsonNumber(c.stop_drift_rad) : Json(nullptr)},
    });
  }
  const FaultMatrixSummary s = summarize(cases);
  const Json j = {
      {"scenario", base.name},
      {"cases", json_cases},
      {"summary",
       {{"cases", s.cases}, {"faults", s.faults}, {"detected", s.detected}, {"false_detections", s.false_detections},
        {"lost", s.lost}, {"isolated_correctly", s.isolated_correctly}, {"isolated_wrongly", s.isolated_wrongly},
        {"missed", s.missed}, {"reactions_wrong", s.reactions_wrong}}},
  };
  f << jsonText(j);
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path);
  if (o.json) std::fputs(jsonText(j).c_str(), stdout);
  std::fprintf(o.json ? stderr : stdout,
      "\n%d cases (%d with a fault): %d isolated correctly, %d isolated wrongly, %d missed, %d false detections, "
      "%d wrong reactions, %d lost; wrote %s\n",
      s.cases, s.faults, s.isolated_correctly, s.isolated_wrongly, s.missed, s.false_detections, s.reactions_wrong, s.lost,
      path.c_str());
  if (!writeFaultMatrixPlot(base.name, cases, o.out_dir)) return 1;
  std::fprintf(o.json ? stderr : stdout, "plot: %s/fault_matrix.png\n", o.out_dir.c_str());
  return 0;
}

}  // namespace tdvdc::app
