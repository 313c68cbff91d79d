#include "runner.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/control_cycle.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/fault_monitor.hpp"
#include "tdvdc/firmware/filters.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
#include "flight_recorder_writer.hpp"

namespace tdvdc::app {

namespace {

bool isDead(sim::FaultKind k) {
  return k == sim::FaultKind::kActuatorDeadReported || k == sim::FaultKind::kActuatorDeadSilent;
}

}  // namespace

std::unique_ptr<fw::Controller> makeController(const config::Scenario& s, const std::string& name) {
  const auto& c = s.controllers;
  if (name == "td_vdc" && c.td_vdc) return std::make_unique<fw::TdVdcController>(s.nominal_model, *c.td_vdc);
  if (name == "smc_pflc" && c.smc_pflc) return std::make_unique<fw::SmcPflcController>(s.nominal_model, *c.smc_pflc);
  if (name == "ctc" && c.ctc) return std::make_unique<fw::ComputedTorqueController>(s.nominal_model, *c.ctc);
  if (name == "pd_g" && c.pd_g) return std::make_unique<fw::PdGravityController>(s.nominal_model, *c.pd_g);
  throw std::invalid_argument("scenario " + s.name + " does not list controller '" + name + "'");
}

RunResult runController(const config::Scenario& s, const std::string& name, int record_every, const std::string& flight_dir) {
  RunResult result;
  result.controller = name;
  RunMetrics& m = result.metrics;
  const auto wall0 = std::chrono::steady_clock::now();

  std::unique_ptr<fw::Controller> ctl = makeController(s, name);
  sim::SimulatedDrives drives(s.plant_model, s.sim);
  const fw::CubicPath path = config::scenarioPath(s);
  fw::CartesianTask task(s.nominal_model, path, s.flange_orientation_W, s.ik_branch_guess_rad, s.task);
  const fw::Chain plant_chain = fw::makeChain(s.plant_model);
  const double T = s.period_s;
  const auto steps = static_cast<long>(std::llround(s.duration_s / T));

  // known_instant: the controller learns of a dead actuator at the instant it dies (control.md
  // §13.5; other fault kinds are not acted on). monitor: the fault monitor detects, the mode
  // machine reacts (underactuated, or a safe stop) after the feasibility check.
  const bool use_monitor = s.fault_handling == "monitor";
  std::vector<std::pair<long, int>> switches;  // (cycle, joint index), known_instant only
  for (const sim::FaultSpec& f : s.sim.faults) {
    const long c = f.at_cycle >= 0 ? static_cast<long>(f.at_cycle) : static_cast<long>(std::ceil(f.at_s / T - 1e-9));
    if (!isDead(f.kind) && !use_monitor) continue;
    if (!use_monitor) switches.emplace_back(c, f.joint - 1);
    if (m.fault_time_s < 0.0 || static_cast<double>(c) * T < m.fault_time_s) m.fault_time_s = static_cast<double>(c) * T;
  }
  std::unique_ptr<fw::FaultMonitor> monitor;
  std::unique_ptr<fw::ModeMachine> modes;
  std::unique_ptr<fw::TaskFeasibility> feasibility;
  if (use_monitor) {
    fw::MonitorParams monitor_params = s.monitor;
    monitor_params.period_s = T;
    monitor_params.torque_feedback_delay_cycles = s.sim.transport_delay_cycles;
    monitor_params.actuator_effectiveness = monitor_params.actuator_effectiveness || s.detector_d;
    monitor = std::make_unique<fw::FaultMonitor>(monitor_params);
    fw::ModeParams mode_params = s.modes;
    mode_params.period_s = T;
    modes = std::make_unique<fw::ModeMachine>(mode_params);
    feasibility = std::make_unique<fw::TaskFeasibility>(s.nominal_model, task, s.duration_s, s.feasibility);
  }
  fw::ControlCycleParams cycle_params;
  cycle_params.period_s = T;
  cycle_params.velocity_filter_hz = s.velocity_filter_hz;
  std::unique_ptr<fw::FlightRecorder> recorder;
  std::unique_ptr<FlightRecorderWriter> writer;
  if (use_monitor && !flight_dir.empty()) {
    recorder = std::make_unique<fw::FlightRecorder>(static_cast<std::size_t>(std::llround(2.5 / T)));
    writer = std::make_unique<FlightRecorderWriter>(*recorder, flight_dir);
  }
  fw::ControlCycle cycle(*ctl, task, monitor.get(), modes.get(), feasibility.get(), recorder.get(), cycle_params);
  const long fault_cycle = m.fault_time_s < 0.0 ? steps : static_cast<long>(std::llround(m.fault_time_s / T));

  const fw::JointVec q0 = task.startJoints() + s.initial_offset_rad;
  hal::BusFeedback fb;
  drives.reset(q0, fw::JointVec::Zero(), fb);
  fw::DriveSamples samples;
  for (std::size_t j = 0; j < 6; ++j) samples[j] = hal::toDriveSample(fb.drive[j]);
  cycle.reset(samples);

  std::vector<double> cart_err_norm(static_cast<std::size_t>(steps), 0.0);
  std::vector<double> active_err(static_cast<std::size_t>(steps), 0.0);
  std::vector<double> max_speed(static_cast<std::size_t>(steps), 0.0);  // max_j |qd_true,j| after the cycle
  std::array<double, 3> sum_sq{};
  double post_sq = 0.0;
  long post_n = 0;
  fw::JointVec q_at_fault = fw::JointVec::Zero();  // each joint's position when it became passive
  fw::JointMask passive = fw::kNoJoints;
  fw::CycleCommands commands;
  hal::BusCommands cmd;
  long stop_cycle = -1;
  fw::Vec3 p_at_stop = fw::Vec3::Zero();
  const std::size_t rows = static_cast<std::size_t>(steps / record_every + 1);
  RunSeries& ser = result.series;
  ser.t_s.reserve(rows);
  long k = 0;
  for (; k < steps; ++k) {
    const double t = static_cast<double>(k) * T;
    for (std::size_t j = 0; j < 6; ++j) samples[j] = hal::toDriveSample(fb.drive[j]);
    for (const auto& [c, joint] : switches) {
      if (c == k) cycle.forcePassive(static_cast<fw::JointMask>(1u << joint));
    }
    cycle.step(samples, t, T, commands);
    const fw::JointReference& ref = cycle.reference();
    const fw::ControlOutput& out = cycle.controlOutput();
    const fw::JointMask newly = static_cast<fw::JointMask>(cycle.passive() & ~passive);
    passive = cycle.passive();
    for (int j = 0; j < 6; ++j) {
      if (fw::inMask(newly, j)) q_at_fault[j] = drives.plant().position()[j];
    }
    if (use_monitor) {
      const fw::FaultEvent& first = cycle.firstFault();
      if (first.code != fw::FaultCode::kNone && m.detected_at_s < 0.0) {
        m.detected_at_s = t;
        m.detected_code = fw::faultName(first.code);
        m.detected_joint = first.joint + 1;
      }
      m.final_mode = fw::modeName(cycle.mode());
      m.min_probe_ratio = std::min(m.min_probe_ratio, cycle.monitorOutput().probe_ratio.minCoeff());
      m.max_probe_boost = std::max(m.max_probe_boost, cycle.monitorOutput().probe_boost.maxCoeff());
      if (cycle.decision().safe_stop_started) {
        stop_cycle = k;
        m.stop_started_at_s = t;
        m.stop_cause = fw::faultName(cycle.decision().cause);
        if (cycle.decision().cause == fw::FaultCode::kTaskInfeasible) m.infeasible_reason = fw::reasonName(cycle.infeasibleReason());
      }
    }

    // Ground truth at time t (before this period is integrated).
    const fw::JointVec q_true = drives.plant().position();
    const fw::Vec3 p_true = fw::flangePose(plant_chain, q_true).translation();
    if (k == stop_cycle) p_at_stop = p_true;
    const fw::Vec3 e_cart = task.desired().p_W_m - p_true;
    for (int a = 0; a < 3; ++a) sum_sq[static_cast<std::size_t>(a)] += e_cart[a] * e_cart[a];
    cart_err_norm[static_cast<std::size_t>(k)] = e_cart.norm();
    if (stop_cycle >= 0) m.max_drift_after_stop_m = std::max(m.max_drift_after_stop_m, (p_true - p_at_stop).norm());
    double worst = 0.0;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      if (fw::inMask(passive, j)) {
        m.max_passive_excursion_rad = std::max(m.max_passive_excursion_rad, std::abs(q_true[j] - q_at_fault[j]));
      } else {
        worst = std::max(worst, std::abs(ref.q_rad[j] - q_true[j]));
      }
      m.peak_torque_Nm[static_cast<std::size_t>(j)] =
          std::max(m.peak_torque_Nm[static_cast<std::size_t>(j)], std::abs(commands.tau_Nm[j]));
    }
    active_err[static_cast<std::size_t>(k)] = worst;
    if (k >= fault_cycle && stop_cycle < 0) {
      // Tracking after the fault (a stopped arm is judged by its stop, not against the path).
      m.max_active_err_after_fault_rad = std::max(m.max_active_err_after_fault_rad, worst);
      post_sq += e_cart.squaredNorm();
      ++post_n;
      m.post_fault_cart_max_m = std::max(m.post_fault_cart_max_m, e_cart.norm());
    }
    if (out.saturated != fw::kNoJoints) m.within_torque_limits = false;
    m.max_passive_required_torque_Nm = std::max(m.max_passive_required_torque_Nm, out.passive_required_torque_max_Nm);
    if (k % record_every == 0) {
      ser.t_s.push_back(t);
      ser.p_desired_m.push_back({task.desired().p_W_m.x(), task.desired().p_W_m.y(), task.desired().p_W_m.z()});
      ser.p_actual_m.push_back({p_true.x(), p_true.y(), p_true.z()});
      std::array<double, 6> e{}, qa{}, tau{};
      for (int j = 0; j < 6; ++j) {
        // A passive joint's error is against its original (fully actuated) path: how far the
        // zero dynamics take it; the task's reference for it is just its measured position.
        const double q_ref = fw::inMask(passive, j) ? task.nominal().q_rad[j] : ref.q_rad[j];
        e[static_cast<std::size_t>(j)] = q_ref - q_true[j];
        qa[static_cast<std::size_t>(j)] = q_true[j];
        tau[static_cast<std::size_t>(j)] = commands.tau_Nm[j];
      }
      ser.joint_err_rad.push_back(e);
      ser.q_rad.push_back(qa);
      ser.tau_Nm.push_back(tau);
      ser.passive_mask.push_back(passive);
    }

    for (int j = 0; j < fw::kNumJoints; ++j) {
      cmd.drive[static_cast<std::size_t>(j)] = {commands.tau_Nm[j], fw::inMask(commands.enable, j), false,
                                                fw::inMask(commands.brake, j)};
    }
    drives.cycle(cmd, fb);
    // Diverged: the state blew up, or a joint runs away at more than 5x its speed limit (a real
    // arm would have tripped its protective stop long before), or the flange is 1 m off its
    // path (off its stop position once stopping).
    const double off_m = stop_cycle >= 0 ? m.max_drift_after_stop_m : e_cart.norm();
    bool runaway = off_m > 1.0;
    const fw::JointVec qd_true = drives.plant().velocity();
    max_speed[static_cast<std::size_t>(k)] = qd_true.cwiseAbs().maxCoeff();
    for (int j = 0; j < fw::kNumJoints; ++j) {
      runaway = runaway || std::abs(qd_true[j]) > 5.0 * s.plant_model.limits[static_cast<std::size_t>(j)].velocity_max_rad_s;
    }
    if (!drives.plant().finite() || !out.tau_required_Nm.allFinite() || runaway) {
      m.finite = false;
      m.diverged_at_s = t + T;  // the state that gave it away is the one at the end of this period
      ++k;
      break;
    }
  }
  const long n = k;
  // known_instant has no mode machine: its mode follows from the passive set.
  if (!use_monitor) m.final_mode = fw::modeName(passive == fw::kNoJoints ? fw::Mode::kFullyActuated : fw::Mode::kUnderactuated);
  for (int a = 0; a < 3; ++a) m.rmse_m[static_cast<std::size_t>(a)] = std::sqrt(sum_sq[static_cast<std::size_t>(a)] / std::max(1L, n));
  m.post_fault_cart_rmse_m = post_n > 0 ? std::sqrt(post_sq / static_cast<double>(post_n)) : 0.0;
  // No post-fault window (no fault, a fault after the end, or a divergence before it): nothing
  // to score (NaN: null in results.json), rather than a 0 that reads as perfect.
  const bool diverged_before_fault = !m.finite && n <= fault_cycle;
  if (fault_cycle >= n) {
    m.post_fault_cart_rmse_m = std::numeric_limits<double>::quiet_NaN();
    m.post_fault_cart_max_m = std::numeric_limits<double>::quiet_NaN();
    m.max_active_err_after_fault_rad = std::numeric_limits<double>::quiet_NaN();
  }
  // t_c: the first instant after which |e| stays below 2 % of |e(0)| until the fault. A run
  // that starts on the path has t_c = 0; one that never settles is judged over the whole run.
  const long window = std::min(n, fault_cycle);
  const double e0 = n > 0 ? cart_err_norm[0] : 0.0;
  long last_above = -1;
  if (e0 > 1e-12) {
    for (long i = 0; i < window; ++i) {
      if (cart_err_norm[static_cast<std::size_t>(i)] > 0.02 * e0) last_above = i;
    }
  }
  // A run that diverged before the fault (or without one) never settled, whatever its error was.
  m.converged = !diverged_before_fault && (last_above + 1 < window || e0 <= 1e-12);
  // Not settled: t_c_s is the end of the window it was judged over (the fault, or the divergence).
  m.t_c_s = static_cast<double>(m.converged ? last_above + 1 : window) * T;
  const long tc_cycle = m.converged ? last_above + 1 : 0;
  for (long i = tc_cycle; i < n; ++i) {
    m.max_active_err_after_tc_rad = std::max(m.max_active_err_after_tc_rad, active_err[static_cast<std::size_t>(i)]);
  }
  if (writer) {
    // A fault in the last flight_post_trigger_records cycles leaves its freeze pending: complete
    // it with the aftermath recorded so far; stop() still writes a recorder frozen by then.
    recorder->completePendingFreeze();
    writer->stop();
    if (!writer->lastError().empty()) throw std::runtime_error("flight recorder: " + writer->lastError());
    for (const auto& f : writer->files()) m.flight_files.push_back(f.string());
  }
  // The arm is at rest from the first cycle after which every joint stays slower than
  // kRestSpeed until the end of the run.
  if (stop_cycle >= 0 && m.finite) {
    constexpr double kRestSpeed_rad_s = 0.01;
    long rest = n;
    for (long i = n - 1; i >= stop_cycle && max_speed[static_cast<std::size_t>(i)] < kRestSpeed_rad_s; --i) rest = i;
    if (rest < n) m.stopped_at_s = static_cast<double>(rest + 1) * T;
  }
  m.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

}  // namespace tdvdc::app
