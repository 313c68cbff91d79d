#include "tune.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "cli.hpp"
#include "json_out.hpp"
#include "parallel_for.hpp"
#include "progress.hpp"
#include "runner.hpp"

namespace tdvdc::app {

namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// NaN (diverged before the fault, or a stop at it: nothing to score) ranks last.
double score(double v) { return std::isnan(v) ? std::numeric_limits<double>::infinity() : v; }

std::string candidateTable(const std::string& label, const TuneFigures& c) {
  char line[256];
  std::snprintf(line, sizeof line, "%-62s %7.3f %14.3e %16.5f %7s %7s %7s", label.c_str(), c.t_c_s, c.objective_rad,
                1e3 * c.post_fault_rmse_m, c.finite ? "yes" : "NO", c.converged ? "yes" : "no", c.within_limits ? "yes" : "no");
  return line;
}

Json figuresJson(const TuneFigures& c) {
  return {
      {"objective_rad", jsonNumber(c.objective_rad)},
      {"post_fault_cart_rmse_m", jsonNumber(c.post_fault_rmse_m)},
      {"t_c_s", jsonNumber(c.t_c_s)},
      {"converged", c.converged},
      {"finite", c.finite},
      {"within_torque_limits", c.within_limits},
  };
}

void writeJson(const Json& j, const std::string& out_dir, const std::string& controller, std::string& path) {
  std::filesystem::create_directories(out_dir);
  path = out_dir + "/tuning_" + controller + ".json";
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  f << jsonText(j);
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path);
}

}  // namespace

TuneFigures tuneFigures(const RunMetrics& m) {
  TuneFigures c;
  c.finite = m.finite;
  c.within_limits = m.within_torque_limits;
  c.post_fault_rmse_m = m.post_fault_cart_rmse_m;
  c.converged = m.converged;
  c.t_c_s = m.t_c_s;
  c.objective_rad = c.finite ? m.max_active_err_after_tc_rad : std::numeric_limits<double>::infinity();
  return c;
}

const char* figureRuleName(FigureRule rule) {
  switch (rule) {
    case FigureRule::finite: return "finite";
    case FigureRule::settled: return "settled";
    case FigureRule::within_limits: return "in limits";
    case FigureRule::error: return "max|e_a|";
    case FigureRule::post_fault_rmse: return "post RMSe";
    case FigureRule::tie: break;
  }
  return "tie";
}

// Lexicographic, the same for every controller (docs/tuning.md): finite, then settled before
// the fault, then (among settled ones) within the torque limits, then the smallest max
// active-joint error over [t_c, end], then the smallest post-fault Cartesian RMSe.
FigureVerdict compareFigures(const TuneFigures& x, const TuneFigures& y, bool count_limits) {
  if (x.finite != y.finite) return {x.finite ? -1 : 1, FigureRule::finite};
  if (x.converged != y.converged) return {x.converged ? -1 : 1, FigureRule::settled};
  // Staying within the limits is a virtue only in a controller that does the job: among
  // candidates that never settle, a gentle one that loses the path must not beat one that
  // saturates and comes closer.
  if (count_limits && x.converged && x.within_limits != y.within_limits) {
    return {x.within_limits ? -1 : 1, FigureRule::within_limits};
  }
  if (x.objective_rad != y.objective_rad) return {x.objective_rad < y.objective_rad ? -1 : 1, FigureRule::error};
  const double rx = score(x.post_fault_rmse_m), ry = score(y.post_fault_rmse_m);
  if (rx != ry) return {rx < ry ? -1 : 1, FigureRule::post_fault_rmse};
  return {};
}

bool betterFigures(const TuneFigures& x, const TuneFigures& y) { return compareFigures(x, y, true).order < 0; }

// The grids (docs/tuning.md). Shared lambda and the controllers' other settings stay as in the
// scenario; only the listed gains are swept.
std::vector<TuneCandidate> tuneGrid(const std::string& name) {
  std::vector<TuneCandidate> out;
  auto add = [&](const std::string& label, const std::function<void(fw::ControllerGains&)>& set) {
    out.push_back({label, set});
  };
  if (name == "td_vdc") {
    for (double g : {0.5, 1.0, 1.5, 1.9}) {
      for (double kv : {10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0}) {
        for (double kj : {0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0}) {
          add("{gamma: " + fmt(g) + ", kv_per_s: " + fmt(kv) + ", kj_Nms_per_rad: " + fmt(kj) + "}",
              [=](fw::ControllerGains& c) {
                c.td_vdc->gamma = g;
                c.td_vdc->kv_per_s = kv;
                c.td_vdc->kj_Nms_per_rad = kj;
              });
        }
      }
    }
  } else if (name == "smc_pflc") {
    for (double k : {20.0, 40.0, 80.0, 160.0, 320.0, 640.0}) {
      for (double eta : {12.5, 25.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0}) {
        for (double phi : {0.0005, 0.001, 0.002, 0.005, 0.01, 0.05, 0.2}) {
          add("{k_per_s: " + fmt(k) + ", eta_rad_s2: " + fmt(eta) + ", phi_rad_s: " + fmt(phi) + "}",
              [=](fw::ControllerGains& c) {
                c.smc_pflc->k_per_s = k;
                c.smc_pflc->eta_rad_s2 = eta;
                c.smc_pflc->phi_rad_s = phi;
              });
        }
      }
    }
  } else if (name == "ctc") {
    for (double kp : {100.0, 400.0, 1600.0, 6400.0, 25600.0, 102400.0, 409600.0, 1638400.0}) {
      for (double kd : {20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0, 2560.0, 5120.0, 10240.0}) {
        add("{kp_per_s2: " + fmt(kp) + ", kd_per_s: " + fmt(kd) + "}", [=](fw::ControllerGains& c) {
          c.ctc->kp_per_s2 = kp;
          c.ctc->kd_per_s = kd;
        });
      }
    }
  } else if (name == "pd_g") {
    // Scales of the fixed reference gains (PdGravityParams' defaults), not of the scenario's
    // current ones, so that rerunning the sweep gives the same grid.
    const fw::PdGravityParams ref;
    const fw::JointVec kp0 = ref.kp_Nm_per_rad, kd0 = ref.kd_Nms_per_rad;
    for (double sp : {0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0}) {
      for (double sd : {0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0}) {
        add("{kp scale: " + fmt(sp) + ", kd scale: " + fmt(sd) + "}", [=](fw::ControllerGains& c) {
          c.pd_g->kp_Nm_per_rad = kp0 * sp;
          c.pd_g->kd_Nms_per_rad = kd0 * sd;
        });
      }
    }
  } else {
    throw std::invalid_argument("tune: unknown controller '" + name + "' (td_vdc, smc_pflc, ctc, pd_g)");
  }
  return out;
}


void checkFamilyRanking(double quantile, double within_limits_fraction) {
  const auto check = [](const char* key, double v, const char* what) {
    if (!(v > 0.0 && v <= 1.0)) {
      throw UsageError(std::string("tune: ") + key + ": '" + fmt(v) + "': allowed: a number in (0, 1] (" + what + ")");
    }
  };
  check("--quantile", quantile, "1: the worst member");
  check("--within-limits-fraction", within_limits_fraction, "the members settled within the torque limits; default 0.95");
}

FamilyVerdict compareFamily(const FamilyCandidate& a, const FamilyCandidate& b) {
  // 1. Finite in every member first: a member that diverges is a failure whatever the others do
  // and whatever the quantile.
  if (a.finite != b.finite) return {a.finite > b.finite ? -1 : 1, FamilyRule::finite_members};
  // 2. The floor, then (below it) the fraction itself. Above it the fraction does not count, so
  // the errors decide among candidates that all meet the bar.
  if (a.meets_within_limits_floor != b.meets_within_limits_floor) {
    return {a.meets_within_limits_floor ? -1 : 1, FamilyRule::within_limits_floor};
  }
  // Both candidates have the same number of members (the family's): counts compare as fractions.
  if (!a.meets_within_limits_floor && a.settled_within_limits != b.settled_within_limits) {
    return {a.settled_within_limits > b.settled_within_limits ? -1 : 1, FamilyRule::within_limits_fraction};
  }
  // 3. The ranking members, then the next better ones in turn: members beyond the quantile never
  // count. The limits were rule 2's: here the members are judged without them, so the worst
  // member is the one with the largest error, not the worst of those outside the limits.
  for (std::size_t k = 0; k < a.counted_members.size() && k < b.counted_members.size(); ++k) {
    const FigureVerdict v = compareFigures(a.members[a.counted_members[k]], b.members[b.counted_members[k]], false);
    if (v.order != 0) return {v.order, k == 0 ? FamilyRule::ranking_member : FamilyRule::next_member, v.rule, k};
  }
  return {};
}

std::string familyRuleText(const FamilyVerdict& v) {
  switch (v.rule) {
    case FamilyRule::finite_members: return "finite members";
    case FamilyRule::within_limits_floor: return "in-limits floor";
    case FamilyRule::within_limits_fraction: return "in-limits fraction";
    case FamilyRule::ranking_member: return std::string("ranking member: ") + figureRuleName(v.figure);
    case FamilyRule::next_member: return "member +" + std::to_string(v.depth) + ": " + figureRuleName(v.figure);
    case FamilyRule::tie: break;
  }
  return "tie";
}

std::vector<std::size_t> rankFamily(std::vector<FamilyCandidate>& cands, double quantile, double within_limits_fraction) {
  checkFamilyRanking(quantile, within_limits_fraction);
  for (FamilyCandidate& c : cands) {
    // The candidate's members worst first; the ranking member sits at the q-quantile.
    std::vector<std::size_t> w;
    for (std::size_t k = 0; k < c.members.size(); ++k) w.push_back(k);
    std::stable_sort(w.begin(), w.end(),
                     [&](std::size_t a, std::size_t b) { return compareFigures(c.members[b], c.members[a], false).order < 0; });
    const std::size_t n = w.size();
    // The q-quantile of n members best first is member ceil(q n) - 1; worst first, n - ceil(q n).
    const auto q_n = static_cast<std::size_t>(std::ceil(quantile * static_cast<double>(n) - 1e-9));
    const std::size_t start = n - std::clamp<std::size_t>(q_n, 1, n);
    c.ranking_member = n > 0 ? w[start] : 0;
    c.counted_members.assign(w.begin() + static_cast<std::ptrdiff_t>(std::min(start, n)), w.end());
    c.finite = c.settled = c.within_limits = c.settled_within_limits = 0;
    for (const TuneFigures& f : c.members) {
      c.finite += f.finite;
      c.settled += f.converged;
      c.within_limits += f.within_limits;
      // As rule 3 of the single-scenario ranking: the limits count only in a run that does the
      // job, so a gentle candidate that never settles cannot meet the floor.
      c.settled_within_limits += f.finite && f.converged && f.within_limits;
    }
    // The floor in members, as the quantile: ceil(fraction n), the 1e-9 against rounding in fraction n.
    const auto floor_n = static_cast<int>(std::ceil(within_limits_fraction * static_cast<double>(n) - 1e-9));
    c.meets_within_limits_floor = n > 0 && c.settled_within_limits >= floor_n;
  }
  std::vector<std::size_t> order(cands.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return compareFamily(cands[a], cands[b]).order < 0; });
  for (std::size_t r = 0; r < order.size(); ++r) {
    cands[order[r]].decided_by = r + 1 < order.size() ? familyRuleText(compareFamily(cands[order[r]], cands[order[r + 1]])) : "";
  }
  return order;
}

std::vector<FamilyCandidate> tuneOnFamily(const std::vector<FamilyMember>& members, const std::string& controller,
                                          const std::vector<TuneCandidate>& candidates, const TuneOptions& o) {
  checkFamilyRanking(o.quantile, o.within_limits_fraction);  // before the runs, not after them
  const std::size_t nm = members.size(), n = candidates.size() * nm;
  std::vector<FamilyCandidate> cands(candidates.size());
  for (std::size_t i = 0; i < cands.size(); ++i) {
    cands[i].label = candidates[i].label;
    cands[i].members.resize(nm);
  }
  {
    Progress progress("tune " + controller, n, "runs", o.progress);
    parallelFor(
        n,
        [&](std::size_t i) {
          config::Scenario s = members[i % nm].scenario;
          candidates[i / nm].set(s.firmware.controllers);
          cands[i / nm].members[i % nm] = tuneFigures(runController(s, controller, 1000).metrics);
          progress.tick();
        },
        o.jobs);
  }
  const std::vector<std::size_t> order = rankFamily(cands, o.quantile, o.within_limits_fraction);
  std::vector<FamilyCandidate> ranked;
  ranked.reserve(order.size());
  for (std::size_t i : order) ranked.push_back(std::move(cands[i]));
  return ranked;
}

int runFamilyTune(const RobustnessFamily& family, const TuneOptions& o) {
  if (std::find(family.controllers.begin(), family.controllers.end(), o.controller) == family.controllers.end()) {
    std::string listed;
    for (const std::string& c : family.controllers) listed.append(listed.empty() ? "" : ", ").append(c);
    throw UsageError("tune: --controller: '" + o.controller + "' is not one of the family's controllers; allowed: " + listed);
  }
  std::vector<FamilyMember> members = drawMembers(family);
  if (o.members < 0 || static_cast<std::size_t>(o.members) > members.size()) {
    throw UsageError("tune: --members: '" + std::to_string(o.members) + "': the family has " + std::to_string(members.size()) +
                     " members; allowed: 1.." + std::to_string(members.size()) + " (the first N), or leave it out for all");
  }
  if (o.members > 0) members.resize(static_cast<std::size_t>(o.members));
  if (!o.member_list.empty()) {
    std::vector<FamilyMember> chosen;
    for (std::size_t k : selectMembers(members, o.member_list, "tune: --member-list")) chosen.push_back(members[k]);
    members = std::move(chosen);
  }
  const std::vector<FamilyCandidate> ranked = tuneOnFamily(members, o.controller, tuneGrid(o.controller), o);

  const std::string ranking = o.quantile >= 1.0 ? "worst" : fmt(o.quantile) + "-quantile";
  std::printf("tune %s on family %s: %zu candidates x %zu members, ranked by 1. finite in more members, 2. settled within the\n"
              "torque limits in >= %s of the members (below that: the larger fraction), 3. the %s member's figures (finite,\n"
              "settled, max active-joint error over [t_c, end], post-fault RMSe; the limits were rule 2's), then the next\n"
              "better member's; \"decided by\": the rule that puts a candidate above the next one\n",
              o.controller.c_str(), family.name.c_str(), ranked.size(), members.size(), fmt(o.within_limits_fraction).c_str(),
              ranking.c_str());
  std::printf("%-4s %-62s %7s %14s %16s %7s %7s %7s  %-36s %6s %6s %6s %7s  %s\n", "rank", "gains", "t_c [s]", "max|e_a| [rad]",
              "post RMSe [mm]", "finite", "settled", "in lim", "ranking member", "finite", "settld", "in lim", "set+lim",
              "decided by");
  Json jc = Json::array();
  for (std::size_t r = 0; r < ranked.size(); ++r) {
    const FamilyCandidate& c = ranked[r];
    const TuneFigures& w = c.members[c.ranking_member];
    std::printf("%-4zu %s  %-36s %3d/%-2zu %3d/%-2zu %3d/%-2zu %3d/%-2zu%s %s\n", r + 1, candidateTable(c.label, w).c_str(),
                members[c.ranking_member].name.c_str(), c.finite, members.size(), c.settled, members.size(), c.within_limits,
                members.size(), c.settled_within_limits, members.size(), c.meets_within_limits_floor ? "*" : " ",
                c.decided_by.c_str());
    Json per = Json::array();
    for (std::size_t k = 0; k < members.size(); ++k) {
      Json m = figuresJson(c.members[k]);
      m["member"] = members[k].name;
      per.push_back(m);
    }
    Json e = {{"rank", r + 1}, {"gains", c.label}, {"ranking_member", members[c.ranking_member].name}};
    e.update(figuresJson(w));
    e["members_finite"] = c.finite;
    e["members_settled"] = c.settled;
    e["members_within_torque_limits"] = c.within_limits;
    e["members_settled_within_torque_limits"] = c.settled_within_limits;
    e["meets_within_limits_fraction"] = c.meets_within_limits_floor;
    e["decided_by"] = c.decided_by;
    e["members"] = per;
    jc.push_back(e);
  }
  std::printf("(set+lim: members settled before the fault and within the torque limits; *: meets the floor)\n");
  Json names = Json::array();
  for (const FamilyMember& m : members) names.push_back(m.name);
  const Json j = {{"family", family.name},        {"source", family.source_path},
                  {"controller", o.controller},   {"quantile", o.quantile},
                  {"within_limits_fraction", o.within_limits_fraction},
                  {"members", names},             {"candidates", jc}};
  std::string path;
  writeJson(j, o.out_dir, o.controller, path);
  std::printf("best: %s (wrote %s)\n", ranked.front().label.c_str(), path.c_str());
  return ranked.front().members[ranked.front().ranking_member].finite ? 0 : 1;
}

int runTune(const config::Scenario& s, const TuneOptions& o) {
  const auto listed = s.firmware.controllers.names();
  if (std::find(listed.begin(), listed.end(), o.controller) == listed.end()) {
    throw std::invalid_argument("tune: scenario " + s.name + " does not list controller '" + o.controller + "'");
  }
  const std::vector<TuneCandidate> grid = tuneGrid(o.controller);
  std::vector<TuneFigures> cands(grid.size());
  {  // the progress line ends before the table
    Progress progress("tune " + o.controller, cands.size(), "candidates", o.progress);
    parallelFor(
        cands.size(),
        [&](std::size_t i) {
          config::Scenario c = s;
          grid[i].set(c.firmware.controllers);
          cands[i] = tuneFigures(runController(c, o.controller, 10).metrics);
          progress.tick();
        },
        o.jobs);
  }
  std::vector<std::size_t> order(cands.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return betterFigures(cands[a], cands[b]); });
  std::printf("tune %s on %s: %zu candidates; ranked by finite, settled before the fault, (if settled) within torque limits,\n"
              "then max active-joint error over [t_c, end], then post-fault Cartesian RMSe\n",
              o.controller.c_str(), s.name.c_str(), cands.size());
  std::printf("%-4s %-62s %7s %14s %16s %7s %7s %7s\n", "rank", "gains", "t_c [s]", "max|e_a| [rad]", "post RMSe [mm]",
              "finite", "settled", "in lim");
  Json json_cands = Json::array();
  for (std::size_t r = 0; r < order.size(); ++r) {
    const TuneFigures& c = cands[order[r]];
    std::printf("%-4zu %s\n", r + 1, candidateTable(grid[order[r]].label, c).c_str());
    Json e = {{"rank", r + 1}, {"gains", grid[order[r]].label}};
    e.update(figuresJson(c));
    json_cands.push_back(e);
  }
  const Json j = {{"scenario", s.name}, {"controller", o.controller}, {"candidates", json_cands}};
  std::string path;
  writeJson(j, o.out_dir, o.controller, path);
  std::printf("best: %s (wrote %s)\n", grid[order[0]].label.c_str(), path.c_str());
  return std::isfinite(cands[order[0]].objective_rad) ? 0 : 1;
}

}  // namespace tdvdc::app
