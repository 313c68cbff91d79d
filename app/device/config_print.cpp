#include "config_print.hpp"

#include <array>
#include <vector>

#include "config/yaml_checked.hpp"
#include "tdvdc/hal/bus_budget.hpp"

namespace tdvdc::app {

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

namespace {

template <class Vec>
std::string listT(const Vec& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i == 0 ? "" : ", ") + num(static_cast<double>(v[i]));
  return s + "]";
}
template <class T, std::size_t N>
std::string listT(const std::array<T, N>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < N; ++i) s += (i == 0 ? "" : ", ") + num(v[i]);
  return s + "]";
}
}  // namespace

std::string list(const fw::JointVec& v) { return listT(v); }
std::string list(const fw::Vec3& v) { return listT(v); }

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
namespace {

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

}  // namespace

void printDeviceSections(Printer& p, const cfg::DeviceConfig& c) {
  const cfg::BusConfig& b = c.bus;
  const fw::FirmwareConfig& fwc = c.firmware;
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


namespace {

void printMonitor(Printer& p, const fw::MonitorParams& m) {
  p.open("fault_monitor");
  p.kv("drive_reported", boolean(m.drive_reported));
  p.kv("enable_timeout_cycles", num(m.enable_timeout_cycles));
  p.kv("torque_tracking", boolean(m.torque_tracking));
  p.kv("torque_residual_abs_Nm", listT(m.torque_residual_abs_Nm));
  p.kv("torque_residual_rel", num(m.torque_residual_rel));
  p.kv("torque_residual_cycles", num(m.torque_residual_cycles));
  p.kv("stale_cycles", num(m.stale_cycles));
  p.kv("boot_timeout_cycles", num(m.boot_timeout_cycles));
  p.kv("actuator_effectiveness", boolean(m.actuator_effectiveness));
  p.kv("effectiveness_window_cycles", num(m.effectiveness_window_cycles));
  p.kv("effectiveness_filter_hz", num(m.effectiveness_filter_hz));
  p.kv("effectiveness_threshold_Nm", listT(m.effectiveness_threshold_Nm));
  p.kv("effectiveness_cycles", num(m.effectiveness_cycles));
  p.kv("warmup_cycles", num(m.warmup_cycles));
  p.kv("probe_amplitude_Nm", listT(m.probe_amplitude_Nm));
  std::string probes = "[";
  for (std::size_t j = 0; j < m.probe_response_test.size(); ++j) probes += (j == 0 ? "" : ", ") + boolean(m.probe_response_test[j]);
  p.kv("probe_response_test", probes + "]");
  p.kv("probe_window_cycles", num(m.probe_window_cycles));
  p.kv("probe_first_harmonic", num(m.probe_first_harmonic));
  p.kv("probe_learn_time_s", num(m.probe_learn_time_s));
  p.kv("probe_min_ratio", num(m.probe_min_ratio));
  p.kv("probe_max_boost", num(m.probe_max_boost));
  p.kv("encoder_plausibility", boolean(m.encoder_plausibility));
  p.kv("frozen_cycles", listT(m.frozen_cycles));
  p.kv("frozen_confirm_cycles", num(m.frozen_confirm_cycles));
  p.kv("frozen_min_ref_speed_rad_s", num(m.frozen_min_ref_speed_rad_s));
  p.kv("jump_margin_rad", num(m.jump_margin_rad));
  p.kv("encoder_resolution_rad", num(m.encoder_resolution_rad));
  p.kv("torque_resolution_Nm", listT(m.torque_resolution_Nm));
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
    p.kv("kp_Nm_per_rad", listT(g.pd_g->kp_Nm_per_rad));
    p.kv("kd_Nms_per_rad", listT(g.pd_g->kd_Nms_per_rad));
    p.close();
  }
  p.close();
}

}  // namespace

void printFirmware(Printer& p, const fw::FirmwareConfig& f, const fw::TaskPath& path) {
  p.open("trajectory");
  p.kv("flange_orientation_W", matrix(path.flange_orientation_W));
  p.kv("ik_branch_guess_rad", listT(path.ik_branch_guess_rad));
  p.open("waypoints");
  for (const fw::Waypoint& w : path.waypoints) {
    p.line("- {p_m: " + listT(w.p_W_m) + ", v_m_s: " + listT(w.v_W_m_s) + ", t_s: " + num(w.t_s) + "}");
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
  p.kv("stop_decel_rad_s2", listT(f.modes.stop_decel_rad_s2));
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
  p.kv("gravity_m_s2", listT(m.gravity_W_m_s2));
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
    p.kv("com_m", listT(k.com_DH_m));
    p.kv("inertia_kgm2", matrix(k.inertia_com_DH_kgm2));
    p.close();
    p.close();
  }
  p.close();
}


void printDevice(Printer& p, const cfg::DeviceConfig& c) {
  const fw::FirmwareConfig& f = c.firmware;
  p.kv("name", yamlString(c.name));
  p.kv("description", yamlString(c.description));
  p.kv("period_s", num(f.period_s));
  p.open("models");
  p.kv("nominal", yamlString(f.nominal_model_path));
  p.close();
  printFirmware(p, f, c.path);
  printDeviceSections(p, c);
  p.document("model file " + f.nominal_model_path + " (models.nominal)");
  printModel(p, f.nominal_model_path, f.nominal_model);
}

}  // namespace tdvdc::app
