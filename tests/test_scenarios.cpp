// The paper's case study and its variants, run in simulated time exactly as the main job runs
// them (app/src/runner.cpp), with the numbers the controller issue asks for asserted. Each test
// prints its table row so a failure shows what was measured.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <thread>

#include <nlohmann/json.hpp>

#include "config/config_error.hpp"
#include "config/scenario_file.hpp"
#include "report.hpp"
#include "runner.hpp"
#include "tdvdc/firmware/assembly.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using testing::HasSubstr;

std::map<std::string, app::RunMetrics> runScenario(const std::string& file, std::vector<std::string> names = {}) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/" + file);
  if (names.empty()) names = s.firmware.controllers.names();
  std::vector<app::RunResult> results(names.size());
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < names.size(); ++i) {
    threads.emplace_back([&, i] { results[i] = app::runController(s, names[i], 1000); });
  }
  for (auto& t : threads) t.join();
  std::map<std::string, app::RunMetrics> out;
  for (const auto& r : results) {
    const auto& m = r.metrics;
    std::printf("%s %-8s RMSe %.4f %.4f %.4f mm, t_c %.3f s, max|e_a| %.3e rad, post-fault RMSe %.5f mm, max %.5f mm, "
                "passive exc. %.3e rad, finite %d, in limits %d, Theorem-1 %.1e N m\n",
                file.c_str(), r.controller.c_str(), 1e3 * m.rmse_m[0], 1e3 * m.rmse_m[1], 1e3 * m.rmse_m[2], m.t_c_s,
                m.max_active_err_after_tc_rad, 1e3 * m.post_fault_cart_rmse_m, 1e3 * m.post_fault_cart_max_m,
                m.max_passive_excursion_rad, m.finite, m.within_torque_limits, m.max_passive_required_torque_Nm);
    out[r.controller] = m;
  }
  return out;
}

// The whole-run RMSe beside the paper's Table 2. It is almost all start-up transient, where the
// drives' torque limits decide (docs/results.md): the main scenario's TD-VDC stays within them
// and its ratio is only printed; at equal lambda and equal gain (TD-VDC's k_v = SMC-PFLC's tuned
// K, both saturating at start-up) the issue's bound is asserted.
void printWholeRunRatio(const char* what, const app::RunMetrics& td, const app::RunMetrics& smc) {
  std::printf("%s: whole-run RMSe TD-VDC / SMC-PFLC = %.3f / %.3f / %.3f (x / y / z)\n", what,
              td.rmse_m[0] / smc.rmse_m[0], td.rmse_m[1] / smc.rmse_m[1], td.rmse_m[2] / smc.rmse_m[2]);
}

TEST(Scenario, PaperCaseStudy) {
  auto r = runScenario("paper_ur10_j5.yaml", {"td_vdc", "smc_pflc"});
  const auto& td = r["td_vdc"];
  const auto& smc = r["smc_pflc"];
  EXPECT_TRUE(td.finite);
  EXPECT_TRUE(td.within_torque_limits);
  EXPECT_TRUE(td.converged);
  EXPECT_LE(td.max_active_err_after_tc_rad, 1e-3);  // the paper's alpha 1e-3
  EXPECT_LE(td.post_fault_cart_rmse_m, 1e-5);       // 0.01 mm
  EXPECT_LE(td.post_fault_cart_rmse_m, 0.5 * smc.post_fault_cart_rmse_m);
  EXPECT_LE(td.max_passive_required_torque_Nm, 1e-9);  // Theorem 1, every underactuated cycle
  EXPECT_TRUE(smc.finite);
  printWholeRunRatio("paper_ur10_j5 (TD-VDC within the torque limits)", td, smc);
}

TEST(Scenario, WholeRunRmseAtEqualLambdaAndGain) {
  auto r = runScenario("paper_ur10_j5_equal_gain.yaml", {"td_vdc", "smc_pflc"});
  const auto& td = r["td_vdc"];
  const auto& smc = r["smc_pflc"];
  printWholeRunRatio("equal lambda and gain", td, smc);
  ASSERT_TRUE(td.finite);
  ASSERT_TRUE(smc.finite);
  for (int axis = 0; axis < 3; ++axis) EXPECT_LE(td.rmse_m[axis], 1.1 * smc.rmse_m[axis]) << "axis " << axis;
  // The gain does not buy the start-up at the cost of what follows.
  EXPECT_LE(td.max_active_err_after_tc_rad, 1e-3);
  EXPECT_LE(td.post_fault_cart_rmse_m, 0.5 * smc.post_fault_cart_rmse_m);
  EXPECT_LE(td.max_passive_required_torque_Nm, 1e-9);
}

TEST(Scenario, PaperCaseStudyExactModelRunsAllControllers) {
  // Whoever wins with an exact model is reported (docs/results.md); here: all stay finite.
  auto r = runScenario("paper_ur10_j5_ideal.yaml");
  for (const auto& [name, m] : r) EXPECT_TRUE(m.finite) << name;
  EXPECT_LE(r["td_vdc"].max_passive_required_torque_Nm, 1e-9);
}

TEST(Scenario, RealisticSensing) {
  auto r = runScenario("paper_ur10_j5_realistic.yaml", {"td_vdc", "smc_pflc"});
  const auto& td = r["td_vdc"];
  EXPECT_TRUE(td.finite);
  EXPECT_LE(td.max_active_err_after_tc_rad, 2e-3);
  EXPECT_LE(td.post_fault_cart_rmse_m, 0.5 * r["smc_pflc"].post_fault_cart_rmse_m);
  EXPECT_LE(td.max_passive_required_torque_Nm, 1e-9);
}

TEST(Scenario, RealisticAtOneKilohertz) {
  auto r = runScenario("paper_ur10_j5_1khz.yaml", {"td_vdc"});
  EXPECT_TRUE(r["td_vdc"].finite);
  EXPECT_LE(r["td_vdc"].max_active_err_after_tc_rad, 4e-3);
}

// A shipped scenario's text with edits (each `from` must occur once), parsed where it lives.
config::Scenario editedScenario(const std::string& file, const std::vector<std::pair<std::string, std::string>>& edits) {
  std::ifstream in(test::kDataDir + "/scenarios/" + file);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const auto& [from, to] : edits) {
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    EXPECT_EQ(text.find(from, at + 1), std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
  }
  return config::parseScenario(text, file, test::kDataDir + "/scenarios");
}

// Issue 12's coarse case: 2^18 counts with 1 count of noise, joint 5 dead at 5.5 s. The
// encoder-differentiated first velocity sample is noise (about 0.2 rad/s); seeding the
// estimator with it put the shoulder at its torque limit 2 ms in. Start-up is from rest.
TEST(StartUp, CoarseEncodersStartWithinTheTorqueLimits) {
  const config::Scenario s = editedScenario(
      "paper_ur10_j5_realistic.yaml", {{"  preset: realistic\n", "  preset: realistic\n  encoder_counts_per_rev: 262144\n  encoder_noise_counts: 1.0\n"},
                                       {"at_s: 2.0}", "at_s: 5.5}"}});
  const app::RunMetrics m = app::runController(s, "td_vdc", 1000).metrics;
  std::printf("coarse: finite %d, in limits %d (first clamp %.4f s, joint %d), t_c %.3f s, max|e_a| %.3e rad, post-fault %.4f mm\n",
              m.finite, m.within_torque_limits, m.first_clamp_s, m.first_clamp_joint, m.t_c_s, m.max_active_err_after_tc_rad,
              1e3 * m.post_fault_cart_rmse_m);
  EXPECT_TRUE(m.finite);
  EXPECT_TRUE(m.within_torque_limits) << "first clamp at " << m.first_clamp_s << " s on joint " << m.first_clamp_joint;
  EXPECT_LE(m.max_active_err_after_tc_rad, 2e-3);
  EXPECT_LE(m.post_fault_cart_rmse_m, 0.2e-3);
}

// The soft start (task.start_settle_time_s): the reference begins where the arm is and joins the
// path within the settle time; without it the reference begins on the path, 0.02 rad away.
TEST(StartUp, TheSoftStartBeginsAtTheArmAndJoinsThePathWithinItsSettleTime) {
  const config::Scenario soft = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic.yaml");
  ASSERT_EQ(soft.firmware.task.start_settle_time_s, 0.5);
  const config::Scenario step = editedScenario("paper_ur10_j5_realistic.yaml", {{"start_settle_time_s: 0.5", "start_settle_time_s: 0"}});
  const app::RunResult a = app::runController(soft, "td_vdc", 1);
  const app::RunResult b = app::runController(step, "td_vdc", 1);
  double e0_soft = 0.0, e0_step = 0.0;
  for (int j = 0; j < 6; ++j) {
    e0_soft = std::max(e0_soft, std::abs(a.series.joint_err_rad[0][static_cast<std::size_t>(j)]));
    e0_step = std::max(e0_step, std::abs(b.series.joint_err_rad[0][static_cast<std::size_t>(j)]));
  }
  std::printf("first reference error: soft %.3e rad, step %.3e rad; t_c soft %.3f s, step %.3f s\n", e0_soft, e0_step,
              a.metrics.t_c_s, b.metrics.t_c_s);
  EXPECT_LE(e0_soft, 1e-4);  // a few counts of 2^20 and their noise
  EXPECT_NEAR(e0_step, 0.02, 1e-4);
  EXPECT_TRUE(a.metrics.converged);
  EXPECT_LE(a.metrics.t_c_s, 0.5);  // 2 % of the initial 39 mm within the settle time
  EXPECT_TRUE(a.metrics.within_torque_limits);
  EXPECT_LE(a.metrics.max_active_err_after_tc_rad, 2e-3);
}

// The set-up sweeps of the path (the feasibility table) see the path, whatever the start: a soft
// start must not blend their copy of the task from the zero state they feed it.
TEST(StartUp, TheFeasibilityTableIsThePathsWithOrWithoutTheSoftStart) {
  config::Scenario soft = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic.yaml");
  ASSERT_GT(soft.firmware.task.start_settle_time_s, 0.0);
  soft.firmware.fault_handling = fw::FaultHandling::kKnownInstantChecked;
  config::Scenario step = soft;
  step.firmware.task.start_settle_time_s = 0.0;
  fw::AssemblyOptions o;
  o.horizon_s = 2.0;
  const fw::FirmwareAssembly a(soft.firmware, soft.experiment.path, o);
  const fw::FirmwareAssembly b(step.firmware, step.experiment.path, o);
  ASSERT_NE(a.feasibility(), nullptr);
  ASSERT_NE(b.feasibility(), nullptr);
  for (double t : {0.0, 0.1, 0.3, 0.6, 1.2}) {
    for (int j = 0; j < 6; ++j) {
      const fw::FeasibilityMargins ma = a.feasibility()->margins(j, t), mb = b.feasibility()->margins(j, t);
      EXPECT_DOUBLE_EQ(ma.sigma_min_m, mb.sigma_min_m) << "t " << t << " joint " << j;
      EXPECT_DOUBLE_EQ(ma.torque_fraction, mb.torque_fraction) << "t " << t << " joint " << j;
      EXPECT_DOUBLE_EQ(ma.passive_drift_rad_s2, mb.passive_drift_rad_s2) << "t " << t << " joint " << j;
    }
  }
}

TEST(Scenario, FrictionlessPassiveJointReallySwings) {
  auto r = runScenario("paper_ur10_j5_free.yaml", {"td_vdc"});
  const auto& td = r["td_vdc"];
  EXPECT_TRUE(td.finite);
  EXPECT_LE(td.post_fault_cart_rmse_m, 1e-4);        // 0.1 mm
  EXPECT_GT(td.max_passive_excursion_rad, 0.05);     // it moves (0.5 N m friction: ~1e-4 rad)
}

// ---- a diverging controller is reported, not a crash ----------------------------------------

std::string scenarioText() {
  std::ifstream f(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

config::Scenario parse(const std::string& text) {
  return config::parseScenario(text, "edited_paper_ur10_j5.yaml", test::kDataDir + "/scenarios");
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(Scenario, DivergingControllerIsReportedWithItsTime) {
  // PD+g without any gain: only the nominal gravity model holds the arm, which is wrong (the
  // plant is the CB3 arm), so the arm falls away from its path until the run is called off.
  config::Scenario s = parse(scenarioText());
  s.experiment.duration_s = 3.0;
  s.firmware.controllers.pd_g->kp_Nm_per_rad.setZero();
  s.firmware.controllers.pd_g->kd_Nms_per_rad.setZero();
  const app::RunResult r = app::runController(s, "pd_g", 10);
  std::printf("diverged at %.4f s\n", r.metrics.diverged_at_s);
  EXPECT_FALSE(r.metrics.finite);
  EXPECT_GT(r.metrics.diverged_at_s, 0.0);
  EXPECT_LT(r.metrics.diverged_at_s, 3.0);
  EXPECT_LT(r.series.t_s.back(), 3.0) << "the run stops where it diverged";
  // Before the fault at 2 s: nothing after the fault to score, and it never settled.
  ASSERT_LT(r.metrics.diverged_at_s, 2.0);
  EXPECT_TRUE(std::isnan(r.metrics.post_fault_cart_rmse_m));
  EXPECT_TRUE(std::isnan(r.metrics.post_fault_cart_max_m));
  EXPECT_FALSE(r.metrics.converged);
  EXPECT_NEAR(r.metrics.t_c_s, r.metrics.diverged_at_s, 2e-4);
  test::ScopedTempDir dir("tdvdc_diverged_");
  app::writeResultsJson(s, {r}, (dir.path() / "results.json").string());
  std::ifstream json(dir.path() / "results.json");
  const std::string text((std::istreambuf_iterator<char>(json)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("\"post_fault_cart_rmse_m\": null"));
  EXPECT_THAT(text, HasSubstr("\"finite\": false"));
  const app::RunResult ok = app::runController(s, "td_vdc", 10);  // the others still run
  EXPECT_TRUE(ok.metrics.finite);
}

TEST(Scenario, RunWithoutAFaultHasNoPostFaultFigures) {
  // Nothing after a fault to score: null, not a 0 that reads as perfect; the run still settles.
  config::Scenario s = parse(scenarioText());
  s.experiment.duration_s = 1.0;
  s.experiment.faults.clear();
  const app::RunResult r = app::runController(s, "td_vdc", 10);
  EXPECT_TRUE(r.metrics.finite);
  EXPECT_TRUE(r.metrics.converged);
  EXPECT_TRUE(std::isnan(r.metrics.post_fault_cart_rmse_m));
  EXPECT_TRUE(std::isnan(r.metrics.post_fault_cart_max_m));
  EXPECT_EQ(app::millimetresOrDash(r.metrics.post_fault_cart_rmse_m, 4), "-");
  EXPECT_EQ(app::millimetresOrDash(0.00123, 4), "1.2300");
}

TEST(Scenario, ResultsJsonHoldsTheExactNumbersAndEscapedStrings) {
  // results.json parses (names are escaped), every number reads back as the very double that was
  // measured, and what was not measured (no fault: no post-fault window) is null.
  config::Scenario s = parse(scenarioText());
  s.name = "quote \" backslash \\ tab \t";
  s.experiment.duration_s = 0.5;
  s.experiment.faults.clear();
  const app::RunResult r = app::runController(s, "td_vdc", 10);
  test::ScopedTempDir dir("tdvdc_results_json_");
  app::writeResultsJson(s, {r}, (dir.path() / "results.json").string());
  std::ifstream f(dir.path() / "results.json");
  const nlohmann::json j = nlohmann::json::parse(f);  // throws on invalid JSON
  EXPECT_EQ(j.at("scenario").get<std::string>(), s.name);
  EXPECT_EQ(j.at("period_s").get<double>(), s.firmware.period_s);
  const nlohmann::json& c = j.at("controllers").at("td_vdc");
  const app::RunMetrics& m = r.metrics;
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(c.at("rmse_m").at(i).get<double>(), m.rmse_m[i]) << i;
  for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(c.at("peak_torque_Nm").at(i).get<double>(), m.peak_torque_Nm[i]) << i;
  EXPECT_EQ(c.at("t_c_s").get<double>(), m.t_c_s);
  EXPECT_EQ(c.at("max_active_err_after_tc_rad").get<double>(), m.max_active_err_after_tc_rad);
  EXPECT_EQ(c.at("wall_s").get<double>(), m.wall_s);
  EXPECT_TRUE(c.at("post_fault_cart_rmse_m").is_null());
  EXPECT_TRUE(c.at("fault_time_s").is_null());
  EXPECT_TRUE(c.at("diverged_at_s").is_null());
  EXPECT_EQ(c.at("final_mode").get<std::string>(), m.final_mode);
}

// ---- detection by the fault monitor instead of an announced fault ---------------------------

std::string detectText() {
  std::ifstream f(test::kDataDir + "/scenarios/paper_ur10_j5_detect.yaml");
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

TEST(Scenario, MonitorDetectsJoint5AndTheArmKeepsTracking) {
  const config::Scenario s = parse(detectText());
  const app::RunResult r = app::runController(s, "td_vdc", 100);
  const auto& m = r.metrics;
  std::printf("detected %s on joint %d at %.4f s, final mode %s, post-fault RMSe %.5f mm\n", m.detected_code.c_str(),
              m.detected_joint, m.detected_at_s, m.final_mode.c_str(), 1e3 * m.post_fault_cart_rmse_m);
  EXPECT_EQ(m.detected_code, "drive_reported_fault");
  EXPECT_EQ(m.detected_joint, 5);
  EXPECT_LE(m.detected_at_s - 2.0, 10 * s.firmware.period_s + 1e-12);  // within 10 cycles
  EXPECT_EQ(m.final_mode, "underactuated");
  EXPECT_TRUE(m.finite);
  EXPECT_LE(m.post_fault_cart_rmse_m, 1e-3);  // issue 4: <= 1 mm
  EXPECT_LE(m.post_fault_cart_rmse_m, 1e-5);  // and as good as the announced fault
}

TEST(Scenario, MonitorDetectsJoint6AndTheArmKeepsTracking) {
  const config::Scenario s = parse(replaced(detectText(), "{joint: 5, kind: actuator_dead_reported", "{joint: 6, kind: actuator_dead_reported"));
  const app::RunResult r = app::runController(s, "td_vdc", 100);
  EXPECT_EQ(r.metrics.detected_joint, 6);
  EXPECT_EQ(r.metrics.final_mode, "underactuated");
  EXPECT_LE(r.metrics.post_fault_cart_rmse_m, 1e-3);
  std::printf("joint 6 dead: post-fault RMSe %.5f mm\n", 1e3 * r.metrics.post_fault_cart_rmse_m);
}

TEST(Scenario, SecondDeadActuatorLeadsToAControlledStop) {
  // 5 then 6: the task cannot be held with two passive wrist joints (max_passive = 1), so the
  // arm stops on the safe-stop ramp and latches; the outcome is reported, nothing diverges.
  const config::Scenario s =
      parse(replaced(detectText(), "  - {joint: 5, kind: actuator_dead_reported, at_s: 2.0}\n",
                     "  - {joint: 5, kind: actuator_dead_reported, at_s: 2.0}\n"
                     "  - {joint: 6, kind: actuator_dead_reported, at_s: 3.0}\n"));
  const app::RunResult r = app::runController(s, "td_vdc", 100);
  std::printf("5 then 6: final mode %s, finite %d\n", r.metrics.final_mode.c_str(), r.metrics.finite);
  EXPECT_TRUE(r.metrics.finite);
  EXPECT_EQ(r.metrics.final_mode, "latched");
}

// ---- bad input refused before the run ------------------------------------------------------

std::string refusal(const std::string& text) {
  try {
    parse(text);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ScenarioFile, ShippedScenariosLoad) {
  for (const char* f : {"paper_ur10_j5", "paper_ur10_j5_ideal", "paper_ur10_j5_realistic", "paper_ur10_j5_1khz",
                        "paper_ur10_j5_free", "paper_ur10_j5_detect", "paper_ur10_j5_realistic_detect",
                        "paper_ur10_j5_healthy", "paper_ur10_j5_equal_gain"}) {
    EXPECT_NO_THROW(config::loadScenario(test::kDataDir + "/scenarios/" + f + ".yaml")) << f;
  }
}

TEST(ScenarioFile, MissingKeyIsRefused) {
  const std::string msg = refusal(replaced(scenarioText(), "duration_s: 8.0\n", ""));
  EXPECT_THAT(msg, HasSubstr("edited_paper_ur10_j5.yaml"));
  EXPECT_THAT(msg, HasSubstr("duration_s"));
}

TEST(ScenarioFile, NanAndInfAreRefused) {
  EXPECT_THAT(refusal(replaced(scenarioText(), "lambda_per_s: 20.0", "lambda_per_s: .nan")),
              HasSubstr("lambda_per_s: got '.nan'"));
  EXPECT_THAT(refusal(replaced(scenarioText(), "kv_per_s: 40,", "kv_per_s: .inf,")), HasSubstr("kv_per_s: got '.inf'"));
}

TEST(ScenarioFile, GammaOutsideOpenIntervalIsRefused) {
  for (const char* g : {"2.0", "0.0", "-1"}) {
    const std::string msg = refusal(replaced(scenarioText(), "gamma: 1.5", std::string("gamma: ") + g));
    EXPECT_THAT(msg, HasSubstr("controllers.td_vdc.gamma"));
    EXPECT_THAT(msg, HasSubstr(g));
    EXPECT_THAT(msg, HasSubstr("(0, 2)"));
  }
}

TEST(ScenarioFile, NegativeGainsAreRefused) {
  EXPECT_THAT(refusal(replaced(scenarioText(), "eta_rad_s2: 800,", "eta_rad_s2: -5,")),
              HasSubstr("controllers.smc_pflc.eta_rad_s2: got '-5'"));
  EXPECT_THAT(refusal(replaced(scenarioText(), "kd_Nms_per_rad: [400,", "kd_Nms_per_rad: [-1,")),
              HasSubstr("controllers.pd_g.kd_Nms_per_rad[0]"));
}

TEST(ScenarioFile, WaypointTimesMustIncrease) {
  const std::string msg = refusal(replaced(scenarioText(), "t_s: 3.0}", "t_s: 1.0}"));
  EXPECT_THAT(msg, HasSubstr("trajectory.waypoints[2].t_s"));
  EXPECT_THAT(msg, HasSubstr("strictly increasing"));
}

TEST(ScenarioFile, RepeatNeedsAClosedPath) {
  const std::string closed = replaced(scenarioText(), "trajectory:\n", "trajectory:\n  repeat: 3\n");
  EXPECT_EQ(refusal(closed), "accepted");  // the pick-and-place ends where it starts
  const std::string msg = refusal(replaced(closed, "{p_m: [-0.898, -0.164, 0.492], v_m_s: [0, 0, 0], t_s: 6.0}",
                                           "{p_m: [-0.898, -0.164, 0.392], v_m_s: [0, 0, 0], t_s: 6.0}"));
  EXPECT_THAT(msg, HasSubstr("trajectory.repeat: got '3', but the last waypoint's p_m '[-0.898, -0.164, 0.392]'"));
  EXPECT_THAT(msg, HasSubstr("allowed: 1, or a closed path"));
  EXPECT_THAT(msg, testing::Not(HasSubstr("trajectory: trajectory")));
}

TEST(ScenarioFile, WaypointOutOfReachIsRefused) {
  // The YAML list's index (0-based): the fourth entry, the place point.
  const std::string msg = refusal(replaced(scenarioText(), "[-0.500, -0.600, 0.292]", "[-2.500, -0.600, 0.292]"));
  EXPECT_THAT(msg, HasSubstr("edited_paper_ur10_j5.yaml:"));
  EXPECT_THAT(msg, HasSubstr("trajectory.waypoints[3].p_m: got '[-2.500, -0.600, 0.292]' (the path leaves the workspace"));
  EXPECT_THAT(msg, HasSubstr("m from the shoulder"));
  EXPECT_THAT(msg, HasSubstr("allowed: points the IK of models.nominal solves with trajectory.flange_orientation_W held"));
  EXPECT_THAT(msg, HasSubstr("|d4| = 0.1639 m"));
  EXPECT_THAT(msg, HasSubstr("1.184 m (||a2| - |a3|| to |a2| + |a3|)"));
}

TEST(ScenarioFile, StartOutOfReachIsRefusedAtItsKey) {
  const std::string msg = refusal(replaced(scenarioText(), "{p_m: [-0.898, -0.164, 0.492], v_m_s: [0, 0, 0], t_s: 0.0}",
                                           "{p_m: [-2.898, -0.164, 0.492], v_m_s: [0, 0, 0], t_s: 0.0}"));
  EXPECT_THAT(msg, HasSubstr("trajectory.waypoints[0].p_m: got '[-2.898, -0.164, 0.492]' (out of reach"));
  EXPECT_THAT(msg, HasSubstr("allowed: points the IK"));
}

TEST(ScenarioFile, OrientationThatIsNotARotationShowsTheMatrix) {
  const std::string msg = refusal(replaced(scenarioText(), "[[0, 1, 0], [1, 0, 0], [0, 0, -1]]", "[[0, 1, 0], [1, 0, 0], [0, 0, 0.5]]"));
  EXPECT_THAT(msg, HasSubstr("edited_paper_ur10_j5.yaml:"));
  EXPECT_THAT(msg, HasSubstr("trajectory.flange_orientation_W: got '[[0, 1, 0], [1, 0, 0], [0, 0, 0.5]]' (not a rotation matrix"));
  EXPECT_THAT(msg, HasSubstr("det = -0.5"));
  EXPECT_THAT(msg, HasSubstr("allowed: a rotation matrix"));
  EXPECT_THAT(msg, HasSubstr("orthonormal with det +1, to |R^T R - I| <= 1e-09"));
  // A reflection is orthonormal, but not a rotation.
  EXPECT_THAT(refusal(replaced(scenarioText(), "[[0, 1, 0], [1, 0, 0], [0, 0, -1]]", "[[0, 1, 0], [1, 0, 0], [0, 0, 1]]")),
              HasSubstr("(not a rotation matrix: |R^T R - I| = 0, det = -1)"));
}

TEST(ScenarioFile, MissingModelFileIsRefusedAtItsKey) {
  const std::string resolved = (std::filesystem::path(test::kDataDir) / "models" / "no_such_model.yaml").lexically_normal().string();
  for (const char* key : {"plant", "nominal"}) {
    const std::string from = std::string("  ") + key + ": ../models/";
    const std::string msg = refusal(replaced(scenarioText(), from, from + "no_such_model.yaml #"));
    EXPECT_THAT(msg, HasSubstr("edited_paper_ur10_j5.yaml:"));
    EXPECT_THAT(msg, HasSubstr(std::string("models.") + key + ": cannot open '" + resolved + "' (No such file or directory)"));
    EXPECT_THAT(msg, HasSubstr("allowed: a readable model file"));
  }
}

TEST(ScenarioFile, TooFewWaypointsAreRefusedOnce) {
  std::string text = scenarioText();
  const auto from = text.find("  waypoints:\n");
  const auto to = text.find("\ntask:");
  ASSERT_NE(from, std::string::npos);
  ASSERT_NE(to, std::string::npos);
  text.replace(from, to - from, "  waypoints: []");
  const std::string msg = refusal(text);
  EXPECT_THAT(msg, HasSubstr("edited_paper_ur10_j5.yaml:"));
  EXPECT_THAT(msg, HasSubstr("trajectory.waypoints: got '[]' (0 waypoints); allowed: a list of 2 to 32 waypoints"));
  EXPECT_THAT(msg, testing::Not(HasSubstr("trajectory: trajectory")));
}

TEST(ScenarioFile, EndWaypointsMustBeAtRest) {
  const std::string msg = refusal(replaced(scenarioText(), "v_m_s: [0, 0, 0], t_s: 6.0}", "v_m_s: [0.1, 0, 0], t_s: 6.0}"));
  EXPECT_THAT(msg, HasSubstr("trajectory.waypoints[4].v_m_s: got '[0.1, 0, 0]' at the last waypoint; allowed: [0, 0, 0]"));
}

TEST(ScenarioFile, FaultOnAJointThatDoesNotExistIsRefused) {
  const std::string msg = refusal(replaced(scenarioText(), "{joint: 5,", "{joint: 7,"));
  EXPECT_THAT(msg, HasSubstr("faults[0].joint: got '7'"));
  EXPECT_THAT(msg, HasSubstr("[1, 6]"));
}

TEST(ScenarioFile, UnknownControllerKeyIsRefused) {
  const std::string msg = refusal(replaced(scenarioText(), "kv_per_s: 40,", "kv_per_s: 40, kp: 3,"));
  EXPECT_THAT(msg, HasSubstr("unknown key 'kp'"));
}

// Every plot `tdvdc scenario` promises (docs/results_format.md) is written and non-empty, and the
// all-controller plot marks the fault instant as each controller's plots do. A short run: 2.5 s
// with the fault at 2 s, two controllers.
TEST(ScenarioPlots, EveryPromisedPlotIsWrittenAndMarksTheFault) {
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  s.experiment.duration_s = 2.5;
  ASSERT_FALSE(s.experiment.faults.empty());
  const std::vector<std::string> names = {"td_vdc", "pd_g"};
  std::vector<app::RunResult> results;
  for (const std::string& n : names) results.push_back(app::runController(s, n));
  test::ScopedTempDir dir("tdvdc_plots_");
  const std::string out = dir.path().string();
  for (const auto& r : results) app::writeSeriesCsv(r, out + "/" + r.controller + ".csv");
  ASSERT_TRUE(app::writePlots(s, results, out)) << "gnuplot failed or is missing: see " << out << "/plots.log";
  std::vector<std::string> plots = {"cartesian_error_all.png"};
  for (const std::string& n : names) {
    for (const char* suffix : {"_joint_errors.png", "_cartesian.png", "_torques.png"}) plots.push_back(n + suffix);
  }
  for (const std::string& p : plots) {
    SCOPED_TRACE(p);
    ASSERT_TRUE(std::filesystem::exists(out + "/" + p));
    EXPECT_GT(std::filesystem::file_size(out + "/" + p), 1000u);
  }
  // The script: the fault's arrow is set (not unset) for the all-controller plot.
  std::ifstream f(out + "/plots.gp");
  const std::string gp((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const std::size_t all = gp.find("cartesian_error_all.png");
  ASSERT_NE(all, std::string::npos);
  const std::size_t arrow = gp.rfind("arrow 1", all);
  ASSERT_NE(arrow, std::string::npos);
  const std::size_t line = gp.rfind('\n', arrow) + 1;
  EXPECT_EQ(gp.substr(line, 18), "set arrow 1 from 2") << "the fault is at 2 s: " << gp.substr(line, 80);
}

}  // namespace
}  // namespace tdvdc
