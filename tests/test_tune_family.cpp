// `tdvdc tune --family` (app/src/tune.hpp, docs/tuning.md "Family mode"): a candidate is ranked
// by its worst member (or a quantile of its members) under the single-scenario rule, so one that
// is best on one member but worst on another loses.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "robustness.hpp"
#include "test_support.hpp"
#include "tune.hpp"

namespace tdvdc {
namespace {

app::TuneFigures settled(double objective_rad, double post_fault_rmse_m = 1e-4) {
  app::TuneFigures f;
  f.finite = f.converged = f.within_limits = true;
  f.objective_rad = objective_rad;
  f.post_fault_rmse_m = post_fault_rmse_m;
  return f;
}

app::FamilyCandidate candidate(const std::string& label, std::vector<app::TuneFigures> members) {
  app::FamilyCandidate c;
  c.label = label;
  c.members = std::move(members);
  return c;
}

TEST(TuneFamily, RanksByTheWorstMemberNotTheAverage) {
  // A is best on members 0 and 2 and worst on member 1; its mean (0.43 mrad) beats B's (1 mrad),
  // its worst (1.1 mrad) does not.
  std::vector<app::FamilyCandidate> c = {candidate("A", {settled(1e-4), settled(1.1e-3), settled(1e-4)}),
                                         candidate("B", {settled(1e-3), settled(1e-3), settled(1e-3)})};
  std::vector<std::size_t> order = app::rankFamily(c, 1.0);
  ASSERT_EQ(order.size(), 2u);
  EXPECT_EQ(c[order[0]].label, "B");
  EXPECT_EQ(c[0].ranking_member, 1u);  // A's worst member
  // By the median (q = 0.5) A wins: its members beyond the quantile do not count.
  order = app::rankFamily(c, 0.5);
  EXPECT_EQ(c[order[0]].label, "A");
  EXPECT_EQ(c[0].ranking_member, 0u);  // the 2nd best of 3 (members 0 and 2 tie; the first kept)
}

TEST(TuneFamily, OneDivergedMemberLosesToLargerErrorsEverywhere) {
  app::TuneFigures diverged;  // finite false: the first rule
  std::vector<app::FamilyCandidate> c = {candidate("A", {settled(1e-5), diverged}),
                                         candidate("B", {settled(5e-3), settled(5e-3)})};
  const std::vector<std::size_t> order = app::rankFamily(c, 1.0);
  EXPECT_EQ(c[order[0]].label, "B");
  EXPECT_EQ(c[0].finite, 1);
  EXPECT_EQ(c[1].finite, 2);
}

TEST(TuneFamily, TiesOnTheWorstMemberGoToTheNextWorst) {
  std::vector<app::FamilyCandidate> c = {candidate("A", {settled(2e-3), settled(1e-3)}),
                                         candidate("B", {settled(2e-3), settled(5e-4)})};
  const std::vector<std::size_t> order = app::rankFamily(c, 1.0);
  EXPECT_EQ(c[order[0]].label, "B");
}

// Two members of 0.5 s drawn from the shipped family (a 10 kHz one and a 1 kHz one with a
// two-cycle transport delay and a light payload), two TD-VDC candidates that differ in k_j only.
// The stiff wrist gain k_j = 1 N m s/rad tracks the 10 kHz member better but drives the light
// joint 6 unstable at 1 kHz with the delay; k_j = 0.2 must win.
TEST(TuneFamily, ACandidateBestOnOneMemberButWorstOnAnotherLoses) {
  const app::RobustnessFamily f = app::loadFamily(test::kDataDir + "/scenarios/robustness_family.yaml");
  const std::vector<app::FamilyMember> all = app::drawMembers(f);
  std::vector<app::FamilyMember> members;
  for (const app::FamilyMember& m : all) {
    if (m.name.rfind("m02_", 0) == 0 || m.name.rfind("m40_", 0) == 0) members.push_back(m);
  }
  ASSERT_EQ(members.size(), 2u);
  ASSERT_EQ(members[0].scenario.firmware.period_s, 1e-4);
  ASSERT_EQ(members[1].scenario.firmware.period_s, 1e-3);
  ASSERT_EQ(members[1].scenario.plant.sim.transport_delay_cycles, 2);
  for (app::FamilyMember& m : members) {
    m.scenario.experiment.duration_s = 0.5;
    m.scenario.experiment.faults.resize(1);
    m.scenario.experiment.faults[0].joint = 5;
    m.scenario.experiment.faults[0].at_s = 0.4;
  }
  const auto gains = [](double kj) {
    return app::TuneCandidate{"kj " + std::to_string(kj), [kj](fw::ControllerGains& g) {
                                g.td_vdc->gamma = 1.9;
                                g.td_vdc->kv_per_s = 20.0;
                                g.td_vdc->kj_Nms_per_rad = kj;
                              }};
  };
  app::TuneOptions o;
  o.jobs = 1;
  const std::vector<app::FamilyCandidate> ranked = app::tuneOnFamily(members, "td_vdc", {gains(1.0), gains(0.2)}, o);
  ASSERT_EQ(ranked.size(), 2u);
  const app::FamilyCandidate& stiff = ranked[0].label == gains(1.0).label ? ranked[0] : ranked[1];
  const app::FamilyCandidate& soft = ranked[0].label == gains(1.0).label ? ranked[1] : ranked[0];
  // The premise: the stiff candidate is the better one on the 10 kHz member, and diverges on the
  // 1 kHz member, where the soft one stays finite.
  EXPECT_TRUE(app::betterFigures(stiff.members[0], soft.members[0]))
      << stiff.members[0].objective_rad << " vs " << soft.members[0].objective_rad;
  EXPECT_FALSE(stiff.members[1].finite);
  EXPECT_TRUE(soft.members[1].finite);
  EXPECT_EQ(stiff.ranking_member, 1u);
  EXPECT_EQ(ranked[0].label, soft.label);
}

}  // namespace
}  // namespace tdvdc
