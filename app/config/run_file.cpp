#include "config/run_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "config/firmware_file.hpp"
#include "config/yaml_checked.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"

namespace tdvdc::config {

Scenario RunConfig::scenario() const {
  Scenario s;
  s.name = scenario_name;
  s.description = description;
  s.source_path = scenario_path;
  s.firmware = firmware;
  s.plant = plant;
  s.experiment.path = path;
  s.experiment.duration_s = duration_s;
  s.experiment.initial_offset_rad = initial_offset_rad;
  s.experiment.faults = faults;
  return s;
}

RunConfig runOfScenario(const Scenario& s) {
  RunConfig c;
  c.name = s.name;
  c.description = s.description;
  c.firmware = s.firmware;
  c.firmware.executive.period_s = s.firmware.period_s;
  c.path = s.experiment.path;
  c.scenario_path = s.source_path;
  c.scenario_name = s.name;
  c.plant = s.plant;
  c.faults = s.experiment.faults;
  c.initial_offset_rad = s.experiment.initial_offset_rad;
  c.duration_s = s.experiment.duration_s;
  return c;
}


RunConfig parseRunConfig(const std::string& yaml_text, const std::string& source_name, const std::string& base_dir,
                         const RunLoadOptions& options) {
  const YamlField root = parseYamlText(yaml_text, source_name);
  std::vector<std::string> keys = {"device", "scenario", "duration_s"};
  keys.insert(keys.end(), kDeviceSectionKeys.begin(), kDeviceSectionKeys.end());
  requireKeys(root, keys);
  const YamlField scenario_f = requireKey(root, "scenario");
  const std::string scenario_path = resolvePath(scenario_f, base_dir);
  Scenario scenario;
  try {
    scenario = loadScenario(scenario_path);
  } catch (const ConfigError& e) {
    fail(scenario_f, std::string("the scenario file does not load: ") + e.what(), "a valid scenario file (docs/scenario_format.md)");
  }
  RunConfig c = runOfScenario(scenario);
  c.scenario_path = scenario_path;

  if (auto device_f = optionalKey(root, "device")) {
    // The device file holds the firmware and everything a box is configured with; the scenario
    // adds only its plant and experiment.
    for (const std::string& k : kDeviceSectionKeys) {
      if (auto f = optionalKey(root, k)) {
        fail(*f, "given beside device: the device file holds it", "no " + k + " key here (edit the device file)");
      }
    }
    c.device_path = resolvePath(*device_f, base_dir);
    try {
      static_cast<DeviceConfig&>(c) = loadDeviceConfig(c.device_path, options);  // its firmware and path replace the scenario's
    } catch (const ConfigError& e) {
      fail(*device_f, std::string("the device file does not load: ") + e.what(), "a valid device file (docs/device_format.md)");
    }
    if (scenario.firmware.period_s != c.firmware.period_s) {
      fail(scenario_f, "its period_s " + formatNumber(scenario.firmware.period_s) + " s differs from the device's " +
                           formatNumber(c.firmware.period_s) + " s",
           "a scenario at the device's period (its simulated plant steps at it)");
    }
  } else {
    readDeviceSections(root, c, options);  // inline, with the scenario's firmware and path
  }
  c.source_path = source_name;
  c.duration_s = readDouble(requireKey(root, "duration_s"), NumberRange{0.0, 3600.0, true, false});

  if (c.bus.codec == BusCodec::kCia402) {
    const int delay = c.scenario().simOptions().transport_delay_cycles;
    if (delay > 1) {
      fail(scenario_f, "its plant.transport_delay_cycles is " + std::to_string(delay) +
           ": over CiA 402 (bus.codec cia402) the simulated drives run with exactly 1 (the synchronous PDO's period, docs/socketcan.md)",
           "a scenario with transport_delay_cycles 0 or 1");
    }
  }
  return c;
}

DeviceConfig loadDeviceOrRunConfig(const std::string& path, const RunLoadOptions& options) {
  const ConfigFileText file = readConfigFile(path);
  const YamlField root = parseYamlText(file.text, path);
  if (root.node.IsMap() && optionalKey(root, "scenario")) return parseRunConfig(file.text, path, file.base_dir, options);
  return parseDeviceConfig(file.text, path, file.base_dir, options);
}

RunConfig loadRunConfig(const std::string& path, const RunLoadOptions& options) {
  const ConfigFileText file = readConfigFile(path);  // a missing file is reported here, malformed YAML by the parse
  return parseRunConfig(file.text, path, file.base_dir, options);
}

}  // namespace tdvdc::config
