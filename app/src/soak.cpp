#include "soak.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "fault_matrix.hpp"
#include "json_out.hpp"
#include "parallel_for.hpp"
#include "runner.hpp"
#include "tdvdc/firmware/fault_codes.hpp"

namespace tdvdc::app {

namespace {

// splitmix64: a well-mixed 64-bit value from (seed, index), so neighbouring segments get
// unrelated noise streams and payloads.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

double segmentLength(const config::Scenario& base, const SoakOptions& o) {
  return o.segment_s > 0.0 ? o.segment_s : base.experiment.duration_s;
}

std::string detectorOfCode(const std::string& code_name) {
  for (fw::FaultCode c : fw::kAllFaultCodes) {
    if (code_name == fw::faultName(c)) return fw::faultDetector(c);
  }
  return "-";
}

void check(const SoakOptions& o) {
  if (!(o.hours > 0.0 && o.hours <= 1000.0)) throw std::invalid_argument("soak: hours = " + std::to_string(o.hours) + "; allowed: (0, 1000]");
  if (!(o.segment_s == 0.0 || (o.segment_s >= 0.1 && o.segment_s <= 3600.0))) {
    throw std::invalid_argument("soak: segment_s = " + std::to_string(o.segment_s) + "; allowed: 0 (the scenario's duration) or [0.1, 3600] s");
  }
  if (!(o.max_payload_kg >= 0.0 && o.max_payload_kg <= 10.0)) {
    throw std::invalid_argument("soak: max_payload_kg = " + std::to_string(o.max_payload_kg) + "; allowed: [0, 10] kg");
  }
}

}  // namespace

SoakSegment soakSegment(const SoakOptions& o, int index) {
  SoakSegment g;
  g.index = index;
  const std::uint64_t h = mix(mix(o.seed) ^ static_cast<std::uint64_t>(index));
  g.noise_seed = h | 1u;  // never 0
  g.payload_kg = o.max_payload_kg * static_cast<double>(mix(h) >> 11) * 0x1.0p-53;  // uniform in [0, max)
  g.torque_feedback = index % 2 == 0;
  return g;
}

config::Scenario soakScenario(const config::Scenario& base, const SoakOptions& o, const SoakSegment& g) {
  check(o);
  config::Scenario s = base;
  s.experiment.faults.clear();
  const double length_s = segmentLength(base, o);
  s.experiment.duration_s = length_s;
  // A segment longer than the path: a closed path is repeated to cover it (an open one holds its
  // last point, as any scenario past its last waypoint).
  const auto& w = s.experiment.path.waypoints;
  if (w.size() >= 2 && (w.front().p_W_m - w.back().p_W_m).norm() < 1e-12 && length_s > w.back().t_s) {
    s.experiment.path.repeats = std::min(100000, static_cast<int>(std::ceil(length_s / w.back().t_s)));
  }
  sim::SimOptions& sim = s.plant.sim;
  sim.noise_seed = g.noise_seed;
  // The payload no controller knows about: the scenario's centre of mass, its inertia scaled
  // with the mass (the same body, heavier or lighter); a scenario without one gets a 0.1 m cube.
  const sim::Payload p0 = sim.payload;
  sim.payload.mass_kg = g.payload_kg;
  if (p0.mass_kg > 0.0) {
    sim.payload.inertia_com_kgm2 = p0.inertia_com_kgm2 * (g.payload_kg / p0.mass_kg);
  } else {
    sim.payload.com_flange_m = fw::Vec3(0.0, 0.0, 0.05);
    sim.payload.inertia_com_kgm2 = fw::Mat3::Identity() * (g.payload_kg * 0.1 * 0.1 / 6.0);
  }
  return s;
}

SoakResult runSoak(const config::Scenario& base, const SoakOptions& o) {
  check(o);
  if (!base.firmware.controllers.td_vdc) throw std::invalid_argument("soak: the scenario must list td_vdc");
  SoakResult r;
  r.scenario = base.name;
  r.segment_s = segmentLength(base, o);
  r.segments = static_cast<int>(std::ceil(o.hours * 3600.0 / r.segment_s - 1e-9));
  r.threads = std::max(1u, std::min(std::thread::hardware_concurrency(), static_cast<unsigned>(r.segments)));
  struct Outcome {
    SoakSegment g;
    RunMetrics m;
    long cycles = 0;
    std::string error;
  };
  std::vector<Outcome> out(static_cast<std::size_t>(r.segments));
  const auto wall0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  std::atomic<int> done{0}, detected{0};
  const int every = std::max(1, r.segments / 20);
  parallelFor(out.size(), [&](std::size_t i) {
    Outcome& u = out[i];
    u.g = soakSegment(o, static_cast<int>(i));
    try {
      const config::Scenario s = soakScenario(base, o, u.g);
      FaultCaseSpec spec;  // joint 0: the fault-free case
      spec.torque_feedback = u.g.torque_feedback;
      u.m = runFaultCase(s, spec);
      u.cycles = std::lround(s.experiment.duration_s / s.firmware.period_s);
      if (!u.m.finite) u.error = "diverged at " + std::to_string(u.m.diverged_at_s) + " s";
    } catch (const std::exception& e) {
      u.error = e.what();
    }
    if (u.m.detected_at_s >= 0.0) {
      ++detected;
      // At once, not only in the summary: a soak stopped early still says what it found.
      if (o.progress) {
        std::fprintf(stderr, "soak: segment %d: false %s on joint %d at %.4f s\n", u.g.index, u.m.detected_code.c_str(),
                     u.m.detected_joint, u.m.detected_at_s);
      }
    }
    const int n = ++done;
    if (o.progress && (n % every == 0 || n == r.segments)) {
      std::fprintf(stderr, "soak: %d of %d segments, %d false detections, %.0f s wall\n", n, r.segments, detected.load(),
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count());
    }
  });
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  r.cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  for (const Outcome& u : out) {
    r.cycles += u.cycles;
    r.warnings += u.m.warnings;
    r.min_probe_ratio = std::min(r.min_probe_ratio, u.m.min_probe_ratio);
    r.max_probe_boost = std::max(r.max_probe_boost, u.m.max_probe_boost);
    r.max_payload_kg = std::max(r.max_payload_kg, u.g.payload_kg);
    if (!u.error.empty()) r.errors.push_back("segment " + std::to_string(u.g.index) + ": " + u.error);
    if (u.m.detected_at_s < 0.0) continue;
    SoakFalseDetection d;
    d.segment = u.g.index;
    d.cycle = u.m.detected_cycle;
    d.t_s = u.m.detected_at_s;
    d.code = u.m.detected_code;
    d.detector = detectorOfCode(d.code);
    d.joint = u.m.detected_joint;
    d.final_mode = u.m.final_mode;
    d.residual_Nm = u.m.detected_residual_Nm;
    d.effectiveness_Nm = u.m.detected_effectiveness_Nm;
    d.probe_ratio = u.m.detected_probe_ratio;
    d.probe_boost = u.m.detected_probe_boost;
    d.params = u.g;
    r.false_detections.push_back(d);
  }
  r.simulated_h = static_cast<double>(r.cycles) * base.firmware.period_s / 3600.0;
  // The evidence of each false detection in full: the segment again (it is deterministic), with
  // the flight recorder.
  if (!o.out_dir.empty()) {
    for (SoakFalseDetection& d : r.false_detections) {
      const std::string dir = o.out_dir + "/flight_segment_" + std::to_string(d.segment);
      std::filesystem::create_directories(dir);
      FaultCaseSpec spec;
      spec.torque_feedback = d.params.torque_feedback;
      try {
        d.flight_files = runFaultCase(soakScenario(base, o, d.params), spec, dir).flight_files;
      } catch (const std::exception& e) {
        r.errors.push_back("segment " + std::to_string(d.segment) + " rerun with the flight recorder: " + e.what());
      }
    }
  }
  return r;
}

int runSoakCommand(const config::Scenario& base, const SoakOptions& o) {
  if (!o.out_dir.empty()) std::filesystem::create_directories(o.out_dir);
  const SoakResult r = runSoak(base, o);
  Json detections = Json::array();
  for (const SoakFalseDetection& d : r.false_detections) {
    std::printf("FALSE DETECTION segment %d (noise seed %llu, payload %.3f kg, torque feedback %s): %s (detector %s) on joint %d "
                "at cycle %ld (%.4f s), final mode %s; evidence on the joint: residual %.4g N m, effectiveness %.4g N m, "
                "probe ratio %.4g, probe boost %.4g\n",
                d.segment, static_cast<unsigned long long>(d.params.noise_seed), d.params.payload_kg,
                d.params.torque_feedback ? "yes" : "no", d.code.c_str(), d.detector.c_str(), d.joint, d.cycle, d.t_s,
                d.final_mode.c_str(), d.residual_Nm, d.effectiveness_Nm, d.probe_ratio, d.probe_boost);
    for (const std::string& f : d.flight_files) std::printf("  flight recording: %s\n", f.c_str());
    detections.push_back({
        {"segment", d.segment},
        {"cycle", d.cycle},
        {"t_s", jsonNumber(d.t_s)},
        {"code", d.code},
        {"detector", d.detector},
        {"joint", d.joint},
        {"final_mode", d.final_mode},
        {"noise_seed", d.params.noise_seed},
        {"payload_kg", jsonNumber(d.params.payload_kg)},
        {"torque_feedback", d.params.torque_feedback},
        {"evidence",
         {{"torque_residual_Nm", jsonNumber(d.residual_Nm)},
          {"effectiveness_Nm", jsonNumber(d.effectiveness_Nm)},
          {"probe_ratio", jsonNumber(d.probe_ratio)},
          {"probe_boost", jsonNumber(d.probe_boost)}}},
        {"flight_files", d.flight_files},
    });
  }
  for (const std::string& e : r.errors) std::printf("ERROR %s\n", e.c_str());
  const double per_core = r.cpu_s > 0.0 ? static_cast<double>(r.cycles) / r.cpu_s : 0.0;
  std::printf(
      "soak %s: %.3f simulated hours (%d segments x %.1f s, %ld cycles) in %.1f s wall on %u threads (%.0fx real time; "
      "%.3g cycles per CPU second); %zu false detections (%.3g per hour), %zu failed segments, %llu warnings; "
      "probe margins: min ratio %.3f, max boost %.3f\n",
      r.scenario.c_str(), r.simulated_h, r.segments, r.segment_s, r.cycles, r.wall_s, r.threads,
      r.wall_s > 0.0 ? r.simulated_h * 3600.0 / r.wall_s : 0.0, per_core, r.false_detections.size(), r.falsePerHour(),
      r.errors.size(), static_cast<unsigned long long>(r.warnings), r.min_probe_ratio, r.max_probe_boost);
  if (!o.out_dir.empty()) {
    const Json j = {
        {"scenario", r.scenario},
        {"simulated_h", jsonNumber(r.simulated_h)},
        {"segments", r.segments},
        {"segment_s", jsonNumber(r.segment_s)},
        {"cycles", r.cycles},
        {"seed", o.seed},
        {"max_payload_kg", jsonNumber(o.max_payload_kg)},
        {"wall_s", jsonNumber(r.wall_s)},
        {"cpu_s", jsonNumber(r.cpu_s)},
        {"threads", r.threads},
        {"cycles_per_cpu_s", jsonNumber(per_core)},
        {"false_detections",
         {{"count", r.false_detections.size()}, {"per_hour", jsonNumber(r.falsePerHour())}, {"events", detections}}},
        {"failed_segments", r.errors},
        {"warnings", r.warnings},
        {"min_probe_ratio", jsonNumber(r.min_probe_ratio)},
        {"max_probe_boost", jsonNumber(r.max_probe_boost)},
    };
    writeJsonFile(j, o.out_dir + "/soak.json");
    std::printf("wrote %s/soak.json\n", o.out_dir.c_str());
  }
  return r.false_detections.empty() && r.errors.empty() ? 0 : 1;
}

}  // namespace tdvdc::app
