// The TDE stability margin (firmware/include/tdvdc/firmware/tde_margin.hpp, docs/controller.md
// "Stability margin"): exact cases checked against their closed forms, then the figures the
// docs quote for the shipped scenarios, printed and bounded.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "config/scenario_file.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/tde_margin.hpp"
#include "tdvdc/firmware/trajectory.hpp"
#include "firmware_loop.hpp"
#include "tde_margin_check.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

std::vector<fw::JointVec> somePoses() {
  std::vector<fw::JointVec> poses{test::homePose(), test::loadedPose(), fw::JointVec::Zero()};
  fw::JointVec q;
  q << 0.4, -0.9, 1.1, -0.5, 1.2, 0.3;
  poses.push_back(q);
  return poses;
}

std::vector<fw::JointVec> scenarioPathPoses(const config::Scenario& s) {
  const fw::ControlModel model(s.firmware.nominal_model, 1.0);
  return fw::pathPoses(app::scenarioTask(s, model), s.experiment.duration_s, 0.01);
}

TEST(TdeMargin, AnExactModelGivesOneMinusTheDistanceOfGammaFromOne) {
  const fw::RobotModel m = test::paperModel();
  for (double gamma : {0.3, 1.0, 1.5, 1.9}) {
    const fw::TdeMargin r = fw::tdeMarginAgainst(m, m, gamma, somePoses());
    EXPECT_NEAR(r.lambda_min, gamma, 1e-9);
    EXPECT_NEAR(r.lambda_max, gamma, 1e-9);
    EXPECT_NEAR(r.norm_M, std::abs(1.0 - gamma), 1e-9);
    EXPECT_NEAR(r.norm_2, std::abs(1.0 - gamma), 1e-9);
    EXPECT_NEAR(r.margin, 1.0 - std::abs(1.0 - gamma), 1e-9);
    EXPECT_NEAR(r.gamma_max, 2.0, 1e-9);
  }
}

TEST(TdeMargin, AUniformlyLighterArmScalesTheEigenvalues) {
  // Every link's mass, CoM inertia and rotor times s, CoMs unchanged: M_true = s M_nom exactly.
  const fw::RobotModel nom = test::paperModel();
  for (double s : {0.75, 1.25}) {
    const fw::RobotModel plant = fw::perturbedInertias(nom, fw::JointVec::Constant(s - 1.0), fw::JointVec::Zero(),
                                                       fw::JointVec::Constant(s - 1.0));
    const fw::TdeMargin r = fw::tdeMarginAgainst(nom, plant, 1.5, somePoses());
    EXPECT_NEAR(r.lambda_max, 1.5 / s, 1e-9);
    EXPECT_NEAR(r.norm_M, std::abs(1.0 - 1.5 / s), 1e-9);
    EXPECT_NEAR(r.gamma_max, 2.0 * s, 1e-9);
  }
}

TEST(TdeMarginInBox, ItsEigenvaluesAreBoundedByTheBoxCornersWhenCentresOfMassAreExact) {
  // M_true = sum_i s_i M_i is linear in the per-link scales, so 0.75 M_nom <= M_true <= 1.25 M_nom
  // and gamma/1.25 <= lambda <= gamma/0.75, with the uniform corners attaining both ends.
  fw::InertiaErrorBox box;
  box.com_rel = 0.0;
  const fw::TdeMargin r = fw::tdeMarginInBox(test::paperModel(), 1.0, somePoses(), box, 32, 7);
  EXPECT_NEAR(r.lambda_max, 1.0 / 0.75, 1e-9);
  EXPECT_NEAR(r.lambda_min, 1.0 / 1.25, 1e-9);
  EXPECT_EQ(r.arms, 8 + 32);
  EXPECT_NEAR(r.margin, 1.0 - (1.0 / 0.75 - 1.0), 1e-9);
}

TEST(TdeMarginInBox, IsReproducibleAndRefusesBadInput) {
  const fw::InertiaErrorBox box;
  const fw::TdeMargin a = fw::tdeMarginInBox(test::paperModel(), 1.2, somePoses(), box, 16, 3);
  const fw::TdeMargin b = fw::tdeMarginInBox(test::paperModel(), 1.2, somePoses(), box, 16, 3);
  EXPECT_EQ(a.norm_M, b.norm_M);
  EXPECT_EQ(a.worst_pose, b.worst_pose);
  EXPECT_THROW(fw::tdeMarginInBox(test::paperModel(), 2.0, somePoses(), box), std::invalid_argument);
  EXPECT_THROW(fw::tdeMarginInBox(test::paperModel(), 1.0, {}, box), std::invalid_argument);
  fw::InertiaErrorBox bad;
  bad.link_mass_rel = -0.1;
  EXPECT_THROW(fw::tdeMarginInBox(test::paperModel(), 1.0, somePoses(), bad), std::invalid_argument);
}

// The figures docs/controller.md quotes: the shipped scenarios' gamma against the simulated CB3
// plant along their paths, and against the +-25 % box around the nominal model.
TEST(TdeMarginShipped, ScenariosKeepAPositiveMarginAgainstTheirPlant) {
  for (const char* name : {"paper_ur10_j5", "paper_ur10_j5_realistic"}) {
    const config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/" + name + ".yaml");
    const double gamma = s.firmware.controllers.td_vdc->gamma;
    const std::vector<fw::JointVec> poses = scenarioPathPoses(s);
    ASSERT_GT(poses.size(), 100u);
    const fw::TdeMargin plant = fw::tdeMarginAgainst(s.firmware.nominal_model, s.plant.model, gamma, poses);
    const fw::TdeMargin box = fw::tdeMarginInBox(s.firmware.nominal_model, gamma, poses, fw::InertiaErrorBox{});
    std::printf("%s: gamma %.3g, %zu poses\n  vs plant: lambda [%.4f, %.4f], ||.||_M %.4f, ||.||_2 %.4f, margin %.4f, "
                "gamma_max %.4f\n  vs +-25%% box (%d arms): lambda [%.4f, %.4f], ||.||_M %.4f, ||.||_2 %.4f, "
                "margin %.4f, gamma_max %.4f\n",
                name, gamma, poses.size(), plant.lambda_min, plant.lambda_max, plant.norm_M, plant.norm_2,
                plant.margin, plant.gamma_max, box.arms, box.lambda_min, box.lambda_max, box.norm_M, box.norm_2,
                box.margin, box.gamma_max);
    EXPECT_GT(plant.margin, 0.0) << name;
    EXPECT_LE(plant.norm_M, plant.norm_2 + 1e-12) << name;  // the M-norm is the sharper one here
  }
}

TEST(TdeMarginCheck, WarnsWhereTheMarginIsGoneAndNamesTheGammaThatKeepsIt) {
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_realistic.yaml");
  app::TdeMarginCheck c = app::checkTdeMargin(s);
  ASSERT_TRUE(c.applies);
  EXPECT_TRUE(c.warnings.empty()) << c.warnings.front();  // gamma 0.5: margin 0.33 in the box
  s.firmware.controllers.td_vdc->gamma = 1.5;  // the box's worst arm is lighter than 2/1.5 of the nominal
  c = app::checkTdeMargin(s);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("controllers.td_vdc.gamma = 1.5 leaves no TDE margin"), std::string::npos) << c.warnings[0];
  EXPECT_NE(c.warnings[0].find("gamma <= 1.2"), std::string::npos) << c.warnings[0];
  s.firmware.controllers.td_vdc->gamma = 1.9;  // beyond the plant's own limit too (1.59)
  c = app::checkTdeMargin(s);
  ASSERT_EQ(c.warnings.size(), 2u);
  EXPECT_NE(c.warnings[1].find("breaks the TDE condition against the simulated plant"), std::string::npos) << c.warnings[1];
  s.firmware.controllers.td_vdc.reset();
  EXPECT_FALSE(app::checkTdeMargin(s).applies);
}

}  // namespace
}  // namespace tdvdc
