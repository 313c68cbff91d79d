// The stability margin of the time-delay estimate (docs/controller.md "Stability margin").
//
// TDE closes the loop through e_TDE(k) = (I - M(q)^-1 Mbar) e_TDE(k-1) + ..., so the sufficient
// condition (docs/derivations.md §6) is that I - M^-1 Mbar is a contraction. For symmetric
// positive definite M (the true inertia, rotor included) and Mbar = gamma M_nom, the eigenvalues
// lambda_i of M^-1 Mbar are real and positive (the generalised eigenvalues of (Mbar, M)), and in
// the M-weighted norm ||x||_M = sqrt(x^T M x)
//     ||I - M^-1 Mbar||_M = max_i |1 - lambda_i|,
// which is < 1 exactly when 0 < Mbar < 2 M (Loewner order). The margin is 1 minus that norm, the
// worst over the poses and over the true arms the model-error box allows. The Euclidean 2-norm is
// reported beside it (it depends on the joint units and is larger; the condition holds in any
// induced norm, so the M-norm is the sharper, coordinate-free statement).
//
// Set-up code: allocates, not for the real-time path.
#pragma once

#include <cstdint>
#include <vector>

#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::fw {

// How far the true arm may be from the nominal model, as relative errors (0.25 = +-25 %): every
// link mass (its inertia about the CoM scales with it), every CoM offset (the vector scales) and
// every rotor inertia, each link drawn independently.
struct InertiaErrorBox {
  double link_mass_rel = 0.25;
  double com_rel = 0.25;
  double rotor_inertia_rel = 0.25;
};
void validate(const InertiaErrorBox& box);  // each in [0, 0.9); throws std::invalid_argument

struct TdeMargin {
  double gamma = 0.0;
  double lambda_min = 0.0;     // smallest eigenvalue of M^-1 Mbar seen (Mbar = gamma M_nom)
  double lambda_max = 0.0;     // largest
  double norm_M = 0.0;         // worst max_i |1 - lambda_i| (the M-weighted norm)
  double norm_2 = 0.0;         // worst Euclidean ||I - M^-1 Mbar||_2
  double margin = 0.0;         // 1 - norm_M: > 0 meets the condition
  double gamma_max = 0.0;      // the largest gamma with norm_M < 1 everywhere: 2 gamma / lambda_max
  int worst_pose = -1;         // index into the poses of the worst norm_M
  int arms = 0;                // true arms evaluated (1 for a given plant)
};

// Against one known true arm (the simulated plant): M from `plant`, Mbar = gamma M(`nominal`).
TdeMargin tdeMarginAgainst(const RobotModel& nominal, const RobotModel& plant, double gamma,
                           const std::vector<JointVec>& poses_rad);

// Against every true arm in `box` around the nominal: the 2^3 arms with every link at the same
// corner of the box (mass, CoM, rotor each at -/+), then `random_arms` drawn per link, uniformly
// in the box, from `seed` (reproducible). The worst over all of them and all poses.
TdeMargin tdeMarginInBox(const RobotModel& nominal, double gamma, const std::vector<JointVec>& poses_rad,
                         const InertiaErrorBox& box, int random_arms = 64, std::uint64_t seed = 1);

// The nominal model with its inertias perturbed: link i's mass and CoM-inertia times
// (1 + mass_rel[i]), its CoM times (1 + com_rel[i]), its rotor inertia times (1 + rotor_rel[i]).
RobotModel perturbedInertias(const RobotModel& nominal, const JointVec& mass_rel, const JointVec& com_rel,
                             const JointVec& rotor_rel);

// The fully actuated joint path of `task` (a copy: the task's own state is untouched), sampled
// every `step_s` from t = 0 to `duration_s` inclusive: the poses the margin is checked at.
std::vector<JointVec> pathPoses(CartesianTask task, double duration_s, double step_s = 0.01);

}  // namespace tdvdc::fw
