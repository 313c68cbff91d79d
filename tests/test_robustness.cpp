// The robustness family (app/src/robustness.hpp, docs/scenario_format.md "Robustness family"):
// the shipped family loads, draws the same members every time, covers what the issue lists, and
// bad family files are refused at their key.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "config/config_error.hpp"
#include "robustness.hpp"
#include "runner.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

const std::string kFamily = test::kDataDir + "/scenarios/robustness_family.yaml";

TEST(RobustnessFamily, TheShippedFamilyDrawsTheSameMembersEveryTimeAndCoversTheIssuesList) {
  const app::RobustnessFamily f = app::loadFamily(kFamily);
  const std::vector<app::FamilyMember> a = app::drawMembers(f), b = app::drawMembers(f);
  ASSERT_GE(a.size(), 50u);
  ASSERT_EQ(a.size(), b.size());
  std::set<double> periods;
  std::set<int> dead;
  std::set<std::string> paths, names;
  int two_faults = 0, early = 0, heavy = 0;
  const fw::RobotModel base_nominal = f.bases[0].scenario.firmware.nominal_model;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].name, b[k].name);
    EXPECT_EQ(a[k].seed, b[k].seed);
    EXPECT_EQ(a[k].summary, b[k].summary);
    names.insert(a[k].name);
    const config::Scenario& s = a[k].scenario;
    periods.insert(s.firmware.period_s);
    EXPECT_EQ(s.firmware.period_s, s.plant.sim.period_s);
    for (const sim::FaultSpec& fs : s.experiment.faults) dead.insert(fs.joint);
    two_faults += s.experiment.faults.size() == 2;
    early += s.experiment.faults.front().at_s < 1.0;  // during the start-up transient
    heavy += s.plant.sim.payload.mass_kg > 2.0;
    paths.insert(a[k].name.substr(a[k].name.rfind('_') + 1));
    EXPECT_GE(s.plant.sim.encoder_counts_per_rev, 1u << 18);
    EXPECT_LE(s.plant.sim.encoder_counts_per_rev, 1u << 20);
    EXPECT_LE(s.plant.sim.torque_quantum_Nm, 0.05);
    EXPECT_LE(s.plant.sim.transport_delay_cycles, 2);
    for (int i = 0; i < fw::kNumJoints; ++i) {  // the nominal mass within +-25 % of its base's
      const double m0 = f.bases[0].scenario.firmware.nominal_model.links[i].mass_kg;
      EXPECT_LE(std::abs(s.firmware.nominal_model.links[i].mass_kg / m0 - 1.0), 0.25 + 1e-12) << a[k].name;
    }
  }
  EXPECT_EQ(names.size(), a.size());
  EXPECT_EQ(periods, (std::set<double>{1e-4, 2e-4, 1e-3}));
  EXPECT_EQ(dead, (std::set<int>{4, 5, 6}));
  EXPECT_EQ(paths, (std::set<std::string>{"paper", "out", "lower", "faster"}));  // further_out ends in "out"
  EXPECT_GT(two_faults, 3);
  EXPECT_GT(early, 1);
  EXPECT_GT(heavy, 5);
}

std::string familyWith(const std::string& from, const std::string& to) {
  std::ifstream in(kFamily);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  text.replace(at, from.size(), to);
  // In a temporary directory, the bases by absolute path (the source tree stays untouched).
  for (std::size_t p = text.find("scenario: "); p != std::string::npos; p = text.find("scenario: ", p + 1)) {
    text.insert(p + 10, test::kDataDir + "/scenarios/");
  }
  const std::string path = (std::filesystem::temp_directory_path() / ("tdvdc_family_" + std::to_string(::getpid()) + ".yaml")).string();
  std::ofstream(path) << text;
  return path;
}

void expectRefused(const std::string& from, const std::string& to, const std::string& needle) {
  const std::string path = familyWith(from, to);
  try {
    (void)app::loadFamily(path);
    ADD_FAILURE() << "accepted: " << to;
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
  std::remove(path.c_str());
}

TEST(RobustnessFamily, BadFamilyFilesAreRefusedAtTheirKey) {
  expectRefused("payload_kg: [0.0, 3.0]", "payload_kg: [3.0, 0.0]", "payload_kg: the interval [3, 0] is reversed");
  expectRefused("controllers: [td_vdc,", "controllers: [td_vcd,", "controllers[0]: unknown controller 'td_vcd'");
  expectRefused("members: 60", "members: 0", "members");
  expectRefused("fault_time_s: [0.5, 6.0]", "fault_time_s: [0.5, 9.0]", "fault_time_s: ends after");
  expectRefused("paths: [paper,", "paths: [papr,", "paths[0]");
  expectRefused("seed: 2026", "seeed: 2026", "seeed");
  expectRefused("scenario: paper_ur10_j5_1khz.yaml", "scenario: nosuch.yaml", "bases[2].scenario");
  expectRefused("fault_handling: known_instant_checked", "fault_handling: monitor", "fault_handling");
}


// fault_handling: known_instant_checked (the shipped family's): a dead joint 4 carrying the wrist
// is refused by the feasibility check (passive load) and the arm stops, where the unchecked
// switch carries on into a divergence; a feasible dead joint 5 runs exactly as unchecked.
const app::FamilyMember& member(const std::vector<app::FamilyMember>& all, const std::string& prefix) {
  for (const app::FamilyMember& m : all) {
    if (m.name.rfind(prefix + "_", 0) == 0) return m;
  }
  throw std::runtime_error("no member " + prefix);
}

TEST(RobustnessFamily, AnInfeasibleDeadJointStopsTheArmWhereTheUncheckedSwitchSaturates) {
  const app::RobustnessFamily f = app::loadFamily(kFamily);
  ASSERT_EQ(f.fault_handling, fw::FaultHandling::kKnownInstantChecked);
  const std::vector<app::FamilyMember> all = app::drawMembers(f);
  config::Scenario s = member(all, "m37").scenario;  // 10 kHz, joint 4 dies at 3.0 s, 2.2 kg payload
  ASSERT_EQ(s.experiment.faults.size(), 1u);
  ASSERT_EQ(s.experiment.faults[0].joint, 4);
  s.experiment.duration_s = 3.8;
  const app::RunMetrics checked = app::runController(s, "td_vdc", 1000).metrics;
  EXPECT_TRUE(checked.finite);
  EXPECT_EQ(checked.stop_cause, "task_infeasible");
  EXPECT_EQ(checked.infeasible_reason, "passive_load");
  EXPECT_NEAR(checked.stop_started_at_s, s.experiment.faults[0].at_s, s.firmware.period_s);  // in the cycle it died
  EXPECT_EQ(checked.final_mode, "latched");
  EXPECT_TRUE(std::isnan(checked.post_fault_cart_rmse_m));  // no tracking after the fault to score
  EXPECT_LT(checked.max_joint_drift_after_stop_rad, 0.5);
  s.firmware.fault_handling = fw::FaultHandling::kKnownInstant;
  const app::RunMetrics unchecked = app::runController(s, "td_vdc", 1000).metrics;
  std::printf("m37 unchecked: finite %d, passive excursion %.3f rad, within limits %d, first clamp %.4f s joint %d, max|e_a| after the fault %.4f rad\n",
              unchecked.finite, unchecked.max_passive_excursion_rad, unchecked.within_torque_limits, unchecked.first_clamp_s,
              unchecked.first_clamp_joint, unchecked.max_active_err_after_fault_rad);
  // Carrying on: the passive wrist falls through 1.8 rad and the drives are at their limits 23 ms
  // after the fault (with the gains before the family tuning it diverged at 3.4 s).
  EXPECT_GT(unchecked.max_passive_excursion_rad, 1.0);
  EXPECT_FALSE(unchecked.within_torque_limits);
  EXPECT_LT(unchecked.first_clamp_s, s.experiment.faults[0].at_s + 0.1);
  EXPECT_GT(unchecked.first_clamp_s, s.experiment.faults[0].at_s);
  EXPECT_EQ(unchecked.final_mode, "underactuated");

  config::Scenario j5 = member(all, "m02").scenario;  // joint 5 at 1.3 s: feasible
  ASSERT_EQ(j5.experiment.faults[0].joint, 5);
  j5.experiment.duration_s = 2.0;
  const app::RunMetrics a = app::runController(j5, "td_vdc", 1000).metrics;
  j5.firmware.fault_handling = fw::FaultHandling::kKnownInstant;
  const app::RunMetrics b = app::runController(j5, "td_vdc", 1000).metrics;
  EXPECT_EQ(a.final_mode, "underactuated");
  EXPECT_EQ(a.stop_cause, "none");
  EXPECT_EQ(a.post_fault_cart_rmse_m, b.post_fault_cart_rmse_m);
  EXPECT_EQ(a.max_active_err_after_tc_rad, b.max_active_err_after_tc_rad);
}

}  // namespace
}  // namespace tdvdc
