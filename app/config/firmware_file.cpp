#include "config/firmware_file.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "config/model_file.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/control_model.hpp"

namespace tdvdc::config {

const std::vector<std::string> kFirmwareKeys = {"period_s", "models", "task", "fault_handling", "fault_monitor",
                                                "reactions", "feasibility", "lambda_per_s", "velocity_filter_hz",
                                                "controllers", "trajectory", "estimator"};
const std::vector<std::string> kScenarioOnlyKeys = {"name", "description", "duration_s", "plant", "disturbance",
                                                    "initial_offset_rad", "faults"};

fw::JointVec readJointVec(const YamlField& f, const NumberRange& range) {
  const std::vector<double> v = readDoubleList(f, fw::kNumJoints, range);
  fw::JointVec out;
  for (int j = 0; j < fw::kNumJoints; ++j) out[j] = v[static_cast<std::size_t>(j)];
  return out;
}

std::string resolvePath(const YamlField& f, const std::string& base_dir) {
  const std::filesystem::path p(readString(f));
  return (p.is_absolute() ? p : std::filesystem::path(base_dir) / p).lexically_normal().string();
}

// A model file named at `f` (models.plant, models.nominal), `path` resolved: one that cannot be
// opened is reported at the scenario's key; what is wrong inside it, at the model file's own line.
fw::RobotModel loadModelAt(const YamlField& f, const std::string& path) {
  const char* allowed = "a readable model file (docs/model_format.md), relative to the scenario file's directory or absolute";
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) fail(f, "cannot open '" + path + "' (a directory)", allowed);
  errno = 0;
  if (!std::ifstream(path)) {
    const int err = errno;
    fail(f, "cannot open '" + path + "' (" + (err != 0 ? std::strerror(err) : "unreadable") + ")", allowed);
  }
  return loadRobotModel(path);
}

namespace {

std::string shortNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// trajectory.flange_orientation_W: the firmware's test (CartesianTask), reported with the matrix.
void checkRotation(const YamlField& f, const fw::Mat3& R) {
  if (fw::isRotationMatrix(R)) return;
  fail(f,
       "got " + writtenValue(f.node) + " (not a rotation matrix: |R^T R - I| = " + shortNumber(fw::orthonormalityError(R)) +
           ", det = " + shortNumber(R.determinant()) + ")",
       "a rotation matrix (rows of R_W_flange): orthonormal with det +1, to |R^T R - I| <= " +
           formatNumber(fw::kRotationTolerance) + " (Frobenius norm; write about 10 significant digits)");
}

// ---- fault_monitor, reactions, feasibility -------------------------------------------------------
// Every key optional (the firmware's defaults otherwise); the consistency rules (a boot timeout
// longer than the freshness timeout, confirmation counts >= 1, ...) are the firmware's validate().


template <class Int>
std::array<Int, fw::kNumJoints> readJointInts(const YamlField& f, int lo, int hi) {
  requireSequence(f, fw::kNumJoints);
  std::array<Int, fw::kNumJoints> out{};
  for (std::size_t i = 0; i < fw::kNumJoints; ++i) out[i] = static_cast<Int>(readInt(element(f, i), lo, hi));
  return out;
}

std::array<bool, fw::kNumJoints> readJointBools(const YamlField& f) {
  requireSequence(f, fw::kNumJoints);
  std::array<bool, fw::kNumJoints> out{};
  for (std::size_t i = 0; i < fw::kNumJoints; ++i) out[i] = readBool(element(f, i));
  return out;
}

void readMonitor(const YamlField& m, fw::MonitorParams& p) {
  requireKeys(m, {"drive_reported", "enable_timeout_cycles", "torque_tracking", "torque_residual_abs_Nm", "torque_residual_rel",
                  "torque_residual_cycles", "stale_cycles", "boot_timeout_cycles", "actuator_effectiveness",
                  "effectiveness_window_cycles", "effectiveness_filter_hz", "effectiveness_threshold_Nm",
                  "effectiveness_cycles", "warmup_cycles", "probe_amplitude_Nm", "probe_response_test",
                  "probe_window_cycles", "probe_first_harmonic", "probe_learn_time_s", "probe_min_ratio",
                  "probe_max_boost", "encoder_plausibility", "frozen_cycles", "frozen_confirm_cycles",
                  "frozen_min_ref_speed_rad_s", "frozen_min_counts", "jump_margin_rad", "encoder_resolution_rad", "torque_resolution_Nm",
                  "probe_ratio_margin", "probe_boost_margin", "probe_noise_sigmas", "probe_noise_time_s",
                  "probe_regime_factor", "probe_drop_fraction", "encoder_noise_counts",
                  "frozen_noise_probability"});
  const auto any = NumberRange::finite();
  if (auto f = optionalKey(m, "drive_reported")) p.drive_reported = readBool(*f);
  if (auto f = optionalKey(m, "enable_timeout_cycles")) p.enable_timeout_cycles = readInt(*f, -1000000, 100000000);
  if (auto f = optionalKey(m, "torque_tracking")) p.torque_tracking = readBool(*f);
  if (auto f = optionalKey(m, "torque_residual_abs_Nm")) p.torque_residual_abs_Nm = readJointVec(*f, NumberRange::nonNegative());
  if (auto f = optionalKey(m, "torque_residual_rel")) p.torque_residual_rel = readDouble(*f, any);
  if (auto f = optionalKey(m, "torque_residual_cycles")) p.torque_residual_cycles = readInt(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "stale_cycles")) p.stale_cycles = readInt(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "boot_timeout_cycles")) p.boot_timeout_cycles = readInt(*f, -100000000, 100000000);
  if (auto f = optionalKey(m, "actuator_effectiveness")) p.actuator_effectiveness = readBool(*f);
  if (auto f = optionalKey(m, "effectiveness_window_cycles")) p.effectiveness_window_cycles = readInt(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "effectiveness_filter_hz")) p.effectiveness_filter_hz = readDouble(*f, any);
  if (auto f = optionalKey(m, "effectiveness_threshold_Nm")) p.effectiveness_threshold_Nm = readJointVec(*f, NumberRange::positive());
  if (auto f = optionalKey(m, "effectiveness_cycles")) p.effectiveness_cycles = readInt(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "warmup_cycles")) p.warmup_cycles = readInt(*f, -100000000, 100000000);
  if (auto f = optionalKey(m, "probe_amplitude_Nm")) p.probe_amplitude_Nm = readJointVec(*f, NumberRange::closed(0, 50));
  if (auto f = optionalKey(m, "probe_response_test")) p.probe_response_test = readJointBools(*f);
  if (auto f = optionalKey(m, "probe_window_cycles")) p.probe_window_cycles = readInt(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "probe_first_harmonic")) p.probe_first_harmonic = readInt(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "probe_learn_time_s")) p.probe_learn_time_s = readDouble(*f, any);
  if (auto f = optionalKey(m, "probe_min_ratio")) p.probe_min_ratio = readDouble(*f, any);
  if (auto f = optionalKey(m, "probe_max_boost")) p.probe_max_boost = readDouble(*f, any);
  if (auto f = optionalKey(m, "encoder_plausibility")) p.encoder_plausibility = readBool(*f);
  if (auto f = optionalKey(m, "frozen_cycles")) p.frozen_cycles = readJointInts<int>(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "frozen_confirm_cycles")) p.frozen_confirm_cycles = readInt(*f, -1000000, 1000000);
  if (auto f = optionalKey(m, "frozen_min_ref_speed_rad_s")) p.frozen_min_ref_speed_rad_s = readDouble(*f, any);
  if (auto f = optionalKey(m, "frozen_min_counts")) p.frozen_min_counts = readDouble(*f, any);
  if (auto f = optionalKey(m, "jump_margin_rad")) p.jump_margin_rad = readDouble(*f, any);
  if (auto f = optionalKey(m, "encoder_resolution_rad")) p.encoder_resolution_rad = readDouble(*f, any);
  if (auto f = optionalKey(m, "torque_resolution_Nm")) p.torque_resolution_Nm = readJointVec(*f, NumberRange::nonNegative());
  if (auto f = optionalKey(m, "probe_ratio_margin")) p.probe_ratio_margin = readDouble(*f, any);
  if (auto f = optionalKey(m, "probe_boost_margin")) p.probe_boost_margin = readDouble(*f, any);
  if (auto f = optionalKey(m, "probe_noise_sigmas")) p.probe_noise_sigmas = readDouble(*f, any);
  if (auto f = optionalKey(m, "probe_noise_time_s")) p.probe_noise_time_s = readDouble(*f, any);
  if (auto f = optionalKey(m, "probe_regime_factor")) p.probe_regime_factor = readDouble(*f, any);
  if (auto f = optionalKey(m, "probe_drop_fraction")) p.probe_drop_fraction = readDouble(*f, any);
  if (auto f = optionalKey(m, "encoder_noise_counts")) p.encoder_noise_counts = readDouble(*f, any);
  if (auto f = optionalKey(m, "frozen_noise_probability")) p.frozen_noise_probability = readDouble(*f, any);
  check(m, [&] { fw::validate(p); });
}

void readReactions(const YamlField& r, fw::ModeParams& p) {
  requireKeys(r, {"on_actuator_fault", "max_passive", "stop_decel_rad_s2", "max_stop_time_s", "stopped_speed_rad_s",
                  "brake_hold_s"});
  if (auto f = optionalKey(r, "on_actuator_fault")) {
    requireSequence(*f, fw::kNumJoints);
    for (std::size_t i = 0; i < fw::kNumJoints; ++i) {
      const std::string c = readChoice(element(*f, i), {"continue_if_feasible", "safe_stop"});
      p.on_actuator_fault[i] = c == "safe_stop" ? fw::ActuatorFaultPolicy::kSafeStop : fw::ActuatorFaultPolicy::kContinueIfFeasible;
    }
  }
  if (auto f = optionalKey(r, "max_passive")) p.max_passive = readInt(*f, -100, 100);
  if (auto f = optionalKey(r, "stop_decel_rad_s2")) p.stop_decel_rad_s2 = readJointVec(*f, NumberRange::finite());
  if (auto f = optionalKey(r, "max_stop_time_s")) p.max_stop_time_s = readDouble(*f, NumberRange::finite());
  if (auto f = optionalKey(r, "stopped_speed_rad_s")) p.stopped_speed_rad_s = readDouble(*f, NumberRange::finite());
  if (auto f = optionalKey(r, "brake_hold_s")) p.brake_hold_s = readDouble(*f, NumberRange::finite());
  check(r, [&] { fw::validate(p); });
}

void readFeasibility(const YamlField& r, fw::FeasibilityParams& p) {
  requireKeys(r, {"sample_period_s", "min_sigma_m", "max_torque_fraction", "max_passive_drift_rad_s2", "max_passive_effect_m"});
  const auto any = NumberRange::finite();
  if (auto f = optionalKey(r, "sample_period_s")) p.sample_period_s = readDouble(*f, any);
  if (auto f = optionalKey(r, "min_sigma_m")) p.min_sigma_m = readDouble(*f, any);
  if (auto f = optionalKey(r, "max_torque_fraction")) p.max_torque_fraction = readDouble(*f, any);
  if (auto f = optionalKey(r, "max_passive_drift_rad_s2")) p.max_passive_drift_rad_s2 = readDouble(*f, any);
  if (auto f = optionalKey(r, "max_passive_effect_m")) p.max_passive_effect_m = readDouble(*f, any);
  check(r, [&] { fw::validate(p); });
}

void readControllers(const YamlField& c, double lambda, double period, const fw::RobotModel& nominal, fw::ControllerGains& out) {
  requireKeys(c, {"td_vdc", "smc_pflc", "ctc", "pd_g"});
  if (auto f = optionalKey(c, "td_vdc")) {
    requireKeys(*f, {"gamma", "kv_per_s", "kj_Nms_per_rad", "coulomb_compensation", "friction_smoothing_rad_s",
                     "tde_filter_hz"});
    fw::TdVdcParams p;
    p.period_s = period;
    p.lambda_per_s = lambda;
    p.gamma = readDouble(requireKey(*f, "gamma"), NumberRange{0.0, 2.0, true, true});
    p.kv_per_s = readDouble(requireKey(*f, "kv_per_s"), NumberRange::nonNegative());
    p.kj_Nms_per_rad = readDouble(requireKey(*f, "kj_Nms_per_rad"), NumberRange::nonNegative());
    p.coulomb_compensation = readBool(requireKey(*f, "coulomb_compensation"));
    p.friction_smoothing_rad_s = readDouble(requireKey(*f, "friction_smoothing_rad_s"), NumberRange::positive());
    const YamlField tde_filter = requireKey(*f, "tde_filter_hz");
    if (tde_filter.node.IsScalar() && tde_filter.node.Scalar() == "auto") {
      p.tde_filter_auto = true;  // resolved by the assembly, from the Kalman filter (docs/controller.md)
    } else {
      p.tde_filter_hz = readDouble(tde_filter, NumberRange::nonNegative());
    }
    check(*f, [&] {
      fw::validate(p);  // gamma first: the model is scaled by it
      const fw::ControlModel model(nominal, p.gamma);
      fw::TdVdcController(model, p);
    });
    out.td_vdc = p;
  }
  if (auto f = optionalKey(c, "smc_pflc")) {
    requireKeys(*f, {"k_per_s", "eta_rad_s2", "phi_rad_s", "friction_compensation", "friction_smoothing_rad_s"});
    fw::SmcPflcParams p;
    p.lambda_per_s = lambda;
    p.k_per_s = readDouble(requireKey(*f, "k_per_s"), NumberRange::nonNegative());
    p.eta_rad_s2 = readDouble(requireKey(*f, "eta_rad_s2"), NumberRange::nonNegative());
    p.phi_rad_s = readDouble(requireKey(*f, "phi_rad_s"), NumberRange::positive());
    p.friction_compensation = readBool(requireKey(*f, "friction_compensation"));
    p.friction_smoothing_rad_s = readDouble(requireKey(*f, "friction_smoothing_rad_s"), NumberRange::positive());
    check(*f, [&] { fw::SmcPflcController(fw::ControlModel(nominal), p); });
    out.smc_pflc = p;
  }
  if (auto f = optionalKey(c, "ctc")) {
    requireKeys(*f, {"kp_per_s2", "kd_per_s", "friction_compensation", "friction_smoothing_rad_s"});
    fw::ComputedTorqueParams p;
    p.kp_per_s2 = readDouble(requireKey(*f, "kp_per_s2"), NumberRange::nonNegative());
    p.kd_per_s = readDouble(requireKey(*f, "kd_per_s"), NumberRange::positive());
    p.friction_compensation = readBool(requireKey(*f, "friction_compensation"));
    p.friction_smoothing_rad_s = readDouble(requireKey(*f, "friction_smoothing_rad_s"), NumberRange::positive());
    check(*f, [&] { fw::ComputedTorqueController(fw::ControlModel(nominal), p); });
    out.ctc = p;
  }
  if (auto f = optionalKey(c, "pd_g")) {
    requireKeys(*f, {"kp_Nm_per_rad", "kd_Nms_per_rad"});
    fw::PdGravityParams p;
    p.kp_Nm_per_rad = readJointVec(requireKey(*f, "kp_Nm_per_rad"), NumberRange::nonNegative());
    p.kd_Nms_per_rad = readJointVec(requireKey(*f, "kd_Nms_per_rad"), NumberRange::nonNegative());
    check(*f, [&] { fw::PdGravityController(fw::ControlModel(nominal), p); });
    out.pd_g = p;
  }
  if (out.names().empty()) fail(c, "no controller listed", "at least one of td_vdc, smc_pflc, ctc, pd_g");
}

// estimator: a kind (`estimator: kalman`) or a map {kind, model, encoder_counts_per_rev,
// encoder_noise_counts, jerk_scale}. The encoder keys are needed for kalman here; a scenario
// takes the simulated plant's when they are left out (parseScenario).
void readEstimator(const YamlField& f, fw::EstimatorParams& p, bool encoder_optional) {
  const auto kindAt = [&](const YamlField& k) {
    const std::string name = readChoice(k, {"lowpass", "kalman"});
    p.kind = *fw::estimatorFromName(name);
  };
  if (f.node.IsScalar()) {
    kindAt(f);
  } else {
    requireKeys(f, {"kind", "model", "encoder_counts_per_rev", "encoder_noise_counts", "jerk_scale"});
    kindAt(requireKey(f, "kind"));
    if (auto m = optionalKey(f, "model")) {
      p.model = *fw::kalmanModelFromName(readChoice(*m, {"constant_acceleration", "constant_jerk"}));
    }
    if (auto c = optionalKey(f, "encoder_counts_per_rev")) {
      p.encoder_counts_per_rev = static_cast<std::uint32_t>(readInt(*c, 1, 1 << 30));
    }
    if (auto n = optionalKey(f, "encoder_noise_counts")) p.encoder_noise_counts = readDouble(*n, NumberRange::closed(0.0, 1e6));
    if (auto j = optionalKey(f, "jerk_scale")) p.jerk_scale = readDouble(*j, NumberRange{0.0, 1e6, true, false});
  }
  if (p.kind == fw::EstimatorKind::kKalman && !encoder_optional && p.encoder_counts_per_rev == 0) {
    fail(f, "got " + writtenValue(f.node) + " without encoder_counts_per_rev",
         "with kind kalman: encoder_counts_per_rev (1..2^30, the drives' encoder) and encoder_noise_counts (RMS counts)");
  }
  if (p.kind == fw::EstimatorKind::kKalman && p.encoder_counts_per_rev > 0) check(f, [&] { fw::validate(p); });
}

}  // namespace

fw::FirmwareConfig readFirmwareSections(const YamlField& root, const std::string& base_dir, FirmwareSource source) {
  const bool device = source == FirmwareSource::kDevice;
  fw::FirmwareConfig c;
  c.period_s = readDouble(requireKey(root, "period_s"), NumberRange::closed(1e-5, 1e-2));
  const YamlField models = requireKey(root, "models");
  if (device) {
    requireKeys(models, {"nominal"});  // a box has no simulated plant
  } else {
    requireKeys(models, {"plant", "nominal"});  // models.plant is the simulation's
  }
  c.nominal_model_path = resolvePath(requireKey(models, "nominal"), base_dir);
  c.nominal_model = loadModelAt(requireKey(models, "nominal"), c.nominal_model_path);

  if (auto f = optionalKey(root, "fault_handling")) {
    const std::string h = device ? readChoice(*f, {"monitor"}) : readChoice(*f, {"known_instant", "known_instant_checked", "monitor"});
    c.fault_handling = h == "monitor"                 ? fw::FaultHandling::kMonitor
                       : h == "known_instant_checked" ? fw::FaultHandling::kKnownInstantChecked
                                                      : fw::FaultHandling::kKnownInstant;
  }
  c.monitor.period_s = c.period_s;
  c.modes.period_s = c.period_s;
  if (auto f = optionalKey(root, "fault_monitor")) readMonitor(*f, c.monitor);
  if (auto f = optionalKey(root, "reactions")) readReactions(*f, c.modes);
  if (auto f = optionalKey(root, "feasibility")) readFeasibility(*f, c.feasibility);

  const YamlField task = requireKey(root, "task");
  requireKeys(task, {"position_gain_per_s", "null_gain_per_s", "damping_m", "passive_velocity_filter_hz",
                     "acceleration_filter_hz", "start_settle_time_s"});
  c.task.period_s = c.period_s;
  c.task.position_gain_per_s = readDouble(requireKey(task, "position_gain_per_s"), NumberRange::nonNegative());
  c.task.null_gain_per_s = readDouble(requireKey(task, "null_gain_per_s"), NumberRange::nonNegative());
  c.task.damping_m = readDouble(requireKey(task, "damping_m"), NumberRange::nonNegative());
  c.task.passive_velocity_filter_hz = readDouble(requireKey(task, "passive_velocity_filter_hz"), NumberRange::nonNegative());
  c.task.acceleration_filter_hz = readDouble(requireKey(task, "acceleration_filter_hz"), NumberRange::nonNegative());
  if (auto f = optionalKey(task, "start_settle_time_s")) c.task.start_settle_time_s = readDouble(*f, NumberRange::nonNegative());

  c.lambda_per_s = readDouble(requireKey(root, "lambda_per_s"), NumberRange::positive());
  c.velocity_filter_hz = readDouble(requireKey(root, "velocity_filter_hz"), NumberRange{0.0, 0.5 / c.period_s, false, true});
  readControllers(requireKey(root, "controllers"), c.lambda_per_s, c.period_s, c.nominal_model, c.controllers);
  if (auto f = optionalKey(root, "estimator")) readEstimator(*f, c.estimator, source == FirmwareSource::kScenarioWithPlant);
  return c;
}

fw::TaskPath readTaskPath(const YamlField& traj, const fw::FirmwareConfig& firmware) {
  fw::TaskPath p;
  requireKeys(traj, {"flange_orientation_W", "ik_branch_guess_rad", "waypoints", "repeat"});
  if (auto f = optionalKey(traj, "repeat")) p.repeats = readInt(*f, 1, 100000);
  const YamlField orientation = requireKey(traj, "flange_orientation_W");
  p.flange_orientation_W = readMatrix3(orientation, NumberRange::closed(-1, 1));
  checkRotation(orientation, p.flange_orientation_W);
  p.ik_branch_guess_rad = readJointVec(requireKey(traj, "ik_branch_guess_rad"), NumberRange::closed(-7, 7));
  const YamlField wps = requireKey(traj, "waypoints");
  const std::size_t n = requireSequence(wps);
  if (n < 2 || n > static_cast<std::size_t>(fw::CubicPath::kMaxWaypoints)) {
    fail(wps, "got " + writtenValue(wps.node) + " (" + std::to_string(n) + (n == 1 ? " waypoint)" : " waypoints)"),
         "a list of 2 to " + std::to_string(fw::CubicPath::kMaxWaypoints) + " waypoints (a start and a goal at least)");
  }
  for (std::size_t i = 0; i < n; ++i) {
    const YamlField w = element(wps, i);
    requireKeys(w, {"p_m", "v_m_s", "t_s"});
    fw::Waypoint wp;
    wp.p_W_m = readVector3(requireKey(w, "p_m"), NumberRange::closed(-3, 3));
    wp.v_W_m_s = readVector3(requireKey(w, "v_m_s"), NumberRange::closed(-5, 5));
    wp.t_s = readDouble(requireKey(w, "t_s"), NumberRange::nonNegative());
    if (i > 0 && !(wp.t_s > p.waypoints.back().t_s)) {
      fail(requireKey(w, "t_s"), "got " + writtenValue(requireKey(w, "t_s").node) + ", not after the previous waypoint's " +
                                     formatNumber(p.waypoints.back().t_s) + " s",
           "strictly increasing times");
    }
    if ((i == 0 || i + 1 == n) && wp.v_W_m_s.norm() != 0.0) {
      const YamlField v = requireKey(w, "v_m_s");
      fail(v, "got " + writtenValue(v.node) + (i == 0 ? " at the first waypoint" : " at the last waypoint"),
           i == 0 ? "[0, 0, 0] (the arm starts at rest)" : "[0, 0, 0] (the path holds its last point)");
    }
    p.waypoints.push_back(wp);
  }
  // A repeated path must close on itself: reported at trajectory.repeat, before the firmware's check.
  if (auto f = optionalKey(traj, "repeat"); f && p.repeats > 1 &&
                                            (p.waypoints.back().p_W_m - p.waypoints.front().p_W_m).norm() > 1e-9) {
    const YamlField last = requireKey(element(wps, n - 1), "p_m");
    fail(*f, "got " + writtenValue(f->node) + ", but the last waypoint's p_m " + writtenValue(last.node) +
                 " is not the first's " + writtenValue(requireKey(element(wps, 0), "p_m").node),
         "1, or a closed path (the last waypoint back at the first's p_m) repeated up to 100000 times");
  }

  // The path, its reachability along one IK branch and the task gains, checked now, not mid-run.
  // A point out of reach is reported at the p_m of the waypoint the path was heading to.
  check(traj, [&] {
    const fw::CubicPath path = fw::makePath(p);
    const fw::ControlModel model(firmware.nominal_model);
    try {
      fw::CartesianTask(model, path, p.flange_orientation_W, p.ik_branch_guess_rad, firmware.task);
    } catch (const fw::PathOutOfReach& e) {
      const auto k = static_cast<std::size_t>(e.waypoint());
      if (k >= n) throw;
      const YamlField p = requireKey(element(wps, k), "p_m");
      fail(p, "got " + writtenValue(p.node) + " (" + e.problem() + ")",
           "points the IK of models.nominal solves with trajectory.flange_orientation_W held: " + e.allowed());
    }
  });

  return p;
}

fw::FirmwareConfig loadFirmwareConfig(const std::string& path) {
  const ConfigFileText file = readConfigFile(path);
  const YamlField root = parseYamlText(file.text, path);
  std::vector<std::string> keys = kFirmwareKeys;
  keys.insert(keys.end(), kScenarioOnlyKeys.begin(), kScenarioOnlyKeys.end());
  requireKeys(root, keys);
  fw::FirmwareConfig c = readFirmwareSections(root, file.base_dir, FirmwareSource::kScenarioAlone);
  readTaskPath(requireKey(root, "trajectory"), c);  // the path is checked against this firmware
  return c;
}

}  // namespace tdvdc::config
