#include "check_config.hpp"

#include <cstdint>
#include <exception>
#include <string_view>
#include <vector>

#include "config/config_error.hpp"
#include "config/run_file.hpp"
#include "config/scenario_file.hpp"
#include "config/yaml_checked.hpp"
#include "robustness.hpp"
#include "tde_margin_check.hpp"
#include "tdvdc/hal/bus_budget.hpp"

namespace tdvdc::app {

namespace {

namespace cfg = tdvdc::config;
namespace c4 = tdvdc::hal::cia402;

// A scalar as YAML: plain when it cannot be mistaken for anything else, double-quoted otherwise
// (an empty string is "").
std::string yamlString(const std::string& s) {
  bool plain = !s.empty();
  for (const char ch : s) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' ||
                    ch == '.' || ch == '/' || ch == '-';
    plain = plain && ok;
  }
  if (plain && (s == "true" || s == "false" || s == "null" || s.front() == '-' || s.front() == '.' ||
                (s.front() >= '0' && s.front() <= '9'))) {
    plain = false;  // would read back as a boolean, null or number
  }
  if (plain) return s;
  std::string q = "\"";
  for (const char ch : s) {
    if (ch == '\n') {
      q += "\\n";
      continue;
    }
    if (ch == '"' || ch == '\\') q += '\\';
    q += ch;
  }
  return q + '"';
}

std::string num(double v) { return cfg::formatNumber(v); }
std::string num(int v) { return std::to_string(v); }
std::string num(std::uint32_t v) { return std::to_string(v); }
std::string num(std::uint64_t v) { return std::to_string(v); }
std::string boolean(bool b) { return b ? "true" : "false"; }

template <class Vec>
std::string list(const Vec& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i == 0 ? "" : ", ") + num(static_cast<double>(v[i]));
  return s + "]";
}
template <class T, std::size_t N>
std::string list(const std::array<T, N>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < N; ++i) s += (i == 0 ? "" : ", ") + num(v[i]);
  return s + "]";
}
std::string matrix(const fw::Mat3& m) {
  std::string s = "[";
  for (Eigen::Index r = 0; r < 3; ++r) {
    s += r == 0 ? "[" : ", [";
    for (Eigen::Index c = 0; c < 3; ++c) s += (c == 0 ? "" : ", ") + num(m(r, c));
    s += "]";
  }
  return s + "]";
}

// Indented "key: value" lines.
class Printer {
 public:
  explicit Printer(std::FILE* out) : out_(out) {}
  void kv(std::string_view key, const std::string& value) { line(std::string(key) + ": " + value); }
  void open(std::string_view key) {
    line(std::string(key) + ":");
    ++depth_;
  }
  // "- key: value" opening a list entry; the entry's further keys follow with close() after.
  void item(std::string_view key, const std::string& value) {
    line("- " + std::string(key) + ": " + value);
    ++depth_;
  }
  void close() { --depth_; }
  void comment(const std::string& text) { line("# " + text); }
  void document(const std::string& text) { std::fprintf(out_, "--- # %s\n", text.c_str()); }
  void line(const std::string& text) {
    std::fprintf(out_, "%*s%s\n", 2 * depth_, "", text.c_str());
  }

 private:
  std::FILE* out_;
  int depth_ = 0;
};

void printScaling(Printer& p, std::string_view key, const c4::DriveScaling& s) {
  p.open(key);
  p.kv("counts_per_rev", num(s.counts_per_rev));
  p.kv("rated_torque_mNm", num(s.rated_torque_mNm));
  p.kv("velocity_unit", s.velocity_unit == c4::VelocityUnit::kMotorRpm ? "motor_rpm" : "counts_per_s");
  p.kv("gear_ratio", num(s.gear_ratio));
  p.kv("max_torque_permille", num(static_cast<int>(s.max_torque_permille)));
  p.kv("torque_measured", boolean(s.torque_measured));
  p.close();
}

// A path key whose absence means "none" (the loaders refuse an empty string): a comment then.
void optionalString(Printer& p, std::string_view key, const std::string& value, const char* meaning) {
  if (value.empty()) {
    p.comment(std::string(key) + ": none (no key: " + meaning + ")");
  } else {
    p.kv(key, yamlString(value));
  }
}

void printRun(Printer& p, const cfg::RunConfig& c) {
  const cfg::BusConfig& b = c.bus;
  const fw::FirmwareConfig& fwc = c.scenario.firmware;
  p.kv("scenario", yamlString(c.scenario_path));
  p.kv("duration_s", num(c.duration_s));
  p.kv("controller", fw::controllerName(c.controller));
  p.open("bus");
  p.kv("backend", cfg::toString(b.backend));
  p.kv("codec", cfg::toString(b.codec));
  p.kv("lockstep", boolean(b.lockstep));
  p.kv("reply_timeout_s", num(b.reply_timeout_s));
  p.kv("layout", c4::toString(b.layout));
  p.kv("sync_overflow", num(b.sync_overflow));
  p.kv("bus_time", boolean(b.bus_time));
  p.kv("warn_load", num(b.warn_load));
  p.open("heartbeat");
  p.kv("master_period_s", num(b.master_heartbeat_s));
  p.kv("drive_period_s", num(b.drive_heartbeat_s));
  p.kv("consumer_timeout_s", num(b.heartbeat_timeout_s));
  p.kv("drive_consumer_timeout_s", num(b.drive_consumer_timeout_s));
  p.close();
  p.kv("boot_timeout_s", num(b.boot_timeout_s));
  p.kv("tx_drop_fault_cycles", num(b.tx_drop_fault_cycles));
  p.kv("node_conflict_syncs", num(b.node_conflict_syncs));
  p.kv("node_conflict_window_syncs", num(b.node_conflict_window_syncs));
  if (b.interfaces.empty()) {
    p.comment("interfaces: none (no key: the in-process drives need none)");
  } else {
    p.open("interfaces");
    const std::vector<hal::budget::InterfaceBudgetInput> in = cfg::budgetInputs(c);
    for (std::size_t i = 0; i < b.interfaces.size(); ++i) {
      const cfg::BusInterfaceConfig& ic = b.interfaces[i];
      p.item("name", yamlString(ic.name));
      p.kv("bitrate", num(ic.bitrate));
      p.kv("data_bitrate", num(ic.data_bitrate));
      p.kv("fd", boolean(ic.fd));
      // The loader accepted the budget, so budgetFor() does too.
      const hal::budget::BudgetRow row = hal::budget::budgetFor(in[i], b.warn_load);
      char budget[160];
      if (row.verdict == hal::budget::Verdict::kNotApplicable) {
        std::snprintf(budget, sizeof budget, "bus budget: %zu drives, n/a (bitrate 0: no bit timing)", row.drives);
      } else {
        std::snprintf(budget, sizeof budget, "bus budget: %zu drives, worst case %.1f us per %.0f us cycle = %.1f %% load: %s",
                      row.drives, row.bus_time_s * 1e6, row.period_s * 1e6, row.load * 100.0, hal::budget::toString(row.verdict));
      }
      p.comment(budget);
      p.close();
    }
    p.close();
  }
  printScaling(p, "scaling", b.scaling);
  if (!b.has_drives) {
    p.comment("drives: none (no key: the in-process drives without codec need none)");
  } else {
    p.open("drives");
    for (std::size_t j = 0; j < b.drives.size(); ++j) {
      const cfg::BusDriveConfig& d = b.drives[j];
      p.item("joint", num(static_cast<int>(j + 1)));
      p.kv("interface", yamlString(b.interfaces[static_cast<std::size_t>(d.interface)].name));
      p.kv("node_id", num(static_cast<int>(d.node_id)));
      printScaling(p, "scaling", d.scaling);
      p.close();
    }
    p.close();
  }
  p.close();
  p.open("executive");
  p.kv("period_s", num(fwc.executive.period_s));
  p.kv("overrun_fault_cycles", num(fwc.executive.overrun_fault_cycles));
  p.kv("watchdog_periods", num(fwc.executive.watchdog_periods));
  p.close();
  p.open("rt");
  p.kv("mode", fwc.rt.enforce ? "enforce" : "permissive");
  p.kv("fifo_priority", num(fwc.rt.fifo_priority));
  p.kv("cpu", num(fwc.rt.cpu));
  p.kv("lock_memory", boolean(fwc.rt.lock_memory));
  p.close();
  p.open("telemetry");
  optionalString(p, "csv", c.telemetry.csv_path, "no CSV");
  optionalString(p, "tdlog", c.telemetry.tdlog_path, "no tdlog");
  p.kv("progress_s", num(c.telemetry.progress_s));
  p.close();
  optionalString(p, "flight_recorder_dir", c.flight_recorder_dir, "the recorder runs, nothing is written");
}

void printMonitor(Printer& p, const fw::MonitorParams& m) {
  p.open("fault_monitor");
  p.kv("drive_reported", boolean(m.drive_reported));
  p.kv("enable_timeout_cycles", num(m.enable_timeout_cycles));
  p.kv("torque_tracking", boolean(m.torque_tracking));
  p.kv("torque_residual_abs_Nm", list(m.torque_residual_abs_Nm));
  p.kv("torque_residual_rel", num(m.torque_residual_rel));
  p.kv("torque_residual_cycles", num(m.torque_residual_cycles));
  p.kv("stale_cycles", num(m.stale_cycles));
  p.kv("boot_timeout_cycles", num(m.boot_timeout_cycles));
  p.kv("actuator_effectiveness", boolean(m.actuator_effectiveness));
  p.kv("effectiveness_window_cycles", num(m.effectiveness_window_cycles));
  p.kv("effectiveness_filter_hz", num(m.effectiveness_filter_hz));
  p.kv("effectiveness_threshold_Nm", list(m.effectiveness_threshold_Nm));
  p.kv("effectiveness_cycles", num(m.effectiveness_cycles));
  p.kv("warmup_cycles", num(m.warmup_cycles));
  p.kv("probe_amplitude_Nm", list(m.probe_amplitude_Nm));
  std::string probes = "[";
  for (std::size_t j = 0; j < m.probe_response_test.size(); ++j) probes += (j == 0 ? "" : ", ") + boolean(m.probe_response_test[j]);
  p.kv("probe_response_test", probes + "]");
  p.kv("probe_window_cycles", num(m.probe_window_cycles));
  p.kv("probe_first_harmonic", num(m.probe_first_harmonic));
  p.kv("probe_learn_time_s", num(m.probe_learn_time_s));
  p.kv("probe_min_ratio", num(m.probe_min_ratio));
  p.kv("probe_max_boost", num(m.probe_max_boost));
  p.kv("encoder_plausibility", boolean(m.encoder_plausibility));
  p.kv("frozen_cycles", list(m.frozen_cycles));
  p.kv("frozen_confirm_cycles", num(m.frozen_confirm_cycles));
  p.kv("frozen_min_ref_speed_rad_s", num(m.frozen_min_ref_speed_rad_s));
  p.kv("jump_margin_rad", num(m.jump_margin_rad));
  p.kv("encoder_resolution_rad", num(m.encoder_resolution_rad));
  p.kv("torque_resolution_Nm", list(m.torque_resolution_Nm));
  p.kv("probe_ratio_margin", num(m.probe_ratio_margin));
  p.kv("probe_boost_margin", num(m.probe_boost_margin));
  p.kv("probe_noise_sigmas", num(m.probe_noise_sigmas));
  p.kv("probe_noise_time_s", num(m.probe_noise_time_s));
  p.kv("probe_regime_factor", num(m.probe_regime_factor));
  p.kv("probe_drop_fraction", num(m.probe_drop_fraction));
  p.kv("frozen_min_counts", num(m.frozen_min_counts));
  p.kv("encoder_noise_counts", num(m.encoder_noise_counts));
  p.kv("frozen_noise_probability", num(m.frozen_noise_probability));
  p.close();
}

void printControllers(Printer& p, const fw::ControllerGains& g) {
  p.open("controllers");
  if (g.td_vdc) {
    p.open("td_vdc");
    p.kv("gamma", num(g.td_vdc->gamma));
    p.kv("kv_per_s", num(g.td_vdc->kv_per_s));
    p.kv("kj_Nms_per_rad", num(g.td_vdc->kj_Nms_per_rad));
    p.kv("coulomb_compensation", boolean(g.td_vdc->coulomb_compensation));
    p.kv("friction_smoothing_rad_s", num(g.td_vdc->friction_smoothing_rad_s));
    p.kv("tde_filter_hz", g.td_vdc->tde_filter_auto ? std::string("auto") : num(g.td_vdc->tde_filter_hz));
    p.close();
  }
  if (g.smc_pflc) {
    p.open("smc_pflc");
    p.kv("k_per_s", num(g.smc_pflc->k_per_s));
    p.kv("eta_rad_s2", num(g.smc_pflc->eta_rad_s2));
    p.kv("phi_rad_s", num(g.smc_pflc->phi_rad_s));
    p.kv("friction_compensation", boolean(g.smc_pflc->friction_compensation));
    p.kv("friction_smoothing_rad_s", num(g.smc_pflc->friction_smoothing_rad_s));
    p.close();
  }
  if (g.ctc) {
    p.open("ctc");
    p.kv("kp_per_s2", num(g.ctc->kp_per_s2));
    p.kv("kd_per_s", num(g.ctc->kd_per_s));
    p.kv("friction_compensation", boolean(g.ctc->friction_compensation));
    p.kv("friction_smoothing_rad_s", num(g.ctc->friction_smoothing_rad_s));
    p.close();
  }
  if (g.pd_g) {
    p.open("pd_g");
    p.kv("kp_Nm_per_rad", list(g.pd_g->kp_Nm_per_rad));
    p.kv("kd_Nms_per_rad", list(g.pd_g->kd_Nms_per_rad));
    p.close();
  }
  p.close();
}

bool isDeadActuator(sim::FaultKind k) {
  return k == sim::FaultKind::kActuatorDeadReported || k == sim::FaultKind::kActuatorDeadSilent;
}

void printScenario(Printer& p, const cfg::Scenario& s) {
  const fw::FirmwareConfig& f = s.firmware;
  const sim::SimOptions& o = s.plant.sim;
  p.kv("name", yamlString(s.name));
  p.kv("description", yamlString(s.description));
  p.kv("period_s", num(f.period_s));
  p.kv("duration_s", num(s.experiment.duration_s));
  p.open("models");
  p.kv("plant", yamlString(s.plant.model_path));
  p.kv("nominal", yamlString(f.nominal_model_path));
  p.close();
  p.open("plant");
  p.kv("preset", s.plant.preset);
  p.kv("integrator", sim::toString(o.integrator));
  p.kv("substeps", num(o.substeps));
  p.kv("encoder_counts_per_rev", num(o.encoder_counts_per_rev));
  p.kv("encoder_noise_counts", num(o.encoder_noise_counts));
  p.kv("velocity_from_encoder", boolean(o.velocity_from_encoder));
  p.kv("torque_feedback", boolean(o.torque_feedback));
  p.kv("noise_seed", num(o.noise_seed));
  p.kv("torque_quantum_Nm", num(o.torque_quantum_Nm));
  p.kv("transport_delay_cycles", num(o.transport_delay_cycles));
  p.kv("joint_friction", boolean(o.joint_friction));
  p.kv("friction_smoothing_rad_s", num(o.friction_smoothing_rad_s));
  p.kv("drive_silent_timeout_cycles", num(o.drive_silent_timeout_cycles));
  p.kv("brake_engage_delay_s", num(o.brake_engage_delay_s));
  p.kv("brake_torque_fraction", num(o.brake_torque_fraction));
  p.open("payload");
  p.kv("mass_kg", num(o.payload.mass_kg));
  p.kv("com_m", list(o.payload.com_flange_m));
  p.kv("inertia_kgm2", matrix(o.payload.inertia_com_kgm2));
  p.close();
  p.close();
  p.kv("disturbance", sim::toString(o.disturbance));
  p.kv("initial_offset_rad", list(s.experiment.initial_offset_rad));
  if (s.experiment.faults.empty()) {
    p.kv("faults", "[]");
  } else {
    p.open("faults");
    for (const sim::FaultSpec& fs : s.experiment.faults) {
      p.item("joint", num(fs.joint));
      p.kv("kind", sim::toString(fs.kind));
      p.kv("at_s", num(fs.at_s));
      // The keys that belong to the kind only (the loader refuses them on other kinds).
      if (fs.kind == sim::FaultKind::kTorqueCapped) p.kv("torque_fraction", num(fs.torque_fraction));
      if (fs.kind == sim::FaultKind::kEmcy) {
        char code[16];
        std::snprintf(code, sizeof code, "0x%04X", static_cast<unsigned>(fs.error_code));
        p.kv("error_code", code);
      }
      if (isDeadActuator(fs.kind)) p.kv("frictionless", boolean(fs.frictionless));
      p.close();
    }
    p.close();
  }
  const fw::TaskPath& path = s.experiment.path;
  p.open("trajectory");
  p.kv("flange_orientation_W", matrix(path.flange_orientation_W));
  p.kv("ik_branch_guess_rad", list(path.ik_branch_guess_rad));
  p.open("waypoints");
  for (const fw::Waypoint& w : path.waypoints) {
    p.line("- {p_m: " + list(w.p_W_m) + ", v_m_s: " + list(w.v_W_m_s) + ", t_s: " + num(w.t_s) + "}");
  }
  p.close();
  p.kv("repeat", num(path.repeats));
  p.close();
  p.open("task");
  p.kv("position_gain_per_s", num(f.task.position_gain_per_s));
  p.kv("null_gain_per_s", num(f.task.null_gain_per_s));
  p.kv("damping_m", num(f.task.damping_m));
  p.kv("passive_velocity_filter_hz", num(f.task.passive_velocity_filter_hz));
  p.kv("acceleration_filter_hz", num(f.task.acceleration_filter_hz));
  p.kv("start_settle_time_s", num(f.task.start_settle_time_s));
  p.close();
  p.kv("fault_handling", f.fault_handling == fw::FaultHandling::kMonitor                ? "monitor"
                         : f.fault_handling == fw::FaultHandling::kKnownInstantChecked ? "known_instant_checked"
                                                                                       : "known_instant");
  printMonitor(p, f.monitor);
  p.open("reactions");
  std::string policies = "[";
  for (std::size_t j = 0; j < f.modes.on_actuator_fault.size(); ++j) {
    policies += (j == 0 ? "" : ", ");
    policies += f.modes.on_actuator_fault[j] == fw::ActuatorFaultPolicy::kSafeStop ? "safe_stop" : "continue_if_feasible";
  }
  p.kv("on_actuator_fault", policies + "]");
  p.kv("max_passive", num(f.modes.max_passive));
  p.kv("stop_decel_rad_s2", list(f.modes.stop_decel_rad_s2));
  p.kv("max_stop_time_s", num(f.modes.max_stop_time_s));
  p.kv("stopped_speed_rad_s", num(f.modes.stopped_speed_rad_s));
  p.kv("brake_hold_s", num(f.modes.brake_hold_s));
  p.close();
  p.open("feasibility");
  p.kv("sample_period_s", num(f.feasibility.sample_period_s));
  p.kv("min_sigma_m", num(f.feasibility.min_sigma_m));
  p.kv("max_torque_fraction", num(f.feasibility.max_torque_fraction));
  p.kv("max_passive_drift_rad_s2", num(f.feasibility.max_passive_drift_rad_s2));
  p.kv("max_passive_effect_m", num(f.feasibility.max_passive_effect_m));
  p.close();
  p.kv("lambda_per_s", num(f.lambda_per_s));
  p.kv("velocity_filter_hz", num(f.velocity_filter_hz));
  p.open("estimator");
  p.kv("kind", fw::estimatorName(f.estimator.kind));
  if (f.estimator.kind == fw::EstimatorKind::kKalman) {
    p.kv("model", fw::kalmanModelName(f.estimator.model));
    p.kv("encoder_counts_per_rev", num(f.estimator.encoder_counts_per_rev));
    p.kv("encoder_noise_counts", num(f.estimator.encoder_noise_counts));
    p.kv("jerk_scale", num(f.estimator.jerk_scale));
  }
  p.close();
  printControllers(p, f.controllers);
}

// The joint names of a model file the loader accepted (fw::RobotModel does not keep them).
std::vector<std::string> jointNames(const std::string& model_path) {
  const cfg::YamlField root = cfg::loadYamlFile(model_path);
  const cfg::YamlField joints = cfg::requireKey(root, "joints");
  std::vector<std::string> names;
  for (std::size_t i = 0; i < cfg::requireSequence(joints); ++i) {
    names.push_back(cfg::readString(cfg::requireKey(cfg::element(joints, i), "name")));
  }
  return names;
}

void printModel(Printer& p, const std::string& path, const fw::RobotModel& m) {
  const std::vector<std::string> names = jointNames(path);
  p.kv("name", yamlString(m.name));
  p.kv("gravity_m_s2", list(m.gravity_W_m_s2));
  p.open("joints");
  for (std::size_t j = 0; j < static_cast<std::size_t>(fw::kNumJoints); ++j) {
    p.item("name", yamlString(j < names.size() ? names[j] : std::string{}));
    p.kv("dh", "{a_m: " + num(m.dh[j].a_m) + ", d_m: " + num(m.dh[j].d_m) + ", alpha_rad: " + num(m.dh[j].alpha_rad) + "}");
    const fw::JointLimits& l = m.limits[j];
    p.kv("limits", "{position_min_rad: " + num(l.position_min_rad) + ", position_max_rad: " + num(l.position_max_rad) +
                       ", velocity_max_rad_s: " + num(l.velocity_max_rad_s) + ", torque_max_Nm: " + num(l.torque_max_Nm) + "}");
    const fw::JointDrive& d = m.drives[j];
    p.kv("drive", "{rotor_inertia_kgm2: " + num(d.rotor_inertia_kgm2) + ", coulomb_friction_Nm: " + num(d.coulomb_friction_Nm) +
                      ", viscous_friction_Nms_per_rad: " + num(d.viscous_friction_Nms_per_rad) + "}");
    const fw::LinkInertia& k = m.links[j];
    p.open("link");
    p.kv("mass_kg", num(k.mass_kg));
    p.kv("com_m", list(k.com_DH_m));
    p.kv("inertia_kgm2", matrix(k.inertia_com_DH_kgm2));
    p.close();
    p.close();
  }
  p.close();
}

void printModels(Printer& p, const cfg::Scenario& s) {
  p.document("model file " + s.plant.model_path + " (models.plant)" +
             (s.plant.model_path == s.firmware.nominal_model_path ? " and models.nominal" : ""));
  printModel(p, s.plant.model_path, s.plant.model);
  if (s.plant.model_path != s.firmware.nominal_model_path) {
    p.document("model file " + s.firmware.nominal_model_path + " (models.nominal)");
    printModel(p, s.firmware.nominal_model_path, s.firmware.nominal_model);
  }
}

enum class FileKind { kRun, kScenario, kFamily };

// By content: a run file has the top-level key `scenario` (which a scenario never has); a scenario
// has `trajectory`, `models` or `period_s` (which a run file never has). The loader then checks
// every other key.
FileKind fileKind(const cfg::YamlField& root) {
  constexpr const char* kExpected =
      "a run file (a map with the key 'scenario', docs/run_format.md) or a scenario (a map with the keys "
      "'period_s', 'models', 'trajectory', ..., docs/scenario_format.md) or a robustness family (a map with "
      "the key 'bases', docs/scenario_format.md \"Robustness family\")";
  if (!root.node.IsMap()) {
    cfg::fail(root, "got " + cfg::writtenValue(root.node) + ", neither a run file, a scenario nor a robustness family", kExpected);
  }
  if (cfg::optionalKey(root, "scenario")) return FileKind::kRun;
  if (cfg::optionalKey(root, "bases")) return FileKind::kFamily;  // neither other kind has it
  for (const char* k : {"trajectory", "models", "period_s"}) {
    if (cfg::optionalKey(root, k)) return FileKind::kScenario;
  }
  std::string keys;
  for (auto it = root.node.begin(); it != root.node.end(); ++it) {
    if (it->first.IsScalar()) keys += (keys.empty() ? "" : ", ") + it->first.Scalar();
  }
  cfg::fail(root, "a map with the keys " + keys + ": neither a run file, a scenario nor a robustness family", kExpected);
}

// "[a, b, c]" (append only: GCC 12's -Wrestrict misfires on chained string operator+).
template <typename T, typename F>
std::string bracketList(const std::vector<T>& items, F text) {
  std::string out("[");
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out.append(", ");
    out.append(text(items[i]));
  }
  out.append("]");
  return out;
}

// A family: its keys as loaded, then every member as drawn (each member's path is checked).
void printFamily(Printer& p, const RobustnessFamily& f) {
  const auto same = [](const std::string& v) { return v; };
  p.kv("name", yamlString(f.name));
  p.kv("description", yamlString(f.description));
  p.kv("seed", std::to_string(f.seed));
  p.kv("members", std::to_string(f.members));
  p.kv("controllers", bracketList(f.controllers, same));
  p.open("bases");
  for (const FamilyBase& b : f.bases) {
    p.item("period_s", num(b.period_s));
    p.kv("scenario", yamlString(b.scenario_path));
    p.close();
  }
  p.close();
  p.open("nominal_error");
  p.kv("link_mass_rel", num(f.nominal_error.link_mass_rel));
  p.kv("com_rel", num(f.nominal_error.com_rel));
  p.kv("rotor_inertia_rel", num(f.nominal_error.rotor_inertia_rel));
  p.close();
  const auto interval = [&](const char* key, double a, double b) { p.kv(key, bracketList(std::vector<double>{a, b}, [](double v) { return num(v); })); };
  interval("payload_kg", f.payload_min_kg, f.payload_max_kg);
  interval("encoder_bits", f.encoder_bits_min, f.encoder_bits_max);
  interval("encoder_noise_counts", f.encoder_noise_min_counts, f.encoder_noise_max_counts);
  interval("torque_quantum_Nm", f.torque_quantum_min_Nm, f.torque_quantum_max_Nm);
  interval("transport_delay_cycles", f.delay_min_cycles, f.delay_max_cycles);
  p.kv("dead_joints", bracketList(f.dead_joints, [](int j) { return std::to_string(j); }));
  interval("fault_time_s", f.fault_min_s, f.fault_max_s);
  p.kv("second_fault_share", num(f.second_fault_share));
  p.kv("paths", bracketList(f.paths, same));
  p.comment("the members as drawn (every path solved by the IK):");
  for (const FamilyMember& m : drawMembers(f)) {
    std::string line(m.name);
    line.append(" (seed ").append(std::to_string(m.seed)).append("): ").append(m.summary);
    p.comment(line);
  }
}

}  // namespace

int runCheckConfig(const std::string& path, std::FILE* out, std::FILE* err) {
  try {
    const cfg::ConfigFileText file = cfg::readConfigFile(path);
    const cfg::YamlField root = cfg::parseYamlText(file.text, path);
    Printer p(out);
    if (fileKind(root) == FileKind::kRun) {
      const cfg::RunConfig c = cfg::parseRunConfig(file.text, path, file.base_dir);
      for (const std::string& w : c.bus.warnings) std::fprintf(err, "%s\n", w.c_str());
      p.comment("tdvdc check-config: " + path + ": a valid run file (docs/run_format.md), resolved with its defaults");
      printRun(p, c);
      p.document("scenario file " + c.scenario_path + " (as the run uses it)");
      printScenario(p, c.scenario);
      printModels(p, c.scenario);
      const TdeMarginCheck check = checkTdeMargin(c.scenario);
      for (const std::string& w : check.warnings) std::fprintf(err, "%s\n", w.c_str());
      for (const std::string& n : check.notes) std::fprintf(err, "%s\n", n.c_str());
    } else if (fileKind(root) == FileKind::kFamily) {
      const RobustnessFamily f = loadFamily(path);
      p.comment("tdvdc check-config: " + path + ": a valid robustness family (docs/scenario_format.md), resolved");
      printFamily(p, f);
    } else {
      const cfg::Scenario s = cfg::parseScenario(file.text, path, file.base_dir);
      p.comment("tdvdc check-config: " + path + ": a valid scenario (docs/scenario_format.md), resolved with its defaults");
      printScenario(p, s);
      printModels(p, s);
      const TdeMarginCheck check = checkTdeMargin(s);
      for (const std::string& w : check.warnings) std::fprintf(err, "%s\n", w.c_str());
      for (const std::string& n : check.notes) std::fprintf(err, "%s\n", n.c_str());
    }
    std::fflush(out);
    return 0;
  } catch (const cfg::ConfigError& e) {
    std::fprintf(err, "tdvdc check-config: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    // Not a loader's message (it would be a ConfigError): still a refusal of this file.
    std::fprintf(err, "tdvdc check-config: %s: %s\n", path.c_str(), e.what());
    return 2;
  }
}

}  // namespace tdvdc::app
