#include "tde_margin_check.hpp"

#include <cstdio>

#include "firmware_loop.hpp"

namespace tdvdc::app {

TdeMarginCheck checkTdeMargin(const config::Scenario& s) {
  TdeMarginCheck c;
  if (!s.firmware.controllers.td_vdc) return c;
  c.applies = true;
  const double gamma = s.firmware.controllers.td_vdc->gamma;
  const fw::ControlModel model(s.firmware.nominal_model, 1.0);
  const std::vector<fw::JointVec> poses = fw::pathPoses(scenarioTask(s, model), s.experiment.duration_s, 0.05);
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
