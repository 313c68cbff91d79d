// `tdvdc demo`: the simulated arm holding a pose under gravity with a PD + gravity-compensation
// loop, while a joint's actuator dies (joint 5 by default). It shows the simulated drives and the
// fault injection at work, without fault handling; the main job is `tdvdc scenario`.
#include "demo.hpp"

#include <cmath>
#include <cstdio>

#include "config/model_file.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace tdvdc::app {

int runDemo(const DemoOptions& o) {
  const fw::RobotModel plant_model = config::loadRobotModel(o.plant_model_path);
  const fw::RobotModel nominal_model = config::loadRobotModel(o.nominal_model_path);
  const fw::Chain nominal = fw::makeChain(nominal_model);

  sim::SimOptions sim_options = o.realistic ? sim::SimOptions::realistic() : sim::SimOptions::ideal();
  sim_options.disturbance = sim::Disturbance::kPaperEq33;
  sim::FaultSpec fault;
  fault.joint = o.fault_joint;
  fault.kind = sim::FaultKind::kActuatorDeadReported;
  fault.at_s = o.fault_time_s;
  sim_options.faults.push_back(fault);
  sim::SimulatedDrives drives(plant_model, sim_options);

  // A pose with the wrist out of line, so that gravity loads joint 5.
  fw::JointVec q_hold;
  q_hold << 0.0, -1.2, 1.6, 0.3, -0.8, 0.0;
  hal::BusFeedback fb;
  drives.reset(q_hold, fw::JointVec::Zero(), fb);

  fw::JointVec kp, kd;
  kp << 4000, 4000, 2000, 400, 400, 50;
  kd << 200, 200, 100, 10, 10, 1;
  const int fj = o.fault_joint - 1;
  const Eigen::Isometry3d T_start = drives.plant().flangePose();
  fw::JointVec g_hold;
  fw::gravityTorques(nominal, q_hold, g_hold);
  std::printf("tdvdc demo: plant '%s', nominal model '%s', %s sensing, disturbance (33)\n",
              plant_model.name.c_str(), nominal_model.name.c_str(), o.realistic ? "realistic" : "ideal");
  std::printf("holding q = [%.2f %.2f %.2f %.2f %.2f %.2f] rad with PD + nominal gravity; nominal g(q) ="
              " [%.2f %.2f %.2f %.2f %.2f %.2f] N m\n",
              q_hold[0], q_hold[1], q_hold[2], q_hold[3], q_hold[4], q_hold[5], g_hold[0], g_hold[1],
              g_hold[2], g_hold[3], g_hold[4], g_hold[5]);
  std::printf("joint %d's actuator dies at t = %.3f s (drive reports it)\n\n", o.fault_joint, o.fault_time_s);
  std::printf("%8s %14s %14s %14s %10s\n", "t [s]", "max|e| others", "e joint [rad]", "flange [mm]", "drive");

  const auto steps = static_cast<long>(std::llround(o.duration_s / drives.periodSeconds()));
  const long print_every = std::max(1L, static_cast<long>(std::llround(0.25 / drives.periodSeconds())));
  std::uint16_t last_sw = fb.drive[static_cast<std::size_t>(fj)].statusword;
  double max_excursion = 0.0, max_flange_mm = 0.0, max_others = 0.0;
  hal::BusCommands cmd;
  for (long k = 0; k <= steps; ++k) {
    fw::JointVec q, qd;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      q[j] = fb.drive[static_cast<std::size_t>(j)].position_rad;
      qd[j] = fb.drive[static_cast<std::size_t>(j)].velocity_rad_s;
    }
    const fw::JointVec e = q_hold - q;
    const double flange_mm = 1e3 * (drives.plant().flangePose().translation() - T_start.translation()).norm();
    double others = 0.0;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      if (j != fj) others = std::max(others, std::abs(e[j]));
    }
    max_excursion = std::max(max_excursion, std::abs(e[fj]));
    max_flange_mm = std::max(max_flange_mm, flange_mm);
    max_others = std::max(max_others, others);
    const std::uint16_t sw = fb.drive[static_cast<std::size_t>(fj)].statusword;
    if (sw != last_sw) {
      std::printf("%8.4f  drive %d statusword 0x%04X -> 0x%04X%s, EMCY 0x%04X\n", fb.time_s, o.fault_joint,
                  last_sw, sw, hal::statusword::isFault(sw) ? " (FAULT)" : "",
                  fb.drive[static_cast<std::size_t>(fj)].error_code);
      last_sw = sw;
    }
    if (k % print_every == 0) {
      std::printf("%8.3f %14.3e %14.3e %14.3f %10s\n", fb.time_s, others, e[fj], flange_mm,
                  hal::statusword::isFault(sw) ? "FAULT" : (hal::statusword::isOperationEnabled(sw) ? "enabled" : "off"));
    }
    if (k == steps) break;
    fw::JointVec g;
    fw::gravityTorques(nominal, q, g);
    const fw::JointVec tau = g + kp.cwiseProduct(e) - kd.cwiseProduct(qd);
    for (int j = 0; j < fw::kNumJoints; ++j) cmd.drive[static_cast<std::size_t>(j)] = {tau[j], true, false};
    drives.cycle(cmd, fb);
  }
  const bool finite = drives.plant().finite();
  std::printf("\nsummary: plant state %s; joint %d swung up to %.3f rad from its hold position; other joints"
              " within %.2e rad; flange moved up to %.1f mm.\n",
              finite ? "finite" : "NOT FINITE", o.fault_joint, max_excursion, max_others, max_flange_mm);
  std::printf("PD + gravity compensation does not know joint %d is passive: the TD-VDC underactuated mode"
              " (tdvdc scenario) is what keeps the flange on its path.\n", o.fault_joint);
  return finite ? 0 : 1;
}

}  // namespace tdvdc::app
