// `tdvdc tune`: the documented gain sweep behind every controller's gains in the scenarios
// (docs/tuning.md). Each controller gets the same treatment: a fixed grid, the same objective.
// On one scenario (--scenario), or on a robustness family (--family): there a candidate must be
// finite in every member, then meet a floor on the fraction of members it runs within the torque
// limits, then is ranked by its worst member (or a quantile of its members) under the same rule.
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
  // The family-level torque-limits rule: a candidate settled and within the limits in at least
  // this fraction of the members ranks before every one that is not (the family's bar, docs/tuning.md).
  double within_limits_fraction = 0.95;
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
// The rules of docs/tuning.md "Ranking", in order; `tie` when none separates two runs.
enum class FigureRule { finite, settled, within_limits, error, post_fault_rmse, tie };
const char* figureRuleName(FigureRule rule);
struct FigureVerdict {
  int order = 0;  // < 0: the first ranks before the second, > 0 after, 0 a tie
  FigureRule rule = FigureRule::tie;
};
// The lexicographic rule of docs/tuning.md "Ranking" and which rule decided; without
// count_limits, rule 3 (within the torque limits) is left out (the family mode judges the limits
// over the members instead).
FigureVerdict compareFigures(const TuneFigures& a, const TuneFigures& b, bool count_limits = true);
// True if `a` ranks before `b`.
bool betterFigures(const TuneFigures& a, const TuneFigures& b);

struct FamilyCandidate {
  std::string label;
  std::vector<TuneFigures> members;  // per member, in the family's order
  std::size_t ranking_member = 0;    // the member whose figures rank the candidate
  int finite = 0, settled = 0, within_limits = 0;  // members
  int settled_within_limits = 0;     // members settled before the fault and within the limits
  bool meets_within_limits_floor = false;
  // The members that count for rule 3, the ranking member first, then the next better in turn.
  std::vector<std::size_t> counted_members;
  // Set by rankFamily: the rule that put this candidate above the next one ("" for the last).
  std::string decided_by;
};
// The family rules of docs/tuning.md "Family mode", in order; `tie` when none separates two.
enum class FamilyRule { finite_members, within_limits_floor, within_limits_fraction, ranking_member, next_member, tie };
struct FamilyVerdict {
  int order = 0;  // < 0: the first ranks before the second, > 0 after, 0 a tie
  FamilyRule rule = FamilyRule::tie;
  FigureRule figure = FigureRule::tie;  // for ranking_member / next_member: which figure
  std::size_t depth = 0;                // for next_member: 1 the next better member after the ranking one, ...
};
// Compares two candidates that rankFamily has prepared (counted_members, the counts).
FamilyVerdict compareFamily(const FamilyCandidate& a, const FamilyCandidate& b);
// What decided a verdict, for the table: "finite members", "in-limits floor", ....
std::string familyRuleText(const FamilyVerdict& verdict);
// Throws UsageError naming --quantile / --within-limits-fraction, the value and (0, 1] unless
// both are in (0, 1].
void checkFamilyRanking(double quantile, double within_limits_fraction);

// Ranks a family's candidates (docs/tuning.md "Family mode"): 1. the more members finite (a
// candidate finite in every member before any other); 2. settled and within the torque limits in
// at least within_limits_fraction of the members, before any candidate that is not; among those
// that miss the floor, the larger fraction first; 3. the ranking members' figures under
// compareFigures without the limits (the q-quantile member, the worst for q = 1: the largest
// error), ties broken by the next better member, and so on. Sets each candidate's counts, ranking_member, counted_members and
// decided_by, and returns the indices best first. Throws as checkFamilyRanking.
std::vector<std::size_t> rankFamily(std::vector<FamilyCandidate>& candidates, double quantile,
                                    double within_limits_fraction = 0.95);

// Every candidate on every member (across options.jobs threads), ranked: the candidates in rank
// order. Throws what runController throws.
std::vector<FamilyCandidate> tuneOnFamily(const std::vector<FamilyMember>& members, const std::string& controller,
                                          const std::vector<TuneCandidate>& candidates, const TuneOptions& options);

// `tdvdc tune --family`: prints the ranked table, writes DIR/tuning_<controller>.json
// (docs/tuning.md "Family mode"). Throws UsageError for a controller the family does not run or
// a members count beyond the family's.
int runFamilyTune(const RobustnessFamily& family, const TuneOptions& options);

}  // namespace tdvdc::app
