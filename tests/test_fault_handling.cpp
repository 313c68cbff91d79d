// Fault handling end to end on the paper's case study (issue 4; the fault matrix and the 10-minute
// run are in test_long_runs.cpp): an infeasible task ends in a braked stop within UR's 500 ms, two dead actuators one
// after the other are handled, an operator reset is bumpless, and bad fault-handling settings
// are refused at load.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <filesystem>
#include <iterator>
#include <unistd.h>

#include "config/config_error.hpp"
#include "config/scenario_file.hpp"
#include "fault_matrix.hpp"
#include "firmware_loop.hpp"
#include "runner.hpp"
#include "soak.hpp"
#include "tdvdc/firmware/control_cycle.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/firmware/task_feasibility.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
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

TEST(FaultHandling, AFrozenProbedWristIsHandedToItsBrakeWithoutAKickFromTheProbe) {
  // Realistic sensing, wrist 3 probed at 6 N m, its encoder frozen at 3.5 s: e confirms after the
  // noise's run (38 cycles) and the hand-over brakes the joint open loop from the velocity the model
  // predicts. The probe was accelerating the joint when its reading last changed: counted as the
  // reference torque, 38 cycles of its value there predicted ~5 rad/s that was not there, and the
  // hand-over's full-torque brake drove the wrist 0.067 rad (the 0.05 envelope) the other way.
  const config::Scenario s = parse(replaced(fileText("paper_ur10_j5_realistic_detect.yaml"),
                                            "{joint: 5, kind: actuator_dead_silent, at_s: 2.0}", "{joint: 6, kind: encoder_frozen, at_s: 3.5}"));
  ASSERT_EQ(s.firmware.monitor.probe_amplitude_Nm[5], 6.0);
  const app::RunResult r = app::runController(s, "td_vdc", 100);
  const auto& m = r.metrics;
  std::printf("frozen wrist 3: %s on joint %d after %.1f ms, joint drift in the stop %.4f rad, at rest after %.3f s\n",
              m.detected_code.c_str(), m.detected_joint, 1e3 * (m.detected_at_s - 3.5), m.max_joint_drift_after_stop_rad,
              m.stopped_at_s - m.stop_started_at_s);
  EXPECT_EQ(m.detected_code, "encoder_frozen");
  EXPECT_EQ(m.detected_joint, 6);
  ASSERT_GE(m.stop_started_at_s, 0.0);
  EXPECT_LE(m.max_joint_drift_after_stop_rad, 0.02);
  EXPECT_LE(m.stopped_at_s - m.stop_started_at_s, 0.5);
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
  EXPECT_NEAR(m.stop_started_at_s, 3.0, 11 * s.firmware.period_s);
  ASSERT_GE(m.stopped_at_s, 0.0);
  EXPECT_LE(m.stopped_at_s - m.stop_started_at_s, 0.5);
  EXPECT_EQ(m.final_mode, "latched");
  EXPECT_LE(m.post_fault_cart_rmse_m, 1e-3);  // tracking between the two faults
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

namespace tdvdc {
namespace {

// A flight-recorder file, summarised: its header, row count, first and last time, and whether a
// row carries joint 5's drive_reported_fault (0x201 = 513).
struct FlightFile {
  std::string header;
  long rows = 0;
  double t_first = -1.0, t_last = -1.0;
  bool fault_row = false;
};

FlightFile readFlightFile(const std::string& path) {
  FlightFile out;
  std::ifstream f(path);
  std::getline(f, out.header);
  std::string line;
  while (std::getline(f, line)) {
    const double t = std::stod(line.substr(line.find(',') + 1));
    if (out.t_first < 0.0) out.t_first = t;
    out.t_last = t;
    out.fault_row = out.fault_row || line.find(",513,5") != std::string::npos;
    ++out.rows;
  }
  return out;
}

// Runs paper_ur10_j5_detect's TD-VDC for duration_s with a flight-recorder directory.
app::RunResult runWithFlightRecorder(double duration_s, const std::string& dir) {
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_detect.yaml");
  s.experiment.duration_s = duration_s;
  std::filesystem::remove_all(dir);
  return app::runController(s, "td_vdc", 1000, dir);
}

TEST(FaultHandling, FlightRecorderIsWrittenOnTheFault) {
  const std::string dir = ::testing::TempDir() + "/tdvdc_flight_" + std::to_string(::getpid());
  const app::RunResult r = runWithFlightRecorder(8.0, dir);
  ASSERT_EQ(r.metrics.flight_files.size(), 1u);
  const FlightFile f = readFlightFile(r.metrics.flight_files[0]);
  std::printf("flight recorder: %ld rows, %.4f .. %.4f s\n", f.rows, f.t_first, f.t_last);
  EXPECT_THAT(f.header, HasSubstr("fault_code"));
  EXPECT_EQ(f.rows, 25000);                 // 2.5 s at 10 kHz: 2 s before the fault, 0.5 s after
  EXPECT_NEAR(f.t_last - 2.0, 0.5, 2e-3);   // the fault at 2 s, then the aftermath
  EXPECT_LE(f.t_first, 2.0 - 1.99);         // >= 2 s of history before it
  EXPECT_TRUE(f.fault_row);
  std::filesystem::remove_all(dir);
}

TEST(FaultHandling, FaultNearTheEndOfARunIsStillRecorded) {
  // The run ends 0.2 s after the fault, before the 0.5 s of aftermath: the file has what there is.
  const std::string dir = ::testing::TempDir() + "/tdvdc_flight_end_" + std::to_string(::getpid());
  const app::RunResult r = runWithFlightRecorder(2.2, dir);
  ASSERT_EQ(r.metrics.flight_files.size(), 1u);
  const FlightFile f = readFlightFile(r.metrics.flight_files[0]);
  std::printf("flight recorder, fault 0.2 s before the end: %ld rows, last at %.4f s\n", f.rows, f.t_last);
  EXPECT_NEAR(f.t_last, 2.2, 2e-3);
  EXPECT_NEAR(static_cast<double>(f.rows), 22000.0, 5.0);  // the whole run fits in the 2.5 s ring
  EXPECT_TRUE(f.fault_row);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tdvdc

namespace tdvdc {
namespace {

// Issue 12 item 5 (docs/results.md "A dead wrist 1 under load"): at 2 s on the paper path wrist 1
// holds up the wrist and the flange; dead, it is refused for its passive load. The check's figure
// comes from the nominal (Table 1) model, which puts far less gravity torque on joint 4 than the
// plant does: the figure is a lower bound, and the refusal holds a fortiori with a payload.
TEST(TaskFeasibility, ADeadWristOneIsRefusedForItsLoadWhichTheNominalModelUnderstates) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  const fw::CubicPath path = fw::makePath(s.experiment.path);
  test::Task task(s.firmware.nominal_model, path, s.experiment.path.flange_orientation_W,
                  s.experiment.path.ik_branch_guess_rad, s.firmware.task);
  const fw::TaskFeasibility f(task.model(), task, s.experiment.duration_s, s.firmware.feasibility);
  const double t_s = 2.0;
  fw::InfeasibleReason why = fw::InfeasibleReason::kNone;
  EXPECT_FALSE(f.feasible(1u << 3, t_s, &why));
  EXPECT_EQ(why, fw::InfeasibleReason::kPassiveLoad);
  const fw::FeasibilityMargins m = f.margins(3, t_s);
  EXPECT_GT(m.passive_drift_rad_s2, s.firmware.feasibility.max_passive_drift_rad_s2);
  // The load at the pose of t_s itself, on the nominal model and on the plant's (no payload).
  task.reset();
  fw::JointReference ref;
  const double T = task.period_s();
  for (long k = 0; k <= std::lround(t_s / T); ++k) {
    task.update(static_cast<double>(k) * T, fw::kNoJoints, fw::JointVec::Zero(), fw::JointVec::Zero(), ref);
  }
  const fw::ControlModel plant(s.plant.model, 1.0);
  double tau4_Nm[2] = {0, 0}, M44_kgm2[2] = {0, 0};
  const fw::Chain* chains[2] = {&task.model().chain(), &plant.chain()};
  for (int i = 0; i < 2; ++i) {
    fw::JointVec tau;
    fw::inverseDynamics(*chains[i], ref.q_rad, ref.qd_rad_s, ref.qdd_rad_s2, tau);
    fw::JointMat M;
    fw::massMatrix(*chains[i], ref.q_rad, M);
    tau4_Nm[i] = tau[3];
    M44_kgm2[i] = M(3, 3);
  }
  std::printf("wrist 1 at %.1f s (q4 %.3f rad): check's suffix figures: passive load %.2f rad/s^2 (limit %.1f), travel %.4f m "
              "(limit %.3f), torque fraction %.3f; at this pose: nominal tau_req,4 %.3f N m / M44 %.4f kg m^2 = %.1f rad/s^2, "
              "plant (no payload) %.3f N m / %.4f = %.1f rad/s^2\n",
              t_s, ref.q_rad[3], m.passive_drift_rad_s2, s.firmware.feasibility.max_passive_drift_rad_s2, m.passive_effect_m,
              s.firmware.feasibility.max_passive_effect_m, m.torque_fraction, tau4_Nm[0], M44_kgm2[0], tau4_Nm[0] / M44_kgm2[0],
              tau4_Nm[1], M44_kgm2[1], tau4_Nm[1] / M44_kgm2[1]);
  // The plant carries more on joint 4 than the nominal model says.
  EXPECT_GT(std::abs(tau4_Nm[1]), std::abs(tau4_Nm[0]));
}

TEST(TaskFeasibility, OnThePaperPathOnlyTheWristsCanGoPassive) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  const fw::CubicPath path = fw::makePath(s.experiment.path);
  const test::Task task(s.firmware.nominal_model, path, s.experiment.path.flange_orientation_W,
                        s.experiment.path.ik_branch_guess_rad, s.firmware.task);
  const fw::TaskFeasibility f(task.model(), task, s.experiment.duration_s, s.firmware.feasibility);
  for (double t : {0.5, 2.0, 3.5, 5.0, 7.9}) {
    SCOPED_TRACE(t);
    fw::InfeasibleReason why = fw::InfeasibleReason::kNone;
    EXPECT_TRUE(f.feasible(fw::kNoJoints, t, &why));
    // Joint 5 holds no load and the path never moves it; joint 6's axis runs through the flange.
    EXPECT_TRUE(f.feasible(1u << 4, t, &why)) << fw::reasonName(why);
    EXPECT_TRUE(f.feasible(1u << 5, t, &why)) << fw::reasonName(why);
    EXPECT_NEAR(f.margins(5, t).passive_effect_m, 0.0, 1e-9);
    // The base must turn for the rest of the path (in the final hold it has nothing left to do
    // and carries no gravity load); the shoulder, elbow and wrist 1 carry load.
    EXPECT_EQ(f.feasible(1u << 0, t, &why), t > 6.0) << fw::reasonName(why);
    EXPECT_FALSE(f.feasible(1u << 1, t, &why));
    EXPECT_FALSE(f.feasible(1u << 2, t, &why));
    EXPECT_EQ(why, fw::InfeasibleReason::kPassiveLoad);
    EXPECT_FALSE(f.feasible(1u << 3, t, &why));
    EXPECT_FALSE(f.feasible((1u << 4) | (1u << 5), t, &why));
    EXPECT_EQ(why, fw::InfeasibleReason::kTooManyPassive);
  }
  // The margins are worst cases over the remaining path: they can only relax as time goes on.
  for (int j = 0; j < 6; ++j) {
    EXPECT_LE(f.margins(j, 5.0).passive_drift_rad_s2, f.margins(j, 0.5).passive_drift_rad_s2 + 1e-12);
    EXPECT_GE(f.margins(j, 5.0).sigma_min_m, f.margins(j, 0.5).sigma_min_m - 1e-12);
  }
}

TEST(TaskFeasibility, BadParametersAreRefused) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  const fw::CubicPath path = fw::makePath(s.experiment.path);
  const test::Task task(s.firmware.nominal_model, path, s.experiment.path.flange_orientation_W,
                        s.experiment.path.ik_branch_guess_rad, s.firmware.task);
  fw::FeasibilityParams p;
  p.max_torque_fraction = 1.5;
  EXPECT_THROW(fw::TaskFeasibility(task.model(), task, 8.0, p), std::invalid_argument);
  p = {};
  p.min_sigma_m = std::nan("");
  EXPECT_THROW(fw::TaskFeasibility(task.model(), task, 8.0, p), std::invalid_argument);
  EXPECT_THROW(fw::TaskFeasibility(task.model(), task, 0.0, fw::FeasibilityParams{}), std::invalid_argument);
}

TEST(CubicPath, RepeatNeedsAClosedPathAndFoldsTime) {
  const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5.yaml");
  fw::CubicPath p(s.experiment.path.waypoints);
  p.setRepeats(3);
  EXPECT_DOUBLE_EQ(p.endTime(), 18.0);
  EXPECT_TRUE((p.sample(7.3).p_W_m - p.sample(1.3).p_W_m).norm() < 1e-12);
  EXPECT_TRUE((p.sample(19.0).p_W_m - p.sample(6.0).p_W_m).norm() < 1e-12);  // holds the end after
  std::vector<fw::Waypoint> open(s.experiment.path.waypoints.begin(), s.experiment.path.waypoints.end() - 1);
  open.back().v_W_m_s.setZero();
  fw::CubicPath q(open);
  EXPECT_THROW(q.setRepeats(2), std::invalid_argument);
  EXPECT_THROW(p.setRepeats(0), std::invalid_argument);
}

}  // namespace
}  // namespace tdvdc

namespace tdvdc {
namespace {

TEST(FaultHandling, OperatorResetIsTheOnlyWayBackAndItIsBumpless) {
  // Healthy simulated drives; faults injected as events: joint 5 reported dead at 2 s
  // (underactuated: its drive is disabled, the joint swings free), an operator reset rejoins it
  // at 3 s; joint 2's encoder "jumps" at 4 s (safe stop, brakes, latched), reset at 5 s.
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_detect.yaml");
  s.experiment.faults.clear();
  app::FirmwareLoop fl(s, app::LoopOptions{});
  hal::ControlLoop& loop = fl.loop();
  const fw::ControlCycle& cycle = fl.firmware().cycle();
  const fw::CartesianTask& task = fl.firmware().task();
  const sim::SimulatedDrives& drives = *fl.simulated();
  const fw::Chain plant_chain = fw::makeChain(s.plant.model);
  fw::JointVec prev_ref = fw::JointVec::Zero();
  double max_ref_step_after_reset = 0.0, max_speed_after_reset = 0.0, err_at_2_9 = 0.0, err_at_3_9 = 0.0, err_at_7_9 = 0.0;
  std::string mode_at[8];
  for (long k = 0; k < 80000; ++k) {
    const double t = 1e-4 * static_cast<double>(k);
    if (k == 25000) {
      EXPECT_FALSE(loop.operatorReset(0)) << "nothing to rejoin: refused";
    }
    if (k == 30000) {
      ASSERT_TRUE(loop.operatorReset(1u << 4)) << "rejoin joint 5, mode " << fw::modeName(cycle.mode()) << " cause " << fw::faultName(cycle.decision().cause) << " passive " << int(cycle.decision().passive);
    }
    if (k == 50000) {
      ASSERT_TRUE(loop.operatorReset(0)) << "leave the latch, mode " << fw::modeName(cycle.mode()) << " cause " << fw::faultName(cycle.decision().cause) << " passive " << int(cycle.decision().passive) << " unobs " << int(cycle.decision().unobservable);
    }
    loop.read();
    loop.estimate(t, 1e-4);
    loop.control();
    fw::FaultEvent e{};
    int n = 0;
    if (k == 20000) {
      e = {fw::FaultCode::kDriveReportedFault, 4, 20000};
      n = 1;
    }
    if (k == 40000) {
      e = {fw::FaultCode::kEncoderJump, 1, 40000};
      n = 1;
    }
    loop.monitor(&e, n);
    const fw::JointVec& r = cycle.reference().q_rad;
    if ((k > 30000 && k < 32000) || (k > 50000 && k < 60000)) {
      double step = 0.0;
      for (int j = 0; j < 6; ++j) {
        if (!fw::inMask(cycle.passive(), j)) step = std::max(step, std::abs(r[j] - prev_ref[j]));
      }
      max_ref_step_after_reset = std::max(max_ref_step_after_reset, step);
      max_speed_after_reset = std::max(max_speed_after_reset, drives.plant().velocity().cwiseAbs().maxCoeff());
    }
    prev_ref = r;
    if (k % 10000 == 5000) mode_at[k / 10000] = fw::modeName(cycle.mode());
    const double err = (task.desired().p_W_m - fw::flangePose(plant_chain, drives.plant().position()).translation()).norm();
    if (k == 29000) err_at_2_9 = err;
    if (k == 39000) err_at_3_9 = err;
    if (k == 79000) err_at_7_9 = err;
    loop.write();
  }
  std::printf("reset: max reference step %.2e rad/cycle, max joint speed %.3f rad/s; error %.4f mm (underactuated), "
              "%.4f mm (0.9 s after rejoining), %.4f mm (2.9 s after leaving the latch)\n",
              max_ref_step_after_reset, max_speed_after_reset, 1e3 * err_at_2_9, 1e3 * err_at_3_9, 1e3 * err_at_7_9);
  EXPECT_EQ(mode_at[2], "underactuated");
  EXPECT_EQ(mode_at[3], "fully_actuated");
  EXPECT_EQ(mode_at[4], "latched");  // nothing recovers by itself
  EXPECT_EQ(mode_at[5], "fully_actuated");
  // Bumpless: the reference moves at most what a joint at its speed limit moves in one cycle.
  EXPECT_LE(max_ref_step_after_reset, 3.2 * 1e-4);
  EXPECT_LE(max_speed_after_reset, 2.0);
  EXPECT_LE(err_at_3_9, 1e-3);  // back on the path within a second
  EXPECT_LE(err_at_7_9, 1e-3);
}

// The matrix's judgement (issue 13): each fault kind's class and codes, and a summary that counts
// right and wrong isolations, misses and wrong reactions apart.
TEST(FaultMatrixJudgement, ClassesCodesAndTheSummaryCountsEachOutcomeApart) {
  EXPECT_EQ(app::faultClassOf("encoder_frozen"), "sensing");
  EXPECT_EQ(app::faultClassOf("actuator_dead_silent"), "actuation");
  EXPECT_EQ(app::faultClassOf("drive_silent"), "communication");
  EXPECT_EQ(app::faultClassOf("none"), "none");
  EXPECT_THROW((void)app::faultClassOf("gremlins"), std::invalid_argument);
  const std::vector<std::string> sensing = app::codesOfClass("sensing");
  EXPECT_NE(std::find(sensing.begin(), sensing.end(), "encoder_frozen"), sensing.end());
  const std::vector<std::string> actuation = app::codesOfClass("actuation");
  EXPECT_EQ(std::find(actuation.begin(), actuation.end(), "encoder_frozen"), actuation.end())
      << "a frozen encoder is never an actuation diagnosis";

  std::vector<app::FaultCase> cases(5);
  cases[0].joint = 0;  // fault-free, nothing detected, nothing done: right
  cases[0].reaction_correct = true;
  cases[1].joint = 3;  // right
  cases[1].detected = cases[1].isolation_correct = cases[1].reaction_correct = true;
  cases[2].joint = 3;  // detected on the wrong joint, wrong reaction
  cases[2].detected = true;
  cases[3].joint = 5;  // missed
  cases[4].joint = 2;  // right joint and code class, wrong reaction
  cases[4].detected = cases[4].isolation_correct = true;
  const app::FaultMatrixSummary s = app::summarize(cases);
  EXPECT_EQ(s.cases, 5);
  EXPECT_EQ(s.faults, 4);
  EXPECT_EQ(s.isolated_correctly, 2);
  EXPECT_EQ(s.isolated_wrongly, 1);
  EXPECT_EQ(s.missed, 1);
  EXPECT_EQ(s.reactions_wrong, 3);
}

// The fault matrix's picture (fault_matrix.png, docs/fault_monitor.md) from a few judged cases:
// detected (two modes), missed, wrongly isolated and a fault-free row, both torque settings.
TEST(FaultMatrixPlot, IsWrittenAndNonEmpty) {
  std::vector<app::FaultCase> cases;
  const auto add = [&](int joint, const char* kind, bool tf, double t, long latency, const char* mode, bool iso) {
    app::FaultCase c;
    c.joint = joint;
    c.kind = kind;
    c.torque_feedback = tf;
    c.t_fault_s = t;
    c.detected = latency >= 0;
    c.detection_latency_cycles = latency;
    c.final_mode = mode;
    c.isolation_correct = iso;
    cases.push_back(c);
  };
  add(0, "none", true, 0.0, -1, "fully_actuated", false);
  add(5, "actuator_dead_reported", true, 2.0, 1, "underactuated", true);
  add(1, "actuator_dead_silent", true, 3.5, 93, "safe_stop", true);
  add(4, "encoder_frozen", false, 2.0, 12, "latched", false);
  add(6, "torque_capped", false, 5.0, -1, "fully_actuated", false);
  test::ScopedTempDir dir("tdvdc_fm_plot_");
  ASSERT_TRUE(app::writeFaultMatrixPlot("unit", cases, dir.path().string()))
      << "gnuplot failed or is missing: see " << dir.file("fault_matrix_plot.log");
  ASSERT_TRUE(std::filesystem::exists(dir.file("fault_matrix.png")));
  EXPECT_GT(std::filesystem::file_size(dir.file("fault_matrix.png")), 1000u);
}

// `tdvdc soak`'s segments (docs/fault_monitor.md, "Soak"): deterministic in (seed, index), each its
// own noise seed, a payload in [0, 3) kg, torque feedback alternating, the scenario's faults
// removed; a few short segments run through the fault matrix's fault-free case.
TEST(Soak, SegmentsDifferAndRunFaultFree) {
  const config::Scenario base = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic_detect.yaml");
  ASSERT_FALSE(base.experiment.faults.empty());
  app::SoakOptions o;
  o.hours = 3.0 / 3600.0;
  o.segment_s = 1.0;
  const app::SoakSegment a = app::soakSegment(o, 0), b = app::soakSegment(o, 1);
  EXPECT_NE(a.noise_seed, b.noise_seed);
  EXPECT_NE(a.payload_kg, b.payload_kg);
  EXPECT_NE(a.torque_feedback, b.torque_feedback);
  EXPECT_EQ(app::soakSegment(o, 1).noise_seed, b.noise_seed) << "a segment can be rerun alone";
  double lo = 10.0, hi = 0.0;
  for (int i = 0; i < 200; ++i) {
    const double m = app::soakSegment(o, i).payload_kg;
    lo = std::min(lo, m);
    hi = std::max(hi, m);
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(lo, 0.2);
  EXPECT_LT(hi, 3.0);
  EXPECT_GT(hi, 2.8);
  const config::Scenario s = app::soakScenario(base, o, b);
  EXPECT_TRUE(s.experiment.faults.empty());
  EXPECT_EQ(s.experiment.duration_s, 1.0);
  EXPECT_EQ(s.plant.sim.noise_seed, b.noise_seed);
  EXPECT_EQ(s.plant.sim.payload.mass_kg, b.payload_kg);
  // A segment longer than the closed path repeats it.
  o.segment_s = 20.0;
  EXPECT_EQ(app::soakScenario(base, o, a).experiment.path.repeats, 4);
  o.segment_s = 0.05;
  EXPECT_THROW((void)app::soakScenario(base, o, a), std::invalid_argument);
  o.segment_s = 1.0;
  const app::SoakResult r = app::runSoak(base, o);
  EXPECT_EQ(r.segments, 3);
  EXPECT_EQ(r.cycles, 30000);
  EXPECT_TRUE(r.errors.empty());
  EXPECT_TRUE(r.false_detections.empty());
}

}  // namespace
}  // namespace tdvdc
