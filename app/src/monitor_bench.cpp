#include "monitor_bench.hpp"

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "tdvdc/firmware/control_cycle.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace tdvdc::app {

namespace {

using Clock = std::chrono::steady_clock;

double percentile_us(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

// Per-cycle step times [us]; *switch_us gets the time of the cycle whose mode changed.
std::vector<double> timeSteps(const config::Scenario& s, bool with_monitor, long cycles, double* switch_us) {
  fw::TdVdcController ctl(s.nominal_model, *s.controllers.td_vdc);
  sim::SimulatedDrives drives(s.plant_model, s.sim);
  const fw::CubicPath path = config::scenarioPath(s);
  fw::CartesianTask task(s.nominal_model, path, s.flange_orientation_W, s.ik_branch_guess_rad, s.task);
  std::unique_ptr<fw::FaultMonitor> monitor;
  std::unique_ptr<fw::ModeMachine> modes;
  std::unique_ptr<fw::TaskFeasibility> feasibility;
  if (with_monitor) {
    fw::MonitorParams mp = s.monitor;
    mp.period_s = s.period_s;
    mp.actuator_effectiveness = true;  // every detector, the probe included
    mp.torque_feedback_delay_cycles = s.sim.transport_delay_cycles;
    monitor = std::make_unique<fw::FaultMonitor>(mp);
    fw::ModeParams mo = s.modes;
    mo.period_s = s.period_s;
    modes = std::make_unique<fw::ModeMachine>(mo);
    feasibility = std::make_unique<fw::TaskFeasibility>(s.nominal_model, task, s.duration_s, s.feasibility);
  }
  fw::ControlCycleParams cp;
  cp.period_s = s.period_s;
  cp.velocity_filter_hz = s.velocity_filter_hz;
  fw::ControlCycle cycle(ctl, task, monitor.get(), modes.get(), feasibility.get(), nullptr, cp);
  hal::BusFeedback fb;
  drives.reset(task.startJoints() + s.initial_offset_rad, fw::JointVec::Zero(), fb);
  fw::DriveSamples samples;
  for (std::size_t j = 0; j < 6; ++j) samples[j] = hal::toDriveSample(fb.drive[j]);
  cycle.reset(samples);
  std::vector<double> us;
  us.reserve(static_cast<std::size_t>(cycles));
  fw::CycleCommands cmd;
  hal::BusCommands bc;
  const long steps = std::min(cycles, static_cast<long>(s.duration_s / s.period_s));
  for (long k = 0; k < steps; ++k) {
    for (std::size_t j = 0; j < 6; ++j) samples[j] = hal::toDriveSample(fb.drive[j]);
    const auto t0 = Clock::now();
    cycle.step(samples, static_cast<double>(k) * s.period_s, s.period_s, cmd);
    const double dt = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
    us.push_back(dt);
    if (with_monitor && cycle.decision().mode_changed && switch_us != nullptr) *switch_us = std::max(*switch_us, dt);
    for (int j = 0; j < 6; ++j) {
      bc.drive[static_cast<std::size_t>(j)] = {cmd.tau_Nm[j], fw::inMask(cmd.enable, j), false, fw::inMask(cmd.brake, j)};
    }
    drives.cycle(bc, fb);
  }
  return us;
}

}  // namespace

MonitorOverhead measureMonitorOverhead(const config::Scenario& scenario, long cycles) {
  MonitorOverhead o;
  // The same fault-free run both ways (both fully actuated); the switch from a run with the fault.
  config::Scenario clean = scenario;
  clean.sim.faults.clear();
  const std::vector<double> without = timeSteps(clean, false, cycles, nullptr);
  const std::vector<double> with = timeSteps(clean, true, cycles, nullptr);
  timeSteps(scenario, true, cycles, &o.switch_cycle_us);
  o.cycles = static_cast<long>(with.size());
  o.step_without_us_median = percentile_us(without, 0.5);
  o.step_with_us_median = percentile_us(with, 0.5);
  o.step_with_us_p99 = percentile_us(with, 0.99);
  o.added_us_median = o.step_with_us_median - o.step_without_us_median;
  return o;
}

}  // namespace tdvdc::app
