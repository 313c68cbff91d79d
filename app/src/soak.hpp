// `tdvdc soak`: "hours without a false alarm". Fault-free segments of a scenario, run
// in simulated time across the machine's cores, each as the fault matrix runs its fault-free case
// (runFaultCase: TD-VDC, every detector with d and its probe, the mode machine), each with its own
// encoder-noise seed, unmodelled payload and torque-feedback setting. Anything the monitor
// confirms is a false detection. docs/fault_monitor.md, "Soak".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "config/scenario_file.hpp"

namespace tdvdc::app {

struct SoakOptions {
  std::string out_dir;
  double hours = 10.0;       // simulated time to cover, (0, 1000]
  double segment_s = 0.0;    // one segment's simulated time; 0: the scenario's duration_s
  std::uint64_t seed = 1;    // segment i's noise seed and payload follow from (seed, i)
  double max_payload_kg = 3.0;  // each segment's payload mass is uniform in [0, max]
  bool progress = false;        // a line on stderr every 5 % of the segments
};

// What segment i runs with (deterministic in (seed, i), so a segment can be rerun alone).
struct SoakSegment {
  int index = 0;
  std::uint64_t noise_seed = 1;
  double payload_kg = 0.0;
  bool torque_feedback = true;  // alternates, as the matrix's two fault-free cases
};

struct SoakFalseDetection {
  int segment = 0;
  long cycle = -1;            // within the segment
  double t_s = 0.0;           // within the segment
  std::string code, detector; // the fault code's name and its detector's letter
  int joint = 0;              // 1-based
  std::string final_mode;
  // The detector's evidence on that joint in the confirming cycle (RunMetrics::detected_*).
  double residual_Nm = 0.0, effectiveness_Nm = 0.0, probe_ratio = 1.0, probe_boost = 1.0;
  std::vector<std::string> flight_files;  // the segment rerun with the flight recorder
  SoakSegment params;
};

struct SoakResult {
  std::string scenario;
  double segment_s = 0.0;
  int segments = 0;
  long cycles = 0;
  double simulated_h = 0.0;
  double wall_s = 0.0;
  double cpu_s = 0.0;        // process CPU time (all threads) over the run
  unsigned threads = 1;
  std::vector<SoakFalseDetection> false_detections;
  std::vector<std::string> errors;  // segments that threw or diverged ("segment i: ...")
  std::uint64_t warnings = 0;       // warning events over all segments (never a detection)
  // d's probe margins over all segments (thresholds probe_min_ratio, probe_max_boost).
  double min_probe_ratio = 1.0, max_probe_boost = 1.0;
  double max_payload_kg = 0.0;
  [[nodiscard]] double falsePerHour() const { return simulated_h > 0.0 ? static_cast<double>(false_detections.size()) / simulated_h : 0.0; }
};

[[nodiscard]] SoakSegment soakSegment(const SoakOptions& options, int index);
// The scenario segment i runs (faults removed, its seed, payload, length); throws
// std::invalid_argument naming a bad option.
[[nodiscard]] config::Scenario soakScenario(const config::Scenario& base, const SoakOptions& options, const SoakSegment& seg);
// Runs every segment (parallelFor); false detections are rerun with the flight recorder into
// <out_dir>/flight_segment_<i>/ when out_dir is set.
SoakResult runSoak(const config::Scenario& base, const SoakOptions& options);
// `tdvdc soak`: runSoak, a summary on stdout, <out_dir>/soak.json; 0 when nothing was detected and
// no segment failed, else 1.
int runSoakCommand(const config::Scenario& base, const SoakOptions& options);

}  // namespace tdvdc::app
