// `tdvdc tune --family` (app/src/tune.hpp, docs/tuning.md "Family mode"): a candidate must be
// finite in every member, then settled within the torque limits in a floor fraction of them, and
// is then ranked by its worst member (or a quantile of its members), so one that is best on one
// member but worst on another loses.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "cli.hpp"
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

// Settled, but a command was clamped.
app::TuneFigures saturating(double objective_rad, double post_fault_rmse_m = 1e-4) {
  app::TuneFigures f = settled(objective_rad, post_fault_rmse_m);
  f.within_limits = false;
  return f;
}

// n members: the first `within` settled within the limits, the rest saturating, all at one error.
std::vector<app::TuneFigures> members(int n, int within, double objective_rad) {
  std::vector<app::TuneFigures> m;
  for (int k = 0; k < n; ++k) m.push_back(k < within ? settled(objective_rad) : saturating(objective_rad));
  return m;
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

TEST(TuneFamily, ALowerErrorAt90PercentWithinTheLimitsLosesToOneAt96) {
  // 50 members: A is settled within the limits in 45 (90 %), B in 48 (96 %); A's errors are 10x
  // smaller. Both have members outside the limits, so the worst-member rule alone (the old
  // ranking) would let the error decide, for A.
  std::vector<app::FamilyCandidate> c = {candidate("A", members(50, 45, 1e-4)), candidate("B", members(50, 48, 1e-3))};
  std::vector<std::size_t> order = app::rankFamily(c, 1.0);  // the default floor, 0.95
  EXPECT_EQ(c[order[0]].label, "B");
  EXPECT_EQ(c[0].settled_within_limits, 45);
  EXPECT_EQ(c[1].settled_within_limits, 48);
  EXPECT_FALSE(c[0].meets_within_limits_floor);
  EXPECT_TRUE(c[1].meets_within_limits_floor);
  EXPECT_EQ(c[order[0]].decided_by, "in-limits floor");
  EXPECT_EQ(c[order[1]].decided_by, "");
  // With a floor of 0.9 both meet it, and the error decides.
  order = app::rankFamily(c, 1.0, 0.9);
  EXPECT_EQ(c[order[0]].label, "A");
  EXPECT_TRUE(c[0].meets_within_limits_floor);
  EXPECT_EQ(c[order[0]].decided_by, "ranking member: max|e_a|");
}

TEST(TuneFamily, WithNoCandidateAtTheFloorTheLargerFractionWins) {
  // 20 members: A 16 within the limits (80 %) with the smaller errors, B 17 (85 %).
  std::vector<app::FamilyCandidate> c = {candidate("A", members(20, 16, 1e-4)), candidate("B", members(20, 17, 5e-3))};
  const std::vector<std::size_t> order = app::rankFamily(c, 1.0);
  EXPECT_EQ(c[order[0]].label, "B");
  EXPECT_FALSE(c[0].meets_within_limits_floor);
  EXPECT_FALSE(c[1].meets_within_limits_floor);
  EXPECT_EQ(c[order[0]].decided_by, "in-limits fraction");
}

TEST(TuneFamily, AboveTheFloorTheWorstErrorDecidesNotTheLimits) {
  // 20 members: A within the limits in all 20, B in 19 (95 %, the floor exactly), B's errors
  // smaller. Above the floor the fraction does not count, nor (in rule 3) which member was outside
  // the limits: B's worst member is its largest error, a member within the limits.
  std::vector<app::TuneFigures> b = members(20, 19, 1e-4);
  b[3] = settled(4e-4);  // B's largest error, within the limits
  std::vector<app::FamilyCandidate> c = {candidate("A", members(20, 20, 1e-3)), candidate("B", b)};
  const std::vector<std::size_t> order = app::rankFamily(c, 1.0);
  EXPECT_TRUE(c[1].meets_within_limits_floor);
  EXPECT_EQ(c[order[0]].label, "B");
  EXPECT_EQ(c[1].ranking_member, 3u);
  EXPECT_EQ(c[order[0]].decided_by, "ranking member: max|e_a|");
}

TEST(TuneFamily, AMemberThatNeverSettlesDoesNotCountAsWithinTheLimits) {
  // A gentle candidate that stays within the limits but never settles in 2 of 20 members misses
  // the floor (18 of 20 settled within the limits); one that settles everywhere meets it.
  std::vector<app::TuneFigures> a = members(20, 20, 1e-4);
  a[0].converged = a[1].converged = false;
  std::vector<app::FamilyCandidate> c = {candidate("A", a), candidate("B", members(20, 19, 1e-3))};
  const std::vector<std::size_t> order = app::rankFamily(c, 1.0);
  EXPECT_EQ(c[0].within_limits, 20);
  EXPECT_EQ(c[0].settled_within_limits, 18);
  EXPECT_EQ(c[order[0]].label, "B");
  EXPECT_EQ(c[order[0]].decided_by, "in-limits floor");
}

TEST(TuneFamily, FiniteInEveryMemberComesBeforeTheFloor) {
  // A is within the limits in all finite members but diverges in one; B saturates everywhere.
  std::vector<app::TuneFigures> a = members(20, 20, 1e-4);
  a[7].finite = false;
  std::vector<app::FamilyCandidate> c = {candidate("A", a), candidate("B", members(20, 0, 1e-3))};
  const std::vector<std::size_t> order = app::rankFamily(c, 0.5);  // the quantile does not excuse it
  EXPECT_EQ(c[order[0]].label, "B");
  EXPECT_EQ(c[order[0]].decided_by, "finite members");
}

TEST(TuneFamily, BadFractionsAreRefusedWithTheKeyTheValueAndTheRange) {
  std::vector<app::FamilyCandidate> c = {candidate("A", members(2, 2, 1e-4))};
  for (double bad : {0.0, -0.1, 1.5, std::nan("")}) {
    try {
      app::rankFamily(c, 1.0, bad);
      ADD_FAILURE() << "within_limits_fraction " << bad << " was accepted";
    } catch (const app::UsageError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("--within-limits-fraction"), std::string::npos) << what;
      EXPECT_NE(what.find("(0, 1]"), std::string::npos) << what;
    }
    EXPECT_THROW(app::rankFamily(c, bad, 0.95), app::UsageError);
  }
  try {
    app::checkFamilyRanking(1.0, 1.5);
    ADD_FAILURE() << "1.5 was accepted";
  } catch (const app::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("'1.5'"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(app::checkFamilyRanking(1.0, 1.0));
  EXPECT_NO_THROW(app::checkFamilyRanking(0.5, 1e-3));
}

// Two members drawn from the shipped family as they are (a 10 kHz one, and a 1 kHz one with a
// two-cycle transport delay, a light payload and dead wrists 2 then 1), and two TD-VDC candidates
// that differ in k_v only. The stiff k_v = 640 1/s tracks the 10 kHz member better but is
// unstable at 1 kHz with the delay; k_v = 160 1/s must win. (Before the joint-side gain cap the
// pair was k_j 1 against 0.2, the 1 kHz last wrist's loop; the cap removed that instability.)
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
  const auto gains = [](double kv) {
    return app::TuneCandidate{"kv " + std::to_string(kv), [kv](fw::ControllerGains& g) {
                                g.td_vdc->gamma = 1.5;
                                g.td_vdc->kv_per_s = kv;
                                g.td_vdc->kj_Nms_per_rad = 4.0;
                              }};
  };
  app::TuneOptions o;
  o.jobs = 1;
  const std::vector<app::FamilyCandidate> ranked = app::tuneOnFamily(members, "td_vdc", {gains(640.0), gains(160.0)}, o);
  ASSERT_EQ(ranked.size(), 2u);
  const app::FamilyCandidate& stiff = ranked[0].label == gains(640.0).label ? ranked[0] : ranked[1];
  const app::FamilyCandidate& soft = ranked[0].label == gains(640.0).label ? ranked[1] : ranked[0];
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
