// Run files (docs/runs/*.yaml, format in docs/run_format.md): one `tdvdc run` of the controller
// at wall-clock rate through the executive: which scenario (plant, models, path, faults, gains),
// how long, which controller, the executive's period and limits, the real-time set-up, and where
// telemetry and the flight recorder go. Loaded and validated completely before anything starts.
#pragma once

#include <string>

#include "config/scenario_file.hpp"
#include "tdvdc/firmware/executive.hpp"

namespace tdvdc::config {

struct RunRtConfig {
  bool enforce = true;     // rt.mode: enforce (a failed set-up step aborts) | permissive (warn)
  int fifo_priority = 80;  // 0: leave the scheduling policy alone
  int cpu = -1;            // -1: no affinity
  bool lock_memory = true;
};

struct RunTelemetryConfig {
  std::string csv_path;    // empty: no CSV
  std::string tdlog_path;  // empty: no tdlog
  double progress_s = 0.0;  // record time between progress lines on stderr; 0: none
};

struct RunConfig {
  std::string source_path;
  std::string scenario_path;  // resolved against the run file's directory
  Scenario scenario;
  double duration_s = 0.0;
  std::string controller = "td_vdc";
  fw::ExecutiveParams executive;  // period_s is the scenario's
  RunRtConfig rt;
  RunTelemetryConfig telemetry;
  std::string flight_recorder_dir;  // empty: the recorder runs, nothing is written
};

// Throws ConfigError naming the file, line, key, value and what is allowed. The scenario path is
// relative to the run file's directory; output paths (telemetry, flight_recorder_dir) are used
// as written (relative ones against the current directory).
RunConfig loadRunConfig(const std::string& path);
RunConfig parseRunConfig(const std::string& yaml_text, const std::string& source_name, const std::string& base_dir);

}  // namespace tdvdc::config
