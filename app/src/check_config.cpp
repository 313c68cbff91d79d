#include "check_config.hpp"

#include <cstdint>
#include <exception>
#include <string_view>
#include <vector>

#include "config/config_error.hpp"
#include "config/run_file.hpp"
#include "config/scenario_file.hpp"
#include "config/yaml_checked.hpp"
#include "config_print.hpp"
#include "robustness.hpp"
#include "tde_margin_check.hpp"
#include "tdvdc/hal/bus_budget.hpp"

namespace tdvdc::app {

namespace {

namespace cfg = tdvdc::config;
namespace c4 = tdvdc::hal::cia402;

bool isDeadActuator(sim::FaultKind k) {
  return k == sim::FaultKind::kActuatorDeadReported || k == sim::FaultKind::kActuatorDeadSilent;
}

void printRun(Printer& p, const cfg::RunConfig& c) {
  if (!c.device_path.empty()) p.kv("device", yamlString(c.device_path));
  p.kv("scenario", yamlString(c.scenario_path));
  p.kv("duration_s", num(c.duration_s));
  if (c.device_path.empty()) printDeviceSections(p, c);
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
  printFirmware(p, f, s.experiment.path);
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

enum class FileKind { kRun, kDevice, kScenario, kFamily };

// By content: a run file has the top-level key `scenario` (which nothing else has); a device file
// has a device section (`bus`, `executive`, `rt`, `telemetry`, `controller` or
// `flight_recorder_dir`, which a scenario never has); a scenario has `trajectory`, `models` or
// `period_s`. The loader then checks every other key.
FileKind fileKind(const cfg::YamlField& root) {
  constexpr const char* kExpected =
      "a run file (a map with the key 'scenario', docs/run_format.md), a device file (a map with the keys "
      "'period_s', 'models', 'trajectory', 'bus', ..., docs/device_format.md) or a scenario (a map with the keys "
      "'period_s', 'models', 'trajectory', ..., docs/scenario_format.md) or a robustness family (a map with "
      "the key 'bases', docs/scenario_format.md \"Robustness family\")";
  if (!root.node.IsMap()) {
    cfg::fail(root, "got " + cfg::writtenValue(root.node) + ", neither a run file, a scenario nor a robustness family", kExpected);
  }
  if (cfg::optionalKey(root, "scenario")) return FileKind::kRun;
  if (cfg::optionalKey(root, "bases")) return FileKind::kFamily;  // no other kind has it
  for (const std::string& k : cfg::kDeviceSectionKeys) {
    if (cfg::optionalKey(root, k)) return FileKind::kDevice;
  }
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
    const FileKind kind = fileKind(root);
    if (kind == FileKind::kRun) {
      const cfg::RunConfig c = cfg::parseRunConfig(file.text, path, file.base_dir);
      for (const std::string& w : c.bus.warnings) std::fprintf(err, "%s\n", w.c_str());
      p.comment("tdvdc check-config: " + path + ": a valid run file (docs/run_format.md), resolved with its defaults");
      printRun(p, c);
      if (!c.device_path.empty()) {
        p.document("device file " + c.device_path);
        printDevice(p, c);
      }
      const cfg::Scenario s = c.scenario();
      p.document("scenario file " + c.scenario_path +
                 (c.device_path.empty() ? " (as the run uses it)" : " (as the run uses it: the device's firmware and path)"));
      printScenario(p, s);
      printModels(p, s);
      const TdeMarginCheck check = checkTdeMargin(s);
      for (const std::string& w : check.warnings) std::fprintf(err, "%s\n", w.c_str());
      for (const std::string& n : check.notes) std::fprintf(err, "%s\n", n.c_str());
    } else if (kind == FileKind::kDevice) {
      const cfg::DeviceConfig c = cfg::parseDeviceConfig(file.text, path, file.base_dir);
      for (const std::string& w : c.bus.warnings) std::fprintf(err, "%s\n", w.c_str());
      p.comment("tdvdc check-config: " + path + ": a valid device file (docs/device_format.md), resolved with its defaults");
      printDevice(p, c);
    } else if (kind == FileKind::kFamily) {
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
