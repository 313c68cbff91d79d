#include "config/model_file.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include <Eigen/Eigenvalues>

#include "config/yaml_checked.hpp"

namespace tdvdc::config {

namespace {

// Relative tolerances of the inertia checks (see docs/model_format.md).
constexpr double kSymmetryRelTol = 1e-12;  // max|I - I^T| <= tol * max|I|
constexpr double kDefiniteRelTol = 1e-12;  // lambda_min > tol * lambda_max
constexpr double kTriangleRelTol = 1e-12;  // lambda_0 + lambda_1 >= (1 - tol) * lambda_2

constexpr const char* kInertiaAllowed =
    "a symmetric, positive-definite 3x3 inertia about the centre of mass whose principal moments "
    "satisfy the triangle inequality (each <= the sum of the other two)";

std::string shortNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

fw::DhRow readDh(const YamlField& f) {
  requireKeys(f, {"a_m", "d_m", "alpha_rad"});
  fw::DhRow dh;
  dh.a_m = readDouble(requireKey(f, "a_m"), NumberRange::finite());
  dh.d_m = readDouble(requireKey(f, "d_m"), NumberRange::finite());
  dh.alpha_rad = readDouble(requireKey(f, "alpha_rad"),
                            NumberRange::closed(-std::numbers::pi, std::numbers::pi));
  return dh;
}

fw::JointLimits readLimits(const YamlField& f) {
  requireKeys(f, {"position_min_rad", "position_max_rad", "velocity_max_rad_s", "torque_max_Nm"});
  fw::JointLimits lim;
  const YamlField min_f = requireKey(f, "position_min_rad");
  const YamlField max_f = requireKey(f, "position_max_rad");
  lim.position_min_rad = readDouble(min_f, NumberRange::finite());
  lim.position_max_rad = readDouble(max_f, NumberRange::finite());
  if (!(lim.position_min_rad < lim.position_max_rad)) {
    fail(min_f,
         "got " + writtenValue(min_f.node) + ", which is not less than position_max_rad " +
             writtenValue(max_f.node),
         "position_min_rad < position_max_rad");
  }
  lim.velocity_max_rad_s = readDouble(requireKey(f, "velocity_max_rad_s"), NumberRange::positive());
  lim.torque_max_Nm = readDouble(requireKey(f, "torque_max_Nm"), NumberRange::positive());
  return lim;
}

fw::JointDrive readDrive(const YamlField& f) {
  requireKeys(f, {"rotor_inertia_kgm2", "coulomb_friction_Nm", "viscous_friction_Nms_per_rad"});
  fw::JointDrive drive;
  drive.rotor_inertia_kgm2 =
      readDouble(requireKey(f, "rotor_inertia_kgm2"), NumberRange::nonNegative());
  drive.coulomb_friction_Nm =
      readDouble(requireKey(f, "coulomb_friction_Nm"), NumberRange::nonNegative());
  drive.viscous_friction_Nms_per_rad =
      readDouble(requireKey(f, "viscous_friction_Nms_per_rad"), NumberRange::nonNegative());
  return drive;
}

// Symmetric, positive definite and physically realisable (principal moments satisfy the triangle
// inequality, i.e. the second moment of the mass distribution, tr(I)/2 * 1 - I, is positive
// semi-definite). Returns the exactly symmetric matrix.
fw::Mat3 checkInertia(const YamlField& f, const fw::Mat3& raw) {
  const double scale = raw.cwiseAbs().maxCoeff();
  for (Eigen::Index r = 0; r < 3; ++r) {
    for (Eigen::Index c = r + 1; c < 3; ++c) {
      if (std::abs(raw(r, c) - raw(c, r)) > kSymmetryRelTol * scale) {
        const auto ur = static_cast<std::size_t>(r);
        const auto uc = static_cast<std::size_t>(c);
        fail(f,
             "got " + writtenValue(f.node) + " (not symmetric: [" + std::to_string(r) + "][" +
                 std::to_string(c) + "] = " + writtenValue(f.node[ur][uc]) + " but [" +
                 std::to_string(c) + "][" + std::to_string(r) +
                 "] = " + writtenValue(f.node[uc][ur]) + ")",
             kInertiaAllowed);
      }
    }
  }
  fw::Mat3 sym = 0.5 * (raw + raw.transpose());
  const Eigen::SelfAdjointEigenSolver<fw::Mat3> eig(sym, Eigen::EigenvaluesOnly);
  const fw::Vec3& lambda = eig.eigenvalues();  // ascending
  const std::string moments = shortNumber(lambda[0]) + ", " + shortNumber(lambda[1]) + ", " +
                              shortNumber(lambda[2]);
  if (eig.info() != Eigen::Success || !(lambda[2] > 0.0) ||
      !(lambda[0] > kDefiniteRelTol * lambda[2])) {
    fail(f,
         "got " + writtenValue(f.node) +
             " (not positive definite: principal moments " + moments + ")",
         kInertiaAllowed);
  }
  if (lambda[0] + lambda[1] < (1.0 - kTriangleRelTol) * lambda[2]) {
    fail(f,
         "got " + writtenValue(f.node) + " (violates the triangle inequality: principal moments " +
             moments + ", and " + shortNumber(lambda[0]) + " + " + shortNumber(lambda[1]) + " < " +
             shortNumber(lambda[2]) + "; no mass distribution has this inertia)",
         kInertiaAllowed);
  }
  return sym;
}

fw::LinkInertia readLink(const YamlField& f) {
  requireKeys(f, {"mass_kg", "com_m", "inertia_kgm2"});
  fw::LinkInertia link;
  link.mass_kg = readDouble(requireKey(f, "mass_kg"), NumberRange::positive());
  link.com_DH_m = readVector3(requireKey(f, "com_m"), NumberRange::finite());
  const YamlField inertia_f = requireKey(f, "inertia_kgm2");
  link.inertia_com_DH_kgm2 = checkInertia(inertia_f, readMatrix3(inertia_f, NumberRange::finite()));
  return link;
}

fw::RobotModel readModel(const YamlField& root) {
  requireKeys(root, {"name", "gravity_m_s2", "joints"});
  fw::RobotModel model;
  model.name = readString(requireKey(root, "name"));
  model.gravity_W_m_s2 = readVector3(requireKey(root, "gravity_m_s2"), NumberRange::finite());

  const YamlField joints = requireKey(root, "joints");
  requireSequence(joints, static_cast<std::size_t>(fw::kNumJoints));
  std::vector<std::string> names;
  for (std::size_t i = 0; i < static_cast<std::size_t>(fw::kNumJoints); ++i) {
    const YamlField j = element(joints, i);
    requireKeys(j, {"name", "dh", "limits", "drive", "link"});
    const YamlField name_f = requireKey(j, "name");
    const std::string name = readString(name_f);
    for (std::size_t k = 0; k < names.size(); ++k) {
      if (names[k] == name) {
        fail(name_f,
             "got " + writtenValue(name_f.node) + " (already the name of joints[" +
                 std::to_string(k) + "])",
             "a joint name not used by another joint");
      }
    }
    names.push_back(name);
    model.dh[i] = readDh(requireKey(j, "dh"));
    model.limits[i] = readLimits(requireKey(j, "limits"));
    model.drives[i] = readDrive(requireKey(j, "drive"));
    model.links[i] = readLink(requireKey(j, "link"));
  }
  return model;
}

}  // namespace

fw::RobotModel loadRobotModel(const std::string& path) { return readModel(loadYamlFile(path)); }

fw::RobotModel parseRobotModel(const std::string& yaml_text, const std::string& source_name) {
  return readModel(parseYamlText(yaml_text, source_name));
}

}  // namespace tdvdc::config
