#include "tdvdc/sim_hal/sim_drives.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace tdvdc::sim {

namespace {

hal::DriveCommand disabledCommand() { return hal::DriveCommand{0.0, false, false, false}; }
// What a drive does when its link times out (its own heartbeat-consumer reaction): torque off,
// brake on.
hal::DriveCommand linkLostCommand() { return hal::DriveCommand{0.0, false, false, true}; }

}  // namespace

fw::JointVec disturbanceTorque(Disturbance disturbance, double t_s) noexcept {
  fw::JointVec tau = fw::JointVec::Zero();
  if (disturbance == Disturbance::kPaperEq33) {
    tau[0] = std::exp(-5.0 * t_s) * std::sin(2.0 * t_s);
    tau[1] = std::cos(2.0 * t_s);
    tau[2] = std::cos(2.0 * t_s);
  }
  return tau;
}

SimulatedDrives::SimulatedDrives(const fw::RobotModel& plant_model, const SimOptions& options)
    : options_(options), rng_(options.noise_seed) {
  validate(options_);
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    torque_max_Nm_[k] = plant_model.limits[k].torque_max_Nm;
    base_friction_[k] = plant_model.drives[k];
  }
  for (const FaultSpec& f : options_.faults) fault_start_cycle_.push_back(faultStartCycle(f, options_.period_s));
  brake_delay_cycles_ = static_cast<int>(std::llround(options_.brake_engage_delay_s / options_.period_s));
  MjcfOptions mjcf;
  mjcf.timestep_s = options_.period_s / options_.substeps;
  mjcf.integrator = options_.integrator;
  mjcf.joint_friction = options_.joint_friction;
  mjcf.friction_smoothing_rad_s = options_.friction_smoothing_rad_s;
  mjcf.payload = options_.payload;
  plant_ = std::make_unique<MujocoPlant>(plant_model, mjcf);
  fault_active_.assign(options_.faults.size(), false);
  delay_line_.assign(static_cast<std::size_t>(options_.transport_delay_cycles) + 1, hal::BusCommands{});
  hal::BusFeedback unused;
  reset(fw::JointVec::Zero(), fw::JointVec::Zero(), unused);
}

void SimulatedDrives::reset(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s,
                            hal::BusFeedback& feedback) {
  plant_->reset(q_rad, qd_rad_s);
  truth_ = {};
  std::fill(fault_active_.begin(), fault_active_.end(), false);
  for (auto& c : delay_line_) c.drive.fill(disabledCommand());
  last_received_.fill(disabledCommand());
  silent_cycles_.fill(0);
  fault_latched_.fill(false);
  latched_code_.fill(hal::emcy::kMotorCommutation);
  prev_fault_reset_.fill(false);
  brake_request_cycles_.fill(0);
  enabled_.fill(false);
  bus_off_ = false;
  bus_off_raised_ = false;
  event_count_ = 0;
  believed_torque_Nm_.fill(0.0);
  rng_.seed(options_.noise_seed);
  unit_normal_.reset();
  published_ = {};
  cycle_ = 0;
  disturbance_Nm_.setZero();
  // Restore the friction a "frictionless" fault of a previous run may have removed.
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    plant_->setJointFriction(j, options_.joint_friction ? base_friction_[k].coulomb_friction_Nm : 0.0,
                             options_.joint_friction ? base_friction_[k].viscous_friction_Nms_per_rad : 0.0);
  }
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    reading_rad_[k] = encoderReading(q_rad[j]);
    // So that an encoder-differentiated first sample reports the initial velocity, not 0.
    prev_reading_rad_[k] = reading_rad_[k] - qd_rad_s[j] * options_.period_s;
  }
  sample(feedback);
}

double SimulatedDrives::encoderReading(double q_rad) noexcept {
  if (options_.encoder_counts_per_rev == 0) return q_rad;
  const double rad_per_count = 2.0 * std::numbers::pi / options_.encoder_counts_per_rev;
  double counts = q_rad / rad_per_count;
  if (options_.encoder_noise_counts > 0.0) counts += options_.encoder_noise_counts * unit_normal_(rng_);
  return std::round(counts) * rad_per_count;
}

void SimulatedDrives::activateFaults() noexcept {
  for (std::size_t f = 0; f < options_.faults.size(); ++f) {
    const FaultSpec& spec = options_.faults[f];
    if (fault_active_[f] || static_cast<std::int64_t>(cycle_) < fault_start_cycle_[f]) continue;
    fault_active_[f] = true;
    const auto k = static_cast<std::size_t>(spec.joint - 1);
    DriveTruth& t = truth_[k];
    switch (spec.kind) {
      case FaultKind::kActuatorDeadReported:
        t.actuator_dead = true;
        t.reports_fault = true;
        fault_latched_[k] = true;
        latched_code_[k] = hal::emcy::kMotorCommutation;
        break;
      case FaultKind::kActuatorDeadSilent: t.actuator_dead = true; break;
      case FaultKind::kDriveSilent: t.silent = true; break;
      case FaultKind::kEncoderFrozen: t.encoder_frozen = true; break;
      case FaultKind::kTorqueCapped: t.torque_fraction = spec.torque_fraction; break;
      case FaultKind::kDriveTrip:
        fault_latched_[k] = true;
        latched_code_[k] = hal::emcy::kMotorCommutation;
        break;
      case FaultKind::kEmcy:
        fault_latched_[k] = true;
        latched_code_[k] = spec.error_code;
        break;
      case FaultKind::kHeartbeatStop:
      case FaultKind::kLinkDown:
      case FaultKind::kDriveReset: break;  // bus-level: the CAN drive server acts on them
      case FaultKind::kDriveNotEnabled: t.refuses_enable = true; break;
      case FaultKind::kBusOff:
        bus_off_ = true;
        for (DriveTruth& d : truth_) d.silent = true;  // each drive loses its link
        break;
    }
    if (spec.frictionless) plant_->setJointFriction(spec.joint - 1, 0.0, 0.0);
  }
}

hal::CycleStatus SimulatedDrives::cycle(const hal::BusCommands& commands,
                                        hal::BusFeedback& feedback) noexcept {
  activateFaults();
  const std::size_t ring = delay_line_.size();
  delay_line_[cycle_ % ring] = commands;
  const hal::BusCommands& effective = delay_line_[(cycle_ + 1) % ring];

  fw::JointVec tau_Nm;
  bool any_silent = false;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    DriveTruth& t = truth_[k];
    hal::DriveCommand cmd;
    if (t.silent) {
      // The link is down: the drive holds what it last received until its own timeout.
      any_silent = true;
      ++silent_cycles_[k];
      cmd = silent_cycles_[k] <= options_.drive_silent_timeout_cycles ? last_received_[k]
                                                                       : linkLostCommand();
    } else {
      cmd = effective.drive[k];
      last_received_[k] = cmd;
      silent_cycles_[k] = 0;
    }
    if (cmd.fault_reset && !prev_fault_reset_[k] && !(t.actuator_dead && t.reports_fault)) {
      fault_latched_[k] = false;  // a dead power stage faults again at once
    }
    prev_fault_reset_[k] = cmd.fault_reset;
    enabled_[k] = cmd.enable && !fault_latched_[k] && !t.refuses_enable;
    // The holding brake bites brake_engage_delay_s after it is asked for, releases at once.
    brake_request_cycles_[k] = cmd.brake ? brake_request_cycles_[k] + 1 : 0;
    const bool bite = cmd.brake && brake_request_cycles_[k] > brake_delay_cycles_;
    if (bite != t.braked) plant_->setBrake(j, bite ? options_.brake_torque_fraction * torque_max_Nm_[k] : 0.0);
    t.braked = bite;
    double tau = enabled_[k] && std::isfinite(cmd.torque_Nm) ? cmd.torque_Nm : 0.0;
    if (options_.torque_quantum_Nm > 0.0) {
      tau = std::round(tau / options_.torque_quantum_Nm) * options_.torque_quantum_Nm;
    }
    tau = std::clamp(tau, -torque_max_Nm_[k], torque_max_Nm_[k]);
    believed_torque_Nm_[k] = tau;  // what the drive's current loop thinks it produces
    if (t.actuator_dead) tau = 0.0;
    tau *= t.torque_fraction;
    t.delivered_torque_Nm = tau;
    tau_Nm[j] = tau;
  }
  const std::int64_t plant_start_ns = plant_clock_ != nullptr ? plant_clock_->now_ns() : 0;
  for (int s = 0; s < options_.substeps; ++s) {
    const fw::JointVec d = disturbanceTorque(options_.disturbance, plant_->time_s());
    if (s == 0) disturbance_Nm_ = d;
    plant_->step(tau_Nm + d);
  }
  if (plant_clock_ != nullptr) plant_step_ns_ = plant_clock_->now_ns() - plant_start_ns;
  ++cycle_;
  sample(feedback);
  if (bus_off_) {
    if (!bus_off_raised_) {
      // Raised in the cycle that found it (cycle_ counts cycle() calls, as the masters do).
      bus_off_raised_ = true;
      for (int j = 0; j < fw::kNumJoints && event_count_ < fw::kNumJoints; ++j) {
        events_[static_cast<std::size_t>(event_count_++)] = {fw::FaultCode::kBusOff, j, cycle_};
      }
    }
    return hal::CycleStatus::kPartial;
  }
  return any_silent ? hal::CycleStatus::kPartial : hal::CycleStatus::kOk;
}

void SimulatedDrives::sample(hal::BusFeedback& feedback) noexcept {
  const fw::JointVec q = plant_->position();
  const fw::JointVec qd = plant_->velocity();
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const DriveTruth& t = truth_[k];
    hal::DriveFeedback& out = published_[k];
    if (t.silent) {
      out.sample_age_s += options_.period_s;  // nothing new arrives: the old sample ages
      continue;
    }
    if (!t.encoder_frozen) reading_rad_[k] = encoderReading(q[j]);
    out.position_rad = reading_rad_[k];
    if (t.encoder_frozen) {
      out.velocity_rad_s = 0.0;
    } else if (options_.velocity_from_encoder) {
      out.velocity_rad_s = (reading_rad_[k] - prev_reading_rad_[k]) / options_.period_s;
    } else {
      out.velocity_rad_s = qd[j];
    }
    prev_reading_rad_[k] = reading_rad_[k];
    out.torque_valid = options_.torque_feedback;
    if (!options_.torque_feedback) {
      out.torque_Nm = 0.0;
    } else if (t.actuator_dead) {
      out.torque_Nm = t.reports_fault ? 0.0 : believed_torque_Nm_[k];
    } else {
      out.torque_Nm = t.delivered_torque_Nm;
    }
    if (fault_latched_[k]) {
      out.statusword = hal::statusword::kStateFault;
      out.error_code = latched_code_[k];
    } else {
      out.statusword = enabled_[k] ? hal::statusword::kStateOperationEnabled
                                   : hal::statusword::kStateSwitchOnDisabled;
      out.error_code = hal::emcy::kNoError;
    }
    ++out.sequence;
    out.sample_age_s = 0.0;
  }
  feedback.drive = published_;
  feedback.cycle = cycle_;
  feedback.time_s = static_cast<double>(cycle_) * options_.period_s;
}

int SimulatedDrives::takeEvents(fw::FaultEvent* out, int capacity) noexcept {
  const int n = std::min(capacity, event_count_);
  for (int i = 0; i < n; ++i) out[i] = events_[static_cast<std::size_t>(i)];
  for (int i = n; i < event_count_; ++i) events_[static_cast<std::size_t>(i - n)] = events_[static_cast<std::size_t>(i)];
  event_count_ -= n;
  return n;
}

}  // namespace tdvdc::sim
