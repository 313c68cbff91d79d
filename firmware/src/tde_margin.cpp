#include "tdvdc/firmware/tde_margin.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"

namespace tdvdc::fw {
namespace {

// Folds one (true M, Mbar) pair at pose `pose` into `r`.
void accumulate(const JointMat& M_true, const JointMat& Mbar, int pose, TdeMargin& r) {
  // Mbar x = lambda M_true x: the eigenvalues of M_true^-1 Mbar, real and positive for SPD pairs.
  const Eigen::GeneralizedSelfAdjointEigenSolver<JointMat> ges(Mbar, M_true, Eigen::EigenvaluesOnly);
  if (ges.info() != Eigen::Success) throw std::invalid_argument("tde margin: an inertia matrix is not positive definite");
  const double lo = ges.eigenvalues().minCoeff(), hi = ges.eigenvalues().maxCoeff();
  const JointMat E = JointMat::Identity() - M_true.ldlt().solve(Mbar);
  const double n2 = Eigen::JacobiSVD<JointMat>(E).singularValues()(0);
  const double nM = std::max(std::abs(1.0 - lo), std::abs(1.0 - hi));
  r.lambda_min = std::min(r.lambda_min, lo);
  r.lambda_max = std::max(r.lambda_max, hi);
  r.norm_2 = std::max(r.norm_2, n2);
  if (nM > r.norm_M || r.worst_pose < 0) {
    r.norm_M = nM;
    r.worst_pose = pose;
  }
}

void finish(TdeMargin& r) {
  r.margin = 1.0 - r.norm_M;
  r.gamma_max = 2.0 * r.gamma / r.lambda_max;
}

void checkInputs(double gamma, const std::vector<JointVec>& poses) {
  if (!(gamma > 0.0 && gamma < 2.0)) {
    throw std::invalid_argument("tde margin: gamma = " + std::to_string(gamma) + "; allowed: 0 < gamma < 2");
  }
  if (poses.empty()) throw std::invalid_argument("tde margin: no poses given; allowed: at least one");
}

// M(q) + diag(I_m) of `chain` at every pose.
std::vector<JointMat> massMatrices(const Chain& chain, const std::vector<JointVec>& poses) {
  std::vector<JointMat> out(poses.size());
  for (std::size_t p = 0; p < poses.size(); ++p) massMatrix(chain, poses[p], out[p]);
  return out;
}

}  // namespace

void validate(const InertiaErrorBox& box) {
  const auto check = [](const char* key, double v) {
    if (!(v >= 0.0 && v < 0.9)) {
      throw std::invalid_argument(std::string("inertia error box: ") + key + " = " + std::to_string(v) +
                                  "; allowed: 0 <= value < 0.9 (a relative error)");
    }
  };
  check("link_mass_rel", box.link_mass_rel);
  check("com_rel", box.com_rel);
  check("rotor_inertia_rel", box.rotor_inertia_rel);
}

RobotModel perturbedInertias(const RobotModel& nominal, const JointVec& mass_rel, const JointVec& com_rel,
                             const JointVec& rotor_rel) {
  RobotModel m = nominal;
  for (int i = 0; i < kNumJoints; ++i) {
    m.links[i].mass_kg *= 1.0 + mass_rel(i);
    m.links[i].inertia_com_DH_kgm2 *= 1.0 + mass_rel(i);
    m.links[i].com_DH_m *= 1.0 + com_rel(i);
    m.drives[i].rotor_inertia_kgm2 *= 1.0 + rotor_rel(i);
  }
  return m;
}

TdeMargin tdeMarginAgainst(const RobotModel& nominal, const RobotModel& plant, double gamma,
                           const std::vector<JointVec>& poses_rad) {
  checkInputs(gamma, poses_rad);
  const std::vector<JointMat> Mnom = massMatrices(makeChain(nominal), poses_rad);
  const std::vector<JointMat> Mtrue = massMatrices(makeChain(plant), poses_rad);
  TdeMargin r;
  r.gamma = gamma;
  r.lambda_min = std::numeric_limits<double>::infinity();
  for (std::size_t p = 0; p < poses_rad.size(); ++p) accumulate(Mtrue[p], gamma * Mnom[p], static_cast<int>(p), r);
  r.arms = 1;
  finish(r);
  return r;
}

TdeMargin tdeMarginInBox(const RobotModel& nominal, double gamma, const std::vector<JointVec>& poses_rad,
                         const InertiaErrorBox& box, int random_arms, std::uint64_t seed) {
  checkInputs(gamma, poses_rad);
  validate(box);
  if (random_arms < 0) throw std::invalid_argument("tde margin: random_arms < 0");
  const std::vector<JointMat> Mnom = massMatrices(makeChain(nominal), poses_rad);
  TdeMargin r;
  r.gamma = gamma;
  r.lambda_min = std::numeric_limits<double>::infinity();
  const auto evaluate = [&](const JointVec& dm, const JointVec& dc, const JointVec& dr) {
    const std::vector<JointMat> Mtrue = massMatrices(makeChain(perturbedInertias(nominal, dm, dc, dr)), poses_rad);
    for (std::size_t p = 0; p < poses_rad.size(); ++p) accumulate(Mtrue[p], gamma * Mnom[p], static_cast<int>(p), r);
    ++r.arms;
  };
  for (int corner = 0; corner < 8; ++corner) {
    const auto side = [&](int bit, double rel) { return JointVec::Constant(((corner >> bit) & 1) ? rel : -rel); };
    evaluate(side(0, box.link_mass_rel), side(1, box.com_rel), side(2, box.rotor_inertia_rel));
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int a = 0; a < random_arms; ++a) {
    JointVec dm, dc, dr;
    for (int i = 0; i < kNumJoints; ++i) {
      dm(i) = box.link_mass_rel * u(rng);
      dc(i) = box.com_rel * u(rng);
      dr(i) = box.rotor_inertia_rel * u(rng);
    }
    evaluate(dm, dc, dr);
  }
  finish(r);
  return r;
}

std::vector<JointVec> pathPoses(CartesianTask task, double duration_s, double step_s) {
  if (!(duration_s >= 0.0 && std::isfinite(duration_s)) || !(step_s > 0.0 && std::isfinite(step_s))) {
    throw std::invalid_argument("path poses: duration_s = " + std::to_string(duration_s) + ", step_s = " +
                                std::to_string(step_s) + "; allowed: duration >= 0, step > 0, finite");
  }
  task.followPathOnly();  // the path's own poses, not a soft start from the zero state fed below
  task.reset();
  std::vector<JointVec> poses;
  JointReference ref;
  const JointVec zero = JointVec::Zero();
  const long n = static_cast<long>(std::floor(duration_s / step_s + 1e-9));
  for (long k = 0; k <= n; ++k) {
    if (task.update(static_cast<double>(k) * step_s, kNoJoints, zero, zero, ref)) poses.push_back(ref.q_rad);
  }
  return poses;
}

}  // namespace tdvdc::fw
