// The set-up checks of TD-VDC: its gamma against the TDE condition (docs/controller.md "Stability
// margin"): the margin of fw::tdeMarginInBox for the configured nominal model at its path's poses,
// and, in simulation, fw::tdeMarginAgainst the plant. Warnings, not refusals: the condition is
// sufficient, not necessary (docs/derivations.md §6).
#pragma once

#include <string>
#include <vector>

#include "config/scenario_file.hpp"
#include "tdvdc/firmware/tde_margin.hpp"

namespace tdvdc::app {

// The model error the documented margin is against: +-25 % on every link mass, CoM and rotor
// inertia (the robustness family's nominal errors).
inline constexpr double kMarginBoxRel = 0.25;

struct TdeMarginCheck {
  bool applies = false;  // the scenario lists td_vdc
  fw::TdeMargin box;     // against the +-25 % box around the nominal
  fw::TdeMargin plant;   // against the simulated plant
  std::vector<std::string> warnings;  // one per margin below 0, naming gamma and the limit
  // The joint-side gain each joint gets (kj capped per joint by fw::kjCapRule_Nms_per_rad at the
  // path's start, as the assembly does), and a note naming the joints where the cap binds.
  fw::JointVec joint_gains_Nms_per_rad = fw::JointVec::Zero();
  std::vector<std::string> notes;
};

// Poses every 0.05 s along the path, 8 corner arms and 24 random ones (seed 1): about 0.3 s.
// Also resolves TD-VDC's joint-side gains (notes).
TdeMarginCheck checkTdeMargin(const config::Scenario& s);

}  // namespace tdvdc::app
