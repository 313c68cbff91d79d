// Fault handling end to end on the paper's case study (issue 4): the fault matrix meets its
// numbers, an infeasible task ends in a braked stop within UR's 500 ms, two dead actuators one
// after the other are handled, a 10-minute fault-free run with realistic sensing raises nothing,
// and bad fault-handling settings are refused at load.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>

#include "config/config_error.hpp"
#include "config/scenario_file.hpp"
#include "fault_matrix.hpp"
#include "runner.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using testing::HasSubstr;

std::string fileText(const std::string& name) {
  std::ifstream f(test::kDataDir + "/scenarios/" + name);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

config::Scenario parse(const std::string& text) {
  return config::parseScenario(text, "edited_scenario.yaml", test::kDataDir + "/scenarios");
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// Faults the drive itself reports (a), a torque measurement shows (b) or the bus shows (c).
bool visibleToAtoC(const app::FaultCase& c) {
  return c.kind == "actuator_dead_reported" || c.kind == "drive_silent" || (c.kind == "torque_capped" && c.torque_feedback);
}

TEST(FaultMatrix, PaperCaseStudyMeetsTheIssueNumbers) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  app::FaultMatrixOptions o;
  const std::vector<app::FaultCase> cases = app::computeFaultMatrix(s, o);
  const app::FaultMatrixSummary sum = app::summarize(cases);
  EXPECT_EQ(sum.cases, 2 + 2 * 6 * 5 * 3);
  long worst_ac = 0, worst_de = 0;
  for (const app::FaultCase& c : cases) {
    SCOPED_TRACE(std::to_string(c.joint) + " " + c.kind + (c.torque_feedback ? " with" : " without") +
                 " torque feedback at " + std::to_string(c.t_fault_s) + " s");
    EXPECT_TRUE(c.error.empty()) << c.error;
    EXPECT_NE(c.outcome, "lost") << "reaction " << c.reaction << ", stop " << c.stop_time_s << " s";
    EXPECT_FALSE(c.false_detection) << c.fault_code;
    if (c.joint == 0) continue;
    EXPECT_TRUE(c.detected);
    if (visibleToAtoC(c)) {
      EXPECT_LE(c.detection_latency_cycles, 10) << c.fault_code;
      worst_ac = std::max(worst_ac, c.detection_latency_cycles);
    } else {
      EXPECT_LE(c.detection_latency_cycles, 200) << c.fault_code;
      worst_de = std::max(worst_de, c.detection_latency_cycles);
    }
    if (c.outcome == "stopped") {
      EXPECT_LE(c.stop_time_s, 0.5);
    }
    // A dead wrist actuator on this path: the arm keeps tracking (issue 4: <= 1 mm).
    if ((c.joint == 5 || c.joint == 6) && c.kind == "actuator_dead_reported") {
      EXPECT_EQ(c.outcome, "tracking");
      EXPECT_LE(c.post_fault_cart_rmse_m, 1e-3);
    }
  }
  EXPECT_EQ(sum.detected, sum.faults);
  EXPECT_EQ(sum.false_detections, 0);
  EXPECT_EQ(sum.lost, 0);
  std::printf("fault matrix: %d cases, %d/%d detected, %d false, %d lost; worst latency a-c %ld, d-e %ld cycles\n",
              sum.cases, sum.detected, sum.faults, sum.false_detections, sum.lost, worst_ac, worst_de);
}

TEST(FaultHandling, DeadShoulderIsInfeasibleAndTheArmStopsBraked) {
  // Joint 2 carries the arm: left passive it falls (the feasibility check's passive-load test),
  // so the arm stops on the ramp, the shoulder's brake holds it, and the mode latches.
  const config::Scenario s = parse(replaced(fileText("paper_ur10_j5_detect.yaml"), "{joint: 5, kind: actuator_dead_reported",
                                            "{joint: 2, kind: actuator_dead_reported"));
  const app::RunResult r = app::runController(s, "td_vdc", 100);
  const auto& m = r.metrics;
  std::printf("dead shoulder: %s -> %s (%s), at rest %.3f s after the stop began, drift %.2f mm\n", m.detected_code.c_str(),
              m.stop_cause.c_str(), m.infeasible_reason.c_str(), m.stopped_at_s - m.stop_started_at_s,
              1e3 * m.max_drift_after_stop_m);
  EXPECT_TRUE(m.finite);
  EXPECT_EQ(m.detected_joint, 2);
  EXPECT_EQ(m.stop_cause, "task_infeasible");
  EXPECT_NE(m.infeasible_reason, "none");
  EXPECT_LE(m.stop_started_at_s - m.detected_at_s, 1e-12);  // braking starts in the cycle it is confirmed
  ASSERT_GE(m.stopped_at_s, 0.0);
  EXPECT_LE(m.stopped_at_s - m.stop_started_at_s, 0.5);
  EXPECT_EQ(m.final_mode, "latched");
  EXPECT_LE(m.max_drift_after_stop_m, 0.05);
}

TEST(FaultHandling, FiveThenSixStopsWithinTheEnvelope) {
  const config::Scenario s = parse(replaced(fileText("paper_ur10_j5_detect.yaml"),
                                            "  - {joint: 5, kind: actuator_dead_reported, at_s: 2.0}\n",
                                            "  - {joint: 5, kind: actuator_dead_reported, at_s: 2.0}\n"
                                            "  - {joint: 6, kind: actuator_dead_reported, at_s: 3.0}\n"));
  const app::RunResult r = app::runController(s, "td_vdc", 100);
  const auto& m = r.metrics;
  std::printf("5 then 6: stop %s, at rest %.3f s after, drift %.3f mm, final %s\n", m.stop_cause.c_str(),
              m.stopped_at_s - m.stop_started_at_s, 1e3 * m.max_drift_after_stop_m, m.final_mode.c_str());
  EXPECT_TRUE(m.finite);
  EXPECT_NEAR(m.stop_started_at_s, 3.0, 11 * s.period_s);
  ASSERT_GE(m.stopped_at_s, 0.0);
  EXPECT_LE(m.stopped_at_s - m.stop_started_at_s, 0.5);
  EXPECT_EQ(m.final_mode, "latched");
  EXPECT_LE(m.post_fault_cart_rmse_m, 1e-3);  // tracking between the two faults
}

TEST(FaultHandling, TenMinutesFaultFreeWithRealisticSensingRaiseNothing) {
  // Realistic sensing (quantised noisy encoders, differentiated velocity, torque steps, one
  // period of delay, friction, an unmodelled 2 kg payload), disturbance (33), the CB3 plant
  // against the paper's model, every detector on: the pick-and-place cycle repeated for 600 s.
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic_detect.yaml");
  s.sim.faults.clear();
  ASSERT_EQ(s.waypoints.size(), 5u);  // start, 4 legs, back at the start at 6 s
  const int repeats = 100;
  s.path_repeats = repeats;
  s.duration_s = 6.0 * repeats;
  const app::RunResult r = app::runController(s, "td_vdc", 1000000);
  const auto& m = r.metrics;
  std::printf("600 s fault-free, realistic: detected %s on joint %d at %.4f s; final mode %s; RMSe %.3f %.3f %.3f mm; "
              "probe: min response ratio %.3f (threshold 0.5), max command boost %.3f (threshold 2)\n",
              m.detected_code.c_str(), m.detected_joint, m.detected_at_s, m.final_mode.c_str(), 1e3 * m.rmse_m[0],
              1e3 * m.rmse_m[1], 1e3 * m.rmse_m[2], m.min_probe_ratio, m.max_probe_boost);
  EXPECT_TRUE(m.finite);
  EXPECT_LT(m.detected_at_s, 0.0) << m.detected_code << " on joint " << m.detected_joint;
  EXPECT_EQ(m.final_mode, "fully_actuated");
}

// ---- bad fault-handling settings ----------------------------------------------------------

std::string refusal(const std::string& extra) {
  try {
    parse(fileText("paper_ur10_j5_detect.yaml") + extra);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(FaultHandlingFile, InconsistentThresholdsAreRefusedWithKeyAndRange) {
  EXPECT_THAT(refusal("fault_monitor: {torque_residual_cycles: 0}\n"),
              HasSubstr("torque_residual_cycles = 0 is not allowed: expected a confirmation count >= 1"));
  EXPECT_THAT(refusal("fault_monitor: {boot_timeout_cycles: 2, stale_cycles: 3}\n"),
              HasSubstr("boot_timeout_cycles = 2 is not allowed"));
  EXPECT_THAT(refusal("fault_monitor: {probe_min_ratio: .nan}\n"), HasSubstr("fault_monitor.probe_min_ratio: got '.nan'"));
  EXPECT_THAT(refusal("fault_monitor: {torque_residual_abs_Nm: [1, 1, 1, 1, 1, -1]}\n"),
              HasSubstr("torque_residual_abs_Nm[5]: got '-1'"));
  EXPECT_THAT(refusal("fault_monitor: {frozen_cycles: [50, 50, 50, 20, 20, 1]}\n"), HasSubstr("frozen_cycles = 1"));
  EXPECT_THAT(refusal("fault_monitor: {probe_window_cycles: 8}\n"), HasSubstr("probe_window_cycles = 8"));
  EXPECT_THAT(refusal("fault_monitor: {bogus: 1}\n"), HasSubstr("unknown key 'bogus'"));
  EXPECT_THAT(refusal("reactions: {on_actuator_fault: [continue_if_feasible, stop, safe_stop, safe_stop, safe_stop, safe_stop]}\n"),
              HasSubstr("reactions.on_actuator_fault[1]: got 'stop'; allowed: one of continue_if_feasible, safe_stop"));
  EXPECT_THAT(refusal("reactions: {max_stop_time_s: 0.6}\n"), HasSubstr("max_stop_time_s = 0.6"));
  EXPECT_THAT(refusal("feasibility: {max_torque_fraction: -1}\n"), HasSubstr("max_torque_fraction = -1"));
  EXPECT_EQ(refusal("fault_monitor: {probe_amplitude_Nm: [0, 0, 0, 4, 4, 4]}\nreactions: {max_passive: 1}\n"), "accepted");
}

}  // namespace
}  // namespace tdvdc
