#include "tde_margin_check.hpp"

#include <algorithm>
#include <cstdio>

#include "firmware_loop.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/firmware/tdvdc.hpp"

namespace tdvdc::app {

TdeMarginCheck checkTdeMargin(const config::Scenario& s) {
  TdeMarginCheck c;
  if (!s.firmware.controllers.td_vdc) return c;
  c.applies = true;
  const double gamma = s.firmware.controllers.td_vdc->gamma;
  const fw::ControlModel model(s.firmware.nominal_model, 1.0);
  const fw::CartesianTask task = scenarioTask(s, model);
  {
    // The joint-side gain rule, as fw::FirmwareAssembly applies it.
    fw::JointMat mass_kgm2;
    fw::massMatrix(model.chain(), task.startJoints(), mass_kgm2);
    const fw::JointVec cap = fw::kjCapRule_Nms_per_rad(mass_kgm2, s.firmware.period_s);
    const double kj = s.firmware.controllers.td_vdc->kj_Nms_per_rad;
    std::string capped;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      c.joint_gains_Nms_per_rad[j] = std::min(kj, cap[j]);
      if (cap[j] < kj) {
        char one[80];
        std::snprintf(one, sizeof one, "%sjoint %d to %.3g", capped.empty() ? "" : ", ", j + 1, cap[j]);
        capped += one;
      }
    }
    if (!capped.empty()) {
      char gain[64];
      std::snprintf(gain, sizeof gain, "%.4g", kj);
      char rule[32];
      std::snprintf(rule, sizeof rule, "%.2g", fw::kJointLoopGainMax);
      c.notes.push_back("note: " + s.source_path + ": controllers.td_vdc.kj_Nms_per_rad = " + gain + " is capped at " +
                        capped + " N m s/rad (" + rule +
                        " J_j / period_s, docs/controller.md \"The joint-side gain\")");
    }
  }
  const std::vector<fw::JointVec> poses = fw::pathPoses(task, s.experiment.duration_s, 0.05);
  fw::InertiaErrorBox box;
  box.link_mass_rel = box.com_rel = box.rotor_inertia_rel = kMarginBoxRel;
  c.box = fw::tdeMarginInBox(s.firmware.nominal_model, gamma, poses, box, 24, 1);
  c.plant = fw::tdeMarginAgainst(s.firmware.nominal_model, s.plant.model, gamma, poses);
  char line[400];
  if (c.box.margin < 0.0) {
    std::snprintf(line, sizeof line,
                  "warning: %s: controllers.td_vdc.gamma = %.4g leaves no TDE margin against +-25 %% inertia errors "
                  "(margin %.3f, worst eigenvalue of M^-1 Mbar %.3f over %d arms x %zu path poses); gamma <= %.3f keeps "
                  "it (docs/controller.md \"Stability margin\")",
                  s.source_path.c_str(), gamma, c.box.margin, c.box.lambda_max, c.box.arms, poses.size(), c.box.gamma_max);
    c.warnings.emplace_back(line);
  }
  if (c.plant.margin < 0.0) {
    std::snprintf(line, sizeof line,
                  "warning: %s: controllers.td_vdc.gamma = %.4g breaks the TDE condition against the simulated plant "
                  "%s (margin %.3f, eigenvalues of M^-1 Mbar in [%.3f, %.3f]); gamma <= %.3f meets it",
                  s.source_path.c_str(), gamma, s.plant.model_path.c_str(), c.plant.margin, c.plant.lambda_min,
                  c.plant.lambda_max, c.plant.gamma_max);
    c.warnings.emplace_back(line);
  }
  return c;
}

}  // namespace tdvdc::app
