#include "robustness.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>
#include <stdexcept>

#include "cli.hpp"
#include "config/yaml_checked.hpp"
#include "firmware_loop.hpp"
#include "json_out.hpp"
#include "parallel_for.hpp"
#include "progress.hpp"
#include "report.hpp"
#include "runner.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/control_model.hpp"

namespace tdvdc::app {
namespace {

using config::YamlField;

const std::vector<std::string> kPathVariants = {"paper", "further_out", "lower", "faster"};

// [lo, hi] from a two-element list, lo <= hi, both in `range`.
std::pair<double, double> readInterval(const YamlField& f, const config::NumberRange& range) {
  const std::vector<double> v = config::readDoubleList(f, 2, range);
  if (v[0] > v[1]) config::fail(f, "the interval [" + config::formatNumber(v[0]) + ", " + config::formatNumber(v[1]) + "] is reversed", "[low, high] with low <= high");
  return {v[0], v[1]};
}

std::pair<int, int> readIntInterval(const YamlField& f, int lo, int hi) {
  config::requireSequence(f, 2);
  const int a = config::readInt(config::element(f, 0), lo, hi), b = config::readInt(config::element(f, 1), lo, hi);
  if (a > b) config::fail(f, "the interval [" + std::to_string(a) + ", " + std::to_string(b) + "] is reversed", "[low, high] with low <= high");
  return {a, b};
}

// splitmix64: member k's seed from the family's, so that members do not share a stream.
std::uint64_t memberSeed(std::uint64_t seed, std::uint64_t k) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (k + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// The path variants (docs/scenario_format.md "Robustness family"): further_out scales the
// horizontal distance from the base axis by 1.12, lower moves every waypoint 0.12 m down, faster
// runs the waypoints in 0.75 of their time (velocities scaled to match).
void applyPathVariant(const std::string& v, fw::TaskPath& path) {
  for (fw::Waypoint& w : path.waypoints) {
    if (v == "further_out") {
      w.p_W_m.head<2>() *= 1.12;
      w.v_W_m_s.head<2>() *= 1.12;
    } else if (v == "lower") {
      w.p_W_m.z() -= 0.12;
    } else if (v == "faster") {
      w.t_s *= 0.75;
      w.v_W_m_s /= 0.75;
    }
  }
}

// printf to `f`, nothing when it is null (the table with --json).
__attribute__((format(printf, 2, 3))) void emit(FILE* f, const char* format, ...) {
  if (f == nullptr) return;
  va_list args;
  va_start(args, format);
  std::vfprintf(f, format, args);
  va_end(args);
}

std::string shortNumber(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

}  // namespace

RobustnessFamily loadFamily(const std::string& path) {
  const YamlField root = config::loadYamlFile(path);
  config::requireKeys(root, {"name", "description", "seed", "members", "controllers", "bases", "nominal_error", "payload_kg",
                             "encoder_bits", "encoder_noise_counts", "torque_quantum_Nm", "transport_delay_cycles",
                             "dead_joints", "fault_time_s", "second_fault_share", "paths", "fault_handling"});
  RobustnessFamily f;
  f.source_path = path;
  f.name = config::readString(config::requireKey(root, "name"));
  f.description = config::readString(config::requireKey(root, "description"));
  f.seed = static_cast<std::uint64_t>(config::readInt(config::requireKey(root, "seed"), 0, 2147483647));
  f.members = config::readInt(config::requireKey(root, "members"), 1, 100000);
  const YamlField ctl = config::requireKey(root, "controllers");
  for (std::size_t i = 0, n = config::requireSequence(ctl); i < n; ++i) {
    const YamlField e = config::element(ctl, i);
    const std::string name = config::readString(e);
    if (std::find(config::kControllerNames.begin(), config::kControllerNames.end(), name) == config::kControllerNames.end()) {
      config::fail(e, "unknown controller '" + name + "'", "td_vdc, smc_pflc, ctc, pd_g");
    }
    if (std::find(f.controllers.begin(), f.controllers.end(), name) != f.controllers.end()) config::fail(e, "'" + name + "' is listed twice", "each controller once");
    f.controllers.push_back(name);
  }
  if (f.controllers.empty()) config::fail(ctl, "no controller listed", "at least one of td_vdc, smc_pflc, ctc, pd_g");
  const std::string dir = std::filesystem::path(path).parent_path().string();
  const YamlField bases = config::requireKey(root, "bases");
  for (std::size_t i = 0, n = config::requireSequence(bases); i < n; ++i) {
    const YamlField b = config::element(bases, i);
    config::requireKeys(b, {"period_s", "scenario"});
    FamilyBase base;
    base.period_s = config::readDouble(config::requireKey(b, "period_s"), config::NumberRange::closed(1e-5, 1e-2));
    const YamlField sp = config::requireKey(b, "scenario");
    base.scenario_path = std::filesystem::absolute(std::filesystem::path(dir) / config::readString(sp)).lexically_normal().string();
    try {
      base.scenario = config::loadScenario(base.scenario_path);
    } catch (const config::ConfigError& e) {
      config::fail(sp, std::string("the scenario is refused: ") + e.what(), "a valid scenario file (docs/scenario_format.md)");
    }
    for (const std::string& c : f.controllers) {
      if (!base.scenario.firmware.controllers.has(*fw::controllerFromName(c))) {
        config::fail(sp, "the scenario does not list controller " + c, "a base that lists every controller of `controllers`");
      }
    }
    f.bases.push_back(std::move(base));
  }
  if (f.bases.empty()) config::fail(bases, "no base scenario", "at least one {period_s, scenario}");
  const YamlField ne = config::requireKey(root, "nominal_error");
  config::requireKeys(ne, {"link_mass_rel", "com_rel", "rotor_inertia_rel"});
  const auto rel = config::NumberRange{0.0, 0.9, false, true};
  f.nominal_error.link_mass_rel = config::readDouble(config::requireKey(ne, "link_mass_rel"), rel);
  f.nominal_error.com_rel = config::readDouble(config::requireKey(ne, "com_rel"), rel);
  f.nominal_error.rotor_inertia_rel = config::readDouble(config::requireKey(ne, "rotor_inertia_rel"), rel);
  std::tie(f.payload_min_kg, f.payload_max_kg) = readInterval(config::requireKey(root, "payload_kg"), config::NumberRange::closed(0.0, 10.0));
  std::tie(f.encoder_bits_min, f.encoder_bits_max) = readIntInterval(config::requireKey(root, "encoder_bits"), 10, 24);
  std::tie(f.encoder_noise_min_counts, f.encoder_noise_max_counts) =
      readInterval(config::requireKey(root, "encoder_noise_counts"), config::NumberRange::closed(0.0, 100.0));
  std::tie(f.torque_quantum_min_Nm, f.torque_quantum_max_Nm) = readInterval(config::requireKey(root, "torque_quantum_Nm"), config::NumberRange::closed(0.0, 1.0));
  std::tie(f.delay_min_cycles, f.delay_max_cycles) = readIntInterval(config::requireKey(root, "transport_delay_cycles"), 0, 10);
  const YamlField dj = config::requireKey(root, "dead_joints");
  f.dead_joints.clear();
  for (std::size_t i = 0, n = config::requireSequence(dj); i < n; ++i) f.dead_joints.push_back(config::readInt(config::element(dj, i), 1, 6));
  if (f.dead_joints.empty()) config::fail(dj, "empty", "one or more joints 1..6");
  std::tie(f.fault_min_s, f.fault_max_s) = readInterval(config::requireKey(root, "fault_time_s"), config::NumberRange::nonNegative());
  for (const FamilyBase& b : f.bases) {
    if (f.fault_max_s > b.scenario.experiment.duration_s) {
      config::fail(config::requireKey(root, "fault_time_s"), "ends after " + b.scenario_path + "'s duration_s " + config::formatNumber(b.scenario.experiment.duration_s),
                   "fault times within every base's duration");
    }
  }
  f.second_fault_share = config::readDouble(config::requireKey(root, "second_fault_share"), config::NumberRange::closed(0.0, 1.0));
  if (f.second_fault_share > 0.0 && f.dead_joints.size() < 2) {
    config::fail(config::requireKey(root, "second_fault_share"), "a second fault needs a second joint", "two or more dead_joints, or 0");
  }
  const YamlField paths = config::requireKey(root, "paths");
  f.paths.clear();
  for (std::size_t i = 0, n = config::requireSequence(paths); i < n; ++i) {
    f.paths.push_back(config::readChoice(config::element(paths, i), {"paper", "further_out", "lower", "faster"}));
  }
  if (f.paths.empty()) config::fail(paths, "empty", "one or more of paper, further_out, lower, faster");
  if (const auto fh = config::optionalKey(root, "fault_handling")) {
    const std::string h = config::readChoice(*fh, {"known_instant", "known_instant_checked"});
    f.fault_handling = h == "known_instant_checked" ? fw::FaultHandling::kKnownInstantChecked : fw::FaultHandling::kKnownInstant;
  }
  return f;
}

std::vector<FamilyMember> drawMembers(const RobustnessFamily& f) {
  std::vector<FamilyMember> out;
  out.reserve(static_cast<std::size_t>(f.members));
  for (int k = 0; k < f.members; ++k) {
    FamilyMember m;
    m.seed = memberSeed(f.seed, static_cast<std::uint64_t>(k));
    std::mt19937_64 rng(m.seed);
    const auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
    const auto pick = [&](std::size_t n) { return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng); };
    const auto integer = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
    const FamilyBase& base = f.bases[pick(f.bases.size())];
    config::Scenario s = base.scenario;
    if (f.fault_handling) s.firmware.fault_handling = *f.fault_handling;
    s.firmware.period_s = base.period_s;
    s.plant.sim.period_s = base.period_s;
    // The controllers' model: every link's mass (with its inertia), CoM and rotor, drawn per link.
    fw::JointVec dm, dc, dr;
    for (int i = 0; i < fw::kNumJoints; ++i) {
      dm(i) = uniform(-f.nominal_error.link_mass_rel, f.nominal_error.link_mass_rel);
      dc(i) = uniform(-f.nominal_error.com_rel, f.nominal_error.com_rel);
      dr(i) = uniform(-f.nominal_error.rotor_inertia_rel, f.nominal_error.rotor_inertia_rel);
    }
    s.firmware.nominal_model = fw::perturbedInertias(s.firmware.nominal_model, dm, dc, dr);
    // Sensing and actuation.
    sim::SimOptions& o = s.plant.sim;
    const double payload_kg = uniform(f.payload_min_kg, f.payload_max_kg);
    if (o.payload.mass_kg > 0.0) {
      o.payload.inertia_com_kgm2 *= payload_kg / o.payload.mass_kg;
    } else {
      o.payload.com_flange_m = fw::Vec3(0.0, 0.0, 0.05);
      o.payload.inertia_com_kgm2 = fw::Mat3::Identity() * (0.4 * payload_kg * 0.05 * 0.05);
    }
    o.payload.mass_kg = payload_kg;
    const int bits = integer(f.encoder_bits_min, f.encoder_bits_max);
    o.encoder_counts_per_rev = 1u << bits;
    o.encoder_noise_counts = uniform(f.encoder_noise_min_counts, f.encoder_noise_max_counts);
    o.torque_quantum_Nm = uniform(f.torque_quantum_min_Nm, f.torque_quantum_max_Nm);
    o.transport_delay_cycles = integer(f.delay_min_cycles, f.delay_max_cycles);
    o.noise_seed = m.seed;
    s.syncEstimatorEncoder();  // a Kalman estimator is configured for the member's encoder
    // Faults: one dead actuator, sometimes a second one 0.5-1.5 s later on another joint.
    sim::FaultSpec first = s.experiment.faults.empty() ? sim::FaultSpec{} : s.experiment.faults.front();
    first.kind = sim::FaultKind::kActuatorDeadReported;
    first.at_cycle = -1;
    first.joint = f.dead_joints[pick(f.dead_joints.size())];
    first.at_s = uniform(f.fault_min_s, f.fault_max_s);
    s.experiment.faults = {first};
    std::string faults = "j" + std::to_string(first.joint) + "@" + shortNumber(first.at_s);
    if (uniform(0.0, 1.0) < f.second_fault_share) {
      std::vector<int> others;
      for (int j : f.dead_joints) {
        if (j != first.joint) others.push_back(j);
      }
      sim::FaultSpec second = first;
      second.joint = others[pick(others.size())];
      second.at_s = first.at_s + uniform(0.5, 1.5);
      if (second.at_s < s.experiment.duration_s - 0.5) {
        s.experiment.faults.push_back(second);
        faults += "+j" + std::to_string(second.joint) + "@" + shortNumber(second.at_s);
      }
    }
    const std::string variant = f.paths[pick(f.paths.size())];
    applyPathVariant(variant, s.experiment.path);
    char name[160];
    std::snprintf(name, sizeof name, "m%02d_T%s_%s_%s", k, shortNumber(base.period_s).c_str(), faults.c_str(), variant.c_str());
    m.name = name;
    s.name = f.name + "/" + m.name;
    char summary[400];
    std::snprintf(summary, sizeof summary,
                  "T %s s; nominal mass %+.0f..%+.0f %%, CoM %+.0f..%+.0f %%, rotor %+.0f..%+.0f %%; payload %.2f kg; 2^%d counts, "
                  "noise %.2f; torque step %.3f N.m; delay %d; faults %s; path %s",
                  shortNumber(base.period_s).c_str(), 100 * dm.minCoeff(), 100 * dm.maxCoeff(), 100 * dc.minCoeff(),
                  100 * dc.maxCoeff(), 100 * dr.minCoeff(), 100 * dr.maxCoeff(), payload_kg, bits, o.encoder_noise_counts,
                  o.torque_quantum_Nm, o.transport_delay_cycles, faults.c_str(), variant.c_str());
    m.summary = summary;
    try {
      sim::validate(s.simOptions());
      const fw::ControlModel model(s.firmware.nominal_model, 1.0);
      (void)scenarioTask(s, model);  // throws for a path the IK cannot solve
    } catch (const std::invalid_argument& e) {
      throw config::ConfigError(f.source_path + ": member " + m.name + " (" + m.summary + "): " + e.what() +
                                "; allowed: members whose path the IK solves (change `paths` or the base)");
    }
    m.scenario = std::move(s);
    out.push_back(std::move(m));
  }
  return out;
}

namespace {

std::vector<std::string> splitCommas(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = s.find(',', start);
    out.push_back(s.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return out;
    start = comma + 1;
  }
}

// A whole number in [0, n) from `s`, or -1 if `s` is not all digits.
long indexIn(const std::string& s) {
  if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::stol(s);
}

}  // namespace

std::vector<std::size_t> selectMembers(const std::vector<FamilyMember>& members, const std::string& list,
                                       const std::string& option) {
  const std::size_t n = members.size();
  const std::string allowed = "allowed: comma-separated member indices 0.." + std::to_string(n - 1) +
                              ", ranges a-b of them, or member names (mNN or the full name, as the table prints them)";
  std::vector<bool> chosen(n, false);
  for (const std::string& item : splitCommas(list)) {
    const auto bad = [&](const std::string& why) {
      throw UsageError(option + ": '" + item + "': " + why + "; " + allowed);
    };
    if (item.empty()) bad("an empty item");
    const std::size_t dash = item.find('-');
    long lo = indexIn(item), hi = lo;
    if (lo < 0 && dash != std::string::npos && dash > 0) {
      lo = indexIn(item.substr(0, dash));
      hi = indexIn(item.substr(dash + 1));
      if (lo < 0 || hi < 0) bad("not a range of indices");
      if (lo > hi) bad("a reversed range");
    }
    if (lo >= 0) {
      if (static_cast<std::size_t>(hi) >= n) bad("the family has " + std::to_string(n) + " members");
      for (long k = lo; k <= hi; ++k) chosen[static_cast<std::size_t>(k)] = true;
      continue;
    }
    bool found = false;
    for (std::size_t k = 0; k < n; ++k) {
      const std::string& name = members[k].name;
      if (name == item || name.substr(0, name.find('_')) == item) {
        chosen[k] = true;
        found = true;
      }
    }
    if (!found) bad("no member has that name");
  }
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < n; ++k) {
    if (chosen[k]) out.push_back(k);
  }
  return out;
}

std::vector<std::string> selectControllers(const RobustnessFamily& family, const std::string& list) {
  std::vector<bool> chosen(family.controllers.size(), false);
  std::string listed;
  for (const std::string& c : family.controllers) listed.append(listed.empty() ? "" : ", ").append(c);
  for (const std::string& item : splitCommas(list)) {
    const auto it = std::find(family.controllers.begin(), family.controllers.end(), item);
    if (it == family.controllers.end()) {
      throw UsageError("robustness: --controllers: '" + item + "' is not one of the family's controllers; allowed: " + listed);
    }
    chosen[static_cast<std::size_t>(it - family.controllers.begin())] = true;
  }
  std::vector<std::string> out;
  for (std::size_t c = 0; c < chosen.size(); ++c) {
    if (chosen[c]) out.push_back(family.controllers[c]);
  }
  return out;
}

int runRobustness(const RobustnessFamily& family_in, const RobustnessOptions& options) {
  const std::vector<FamilyMember> drawn = drawMembers(family_in);
  // A subset (--members, --controllers): the same members, drawn from the whole family, so that
  // member k is the same run with or without the others.
  RobustnessFamily family = family_in;
  if (!options.controllers.empty()) family.controllers = selectControllers(family_in, options.controllers);
  std::vector<FamilyMember> members;
  if (options.members.empty()) {
    members = drawn;
  } else {
    for (std::size_t k : selectMembers(drawn, options.members)) members.push_back(drawn[k]);
  }
  const std::size_t nc = family.controllers.size(), n = members.size() * nc;
  std::vector<RunResult> results(n);
  std::vector<std::string> errors(n);
  const auto t0 = std::chrono::steady_clock::now();
  if (options.series) std::filesystem::create_directories(options.out_dir);
  {
    Progress progress("robustness", n, "runs", options.progress);
    parallelFor(n, [&](std::size_t i) {
      try {
        results[i] = runController(members[i / nc].scenario, family.controllers[i % nc], options.series ? 10 : 50);
        if (options.series) {
          const std::string dir = options.out_dir + "/" + members[i / nc].name;
          std::filesystem::create_directories(dir);
          writeSeriesCsv(results[i], dir + "/" + family.controllers[i % nc] + ".csv");
          results[i].series = RunSeries{};  // written; the table needs the metrics only
        }
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
      progress.tick();
    }, options.jobs);
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  FILE* const table = options.json ? nullptr : stdout;  // with json: the document alone on stdout
  FILE* const notes = options.json ? stderr : stdout;
  // The table: per member, each controller's post-fault Cartesian RMSe [mm] and max active-joint
  // error after t_c [mrad]; '!' marks not finite, '*' a clamped command.
  emit(table, "%-44s", "member");
  for (const std::string& c : family.controllers) emit(table, " %18s", c.c_str());
  emit(table, "\n%-44s", "");
  for (std::size_t c = 0; c < nc; ++c) emit(table, " %18s", "pf mm / mrad");
  emit(table, "\n");
  Json jm = Json::array();
  int failures_total = 0;
  for (std::size_t k = 0; k < members.size(); ++k) {
    emit(table, "%-44s", members[k].name.c_str());
    Json jc = Json::object();
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t i = k * nc + c;
      if (!errors[i].empty()) {
        emit(table, " %18s", "error");
        jc[family.controllers[c]] = {{"error", errors[i]}};
        ++failures_total;
        continue;
      }
      const RunMetrics& m = results[i].metrics;
      char cell[64];
      std::snprintf(cell, sizeof cell, "%s%s%.4g / %.3g%s", m.finite ? "" : "!", m.stop_started_at_s >= 0.0 ? "S" : "",
                    1e3 * m.post_fault_cart_rmse_m, 1e3 * m.max_active_err_after_tc_rad, m.within_torque_limits ? "" : "*");
      emit(table, " %18s", cell);
      Json mj = metricsJson(m);
      if (m.stop_started_at_s >= 0.0) {  // a mode machine stopped the arm (known_instant_checked)
        mj["stop_started_at_s"] = jsonNumber(m.stop_started_at_s);
        mj["stop_cause"] = m.stop_cause;
        mj["infeasible_reason"] = m.infeasible_reason;
        mj["stopped_at_s"] = m.stopped_at_s < 0.0 ? Json(nullptr) : jsonNumber(m.stopped_at_s);
      }
      jc[family.controllers[c]] = mj;
    }
    emit(table, "\n");
    jm.push_back({{"name", members[k].name}, {"seed", members[k].seed}, {"drawn", members[k].summary},
                  {"period_s", members[k].scenario.firmware.period_s}, {"controllers", jc}});
  }

  // Summary per controller: worst, median, failures (not finite, or an error).
  Json js = Json::object();
  emit(table, "\n%-10s %14s %14s %14s %14s %9s %9s %12s %7s\n", "controller", "pf RMSe med", "pf RMSe worst", "err>tc med",
              "err>tc worst", "finite", "in limits", "best of all", "stops");
  for (std::size_t c = 0; c < nc; ++c) {
    std::vector<double> pf, err;
    int not_finite = 0, clamped = 0, errs = 0, best = 0, stops = 0;
    for (std::size_t k = 0; k < members.size(); ++k) {
      const std::size_t i = k * nc + c;
      if (!errors[i].empty()) {
        ++errs;
        continue;
      }
      const RunMetrics& m = results[i].metrics;
      if (!m.finite) ++not_finite;
      if (!m.within_torque_limits) ++clamped;
      if (m.stop_started_at_s >= 0.0) ++stops;
      // A finite run without a post-fault figure (a safe stop at the fault) has no RMSe to rank.
      const bool scored = !m.finite || !std::isnan(m.post_fault_cart_rmse_m);
      if (scored) pf.push_back(m.finite ? m.post_fault_cart_rmse_m : std::numeric_limits<double>::infinity());
      err.push_back(m.finite ? m.max_active_err_after_tc_rad : std::numeric_limits<double>::infinity());
      bool is_best = m.finite && scored;
      for (std::size_t o = 0; o < nc && is_best; ++o) {
        const std::size_t io = k * nc + o;
        if (o != c && errors[io].empty() && results[io].metrics.finite && results[io].metrics.post_fault_cart_rmse_m < m.post_fault_cart_rmse_m) is_best = false;
      }
      if (is_best) ++best;
    }
    const auto median = [](std::vector<double> v) -> double {
      if (v.empty()) return std::nan("");
      std::sort(v.begin(), v.end());
      return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
    };
    const auto worst = [](const std::vector<double>& v) -> double { return v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end()); };
    const std::size_t total = members.size();
    emit(table, "%-10s %11.4g mm %11.4g mm %9.3g mrad %9.3g mrad %5zu/%zu %5zu/%zu %8d/%zu %7d\n", family.controllers[c].c_str(),
                1e3 * median(pf), 1e3 * worst(pf), 1e3 * median(err), 1e3 * worst(err), total - not_finite - errs, total,
                total - clamped - errs, total, best, total, stops);
    js[family.controllers[c]] = {
        {"post_fault_cart_rmse_m", {{"median", jsonNumber(median(pf))}, {"worst", jsonNumber(worst(pf))}}},
        {"max_active_err_after_tc_rad", {{"median", jsonNumber(median(err))}, {"worst", jsonNumber(worst(err))}}},
        {"failures", {{"not_finite", not_finite}, {"outside_torque_limits", clamped}, {"errors", errs}}},
        {"best_post_fault_rmse", best},
        {"safe_stops", stops},
    };
  }
  emit(notes, "%zu members x %zu controllers in %.1f s wall\n", members.size(), nc, wall_s);
  Json j = {{"family", family.name}, {"source", family.source_path}, {"seed", family.seed},
            {"members", jm}, {"summary", js}, {"wall_s", wall_s}};
  if (!options.members.empty() || !options.controllers.empty()) {
    j["subset"] = {{"members", options.members.empty() ? std::string("all") : options.members},
                   {"controllers", options.controllers.empty() ? std::string("all") : options.controllers}};
  }
  std::filesystem::create_directories(options.out_dir);
  writeJsonFile(j, options.out_dir + "/robustness.json");
  if (options.json) std::fputs(jsonText(j).c_str(), stdout);
  emit(notes, "wrote %s/robustness.json\n", options.out_dir.c_str());
  return failures_total == 0 ? 0 : 1;
}

}  // namespace tdvdc::app
