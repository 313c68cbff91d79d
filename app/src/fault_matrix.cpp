#include "fault_matrix.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "runner.hpp"
#include "tdvdc/firmware/fault_codes.hpp"

namespace tdvdc::app {

namespace {

struct Case {
  int joint = 0;  // 0: fault-free
  sim::FaultKind kind = sim::FaultKind::kActuatorDeadReported;
  bool torque_feedback = true;
  double t_fault_s = 0.0;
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

}  // namespace

int runFaultMatrix(const config::Scenario& base, const FaultMatrixOptions& o) {
  if (!base.controllers.td_vdc) throw std::invalid_argument("fault-matrix: the scenario must list td_vdc");
  std::vector<Case> cases;
  for (bool tf : {true, false}) {
    Case clean;
    clean.torque_feedback = tf;
    cases.push_back(clean);
    for (int j = 1; j <= fw::kNumJoints; ++j) {
      for (sim::FaultKind k : {sim::FaultKind::kActuatorDeadReported, sim::FaultKind::kActuatorDeadSilent,
                               sim::FaultKind::kDriveSilent, sim::FaultKind::kEncoderFrozen, sim::FaultKind::kTorqueCapped}) {
        for (double t : o.fault_times_s) {
          Case c;
          c.joint = j;
          c.kind = k;
          c.torque_feedback = tf;
          c.t_fault_s = t;
          cases.push_back(c);
        }
      }
    }
  }
  const unsigned workers = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned w = 0; w < workers; ++w) {
    pool.emplace_back([&, w] {
      for (std::size_t i = w; i < cases.size(); i += workers) {
        Case& c = cases[i];
        config::Scenario s = base;
        s.fault_handling = "monitor";
        s.detector_d = true;
        s.sim.torque_feedback = c.torque_feedback;
        s.sim.faults.clear();
        if (c.joint > 0) {
          sim::FaultSpec f;
          f.joint = c.joint;
          f.kind = c.kind;
          f.at_s = c.t_fault_s;
          f.torque_fraction = 0.3;
          s.sim.faults.push_back(f);
        }
        try {
          c.m = runController(s, "td_vdc", 1000).metrics;
        } catch (const std::exception& e) {
          c.error = e.what();
        }
      }
    });
  }
  for (auto& t : pool) t.join();

  std::filesystem::create_directories(o.out_dir);
  const std::string path = o.out_dir + "/fault_matrix.json";
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  int n_faults = 0, detected = 0, false_detections = 0, lost = 0;
  std::printf("%5s %-24s %6s %7s %8s %8s %-26s %-13s %-9s %11s %11s %9s %-16s\n", "joint", "kind", "torque", "t_f [s]",
              "detected", "latency", "code", "reaction", "outcome", "post [mm]", "max [mm]", "stop [s]", "infeasible");
  f << "{\"scenario\": \"" << base.name << "\", \"cases\": [";
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const RunMetrics& m = c.m;
    const bool is_fault = c.joint > 0;
    const bool det = m.detected_at_s >= 0.0 && (!is_fault || m.detected_at_s >= c.t_fault_s - 1e-9);
    const long latency = det && is_fault ? std::lround((m.detected_at_s - c.t_fault_s) / base.period_s) : -1;
    const std::string reaction = reactionOf(m);
    std::string outcome;
    // A stop counts when the arm is at rest within the 500 ms UR promises for its own stops
    // (measured from the cycle the stop began; braking starts in that cycle).
    const double stop_time_s = m.stop_started_at_s >= 0.0 && m.stopped_at_s >= 0.0 ? m.stopped_at_s - m.stop_started_at_s : -1.0;
    if (!c.error.empty() || !m.finite) {
      outcome = "lost";
    } else if (reaction == "safe_stop") {
      outcome = stop_time_s >= 0.0 && stop_time_s <= 0.5 + 1e-9 ? "stopped" : "lost";
    } else {
      outcome = m.post_fault_cart_max_m <= o.envelope_m || !is_fault ? "tracking" : "lost";
    }
    if (is_fault) {
      ++n_faults;
      if (det) ++detected;
    } else if (m.detected_at_s >= 0.0) {
      ++false_detections;
    }
    if (outcome == "lost") ++lost;
    const char* kind = is_fault ? sim::toString(c.kind) : "none";
    std::printf("%5d %-24s %6s %7.2f %8s %8ld %-26s %-13s %-9s %11.4f %11.4f %9.3f %-16s\n", c.joint, kind,
                c.torque_feedback ? "yes" : "no", c.t_fault_s, det ? "yes" : "no", latency, m.detected_code.c_str(),
                reaction.c_str(), outcome.c_str(), 1e3 * m.post_fault_cart_rmse_m, 1e3 * m.post_fault_cart_max_m, stop_time_s,
                m.infeasible_reason.c_str());
    f << (i ? "," : "") << "\n  {\"joint\": " << c.joint << ", \"kind\": \"" << kind << "\", \"torque_feedback\": "
      << (c.torque_feedback ? "true" : "false") << ", \"t_fault_s\": " << c.t_fault_s << ", \"detected\": "
      << (det ? "true" : "false") << ", \"detector\": \"" << (det ? detectorOf(m.detected_code) : "-")
      << "\", \"detection_latency_cycles\": " << latency << ", \"fault_code\": \"" << m.detected_code
      << "\", \"reaction\": \"" << reaction << "\", \"outcome\": \"" << outcome << "\", \"post_fault_cart_rmse_m\": "
      << m.post_fault_cart_rmse_m << ", \"max_cart_err_m\": " << m.post_fault_cart_max_m << ", \"stop_cause\": \""
      << m.stop_cause << "\", \"infeasible_reason\": \"" << m.infeasible_reason << "\", \"stop_time_s\": " << stop_time_s
      << ", \"drift_after_stop_m\": " << m.max_drift_after_stop_m << "}";
  }
  f << "\n], \"summary\": {\"cases\": " << cases.size() << ", \"faults\": " << n_faults << ", \"detected\": " << detected
    << ", \"false_detections\": " << false_detections << ", \"lost\": " << lost << "}}\n";
  std::printf("\n%zu cases (%d with a fault): %d detected, %d false detections, %d lost; wrote %s\n", cases.size(), n_faults,
              detected, false_detections, lost, path.c_str());
  return 0;
}

}  // namespace tdvdc::app
