// Run files (docs/runs/*.yaml, format in docs/run_format.md): one `tdvdc run` of the device loop at
// wall-clock rate through the executive, on the host: a device file (device_file.hpp: firmware,
// path, controller, bus, executive, rt, telemetry) with, for simulated drives, a scenario's plant
// and experiment (its faults and start offset) and a duration. A run file may instead carry the
// device's sections inline, with the firmware and path of its scenario. Loaded and validated
// completely before anything starts.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "config/device_file.hpp"
#include "config/scenario_file.hpp"

namespace tdvdc::config {

// A device configuration with what the host adds to simulate it.
struct RunConfig : DeviceConfig {
  std::string device_path;    // the device file, resolved; empty: the device's sections are inline
  std::string scenario_path;  // resolved against the run file's directory
  std::string scenario_name;
  // The simulated plant and the experiment's faults and start offset, from the scenario. The
  // firmware and the path are the device's (DeviceConfig::firmware, ::path).
  PlantConfig plant;
  std::vector<sim::FaultSpec> faults;
  fw::JointVec initial_offset_rad = fw::JointVec::Zero();
  double duration_s = 0.0;
  // The scenario the simulated-time parts run: the device's firmware and path, the plant and
  // experiment above.
  [[nodiscard]] Scenario scenario() const;
};

// A run of `scenario` as it stands: its firmware and path as the device's, its plant and experiment,
// the in-process simulated drives (the device's other sections at their defaults).
[[nodiscard]] RunConfig runOfScenario(const Scenario& scenario);

// Throws ConfigError naming the file, line, key, value and what is allowed. The device and scenario
// paths are relative to the run file's directory; output paths (telemetry, flight_recorder_dir)
// are used as written (relative ones against the current directory).
using RunLoadOptions = DeviceLoadOptions;
RunConfig loadRunConfig(const std::string& path, const RunLoadOptions& options = {});
// A device file, or the device part of a run file (one with the key `scenario`): for the commands
// that need only what a box is configured with (tdvdc budget).
DeviceConfig loadDeviceOrRunConfig(const std::string& path, const RunLoadOptions& options = {});
RunConfig parseRunConfig(const std::string& yaml_text, const std::string& source_name, const std::string& base_dir,
                         const RunLoadOptions& options = {});

}  // namespace tdvdc::config
