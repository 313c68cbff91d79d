// The long system runs of issue 4 (label "long": the release preset runs them; the sanitizer
// and rtcheck presets leave them out, where they would take ~30 min, and run every unit and
// scenario test of the same code): the whole fault matrix on the paper's case study, ten
// minutes of fault-free running with realistic sensing, and a one-hour soak.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "config/scenario_file.hpp"
#include "fault_matrix.hpp"
#include "runner.hpp"
#include "soak.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

// Faults the drive itself reports (a), a torque measurement shows (b) or the bus shows (c).
bool visibleToAtoC(const app::FaultCase& c) {
  return c.kind == "actuator_dead_reported" || c.kind == "drive_silent" || (c.kind == "torque_capped" && c.torque_feedback);
}

// Issue 13 item 5's isolation latencies [cycles at 10 kHz]: what a, b or c see; a dead actuator
// only d can see (silent, with or without torque feedback: the drive's reading shows what it was
// told); a frozen encoder.
struct LatencyBounds {
  long a_to_c = 5;
  long dead_silent = 50;
  long encoder_frozen = 20;
  long other = 200;  // a torque cap without torque feedback (d's probe boost)
};

// Every case of the matrix: isolated right, reacted right, no false detection, none lost, every
// stop within UR's envelope, each kind within its latency bound, except where `physics_limited`
// says physics forbids one (the case must still be found, isolated, reacted to and end safe).
// Prints max and median per kind, and each case exempted from its bound.
void expectMatrixMeets(const config::Scenario& s, const std::vector<app::FaultCase>& cases, const LatencyBounds& b, bool realistic,
                       const std::function<const char*(const app::FaultCase&)>& physics_limited = {}) {
  const app::FaultMatrixSummary sum = app::summarize(cases);
  EXPECT_EQ(sum.cases, 2 + 2 * 6 * 5 * 3);
  std::map<std::string, std::vector<long>> latency;  // per kind (+ " tf" with torque feedback)
  for (const app::FaultCase& c : cases) {
    SCOPED_TRACE(std::to_string(c.joint) + " " + c.kind + (c.torque_feedback ? " with" : " without") +
                 " torque feedback at " + std::to_string(c.t_fault_s) + " s");
    EXPECT_TRUE(c.error.empty()) << c.error;
    EXPECT_NE(c.outcome, "lost") << "reaction " << c.reaction << ", stop " << c.stop_time_s << " s";
    EXPECT_FALSE(c.false_detection) << c.fault_code;
    if (c.joint == 0) continue;
    EXPECT_TRUE(c.detected);
    const long bound = visibleToAtoC(c) ? b.a_to_c
                       : c.kind == "actuator_dead_silent" ? b.dead_silent
                       : c.kind == "encoder_frozen"       ? b.encoder_frozen
                                                          : b.other;
    const char* why = physics_limited ? physics_limited(c) : nullptr;
    if (why == nullptr) {
      EXPECT_LE(c.detection_latency_cycles, bound) << c.fault_code;
    } else {
      std::printf("  not bounded (%s): joint %d %s %s torque feedback at %.1f s: %ld cycles, %s\n", why, c.joint, c.kind.c_str(),
                  c.torque_feedback ? "with" : "without", c.t_fault_s, c.detection_latency_cycles, c.final_mode.c_str());
    }
    latency[c.kind + (c.kind == "torque_capped" ? (c.torque_feedback ? " (b)" : " (d)") : "")].push_back(c.detection_latency_cycles);
    // Judged on the diagnosis (issue 13): the right joint, a code of the kind's class, and the
    // reaction the class calls for (a sensing fault must not be taken for a dead actuator).
    EXPECT_TRUE(c.isolation_correct) << c.fault_code << " on joint " << c.isolated_joint;
    EXPECT_TRUE(c.reaction_correct) << "expected " << c.reaction_expected << ", took " << c.reaction_taken;
    // Every stop, hand-over included, within UR's envelope: at rest within 0.5 s, <= 0.05 rad.
    if (c.stop_drift_rad >= 0.0) {
      EXPECT_EQ(c.outcome, "stopped");
      EXPECT_LE(c.stop_time_s, 0.5);
      EXPECT_LE(c.stop_drift_rad, 0.05);
    }
    // A dead wrist actuator on this path: the arm keeps tracking (issue 4: <= 1 mm).
    if (!realistic && (c.joint == 5 || c.joint == 6) && c.kind == "actuator_dead_reported") {
      EXPECT_EQ(c.outcome, "tracking");
      EXPECT_LE(c.post_fault_cart_rmse_m, 1e-3);
    }
  }
  EXPECT_EQ(sum.detected, sum.faults);
  EXPECT_EQ(sum.isolated_correctly, sum.faults);
  EXPECT_EQ(sum.isolated_wrongly, 0);
  EXPECT_EQ(sum.missed, 0);
  EXPECT_EQ(sum.reactions_wrong, 0);
  EXPECT_EQ(sum.false_detections, 0);
  EXPECT_EQ(sum.lost, 0);
  // Its picture (`tdvdc fault-matrix` writes it beside fault_matrix.json).
  test::ScopedTempDir dir("tdvdc_fault_matrix_");
  EXPECT_TRUE(app::writeFaultMatrixPlot(s.name, cases, dir.path().string()))
      << "gnuplot failed or is missing: see " << dir.file("fault_matrix_plot.log");
  ASSERT_TRUE(std::filesystem::exists(dir.file("fault_matrix.png")));
  EXPECT_GT(std::filesystem::file_size(dir.file("fault_matrix.png")), 1000u);
  std::printf("fault matrix: %d cases, %d/%d isolated correctly (%d wrongly, %d missed), %d false, %d wrong reactions, "
              "%d lost; latency [cycles] per kind:\n",
              sum.cases, sum.isolated_correctly, sum.faults, sum.isolated_wrongly, sum.missed, sum.false_detections,
              sum.reactions_wrong, sum.lost);
  for (auto& [kind, l] : latency) {
    std::sort(l.begin(), l.end());
    const double median = l.size() % 2 ? l[l.size() / 2] : 0.5 * (l[l.size() / 2 - 1] + l[l.size() / 2]);
    std::printf("  %-28s max %4ld  median %6.1f  (%zu cases)\n", kind.c_str(), l.back(), median, l.size());
  }
}

TEST(FaultMatrix, PaperCaseStudyMeetsTheIssueNumbers) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  expectMatrixMeets(s, app::computeFaultMatrix(s, app::FaultMatrixOptions{}), LatencyBounds{}, false);
}

// The same matrix with realistic sensing (quantised noisy encoders, differentiated velocity,
// torque steps, one period of delay, an unmodelled 2 kg payload): the latency bounds may double,
// and where physics forbids a bound the case must still be found, isolated, reacted to and end in
// a stop within UR's envelope (docs/fault_monitor.md, "Measured"). Two such limits, each derived
// here from the fault-free run, not listed:
//  - an actuator fault only d can see (silent, or a cap without torque feedback) on a joint that
//    has no probe and that gravity never loads (the base's vertical axis): the path's next
//    acceleration of that joint is the first evidence there is;
//  - a frozen encoder on a joint whose reference moves slower than e's v_min at the fault: a
//    healthy joint may stick under so slow a reference, so e does not judge it and only d's TDE
//    test sees the frozen reading's effect.
TEST(FaultMatrix, RealisticSensingMeetsTheIssueNumbers) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic_detect.yaml");
  config::Scenario clean = s;
  clean.experiment.faults.clear();
  const app::RunResult free_run = app::runController(clean, "td_vdc", 1);
  const app::RunSeries& ser = free_run.series;
  ASSERT_GT(ser.t_s.size(), 100u);
  const fw::Chain plant = fw::makeChain(s.plant.model);
  const fw::MonitorParams& mp = s.firmware.monitor;
  // The sample at t and its reference speed (q_ref = q + e, differenced) and gravity torque.
  const auto at = [&](double t_s) {
    const auto it = std::lower_bound(ser.t_s.begin(), ser.t_s.end(), t_s);
    return static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(it - ser.t_s.begin(), 1, static_cast<std::ptrdiff_t>(ser.t_s.size()) - 1));
  };
  const auto refSpeed = [&](int j, double t_s) {
    const std::size_t i = at(t_s);
    const auto k = static_cast<std::size_t>(j);
    const double q1 = ser.q_rad[i][k] + ser.joint_err_rad[i][k], q0 = ser.q_rad[i - 1][k] + ser.joint_err_rad[i - 1][k];
    return std::abs(q1 - q0) / (ser.t_s[i] - ser.t_s[i - 1]);
  };
  const auto gravityLoad = [&](int j, double t_s) {
    const std::size_t i = at(t_s);
    fw::JointVec q, g;
    for (int n = 0; n < fw::kNumJoints; ++n) q[n] = ser.q_rad[i][static_cast<std::size_t>(n)];
    fw::gravityTorques(plant, q, g);
    return std::abs(g[j]);
  };
  const auto limited = [&](const app::FaultCase& c) -> const char* {
    const int j = c.joint - 1;
    const bool d_only = c.kind == "actuator_dead_silent" || (c.kind == "torque_capped" && !c.torque_feedback);
    if (d_only && mp.probe_amplitude_Nm[j] == 0.0 && gravityLoad(j, c.t_fault_s) < 1e-6) return "no probe, no gravity load";
    if (c.kind == "encoder_frozen" && refSpeed(j, c.t_fault_s) < mp.frozen_min_ref_speed_rad_s) return "reference slower than v_min";
    return nullptr;
  };
  LatencyBounds b;
  b.a_to_c = 10;
  b.dead_silent = 100;
  b.encoder_frozen = 40;
  b.other = 400;
  expectMatrixMeets(s, app::computeFaultMatrix(s, app::FaultMatrixOptions{}), b, true, limited);
}

TEST(FaultHandling, TenMinutesFaultFreeWithRealisticSensingRaiseNothing) {
  // Realistic sensing (quantised noisy encoders, differentiated velocity, torque steps, one
  // period of delay, friction, an unmodelled 2 kg payload), disturbance (33), the CB3 plant
  // against the paper's model, every detector on: the pick-and-place cycle repeated for 600 s.
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic_detect.yaml");
  s.experiment.faults.clear();
  ASSERT_EQ(s.experiment.path.waypoints.size(), 5u);  // start, 4 legs, back at the start at 6 s
  const int repeats = 100;
  s.experiment.path.repeats = repeats;
  s.experiment.duration_s = 6.0 * repeats;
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

TEST(Soak, OneSimulatedHourWithoutAFalseDetection) {
  // `tdvdc soak` for 1 h: 450 fault-free 8 s segments of the realistic detect scenario (its fault
  // removed), each with its own encoder-noise seed, an unmodelled payload of 0-3 kg and torque
  // feedback on or off, every detector with d and its wrist probe (docs/fault_monitor.md, "Soak").
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic_detect.yaml");
  app::SoakOptions o;
  o.hours = 1.0;
  const app::SoakResult r = app::runSoak(s, o);
  std::printf("soak: %.3f simulated h, %d segments, %ld cycles, %.1f s wall, %.1f s CPU (%.3g cycles per CPU second) on %u "
              "threads; %zu false detections, %llu warnings; probe margins: min ratio %.3f, max boost %.3f; payload up to %.2f kg\n",
              r.simulated_h, r.segments, r.cycles, r.wall_s, r.cpu_s, static_cast<double>(r.cycles) / r.cpu_s, r.threads,
              r.false_detections.size(), static_cast<unsigned long long>(r.warnings), r.min_probe_ratio, r.max_probe_boost,
              r.max_payload_kg);
  EXPECT_GE(r.simulated_h, 1.0);
  EXPECT_EQ(r.segments, 450);
  EXPECT_GT(r.max_payload_kg, 2.9) << "the payloads span 0-3 kg";
  EXPECT_TRUE(r.errors.empty()) << r.errors.front();
  for (const app::SoakFalseDetection& d : r.false_detections) {
    ADD_FAILURE() << "segment " << d.segment << " (seed " << d.params.noise_seed << ", payload " << d.params.payload_kg
                  << " kg, torque feedback " << d.params.torque_feedback << "): " << d.code << " on joint " << d.joint
                  << " at cycle " << d.cycle << "; residual " << d.residual_Nm << " N m, effectiveness "
                  << d.effectiveness_Nm << " N m, probe ratio " << d.probe_ratio << ", boost " << d.probe_boost;
  }
  EXPECT_EQ(r.falsePerHour(), 0.0);
}

}  // namespace
}  // namespace tdvdc
