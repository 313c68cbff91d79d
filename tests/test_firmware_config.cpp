// The firmware's configuration loads without the simulator: this test binary links tdvdc_config
// and the firmware only (no sim_hal, no MuJoCo; tests/CMakeLists.txt and the top-level
// CMakeLists.txt check it), as a controller box would.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "config/config_error.hpp"
#include "config/firmware_file.hpp"
#include "config/yaml_checked.hpp"
#include "tdvdc/firmware/assembly.hpp"

namespace tdvdc {
namespace {

const std::string kDataDir = TDVDC_DATA_DIR;

TEST(FirmwareConfig, EveryShippedScenarioLoadsAndAssemblesWithoutTheSimulator) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(kDataDir + "/scenarios")) {
    if (e.path().extension() != ".yaml") continue;
    // Robustness families live beside the scenarios (docs/scenario_format.md "Robustness family").
    if (e.path().filename().string().ends_with("_family.yaml")) continue;
    SCOPED_TRACE(e.path().string());
    fw::FirmwareConfig c;
    try {
      c = config::loadFirmwareConfig(e.path().string());
    } catch (const config::ConfigError& err) {
      // The one refusal a shipped scenario may draw: a Kalman filter sized from the simulated
      // plant's encoder. Alone, the firmware must be told the drives' encoder, and says so at the
      // key; told it (here the realistic preset's 2^20 counts, 0.5 count of noise), it assembles.
      const std::string what = err.what();
      ASSERT_NE(what.find("estimator: got 'kalman' without encoder_counts_per_rev"), std::string::npos) << what;
      const config::ConfigFileText file = config::readConfigFile(e.path().string());
      c = config::readFirmwareSections(config::parseYamlText(file.text, e.path().string()), file.base_dir,
                                        config::FirmwareSource::kScenarioWithPlant);
      c.estimator.encoder_counts_per_rev = 1u << 20;
      c.estimator.encoder_noise_counts = 0.5;
    }
    EXPECT_GT(c.period_s, 0.0);
    EXPECT_FALSE(c.controllers.names().empty());
    EXPECT_NE(c.nominal_model_path.find("ur10_paper_table1.yaml"), std::string::npos);
    // The path is the experiment's; the firmware assembles on any it can reach.
    fw::TaskPath path;
    path.flange_orientation_W << 0, 1, 0, 1, 0, 0, 0, 0, -1;
    path.ik_branch_guess_rad << 0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0;
    path.waypoints = {{fw::Vec3(-0.898, -0.164, 0.492), fw::Vec3::Zero(), 0.0},
                      {fw::Vec3(-0.898, -0.164, 0.292), fw::Vec3::Zero(), 1.5}};
    fw::AssemblyOptions o;
    o.horizon_s = 2.0;
    const fw::FirmwareAssembly a(c, path, o);
    EXPECT_EQ(a.cycle().mode(), fw::Mode::kFullyActuated);
    ++n;
  }
  EXPECT_GE(n, 9);
}

TEST(FirmwareConfig, AnErrorInAFirmwareSectionIsReportedAtItsKey) {
  const std::string dir = ::testing::TempDir();
  const std::string path = dir + "/bad_firmware.yaml";
  {
    std::string text;
    std::FILE* f = std::fopen((kDataDir + "/scenarios/paper_ur10_j5.yaml").c_str(), "r");
    ASSERT_NE(f, nullptr);
    char buf[4096];
    for (std::size_t r; (r = std::fread(buf, 1, sizeof buf, f)) > 0;) text.append(buf, r);
    std::fclose(f);
    const auto at = text.find("gamma: 1.5");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 10, "gamma: 2.5");
    // The model paths are relative to the scenario's directory.
    for (std::size_t p; (p = text.find("../models/")) != std::string::npos;) text.replace(p, 10, kDataDir + "/models/");
    std::FILE* o = std::fopen(path.c_str(), "w");
    ASSERT_NE(o, nullptr);
    std::fwrite(text.data(), 1, text.size(), o);
    std::fclose(o);
  }
  try {
    (void)config::loadFirmwareConfig(path);
    FAIL() << "accepted gamma 2.5";
  } catch (const config::ConfigError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("controllers.td_vdc.gamma"), std::string::npos) << m;
    EXPECT_NE(m.find("2.5"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace tdvdc
