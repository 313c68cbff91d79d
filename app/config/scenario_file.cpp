#include "config/scenario_file.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "config/model_file.hpp"
#include "config/yaml_checked.hpp"

namespace tdvdc::config {

namespace {

fw::JointVec readJointVec(const YamlField& f, const NumberRange& range) {
  const std::vector<double> v = readDoubleList(f, fw::kNumJoints, range);
  fw::JointVec out;
  for (int j = 0; j < fw::kNumJoints; ++j) out[j] = v[static_cast<std::size_t>(j)];
  return out;
}

std::string shortNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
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

// trajectory.flange_orientation_W: the firmware's test (CartesianTask), reported with the matrix.
void checkRotation(const YamlField& f, const fw::Mat3& R) {
  if (fw::isRotationMatrix(R)) return;
  fail(f,
       "got " + writtenValue(f.node) + " (not a rotation matrix: |R^T R - I| = " + shortNumber(fw::orthonormalityError(R)) +
           ", det = " + shortNumber(R.determinant()) + ")",
       "a rotation matrix (rows of R_W_flange): orthonormal with det +1, to |R^T R - I| <= " +
           formatNumber(fw::kRotationTolerance) + " (Frobenius norm; write about 10 significant digits)");
}

// Runs a set-up check that throws std::invalid_argument and reports it at `f`.
template <typename F>
void check(const YamlField& f, F&& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& e) {
    fail(f, e.what(), "");
  }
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
  requireKeys(m, {"drive_reported", "torque_tracking", "torque_residual_abs_Nm", "torque_residual_rel",
                  "torque_residual_cycles", "stale_cycles", "boot_timeout_cycles", "actuator_effectiveness",
                  "effectiveness_window_cycles", "effectiveness_filter_hz", "effectiveness_threshold_Nm",
                  "effectiveness_cycles", "warmup_cycles", "probe_amplitude_Nm", "probe_response_test",
                  "probe_window_cycles", "probe_first_harmonic", "probe_learn_time_s", "probe_min_ratio",
                  "probe_max_boost", "encoder_plausibility", "frozen_cycles", "frozen_confirm_cycles",
                  "frozen_min_ref_speed_rad_s", "jump_margin_rad"});
  const auto any = NumberRange::finite();
  if (auto f = optionalKey(m, "drive_reported")) p.drive_reported = readBool(*f);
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
  if (auto f = optionalKey(m, "jump_margin_rad")) p.jump_margin_rad = readDouble(*f, any);
  check(m, [&] { fw::validate(p); });
}

void readReactions(const YamlField& r, fw::ModeParams& p) {
  requireKeys(r, {"on_actuator_fault", "max_passive", "stop_decel_rad_s2", "max_stop_time_s", "stopped_speed_rad_s"});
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

void readPlant(const YamlField& plant, sim::SimOptions& o) {
  requireKeys(plant, {"preset", "integrator", "substeps", "encoder_counts_per_rev", "encoder_noise_counts",
                      "velocity_from_encoder", "torque_feedback", "noise_seed", "torque_quantum_Nm",
                      "transport_delay_cycles", "joint_friction", "friction_smoothing_rad_s",
                      "drive_silent_timeout_cycles", "brake_engage_delay_s", "brake_torque_fraction", "payload"});
  const std::string preset = readChoice(requireKey(plant, "preset"), {"ideal", "realistic"});
  const double period = o.period_s;
  o = preset == "ideal" ? sim::SimOptions::ideal() : sim::SimOptions::realistic();
  o.period_s = period;
  if (auto f = optionalKey(plant, "integrator")) {
    const std::string i = readChoice(*f, {"euler", "rk4", "implicit"});
    o.integrator = i == "euler" ? sim::Integrator::kEuler : i == "rk4" ? sim::Integrator::kRk4 : sim::Integrator::kImplicit;
  }
  if (auto f = optionalKey(plant, "substeps")) o.substeps = readInt(*f, 1, 1000);
  if (auto f = optionalKey(plant, "encoder_counts_per_rev")) {
    o.encoder_counts_per_rev = static_cast<std::uint32_t>(readDouble(*f, NumberRange::closed(0, 2147483648.0)));
  }
  if (auto f = optionalKey(plant, "encoder_noise_counts")) o.encoder_noise_counts = readDouble(*f, NumberRange::nonNegative());
  if (auto f = optionalKey(plant, "velocity_from_encoder")) o.velocity_from_encoder = readBool(*f);
  if (auto f = optionalKey(plant, "torque_feedback")) o.torque_feedback = readBool(*f);
  if (auto f = optionalKey(plant, "noise_seed")) o.noise_seed = static_cast<std::uint64_t>(readInt(*f, 0, 2147483647));
  if (auto f = optionalKey(plant, "torque_quantum_Nm")) o.torque_quantum_Nm = readDouble(*f, NumberRange::closed(0, 10));
  if (auto f = optionalKey(plant, "transport_delay_cycles")) o.transport_delay_cycles = readInt(*f, 0, 100);
  if (auto f = optionalKey(plant, "joint_friction")) o.joint_friction = readBool(*f);
  if (auto f = optionalKey(plant, "friction_smoothing_rad_s")) o.friction_smoothing_rad_s = readDouble(*f, NumberRange::positive());
  if (auto f = optionalKey(plant, "drive_silent_timeout_cycles")) o.drive_silent_timeout_cycles = readInt(*f, 0, 1000000);
  if (auto f = optionalKey(plant, "brake_engage_delay_s")) o.brake_engage_delay_s = readDouble(*f, NumberRange::closed(0, 0.024));
  if (auto f = optionalKey(plant, "brake_torque_fraction")) o.brake_torque_fraction = readDouble(*f, NumberRange::closed(0.05, 10));
  if (auto f = optionalKey(plant, "payload")) {
    requireKeys(*f, {"mass_kg", "com_m", "inertia_kgm2"});
    o.payload.mass_kg = readDouble(requireKey(*f, "mass_kg"), NumberRange::closed(0, 100));
    o.payload.com_flange_m = readVector3(requireKey(*f, "com_m"), NumberRange::closed(-1, 1));
    o.payload.inertia_com_kgm2 = readMatrix3(requireKey(*f, "inertia_kgm2"), NumberRange::finite());
  }
}

std::vector<sim::FaultSpec> readFaults(const YamlField& faults) {
  std::vector<sim::FaultSpec> out;
  const std::size_t n = requireSequence(faults);
  for (std::size_t i = 0; i < n; ++i) {
    const YamlField f = element(faults, i);
    requireKeys(f, {"joint", "kind", "at_s", "torque_fraction", "frictionless"});
    sim::FaultSpec s;
    s.joint = readInt(requireKey(f, "joint"), 1, fw::kNumJoints);
    const std::string kind = readChoice(requireKey(f, "kind"), {"actuator_dead_reported", "actuator_dead_silent",
                                                                "drive_silent", "encoder_frozen", "torque_capped"});
    for (sim::FaultKind k : {sim::FaultKind::kActuatorDeadReported, sim::FaultKind::kActuatorDeadSilent,
                             sim::FaultKind::kDriveSilent, sim::FaultKind::kEncoderFrozen, sim::FaultKind::kTorqueCapped}) {
      if (kind == sim::toString(k)) s.kind = k;
    }
    s.at_s = readDouble(requireKey(f, "at_s"), NumberRange::nonNegative());
    if (s.kind == sim::FaultKind::kTorqueCapped) {
      const YamlField tf = requireKey(f, "torque_fraction");
      s.torque_fraction = readDouble(tf, NumberRange{0.0, 1.0, false, true});
    } else if (auto tf = optionalKey(f, "torque_fraction")) {
      fail(*tf, "torque_fraction given for kind " + kind, "torque_fraction only with kind torque_capped");
    }
    if (auto fr = optionalKey(f, "frictionless")) {
      s.frictionless = readBool(*fr);
      if (s.frictionless && s.kind != sim::FaultKind::kActuatorDeadReported && s.kind != sim::FaultKind::kActuatorDeadSilent) {
        fail(*fr, "frictionless: true for kind " + kind, "frictionless only with actuator_dead_reported or actuator_dead_silent");
      }
    }
    out.push_back(s);
  }
  return out;
}

void readControllers(const YamlField& c, double lambda, double period, const fw::RobotModel& nominal, ControllerSet& out) {
  requireKeys(c, {"td_vdc", "smc_pflc", "ctc", "pd_g"});
  if (auto f = optionalKey(c, "td_vdc")) {
    requireKeys(*f, {"gamma", "kv_per_s", "kj_Nms_per_rad", "coulomb_compensation", "friction_smoothing_rad_s",
                     "velocity_filter_hz", "tde_filter_hz"});
    fw::TdVdcParams p;
    p.period_s = period;
    p.lambda_per_s = lambda;
    p.gamma = readDouble(requireKey(*f, "gamma"), NumberRange{0.0, 2.0, true, true});
    p.kv_per_s = readDouble(requireKey(*f, "kv_per_s"), NumberRange::nonNegative());
    p.kj_Nms_per_rad = readDouble(requireKey(*f, "kj_Nms_per_rad"), NumberRange::nonNegative());
    p.coulomb_compensation = readBool(requireKey(*f, "coulomb_compensation"));
    p.friction_smoothing_rad_s = readDouble(requireKey(*f, "friction_smoothing_rad_s"), NumberRange::positive());
    p.velocity_filter_hz = readDouble(requireKey(*f, "velocity_filter_hz"), NumberRange::nonNegative());
    p.tde_filter_hz = readDouble(requireKey(*f, "tde_filter_hz"), NumberRange::nonNegative());
    check(*f, [&] { fw::TdVdcController(nominal, p); });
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
    check(*f, [&] { fw::SmcPflcController(nominal, p); });
    out.smc_pflc = p;
  }
  if (auto f = optionalKey(c, "ctc")) {
    requireKeys(*f, {"kp_per_s2", "kd_per_s", "friction_compensation", "friction_smoothing_rad_s"});
    fw::ComputedTorqueParams p;
    p.kp_per_s2 = readDouble(requireKey(*f, "kp_per_s2"), NumberRange::nonNegative());
    p.kd_per_s = readDouble(requireKey(*f, "kd_per_s"), NumberRange::positive());
    p.friction_compensation = readBool(requireKey(*f, "friction_compensation"));
    p.friction_smoothing_rad_s = readDouble(requireKey(*f, "friction_smoothing_rad_s"), NumberRange::positive());
    check(*f, [&] { fw::ComputedTorqueController(nominal, p); });
    out.ctc = p;
  }
  if (auto f = optionalKey(c, "pd_g")) {
    requireKeys(*f, {"kp_Nm_per_rad", "kd_Nms_per_rad"});
    fw::PdGravityParams p;
    p.kp_Nm_per_rad = readJointVec(requireKey(*f, "kp_Nm_per_rad"), NumberRange::nonNegative());
    p.kd_Nms_per_rad = readJointVec(requireKey(*f, "kd_Nms_per_rad"), NumberRange::nonNegative());
    check(*f, [&] { fw::PdGravityController(nominal, p); });
    out.pd_g = p;
  }
  if (out.names().empty()) fail(c, "no controller listed", "at least one of td_vdc, smc_pflc, ctc, pd_g");
}

}  // namespace

std::vector<std::string> ControllerSet::names() const {
  std::vector<std::string> n;
  if (td_vdc) n.emplace_back("td_vdc");
  if (smc_pflc) n.emplace_back("smc_pflc");
  if (ctc) n.emplace_back("ctc");
  if (pd_g) n.emplace_back("pd_g");
  return n;
}

fw::CubicPath scenarioPath(const Scenario& s) {
  fw::CubicPath path(s.waypoints);
  path.setRepeats(s.path_repeats);
  return path;
}

Scenario parseScenario(const std::string& yaml_text, const std::string& source_name, const std::string& base_dir) {
  const YamlField root = parseYamlText(yaml_text, source_name);
  requireKeys(root, {"name", "description", "period_s", "duration_s", "models", "plant", "disturbance",
                     "initial_offset_rad", "trajectory", "task", "faults", "fault_handling", "fault_monitor",
                     "reactions", "feasibility", "lambda_per_s", "velocity_filter_hz", "controllers"});
  Scenario s;
  s.source_path = source_name;
  s.name = readString(requireKey(root, "name"));
  s.description = readString(requireKey(root, "description"));
  s.period_s = readDouble(requireKey(root, "period_s"), NumberRange::closed(1e-5, 1e-2));
  s.duration_s = readDouble(requireKey(root, "duration_s"), NumberRange{0.0, 3600.0, true, false});

  const YamlField models = requireKey(root, "models");
  requireKeys(models, {"plant", "nominal"});
  auto modelPath = [&](const YamlField& f) {
    const std::filesystem::path p(readString(f));
    return (p.is_absolute() ? p : std::filesystem::path(base_dir) / p).lexically_normal().string();
  };
  s.plant_model_path = modelPath(requireKey(models, "plant"));
  s.nominal_model_path = modelPath(requireKey(models, "nominal"));
  s.plant_model = loadModelAt(requireKey(models, "plant"), s.plant_model_path);
  s.nominal_model = loadModelAt(requireKey(models, "nominal"), s.nominal_model_path);

  s.sim.period_s = s.period_s;
  const YamlField plant = requireKey(root, "plant");
  readPlant(plant, s.sim);
  s.sim.period_s = s.period_s;
  const std::string dist = readChoice(requireKey(root, "disturbance"), {"none", "paper_eq33"});
  s.sim.disturbance = dist == "none" ? sim::Disturbance::kNone : sim::Disturbance::kPaperEq33;
  s.sim.faults = readFaults(requireKey(root, "faults"));
  if (auto f = optionalKey(root, "fault_handling")) s.fault_handling = readChoice(*f, {"known_instant", "monitor"});
  s.monitor.period_s = s.period_s;
  s.modes.period_s = s.period_s;
  if (auto f = optionalKey(root, "fault_monitor")) readMonitor(*f, s.monitor);
  if (auto f = optionalKey(root, "reactions")) readReactions(*f, s.modes);
  if (auto f = optionalKey(root, "feasibility")) readFeasibility(*f, s.feasibility);
  for (std::size_t i = 0; i < s.sim.faults.size(); ++i) {
    if (s.sim.faults[i].at_s > s.duration_s) {
      fail(element(requireKey(root, "faults"), i), "at_s " + formatNumber(s.sim.faults[i].at_s) + " s is after the end",
           "a time within duration_s = " + formatNumber(s.duration_s) + " s");
    }
  }
  check(plant, [&] { sim::validate(s.sim); });

  s.initial_offset_rad = readJointVec(requireKey(root, "initial_offset_rad"), NumberRange::closed(-0.5, 0.5));

  const YamlField traj = requireKey(root, "trajectory");
  requireKeys(traj, {"flange_orientation_W", "ik_branch_guess_rad", "waypoints", "repeat"});
  if (auto f = optionalKey(traj, "repeat")) s.path_repeats = readInt(*f, 1, 100000);
  const YamlField orientation = requireKey(traj, "flange_orientation_W");
  s.flange_orientation_W = readMatrix3(orientation, NumberRange::closed(-1, 1));
  checkRotation(orientation, s.flange_orientation_W);
  s.ik_branch_guess_rad = readJointVec(requireKey(traj, "ik_branch_guess_rad"), NumberRange::closed(-7, 7));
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
    if (i > 0 && !(wp.t_s > s.waypoints.back().t_s)) {
      fail(requireKey(w, "t_s"), "got " + writtenValue(requireKey(w, "t_s").node) + ", not after the previous waypoint's " +
                                     formatNumber(s.waypoints.back().t_s) + " s",
           "strictly increasing times");
    }
    if ((i == 0 || i + 1 == n) && wp.v_W_m_s.norm() != 0.0) {
      const YamlField v = requireKey(w, "v_m_s");
      fail(v, "got " + writtenValue(v.node) + (i == 0 ? " at the first waypoint" : " at the last waypoint"),
           i == 0 ? "[0, 0, 0] (the arm starts at rest)" : "[0, 0, 0] (the path holds its last point)");
    }
    s.waypoints.push_back(wp);
  }
  // A repeated path must close on itself: reported at trajectory.repeat, before the firmware's check.
  if (auto f = optionalKey(traj, "repeat"); f && s.path_repeats > 1 &&
                                            (s.waypoints.back().p_W_m - s.waypoints.front().p_W_m).norm() > 1e-9) {
    const YamlField last = requireKey(element(wps, n - 1), "p_m");
    fail(*f, "got " + writtenValue(f->node) + ", but the last waypoint's p_m " + writtenValue(last.node) +
                 " is not the first's " + writtenValue(requireKey(element(wps, 0), "p_m").node),
         "1, or a closed path (the last waypoint back at the first's p_m) repeated up to 100000 times");
  }

  const YamlField task = requireKey(root, "task");
  requireKeys(task, {"position_gain_per_s", "null_gain_per_s", "damping_m", "passive_velocity_filter_hz",
                     "acceleration_filter_hz"});
  s.task.period_s = s.period_s;
  s.task.position_gain_per_s = readDouble(requireKey(task, "position_gain_per_s"), NumberRange::nonNegative());
  s.task.null_gain_per_s = readDouble(requireKey(task, "null_gain_per_s"), NumberRange::nonNegative());
  s.task.damping_m = readDouble(requireKey(task, "damping_m"), NumberRange::nonNegative());
  s.task.passive_velocity_filter_hz = readDouble(requireKey(task, "passive_velocity_filter_hz"), NumberRange::nonNegative());
  s.task.acceleration_filter_hz = readDouble(requireKey(task, "acceleration_filter_hz"), NumberRange::nonNegative());
  // The path, its reachability along one IK branch and the task gains, checked now, not mid-run.
  // A point out of reach is reported at the p_m of the waypoint the path was heading to.
  check(traj, [&] {
    const fw::CubicPath path = scenarioPath(s);
    try {
      fw::CartesianTask(s.nominal_model, path, s.flange_orientation_W, s.ik_branch_guess_rad, s.task);
    } catch (const fw::PathOutOfReach& e) {
      const auto k = static_cast<std::size_t>(e.waypoint());
      if (k >= n) throw;
      const YamlField p = requireKey(element(wps, k), "p_m");
      fail(p, "got " + writtenValue(p.node) + " (" + e.problem() + ")",
           "points the IK of models.nominal solves with trajectory.flange_orientation_W held: " + e.allowed());
    }
  });

  s.lambda_per_s = readDouble(requireKey(root, "lambda_per_s"), NumberRange::positive());
  s.velocity_filter_hz = readDouble(requireKey(root, "velocity_filter_hz"), NumberRange{0.0, 0.5 / s.period_s, false, true});
  readControllers(requireKey(root, "controllers"), s.lambda_per_s, s.period_s, s.nominal_model, s.controllers);
  return s;
}

Scenario loadScenario(const std::string& path) {
  const ConfigFileText file = readConfigFile(path);  // a missing file is reported here, malformed YAML by the parse
  return parseScenario(file.text, path, file.base_dir);
}

}  // namespace tdvdc::config
