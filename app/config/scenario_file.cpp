#include "config/scenario_file.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "config/firmware_file.hpp"
#include "config/yaml_checked.hpp"

namespace tdvdc::config {

namespace {

void readPlant(const YamlField& plant, sim::SimOptions& o, std::string& preset_out) {
  requireKeys(plant, {"preset", "integrator", "substeps", "encoder_counts_per_rev", "encoder_noise_counts",
                      "velocity_from_encoder", "torque_feedback", "noise_seed", "torque_quantum_Nm",
                      "transport_delay_cycles", "joint_friction", "friction_smoothing_rad_s",
                      "drive_silent_timeout_cycles", "brake_engage_delay_s", "brake_torque_fraction", "payload"});
  const std::string preset = readChoice(requireKey(plant, "preset"), {"ideal", "realistic"});
  preset_out = preset;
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

// An EMCY error code (CiA 301 / 402), written in hex as the standards do (0x2310) or in decimal.
std::uint16_t readErrorCode(const YamlField& f) {
  const std::string t = readString(f);
  const bool hex = t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X');
  std::size_t used = 0;
  unsigned long v = 0;
  try {
    v = std::stoul(hex ? t.substr(2) : t, &used, hex ? 16 : 10);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != (hex ? t.size() - 2 : t.size()) || used == 0 || v < 1 || v > 0xFFFF) {
    fail(f, "got " + writtenValue(f.node), "an EMCY error code 0x0001..0xFFFF (0x0000 is 'no error'), e.g. 0x2310");
  }
  return static_cast<std::uint16_t>(v);
}

std::vector<sim::FaultSpec> readFaults(const YamlField& faults) {
  std::vector<sim::FaultSpec> out;
  const std::size_t n = requireSequence(faults);
  for (std::size_t i = 0; i < n; ++i) {
    const YamlField f = element(faults, i);
    requireKeys(f, {"joint", "kind", "at_s", "torque_fraction", "frictionless", "error_code"});
    sim::FaultSpec s;
    s.joint = readInt(requireKey(f, "joint"), 1, fw::kNumJoints);
    const std::string kind = readChoice(requireKey(f, "kind"), {"actuator_dead_reported", "actuator_dead_silent",
                                                                "drive_silent", "encoder_frozen", "torque_capped", "drive_trip",
                                                                "drive_not_enabled", "bus_off", "emcy", "heartbeat_stop",
                                                                "link_down", "drive_reset"});
    for (sim::FaultKind k : {sim::FaultKind::kActuatorDeadReported, sim::FaultKind::kActuatorDeadSilent,
                             sim::FaultKind::kDriveSilent, sim::FaultKind::kEncoderFrozen, sim::FaultKind::kTorqueCapped,
                             sim::FaultKind::kDriveTrip, sim::FaultKind::kDriveNotEnabled,
                             sim::FaultKind::kBusOff, sim::FaultKind::kEmcy, sim::FaultKind::kHeartbeatStop,
                             sim::FaultKind::kLinkDown, sim::FaultKind::kDriveReset}) {
      if (kind == sim::toString(k)) s.kind = k;
    }
    s.at_s = readDouble(requireKey(f, "at_s"), NumberRange::nonNegative());
    if (s.kind == sim::FaultKind::kTorqueCapped) {
      const YamlField tf = requireKey(f, "torque_fraction");
      s.torque_fraction = readDouble(tf, NumberRange{0.0, 1.0, false, true});
    } else if (auto tf = optionalKey(f, "torque_fraction")) {
      fail(*tf, "torque_fraction given for kind " + kind, "torque_fraction only with kind torque_capped");
    }
    if (s.kind == sim::FaultKind::kEmcy) {
      s.error_code = readErrorCode(requireKey(f, "error_code"));
    } else if (auto ef = optionalKey(f, "error_code")) {
      fail(*ef, "error_code given for kind " + kind, "error_code only with kind emcy");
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

}  // namespace

void Scenario::syncEstimatorEncoder() {
  if (!estimator_encoder_from_plant) return;
  firmware.estimator.encoder_counts_per_rev = plant.sim.encoder_counts_per_rev;
  firmware.estimator.encoder_noise_counts = plant.sim.encoder_noise_counts;
}

sim::SimOptions Scenario::simOptions() const {
  sim::SimOptions o = plant.sim;
  o.faults = experiment.faults;
  return o;
}

Scenario parseScenario(const std::string& yaml_text, const std::string& source_name, const std::string& base_dir) {
  const YamlField root = parseYamlText(yaml_text, source_name);
  std::vector<std::string> keys = kFirmwareKeys;
  keys.insert(keys.end(), kScenarioOnlyKeys.begin(), kScenarioOnlyKeys.end());
  requireKeys(root, keys);
  Scenario s;
  s.source_path = source_name;
  s.name = readString(requireKey(root, "name"));
  s.description = readString(requireKey(root, "description"));
  s.firmware = readFirmwareSections(root, base_dir, FirmwareSource::kScenarioWithPlant);
  const double T = s.firmware.period_s;

  // The plant: the simulated arm and its drives, at the firmware's period.
  Experiment& e = s.experiment;
  e.duration_s = readDouble(requireKey(root, "duration_s"), NumberRange{0.0, 3600.0, true, false});
  const YamlField models = requireKey(root, "models");
  s.plant.model_path = resolvePath(requireKey(models, "plant"), base_dir);
  s.plant.model = loadModelAt(requireKey(models, "plant"), s.plant.model_path);
  sim::SimOptions& o = s.plant.sim;
  o.period_s = T;
  const YamlField plant = requireKey(root, "plant");
  readPlant(plant, o, s.plant.preset);
  o.period_s = T;
  const std::string dist = readChoice(requireKey(root, "disturbance"), {"none", "paper_eq33"});
  o.disturbance = dist == "none" ? sim::Disturbance::kNone : sim::Disturbance::kPaperEq33;

  // The experiment: faults, start, path.
  e.faults = readFaults(requireKey(root, "faults"));
  for (std::size_t i = 0; i < e.faults.size(); ++i) {
    if (e.faults[i].at_s > e.duration_s) {
      fail(element(requireKey(root, "faults"), i), "at_s " + formatNumber(e.faults[i].at_s) + " s is after the end",
           "a time within duration_s = " + formatNumber(e.duration_s) + " s");
    }
  }
  check(plant, [&] { sim::validate(s.simOptions()); });
  // The Kalman filter is configured for the encoder the drives have: the plant's, unless given.
  if (auto est = optionalKey(root, "estimator")) {
    s.estimator_encoder_from_plant = est->node.IsScalar() || !optionalKey(*est, "encoder_counts_per_rev");
    if (s.estimator_encoder_from_plant && s.firmware.estimator.kind == fw::EstimatorKind::kKalman) {
      if (o.encoder_counts_per_rev == 0) {
        fail(*est, "got " + writtenValue(est->node) + " with an ideal plant encoder (plant.encoder_counts_per_rev 0)",
             "kalman with a quantised encoder (plant.encoder_counts_per_rev > 0, or estimator.encoder_counts_per_rev), or lowpass");
      }
      s.syncEstimatorEncoder();
    }
  }
  e.initial_offset_rad = readJointVec(requireKey(root, "initial_offset_rad"), NumberRange::closed(-0.5, 0.5));
  e.path = readTaskPath(requireKey(root, "trajectory"), s.firmware);
  return s;
}

Scenario loadScenario(const std::string& path) {
  const ConfigFileText file = readConfigFile(path);  // a missing file is reported here, malformed YAML by the parse
  return parseScenario(file.text, path, file.base_dir);
}

}  // namespace tdvdc::config
