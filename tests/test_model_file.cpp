// The model-file loader (app/config/model_file.*, on app/config/yaml_checked.*): the two shipped
// model files load with the documented values, and every kind of bad input is refused with a
// message that names the source, the key path and the offending value as written (and its line).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "config/config_error.hpp"
#include "config/model_file.hpp"
#include "config/yaml_checked.hpp"

#ifndef TDVDC_DATA_DIR
#error "TDVDC_DATA_DIR must point to the repository's docs/ directory"
#endif

namespace {

using testing::ContainsRegex;
using testing::HasSubstr;
using testing::Not;
using tdvdc::config::ConfigError;
using tdvdc::config::loadRobotModel;
using tdvdc::config::parseRobotModel;

const std::string kDataDir = TDVDC_DATA_DIR;
const std::string kPlantFile = kDataDir + "/models/ur10_cb3.yaml";
const std::string kNominalFile = kDataDir + "/models/ur10_paper_table1.yaml";
constexpr const char* kSource = "edited_ur10_cb3.yaml";

std::string readText(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Replaces occurrence number `n` (0-based) of `from` in `text` by `to`; the edit must exist.
std::string replaceNth(std::string text, const std::string& from, const std::string& to,
                       std::size_t n = 0) {
  std::size_t pos = text.find(from);
  for (std::size_t k = 0; k < n && pos != std::string::npos; ++k) pos = text.find(from, pos + 1);
  if (pos == std::string::npos) {
    ADD_FAILURE() << "test edit: occurrence " << n << " of '" << from << "' not found";
    return text;
  }
  text.replace(pos, from.size(), to);
  return text;
}

// As replaceNth(), but `from` must occur exactly once.
std::string replaceOnce(const std::string& text, const std::string& from, const std::string& to) {
  const std::size_t first = text.find(from);
  EXPECT_NE(first, std::string::npos) << "test edit: '" << from << "' not found";
  EXPECT_EQ(text.find(from, first + 1), std::string::npos)
      << "test edit: '" << from << "' is not unique";
  return replaceNth(text, from, to);
}

// 1-based line on which `needle` starts in `text`.
int lineOf(const std::string& text, const std::string& needle) {
  const std::size_t pos = text.find(needle);
  EXPECT_NE(pos, std::string::npos);
  int line = 1;
  for (std::size_t i = 0; i < pos && i < text.size(); ++i) line += (text[i] == '\n') ? 1 : 0;
  return line;
}

// Parses `text`, expects a ConfigError and returns its message.
std::string errorOf(const std::string& text) {
  try {
    (void)parseRobotModel(text, kSource);
  } catch (const ConfigError& e) {
    testing::Test::RecordProperty("message", e.what());  // visible with --gtest_output=xml
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected ConfigError, got another exception: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected ConfigError, but the text was accepted";
  return {};
}

class ModelFileTest : public testing::Test {
 protected:
  void SetUp() override {
    valid_ = readText(kPlantFile);
    ASSERT_FALSE(valid_.empty()) << "cannot read " << kPlantFile;
  }
  // The error of `text`, checked for the source name, the line "source:<line>:", the key path
  // and every extra substring.
  std::string expectError(const std::string& text, int line, const std::string& key_path,
                          const std::vector<std::string>& extra) {
    const std::string msg = errorOf(text);
    EXPECT_THAT(msg, HasSubstr(std::string(kSource) + ":" + std::to_string(line) + ":"));
    EXPECT_THAT(msg, HasSubstr(key_path));
    for (const std::string& s : extra) EXPECT_THAT(msg, HasSubstr(s));
    return msg;
  }
  std::string valid_;
};

// ---- the shipped files ------------------------------------------------------------------------

TEST(ShippedModels, PlantUr10Cb3LoadsWithDocumentedValues) {
  const tdvdc::fw::RobotModel m = loadRobotModel(kPlantFile);
  constexpr double kPi = std::numbers::pi;
  EXPECT_EQ(m.name, "ur10_cb3");
  EXPECT_EQ(m.gravity_W_m_s2, tdvdc::fw::Vec3(0.0, 0.0, -9.81));

  // DH, docs/derivations.md §12.1.
  EXPECT_DOUBLE_EQ(m.dh[0].d_m, 0.1273);
  EXPECT_DOUBLE_EQ(m.dh[0].alpha_rad, kPi / 2);
  EXPECT_DOUBLE_EQ(m.dh[1].a_m, -0.612);
  EXPECT_DOUBLE_EQ(m.dh[2].a_m, -0.5723);
  EXPECT_DOUBLE_EQ(m.dh[3].d_m, 0.163941);
  EXPECT_DOUBLE_EQ(m.dh[4].alpha_rad, -kPi / 2);
  EXPECT_DOUBLE_EQ(m.dh[5].d_m, 0.0922);
  EXPECT_EQ(m.dh[5].alpha_rad, 0.0);

  // Links, docs/derivations.md §12.2.
  const double masses[] = {7.1, 12.7, 4.27, 2.0, 2.0, 0.365};
  for (std::size_t i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(m.links[i].mass_kg, masses[i]) << i;
  EXPECT_EQ(m.links[0].com_DH_m, tdvdc::fw::Vec3(0.021, 0.0, 0.027));
  EXPECT_EQ(m.links[1].com_DH_m, tdvdc::fw::Vec3(0.38, 0.0, 0.158));
  EXPECT_EQ(m.links[5].com_DH_m, tdvdc::fw::Vec3(0.0, 0.0, -0.026));
  const tdvdc::fw::Mat3& I2 = m.links[1].inertia_com_DH_kgm2;
  EXPECT_DOUBLE_EQ(I2(0, 0), 0.02814);
  EXPECT_DOUBLE_EQ(I2(0, 1), 0.00005);
  EXPECT_DOUBLE_EQ(I2(0, 2), -0.01561);
  EXPECT_DOUBLE_EQ(I2(1, 1), 0.77068);
  EXPECT_DOUBLE_EQ(I2(1, 2), 0.00002);
  EXPECT_DOUBLE_EQ(I2(2, 2), 0.76943);
  EXPECT_EQ(I2, I2.transpose());
  EXPECT_DOUBLE_EQ(m.links[3].inertia_com_DH_kgm2(1, 2), -0.00024);

  // Limits, docs/derivations.md §12.3.
  const double torques[] = {330, 330, 150, 56, 56, 56};
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_DOUBLE_EQ(m.limits[i].position_min_rad, -2 * kPi) << i;
    EXPECT_DOUBLE_EQ(m.limits[i].position_max_rad, 2 * kPi) << i;
    EXPECT_DOUBLE_EQ(m.limits[i].velocity_max_rad_s, (i < 2 ? 120.0 : 180.0) * kPi / 180.0) << i;
    EXPECT_EQ(m.limits[i].torque_max_Nm, torques[i]) << i;
  }

  // Drives: the paper's Table 1 I_m, ξc = 0.5, no viscous friction.
  const double rotor[] = {0.04201, 1.6143, 0.4225, 0.0175, 0.0087, 0.0005};
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_DOUBLE_EQ(m.drives[i].rotor_inertia_kgm2, rotor[i]) << i;
    EXPECT_EQ(m.drives[i].coulomb_friction_Nm, 0.5) << i;
    EXPECT_EQ(m.drives[i].viscous_friction_Nms_per_rad, 0.0) << i;
  }
}

TEST(ShippedModels, NominalPaperTable1LoadsWithDocumentedValues) {
  const tdvdc::fw::RobotModel m = loadRobotModel(kNominalFile);
  const tdvdc::fw::RobotModel plant = loadRobotModel(kPlantFile);
  EXPECT_EQ(m.name, "ur10_paper_table1");

  const double masses[] = {7.778, 12.93, 3.87, 1.96, 1.96, 0.202};
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_DOUBLE_EQ(m.links[i].mass_kg, masses[i]) << i;
    // Same kinematics, limits and drives as the plant.
    EXPECT_EQ(m.dh[i].a_m, plant.dh[i].a_m) << i;
    EXPECT_EQ(m.dh[i].d_m, plant.dh[i].d_m) << i;
    EXPECT_EQ(m.dh[i].alpha_rad, plant.dh[i].alpha_rad) << i;
    EXPECT_EQ(m.limits[i].position_max_rad, plant.limits[i].position_max_rad) << i;
    EXPECT_EQ(m.limits[i].velocity_max_rad_s, plant.limits[i].velocity_max_rad_s) << i;
    EXPECT_EQ(m.limits[i].torque_max_Nm, plant.limits[i].torque_max_Nm) << i;
    EXPECT_EQ(m.drives[i].rotor_inertia_kgm2, plant.drives[i].rotor_inertia_kgm2) << i;
    EXPECT_EQ(m.drives[i].coulomb_friction_Nm, 0.5) << i;
    // Products of inertia are zero.
    const tdvdc::fw::Mat3& I = m.links[i].inertia_com_DH_kgm2;
    EXPECT_TRUE(I.isDiagonal(0.0)) << i;
  }
  // Inertial origins and diagonal inertias, docs/derivations.md §12.4.
  EXPECT_EQ(m.links[0].com_DH_m, tdvdc::fw::Vec3::Zero());
  EXPECT_EQ(m.links[1].com_DH_m, tdvdc::fw::Vec3(0.306, 0.0, 0.220941));
  EXPECT_EQ(m.links[2].com_DH_m, tdvdc::fw::Vec3(0.28615, 0.0, 0.049041));
  EXPECT_EQ(m.links[3].com_DH_m, tdvdc::fw::Vec3(0.0, -0.1149, 0.0));
  EXPECT_EQ(m.links[4].com_DH_m, tdvdc::fw::Vec3(0.0, 0.1157, 0.0));
  EXPECT_EQ(m.links[5].com_DH_m, tdvdc::fw::Vec3(0.0, 0.0, -0.0922));
  EXPECT_EQ(m.links[1].inertia_com_DH_kgm2.diagonal(),
            tdvdc::fw::Vec3(0.036366, 0.421754, 0.421754));
  EXPECT_EQ(m.links[3].inertia_com_DH_kgm2.diagonal(),
            tdvdc::fw::Vec3(0.005108, 0.005108, 0.005513));
  EXPECT_EQ(m.links[4].inertia_com_DH_kgm2.diagonal(),
            tdvdc::fw::Vec3(0.005108, 0.005513, 0.005108));
}

TEST(ShippedModels, ParsingTheTextGivesTheSameModelAsLoadingTheFile) {
  const tdvdc::fw::RobotModel a = loadRobotModel(kPlantFile);
  const tdvdc::fw::RobotModel b = parseRobotModel(readText(kPlantFile), "in-memory");
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(a.links[i].inertia_com_DH_kgm2, b.links[i].inertia_com_DH_kgm2);
    EXPECT_EQ(a.links[i].com_DH_m, b.links[i].com_DH_m);
  }
}

// ---- bad inputs -------------------------------------------------------------------------------

TEST(ModelFileErrors, MissingFileNamesTheFile) {
  const std::string path = kDataDir + "/models/no_such_model.yaml";
  try {
    (void)loadRobotModel(path);
    FAIL() << "a missing file was accepted";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path));
    EXPECT_THAT(e.what(), HasSubstr("cannot open file"));
  }
}

TEST_F(ModelFileTest, ShippedTextIsValid) {
  EXPECT_NO_THROW((void)parseRobotModel(valid_, kSource));
}

TEST_F(ModelFileTest, MalformedYamlNamesTheSourceAndLine) {
  // An unterminated flow sequence.
  const std::string text =
      replaceOnce(valid_, "com_m: [0.021, 0.0, 0.027]", "com_m: [0.021, 0.0, 0.027");
  const std::string msg = errorOf(text);
  EXPECT_THAT(msg, ContainsRegex(std::string(kSource) + ":[0-9]+:[0-9]+: malformed YAML"));
}

TEST_F(ModelFileTest, EmptyDocumentIsRefused) {
  const std::string msg = errorOf("# nothing here\n");
  EXPECT_THAT(msg, HasSubstr(kSource));
  EXPECT_THAT(msg, HasSubstr("(document root)"));
  EXPECT_THAT(msg, HasSubstr("got nothing (an empty value); allowed: a map"));
}

TEST_F(ModelFileTest, MissingKeyIsNamed) {
  const std::string text = replaceOnce(valid_, "      mass_kg: 7.1\n", "");
  const std::string msg = expectError(text, lineOf(text, "com_m: [0.021, 0.0, 0.027]"),
                                      "joints[0].link", {"missing required key 'mass_kg'"});
  EXPECT_THAT(msg, HasSubstr("com_m"));  // the keys that are present
}

TEST_F(ModelFileTest, UnknownKeyIsNamedWithTheAllowedKeys) {
  const std::string text = replaceOnce(valid_, "mass_kg: 12.7", "mass_kgs: 12.7");
  expectError(text, lineOf(text, "mass_kgs: 12.7"), "joints[1].link.mass_kgs",
              {"unknown key 'mass_kgs' (did you mean 'mass_kg'?)", "mass_kg, com_m, inertia_kgm2"});
}

TEST_F(ModelFileTest, UnknownKeySuggestsOnlyACloseOne) {
  // A swap of two letters is one edit; a key with nothing close gets no suggestion.
  EXPECT_THAT(errorOf(replaceOnce(valid_, "mass_kg: 12.7", "mass_gk: 12.7")), HasSubstr("(did you mean 'mass_kg'?)"));
  const std::string far = errorOf(replaceOnce(valid_, "mass_kg: 12.7", "weight: 12.7"));
  EXPECT_THAT(far, HasSubstr("unknown key 'weight'; allowed:"));
  EXPECT_THAT(far, Not(HasSubstr("did you mean")));
}

TEST_F(ModelFileTest, UnknownTopLevelKeyIsRefused) {
  const std::string text =
      replaceOnce(valid_, "name: ur10_cb3\n", "name: ur10_cb3\npayload_kg: 5\n");
  expectError(text, lineOf(text, "payload_kg"), "payload_kg",
              {"unknown key 'payload_kg'", "name, gravity_m_s2, joints"});
}

TEST_F(ModelFileTest, DuplicateKeyIsRefused) {
  const std::string text =
      replaceOnce(valid_, "      mass_kg: 7.1\n", "      mass_kg: 7.1\n      mass_kg: 7.2\n");
  expectError(text, lineOf(text, "mass_kg: 7.2"), "joints[0].link.mass_kg",
              {"duplicate key 'mass_kg'", "first written on line " +
                                              std::to_string(lineOf(text, "mass_kg: 7.1"))});
}

TEST_F(ModelFileTest, ZeroMassIsRefused) {
  const std::string text = replaceOnce(valid_, "mass_kg: 4.27", "mass_kg: 0");
  expectError(text, lineOf(text, "mass_kg: 0"), "joints[2].link.mass_kg",
              {"got '0'", "a finite number > 0"});
}

TEST_F(ModelFileTest, NegativeMassIsRefused) {
  const std::string text = replaceOnce(valid_, "mass_kg: 4.27", "mass_kg: -4.27");
  expectError(text, lineOf(text, "mass_kg: -4.27"), "joints[2].link.mass_kg",
              {"got '-4.27'", "a finite number > 0"});
}

TEST_F(ModelFileTest, NanInComIsRefused) {
  const std::string text =
      replaceOnce(valid_, "com_m: [0.021, 0.0, 0.027]", "com_m: [0.021, .nan, 0.027]");
  expectError(text, lineOf(text, "com_m: [0.021, .nan"), "joints[0].link.com_m[1]",
              {"got '.nan'", "NaN is not a finite number"});
}

TEST_F(ModelFileTest, InfIsRefused) {
  const std::string text =
      replaceOnce(valid_, "gravity_m_s2: [0.0, 0.0, -9.81]", "gravity_m_s2: [0.0, 0.0, -.inf]");
  expectError(text, lineOf(text, "gravity_m_s2: [0.0, 0.0, -.inf]"), "gravity_m_s2[2]",
              {"got '-.inf'", "infinity is not a finite number"});
}

TEST_F(ModelFileTest, InfMassIsRefused) {
  const std::string text = replaceOnce(valid_, "mass_kg: 0.365", "mass_kg: .inf");
  expectError(text, lineOf(text, "mass_kg: .inf"), "joints[5].link.mass_kg", {"got '.inf'"});
}

TEST_F(ModelFileTest, QuotedNumberIsRefused) {
  const std::string text = replaceOnce(valid_, "mass_kg: 0.365", "mass_kg: \"0.365\"");
  expectError(text, lineOf(text, "mass_kg: \"0.365\""), "joints[5].link.mass_kg",
              {"got \"0.365\"", "quoted"});
}

TEST_F(ModelFileTest, NonSymmetricInertiaIsRefused) {
  const std::string text = replaceOnce(valid_, "[[0.03408, 0.00002, -0.00425],",
                                       "[[0.03408, 0.00003, -0.00425],");
  expectError(text, lineOf(text, "[[0.03408, 0.00003"), "joints[0].link.inertia_kgm2",
              {"not symmetric", "[0][1] = '0.00003'", "[1][0] = '0.00002'", "0.03408"});
}

TEST_F(ModelFileTest, NonPositiveDefiniteInertiaIsRefused) {
  const std::string text =
      replaceOnce(valid_, "[[0.00040, 0.0, 0.0],", "[[-0.00040, 0.0, 0.0],");
  expectError(text, lineOf(text, "[[-0.00040"), "joints[5].link.inertia_kgm2",
              {"not positive definite", "-0.00040", "positive-definite"});
}

TEST_F(ModelFileTest, TriangleInequalityViolationIsRefused) {
  // Principal moments 0.0004, 0.00041, 0.0009: positive definite, but 0.0004 + 0.00041 < 0.0009.
  const std::string text = replaceOnce(valid_, "[0.0, 0.0, 0.00034]]", "[0.0, 0.0, 0.00090]]");
  expectError(text, lineOf(text, "[[0.00040, 0.0, 0.0],"), "joints[5].link.inertia_kgm2",
              {"triangle inequality", "0.00090"});
}

TEST_F(ModelFileTest, FiveJointsAreRefused) {
  const std::size_t joint6 = valid_.find("  # ---- joint 6");
  ASSERT_NE(joint6, std::string::npos);
  const std::string text = valid_.substr(0, joint6);
  expectError(text, lineOf(text, "  # ---- joint 1") + 1, "joints",
              {"a sequence of 5 entries", "exactly 6 entries", "shoulder_pan"});
}

TEST_F(ModelFileTest, PositionMinEqualToMaxIsRefused) {
  // Joint 3's lower position limit set to its upper one.
  const std::string text = replaceNth(valid_, "position_min_rad: -6.283185307179586",
                                      "position_min_rad: 6.283185307179586", 2);
  const std::string msg = errorOf(text);
  EXPECT_THAT(msg, HasSubstr("joints[2].limits.position_min_rad"));
  EXPECT_THAT(msg, HasSubstr("got '6.283185307179586'"));
  EXPECT_THAT(msg, HasSubstr("not less than position_max_rad '6.283185307179586'"));
  EXPECT_THAT(msg, HasSubstr(kSource));
}

TEST_F(ModelFileTest, PositionMinAboveMaxIsRefused) {
  const std::string text = replaceNth(valid_, "position_min_rad: -6.283185307179586",
                                      "position_min_rad: 7.5", 4);
  expectError(text, lineOf(text, "position_min_rad: 7.5"), "joints[4].limits.position_min_rad",
              {"got '7.5'", "position_min_rad < position_max_rad"});
}

TEST_F(ModelFileTest, NonPositiveVelocityLimitIsRefused) {
  const std::string text = replaceNth(valid_, "velocity_max_rad_s: 3.141592653589793",
                                      "velocity_max_rad_s: 0.0", 0);
  expectError(text, lineOf(text, "velocity_max_rad_s: 0.0"), "joints[2].limits.velocity_max_rad_s",
              {"got '0.0'", "> 0"});
}

TEST_F(ModelFileTest, NegativeFrictionIsRefused) {
  const std::string text =
      replaceNth(valid_, "coulomb_friction_Nm: 0.5", "coulomb_friction_Nm: -0.5", 1);
  expectError(text, lineOf(text, "coulomb_friction_Nm: -0.5"),
              "joints[1].drive.coulomb_friction_Nm",
              {"got '-0.5'", ">= 0"});
}

TEST_F(ModelFileTest, EmptyOrDuplicateJointNameIsRefused) {
  const std::string empty = replaceOnce(valid_, "- name: elbow", "- name: \"\"");
  expectError(empty, lineOf(empty, "- name: \"\""), "joints[2].name", {"a non-empty string"});
  const std::string dup = replaceOnce(valid_, "- name: elbow", "- name: shoulder_lift");
  expectError(dup, lineOf(dup, "- name: shoulder_lift\n    # sources: dh §12.1 row 3"),
              "joints[2].name", {"got 'shoulder_lift'", "joints[1]"});
}

TEST_F(ModelFileTest, WrongShapeOfMatrixIsRefused) {
  const std::string text =
      replaceOnce(valid_, "[-0.00425, 0.00008, 0.02156]]", "[-0.00425, 0.00008]]");
  expectError(text, lineOf(text, "[-0.00425, 0.00008]]"), "joints[0].link.inertia_kgm2[2]",
              {"a sequence of 2 entries", "exactly 3 entries"});
}

// ---- yaml_checked helpers beyond the model format ---------------------------------------------

namespace yc = tdvdc::config;

TEST(YamlChecked, BoolAcceptsOnlyTrueAndFalse) {
  const yc::YamlField root = yc::parseYamlText("a: true\nb: FALSE\nc: yes\n", "flags.yaml");
  EXPECT_TRUE(yc::readBool(yc::requireKey(root, "a")));
  EXPECT_FALSE(yc::readBool(yc::requireKey(root, "b")));
  try {
    (void)yc::readBool(yc::requireKey(root, "c"));
    FAIL() << "'yes' was accepted as a boolean";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("flags.yaml:3:4: c: got 'yes'"));
    EXPECT_THAT(e.what(), HasSubstr("allowed: true or false"));
  }
}

TEST(YamlChecked, NumbersFollowTheCoreSchema) {
  const yc::YamlField root =
      yc::parseYamlText("ok: [1, -2.5, +3e2, .5, 1.]\nhex: 0x10\nbig: 1e999\n", "n.yaml");
  EXPECT_EQ(yc::readDoubleArray<5>(yc::requireKey(root, "ok"), yc::NumberRange::finite()),
            (std::array<double, 5>{1.0, -2.5, 300.0, 0.5, 1.0}));
  EXPECT_THROW((void)yc::readDouble(yc::requireKey(root, "hex"), yc::NumberRange::finite()),
               ConfigError);
  EXPECT_THROW((void)yc::readDouble(yc::requireKey(root, "big"), yc::NumberRange::finite()),
               ConfigError);
  EXPECT_THROW((void)yc::readDouble(yc::requireKey(root, "ok"), yc::NumberRange::finite()),
               ConfigError);
}

TEST(YamlChecked, RangeIsEnforcedAndDescribed) {
  const yc::YamlField root = yc::parseYamlText("x: 4\n", "r.yaml");
  EXPECT_EQ(yc::readDouble(yc::requireKey(root, "x"), yc::NumberRange::closed(0, 4)), 4.0);
  try {
    (void)yc::readDouble(yc::requireKey(root, "x"), yc::NumberRange::closed(0, 3.5));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("r.yaml:1:4: x: got '4' (out of range); allowed: a finite "
                                    "number in [0, 3.5]"));
  }
}

TEST(YamlChecked, SeveralDocumentsAreRefused) {
  EXPECT_THROW((void)yc::parseYamlText("a: 1\n---\na: 2\n", "two.yaml"), ConfigError);
}

TEST(YamlChecked, OptionalKeyAndAnyLengthSequence) {
  const yc::YamlField root = yc::parseYamlText("list: [a, b, c, d]\n", "o.yaml");
  EXPECT_FALSE(yc::optionalKey(root, "missing").has_value());
  const yc::YamlField list = yc::requireKey(root, "list");
  EXPECT_EQ(yc::requireSequence(list), 4U);
  EXPECT_EQ(yc::readString(yc::element(list, 3)), "d");
  EXPECT_EQ(yc::element(list, 3).ctx.path(), "list[3]");
}

}  // namespace
