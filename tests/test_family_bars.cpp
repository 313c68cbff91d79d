// Issue 12's bars on the robustness family (label "long"): every controller on every member of
// docs/scenarios/robustness_family.yaml with the shipped gains, as `tdvdc robustness --family`
// runs them, and the figures judged from robustness.json. Prints each bar's figure so a
// failure shows what was measured; docs/results.md "The robustness family" has the table.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "robustness.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using nlohmann::json;

double number(const json& j) { return j.is_number() ? j.get<double>() : std::numeric_limits<double>::quiet_NaN(); }

TEST(FamilyBars, TheShippedGainsOnTheRobustnessFamily) {
  const std::string dir = ::testing::TempDir() + "/family_bars_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const app::RobustnessFamily family = app::loadFamily(test::kDataDir + "/scenarios/robustness_family.yaml");
  app::RobustnessOptions o;
  o.out_dir = dir;
  ASSERT_EQ(app::runRobustness(family, o), 0);
  std::ifstream in(dir + "/robustness.json");
  const json doc = json::parse(in);
  const json& members = doc.at("members");
  ASSERT_GE(members.size(), 50u);

  std::size_t finite = 0, within = 0, compared = 0, at_or_below = 0;
  double worst_td = 0.0, worst_best_baseline = 0.0;
  double worst_err_rad[3] = {0.0, 0.0, 0.0};  // 10, 5, 1 kHz
  for (const json& m : members) {
    const std::string name = m.at("name");
    const double T = m.at("period_s");
    const json& td = m.at("controllers").at("td_vdc");
    const bool ok = td.at("finite");
    finite += ok ? 1 : 0;
    within += td.at("within_torque_limits").get<bool>() ? 1 : 0;
    // Bar 2: max active-joint error after t_c, 2e-3 rad at 10 and 5 kHz, 4e-3 at 1 kHz.
    const double bar_rad = T > 5e-4 ? 4e-3 : 2e-3;
    const double err = number(td.at("max_active_err_after_tc_rad"));
    EXPECT_TRUE(ok) << name << " diverged at " << td.at("diverged_at_s");
    EXPECT_LE(err, bar_rad) << name;
    double& worst_err = worst_err_rad[T > 5e-4 ? 2 : (T > 1.5e-4 ? 1 : 0)];
    worst_err = std::max(worst_err, std::isnan(err) ? std::numeric_limits<double>::infinity() : err);
    // Bar 3: post-fault Cartesian RMSe against the best baseline's, where either tracks after
    // the fault (a member the feasibility check stops has none for anyone).
    const double pf = number(td.at("post_fault_cart_rmse_m"));
    double best = std::numeric_limits<double>::infinity();
    for (const auto& [controller, r] : m.at("controllers").items()) {
      if (controller == "td_vdc") continue;
      const double b = number(r.at("post_fault_cart_rmse_m"));
      if (r.at("finite").get<bool>() && !std::isnan(b)) best = std::min(best, b);
    }
    if (std::isnan(pf) && std::isinf(best)) continue;
    ++compared;
    if (!std::isnan(pf) && pf <= best) ++at_or_below;
    if (!std::isnan(pf)) worst_td = std::max(worst_td, pf);
    if (!std::isinf(best)) worst_best_baseline = std::max(worst_best_baseline, best);
    if (std::isnan(pf)) worst_td = std::numeric_limits<double>::infinity();
  }
  const double n = static_cast<double>(members.size());
  std::printf("family bars: TD-VDC's max active-joint error after t_c, worst member at 10 / 5 / 1 kHz: %.3f / %.3f / %.3f "
              "mrad (bars 2 / 2 / 4)\n",
              1e3 * worst_err_rad[0], 1e3 * worst_err_rad[1], 1e3 * worst_err_rad[2]);
  std::printf("family bars: TD-VDC finite in %zu of %zu, within the torque limits in %zu (%.1f %%); post-fault RMSe at or "
              "below the best baseline's in %zu of %zu (%.1f %%); worst %.4f mm against the best baseline's worst %.4f mm\n",
              finite, members.size(), within, 100.0 * static_cast<double>(within) / n, at_or_below, compared,
              100.0 * static_cast<double>(at_or_below) / static_cast<double>(compared), 1e3 * worst_td, 1e3 * worst_best_baseline);
  // Bar 1: finite in every member (above, per member) and within the limits in >= 95 %.
  EXPECT_GE(static_cast<double>(within), 0.95 * n);
  EXPECT_GE(static_cast<double>(at_or_below), 0.90 * static_cast<double>(compared));
  EXPECT_LE(worst_td, worst_best_baseline);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tdvdc
