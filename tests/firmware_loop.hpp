// The whole firmware cycle on the in-process simulated drives, set up once, stepped cycle by
// cycle: the paper's path (paper_ur10_j5_detect), TD-VDC in its real-time setting, every
// detector with d's probe, the mode machine, the feasibility lookup and the flight recorder;
// joint 5 dead at cycle 5000 (underactuated), joint 6 at 15 000 (safe stop, then latched). The
// tests that prove the real-time path allocates nothing and makes no system call share it.
#pragma once

#include <memory>

#include "config/scenario_file.hpp"
#include "tdvdc/firmware/control_cycle.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
#include "test_support.hpp"

namespace tdvdc::test {

struct FirmwareLoop {
  config::Scenario s = withTwoDeadWrists(config::loadScenario(kDataDir + "/scenarios/paper_ur10_j5_detect.yaml"));
  fw::TdVdcController ctl{s.nominal_model, realTime(*s.controllers.td_vdc)};
  sim::SimulatedDrives drives{s.plant_model, s.sim};
  fw::CubicPath path = config::scenarioPath(s);
  fw::CartesianTask task{s.nominal_model, path, s.flange_orientation_W, s.ik_branch_guess_rad, s.task};
  fw::FaultMonitor monitor{withProbe()};
  fw::ModeMachine modes{fw::ModeParams{}};
  fw::TaskFeasibility feasibility{s.nominal_model, task, s.duration_s, s.feasibility};
  fw::FlightRecorder recorder{25000};
  fw::ControlCycle cycle{ctl, task, &monitor, &modes, &feasibility, &recorder, fw::ControlCycleParams{}};
  hal::BusFeedback fb;
  fw::DriveSamples samples{};
  fw::CycleCommands cmd;
  hal::BusCommands bc;
  long k = 0;

  FirmwareLoop() {
    drives.reset(task.startJoints(), fw::JointVec::Zero(), fb);
    for (std::size_t j = 0; j < 6; ++j) samples[j] = hal::toDriveSample(fb.drive[j]);
    cycle.reset(samples);
  }

  // One cycle: feedback in, the firmware's cycle, commands out through the simulated bus.
  void step() noexcept {
    for (std::size_t j = 0; j < 6; ++j) samples[j] = hal::toDriveSample(fb.drive[j]);
    cycle.step(samples, 1e-4 * static_cast<double>(k), 1e-4, cmd);
    for (int j = 0; j < 6; ++j) {
      bc.drive[static_cast<std::size_t>(j)] = {cmd.tau_Nm[j], fw::inMask(cmd.enable, j), false, fw::inMask(cmd.brake, j)};
    }
    drives.cycle(bc, fb);
    ++k;
  }

  static config::Scenario withTwoDeadWrists(config::Scenario s) {
    s.sim.faults.clear();
    for (int joint : {5, 6}) {
      sim::FaultSpec f;
      f.joint = joint;
      f.kind = sim::FaultKind::kActuatorDeadReported;
      f.at_cycle = joint == 5 ? 5000 : 15000;
      s.sim.faults.push_back(f);
    }
    return s;
  }
  static fw::TdVdcParams realTime(fw::TdVdcParams p) {
    p.verify_theorem1 = false;  // the real-time path's setting (tdvdc run)
    return p;
  }
  static fw::MonitorParams withProbe() {
    fw::MonitorParams mp;
    mp.actuator_effectiveness = true;
    return mp;
  }
};

}  // namespace tdvdc::test
