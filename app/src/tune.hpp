// `tdvdc tune`: the documented gain sweep behind every controller's gains in the scenarios
// (docs/tuning.md). Each controller gets the same treatment: a fixed grid, the same objective.
// On one scenario (--scenario), or on a robustness family (--family): there a candidate is
// ranked by its worst member (or a quantile of its members), under the same rule.
#pragma once

#include <cstddef>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "config/scenario_file.hpp"
#include "robustness.hpp"
#include "runner.hpp"

namespace tdvdc::app {

struct TuneOptions {
  std::string controller;
  std::string out_dir;
  bool progress = false;  // a progress line on stderr while the candidates run (progress.hpp)
  std::size_t jobs = 0;   // worker threads (0: one per core)
  // Family mode only.
  int members = 0;         // the family's first N members (0: all)
  std::string member_list; // or these (robustness's --members syntax: selectMembers)
  double quantile = 1.0;   // the member that ranks a candidate: its worst (1) or its q-quantile
};

int runTune(const config::Scenario& scenario, const TuneOptions& options);

// One candidate of a controller's grid: its gains as a YAML flow map and how to set them.
struct TuneCandidate {
  std::string label;
  std::function<void(fw::ControllerGains&)> set;
};
// The grid of docs/tuning.md. Throws std::invalid_argument for an unknown controller.
std::vector<TuneCandidate> tuneGrid(const std::string& controller);

// A run's figures as the ranking sees them.
struct TuneFigures {
  bool finite = false;
  bool converged = false;
  bool within_limits = false;
  double objective_rad = std::numeric_limits<double>::infinity();  // max active-joint error over [t_c, end]
  double post_fault_rmse_m = std::numeric_limits<double>::infinity();  // NaN: nothing to score
  double t_c_s = 0.0;
};
TuneFigures tuneFigures(const RunMetrics& m);
// The lexicographic rule of docs/tuning.md "Ranking": true if `a` ranks before `b`.
bool betterFigures(const TuneFigures& a, const TuneFigures& b);

struct FamilyCandidate {
  std::string label;
  std::vector<TuneFigures> members;  // per member, in the family's order
  std::size_t ranking_member = 0;    // the member whose figures rank the candidate
  int finite = 0, settled = 0, within_limits = 0;  // members
};
// Sets each candidate's ranking_member (the q-quantile of its members under betterFigures, the
// worst for q = 1) and returns the candidates' indices best first: by the ranking members'
// figures, ties broken by the next better member, and so on. q in (0, 1].
std::vector<std::size_t> rankFamily(std::vector<FamilyCandidate>& candidates, double quantile);

// Every candidate on every member (across options.jobs threads), ranked: the candidates in rank
// order. Throws what runController throws.
std::vector<FamilyCandidate> tuneOnFamily(const std::vector<FamilyMember>& members, const std::string& controller,
                                          const std::vector<TuneCandidate>& candidates, const TuneOptions& options);

// `tdvdc tune --family`: prints the ranked table, writes DIR/tuning_<controller>.json
// (docs/tuning.md "Family mode"). Throws UsageError for a controller the family does not run or
// a members count beyond the family's.
int runFamilyTune(const RobustnessFamily& family, const TuneOptions& options);

}  // namespace tdvdc::app
