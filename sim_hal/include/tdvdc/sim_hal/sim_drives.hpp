// Simulated joint drives on the MuJoCo plant, behind the drive-level HAL interface. Each drive
// models what a CiA 402 cyclic-synchronous-torque drive shows its master: a torque set-point and
// enable in; encoder position, velocity, measured torque, statusword, error code and sample
// freshness out; plus the injected faults and the sensing/actuation realism of SimOptions.
#pragma once

#include <array>
#include <memory>
#include <random>

#include "tdvdc/firmware/executive.hpp"
#include "tdvdc/hal/drive_bus.hpp"
#include "tdvdc/sim_hal/plant.hpp"
#include "tdvdc/sim_hal/sim_options.hpp"

namespace tdvdc::sim {

// What each drive is doing to its joint right now (ground truth, for tests and results).
struct DriveTruth {
  bool actuator_dead = false;
  bool reports_fault = false;
  bool silent = false;
  bool encoder_frozen = false;
  bool refuses_enable = false;       // stays out of operation enabled whatever it is commanded
  double torque_fraction = 1.0;      // < 1 while torque-capped
  bool braked = false;               // the holding brake acts on the joint
  double delivered_torque_Nm = 0.0;  // what the actuator put into the joint over the last period
};

class SimulatedDrives final : public hal::DriveBus {
 public:
  // Validates the options (std::invalid_argument on bad ones, e.g. a fault on joint 7).
  SimulatedDrives(const fw::RobotModel& plant_model, const SimOptions& options);

  // Puts the plant at time 0 in the given state, clears all drive state, and fills `feedback`
  // with the first sample (drives disabled).
  void reset(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s, hal::BusFeedback& feedback);
  // Set-up: the state start() puts the plant in (zero until set).
  void setInitialState(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s) noexcept {
    initial_q_rad_ = q_rad;
    initial_qd_rad_s_ = qd_rad_s;
  }
  [[nodiscard]] const fw::JointVec& initialPosition() const noexcept { return initial_q_rad_; }
  // reset() at the initial state.
  void start(hal::BusFeedback& first) override { reset(initial_q_rad_, initial_qd_rad_s_, first); }

  [[nodiscard]] int numDrives() const noexcept override { return fw::kNumJoints; }
  [[nodiscard]] double periodSeconds() const noexcept override { return options_.period_s; }
  [[nodiscard]] int commandLatencyCycles() const noexcept override { return options_.transport_delay_cycles; }
  // Duration of the last cycle()'s plant integration on the plant-step clock [ns]; 0 when not timed.
  [[nodiscard]] std::int64_t simulationStep_ns() const noexcept override { return plant_step_ns_; }
  // A simulated bus-off (fault kind bus_off) is kPartial, every drive silent, and bus_off (0x106)
  // on every joint once per outage (takeEvents), as the CAN master and the in-process codec bus
  // read it: the same code on every path (docs/socketcan.md, "Faults the master finds").
  hal::CycleStatus cycle(const hal::BusCommands& commands, hal::BusFeedback& feedback) noexcept override;
  int takeEvents(fw::FaultEvent* out, int capacity) noexcept override;
  // The simulated bus is off (fault kind bus_off active): the drive side sends the error frame.
  [[nodiscard]] bool busOff() const noexcept { return bus_off_; }

  [[nodiscard]] const MujocoPlant& plant() const noexcept { return *plant_; }
  [[nodiscard]] const std::array<DriveTruth, fw::kNumJoints>& truth() const noexcept { return truth_; }
  [[nodiscard]] const fw::JointVec& disturbance_Nm() const noexcept { return disturbance_Nm_; }
  [[nodiscard]] const SimOptions& options() const noexcept { return options_; }
  [[nodiscard]] std::uint64_t cycleCount() const noexcept { return cycle_; }

  // Times the plant integration inside cycle() on `clock` (null: not timed, the default), so a
  // caller can report its own cycle without the plant, on its own clock (a SimClock gives 0).
  // Set-up only; the clock must outlive the drives or be unset.
  void setPlantStepClock(fw::MonotonicClock* clock) noexcept { plant_clock_ = clock; }

 private:
  void activateFaults() noexcept;
  void sample(hal::BusFeedback& feedback) noexcept;
  double encoderReading(double q_rad) noexcept;

  SimOptions options_;
  fw::JointVec initial_q_rad_ = fw::JointVec::Zero();
  fw::JointVec initial_qd_rad_s_ = fw::JointVec::Zero();
  std::array<double, fw::kNumJoints> torque_max_Nm_{};
  std::unique_ptr<MujocoPlant> plant_;
  std::array<DriveTruth, fw::kNumJoints> truth_{};
  std::array<fw::JointDrive, fw::kNumJoints> base_friction_{};
  std::vector<bool> fault_active_;               // one per scheduled fault
  std::vector<std::int64_t> fault_start_cycle_;  // first cycle each fault is active

  // Command pipeline: ring of the last transport_delay_cycles + 1 command sets.
  std::vector<hal::BusCommands> delay_line_;
  std::array<hal::DriveCommand, fw::kNumJoints> last_received_{};
  std::array<int, fw::kNumJoints> silent_cycles_{};
  std::array<bool, fw::kNumJoints> fault_latched_{};
  std::array<std::uint16_t, fw::kNumJoints> latched_code_{};  // the EMCY code of the latched fault
  std::array<bool, fw::kNumJoints> prev_fault_reset_{};
  std::array<bool, fw::kNumJoints> enabled_{};
  bool bus_off_ = false;
  bool bus_off_raised_ = false;  // this outage's bus_off events queued
  std::array<fw::FaultEvent, fw::kNumJoints> events_{};
  int event_count_ = 0;
  std::array<int, fw::kNumJoints> brake_request_cycles_{};
  int brake_delay_cycles_ = 0;
  std::array<double, fw::kNumJoints> believed_torque_Nm_{};
  std::array<hal::DriveFeedback, fw::kNumJoints> published_{};  // last sample of each drive

  // Sensing state.
  std::array<double, fw::kNumJoints> reading_rad_{};
  std::array<double, fw::kNumJoints> prev_reading_rad_{};
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_normal_{0.0, 1.0};

  fw::JointVec disturbance_Nm_ = fw::JointVec::Zero();
  std::uint64_t cycle_ = 0;
  fw::MonotonicClock* plant_clock_ = nullptr;
  std::int64_t plant_step_ns_ = 0;
};

// tau_d(t) of the chosen disturbance.
fw::JointVec disturbanceTorque(Disturbance disturbance, double t_s) noexcept;

}  // namespace tdvdc::sim
