#include "tdvdc/firmware/task_feasibility.hpp"

#include "tdvdc/firmware/param_check.hpp"
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/firmware/kinematics.hpp"

namespace tdvdc::fw {

namespace {

void require(bool ok, const char* key, double v, const char* allowed) { requireParam("feasibility", ok, key, v, allowed); }

}  // namespace

void validate(const FeasibilityParams& p) {
  require(p.sample_period_s > 0.0 && p.sample_period_s <= 0.1, "sample_period_s", p.sample_period_s, "a period in (0, 0.1] s");
  require(p.min_sigma_m >= 0.0 && p.min_sigma_m < 1.0, "min_sigma_m", p.min_sigma_m, "a length in [0, 1) m");
  require(p.max_torque_fraction > 0.0 && p.max_torque_fraction <= 1.0, "max_torque_fraction", p.max_torque_fraction,
          "a fraction of the torque limit in (0, 1]");
  require(p.max_passive_drift_rad_s2 >= 0.0, "max_passive_drift_rad_s2", p.max_passive_drift_rad_s2,
          "an acceleration >= 0 rad/s^2");
  require(p.max_passive_effect_m >= 0.0, "max_passive_effect_m", p.max_passive_effect_m, "a length >= 0 m");
}

const char* reasonName(InfeasibleReason reason) noexcept {
  switch (reason) {
    case InfeasibleReason::kNone: return "none";
    case InfeasibleReason::kRank: return "rank";
    case InfeasibleReason::kTorque: return "torque_margin";
    case InfeasibleReason::kPassiveLoad: return "passive_load";
    case InfeasibleReason::kPassiveTravel: return "passive_travel";
    case InfeasibleReason::kTooManyPassive: return "too_many_passive";
  }
  return "unknown";
}

TaskFeasibility::TaskFeasibility(const ControlModel& model, const CartesianTask& task, double duration_s,
                                 const FeasibilityParams& params)
    : params_(params) {
  validate(params_);
  require(duration_s > 0.0, "duration_s", duration_s, "a duration > 0 s");
  samples_ = static_cast<std::size_t>(std::ceil(duration_s / params_.sample_period_s)) + 1;
  for (int j = 0; j < kNumJoints; ++j) {
    for (auto* v : {&sigma_min_, &torque_fraction_, &drift_, &jp_norm_max_, &q_, &q_max_, &q_min_}) {
      (*v)[static_cast<std::size_t>(j)].assign(samples_, 0.0);
    }
  }
  const Chain& chain = model.chain();
  CartesianTask sweep = task;
  sweep.followPathOnly();  // the path's own poses, not a soft start from the zero state fed below
  sweep.reset();
  JointReference ref;
  const double T = task.period_s();
  const auto substeps = std::max<long>(1, std::lround(params_.sample_period_s / T));
  long cycle = 0;
  for (std::size_t k = 0; k < samples_; ++k) {
    // The task differentiates its IK: step it at its own period up to the sample time.
    const long target = static_cast<long>(k) * substeps;
    for (; cycle <= target; ++cycle) {
      sweep.update(static_cast<double>(cycle) * T, kNoJoints, JointVec::Zero(), JointVec::Zero(), ref);
    }
    JointVec tau_req;
    inverseDynamics(chain, ref.q_rad, ref.qd_rad_s, ref.qdd_rad_s2, tau_req);
    JointMat M;
    massMatrix(chain, ref.q_rad, M);
    Jacobian6 J;
    flangeJacobian(chain, ref.q_rad, J);
    for (int j = 0; j < kNumJoints; ++j) {
      const auto jj = static_cast<std::size_t>(j);
      // 1. The active joints' position Jacobian (3 x 5): its smallest singular value.
      Eigen::Matrix<double, 3, kNumJoints - 1> Jp;
      for (int a = 0, c = 0; a < kNumJoints; ++a) {
        if (a != j) Jp.col(c++) = J.block<3, 1>(0, a);
      }
      // sigma_min = sqrt(lambda_min(Jp Jp^T)) (a 3 x 3 symmetric eigenproblem).
      const Mat3 JJt = Jp * Jp.transpose();
      const double lambda_min = Eigen::SelfAdjointEigenSolver<Mat3>(JJt, Eigen::EigenvaluesOnly).eigenvalues()(0);
      sigma_min_[jj][k] = std::sqrt(std::max(0.0, lambda_min));
      // 2.-3. Theorem 1 along the path: the passive joint's unsupported torque makes it drift.
      const double drift = tau_req[j] / M(j, j);
      drift_[jj][k] = std::abs(drift);
      double worst = 0.0;
      for (int a = 0; a < kNumJoints; ++a) {
        if (a == j) continue;
        const double tau_a = tau_req[a] - M(a, j) * drift;
        worst = std::max(worst, std::abs(tau_a) / model.model().limits[static_cast<std::size_t>(a)].torque_max_Nm);
      }
      torque_fraction_[jj][k] = worst;
      // 4. How much the flange moves per radian of the passive joint.
      jp_norm_max_[jj][k] = J.block<3, 1>(0, j).norm();
      q_[jj][k] = ref.q_rad[j];
    }
  }
  // Suffix aggregates: entry k = worst over k..end.
  for (int j = 0; j < kNumJoints; ++j) {
    const auto jj = static_cast<std::size_t>(j);
    q_max_[jj] = q_[jj];
    q_min_[jj] = q_[jj];
    for (std::size_t k = samples_ - 1; k-- > 0;) {
      sigma_min_[jj][k] = std::min(sigma_min_[jj][k], sigma_min_[jj][k + 1]);
      torque_fraction_[jj][k] = std::max(torque_fraction_[jj][k], torque_fraction_[jj][k + 1]);
      drift_[jj][k] = std::max(drift_[jj][k], drift_[jj][k + 1]);
      jp_norm_max_[jj][k] = std::max(jp_norm_max_[jj][k], jp_norm_max_[jj][k + 1]);
      q_max_[jj][k] = std::max(q_max_[jj][k], q_max_[jj][k + 1]);
      q_min_[jj][k] = std::min(q_min_[jj][k], q_min_[jj][k + 1]);
    }
  }
}

std::size_t TaskFeasibility::index(double t_s) const noexcept {
  if (!(t_s > 0.0)) return 0;
  // The sample at or before t: the suffix from there covers the whole remaining path.
  const double k = std::floor(t_s / params_.sample_period_s);
  return k >= static_cast<double>(samples_ - 1) ? samples_ - 1 : static_cast<std::size_t>(k);
}

FeasibilityMargins TaskFeasibility::margins(int joint, double t_s) const noexcept {
  FeasibilityMargins m;
  if (joint < 0 || joint >= kNumJoints) return m;
  const auto j = static_cast<std::size_t>(joint);
  const std::size_t k = index(t_s);
  m.sigma_min_m = sigma_min_[j][k];
  m.torque_fraction = torque_fraction_[j][k];
  m.passive_drift_rad_s2 = drift_[j][k];
  const double travel = std::max(q_max_[j][k] - q_[j][k], q_[j][k] - q_min_[j][k]);
  m.passive_effect_m = jp_norm_max_[j][k] * travel;
  return m;
}

bool TaskFeasibility::feasible(JointMask passive, double t_s, InfeasibleReason* why) const noexcept {
  InfeasibleReason r = InfeasibleReason::kNone;
  if (maskCount(passive) > 1) {
    r = InfeasibleReason::kTooManyPassive;
  } else {
    for (int j = 0; j < kNumJoints && r == InfeasibleReason::kNone; ++j) {
      if (!inMask(passive, j)) continue;
      const FeasibilityMargins m = margins(j, t_s);
      if (m.sigma_min_m < params_.min_sigma_m) {
        r = InfeasibleReason::kRank;
      } else if (m.torque_fraction > params_.max_torque_fraction) {
        r = InfeasibleReason::kTorque;
      } else if (m.passive_drift_rad_s2 > params_.max_passive_drift_rad_s2) {
        r = InfeasibleReason::kPassiveLoad;
      } else if (m.passive_effect_m > params_.max_passive_effect_m) {
        r = InfeasibleReason::kPassiveTravel;
      }
    }
  }
  if (why != nullptr) *why = r;
  return r == InfeasibleReason::kNone;
}

}  // namespace tdvdc::fw
