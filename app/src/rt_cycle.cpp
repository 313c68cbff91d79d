#include "rt_cycle.hpp"

#include <algorithm>
#include <limits>

#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace tdvdc::app {

namespace {

std::uint32_t toU32(std::int64_t ns) noexcept {
  return static_cast<std::uint32_t>(std::clamp<std::int64_t>(ns, 0, std::numeric_limits<std::uint32_t>::max()));
}

std::int32_t toI32(std::int64_t ns) noexcept {
  return static_cast<std::int32_t>(
      std::clamp<std::int64_t>(ns, std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::max()));
}

}  // namespace

RtCycle::RtCycle(fw::ControlCycle& control, const fw::Controller& controller, hal::DriveBus& bus,
                 fw::MonotonicClock& clock, fw::TelemetryRing* ring, const sim::SimulatedDrives* plant)
    : control_(control),
      tdvdc_(dynamic_cast<const fw::TdVdcController*>(&controller)),
      bus_(bus),
      clock_(clock),
      ring_(ring),
      plant_(plant) {}

void RtCycle::start(const hal::BusFeedback& first) noexcept {
  feedback_ = first;
  for (std::size_t j = 0; j < fw::kNumJoints; ++j) samples_[j] = hal::toDriveSample(feedback_.drive[j]);
  control_.reset(samples_);
  have_t0_ = false;
}

void RtCycle::keepWakeupLatencies(std::int64_t* buffer, std::size_t n) noexcept {
  latency_buffer_ = buffer;
  latency_capacity_ = buffer != nullptr ? n : 0;
}

void RtCycle::noteFault(const fw::FaultEvent& e, double t_s) noexcept {
  ++faults_raised_;
  if (faults_kept_ < kMaxFaultsKept) faults_[static_cast<std::size_t>(faults_kept_++)] = RtFault{e, t_s};
}

void RtCycle::cycle(const fw::CycleTiming& timing) noexcept {
  // read
  for (std::size_t j = 0; j < fw::kNumJoints; ++j) samples_[j] = hal::toDriveSample(feedback_.drive[j]);
  timing.mark(fw::Stage::kRead);

  // estimate: controller time from the first wake-up, dt the measured wake-to-wake period.
  if (!have_t0_) {
    t0_ns_ = timing.wake_ns;
    have_t0_ = true;
  }
  const double t_s = static_cast<double>(timing.wake_ns - t0_ns_) * 1e-9;
  control_.estimate(samples_, t_s, timing.period_measured_s);
  timing.mark(fw::Stage::kEstimate);

  // control
  control_.control();
  timing.mark(fw::Stage::kControl);

  // monitor
  const fw::FaultEvent overrun_fault{fw::FaultCode::kConsecutiveOverruns, -1, timing.cycle};
  const int extra = timing.consecutive_overruns_fault ? 1 : 0;
  control_.monitor(commands_, &overrun_fault, extra);
  const fw::MonitorOutput& mo = control_.monitorOutput();
  for (int i = 0; i < mo.count; ++i) noteFault(mo.events[static_cast<std::size_t>(i)], t_s);
  if (extra != 0) noteFault(overrun_fault, t_s);
  const fw::ModeDecision& decision = control_.decision();
  if (decision.safe_stop_started && safe_stop_cycle_ == kNever) {
    safe_stop_cycle_ = timing.cycle;
    safe_stop_cause_ = decision.cause;
  }
  const auto mode_index = static_cast<std::size_t>(decision.mode);
  if (mode_index < mode_cycles_.size()) ++mode_cycles_[mode_index];
  timing.mark(fw::Stage::kMonitor);

  // write
  const bool off = drives_off_.load(std::memory_order_acquire);
  if (off && drives_off_cycle_ == kNever) drives_off_cycle_ = timing.cycle;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    hal::DriveCommand& d = bus_commands_.drive[static_cast<std::size_t>(j)];
    if (off) {
      d = hal::DriveCommand{0.0, false, false, true};
      commands_.tau_Nm[j] = 0.0;
    } else {
      d = hal::DriveCommand{commands_.tau_Nm[j], fw::inMask(commands_.enable, j), false, fw::inMask(commands_.brake, j)};
    }
  }
  bus_status_ = bus_.cycle(bus_commands_, feedback_);
  timing.mark(fw::Stage::kWrite);
  const std::int64_t plant_ns = plant_ != nullptr ? plant_->lastPlantStep_ns() : 0;
  const fw::StageStamper* st = timing.stamper;
  const std::int64_t write_end_ns = st != nullptr ? st->lastMark_ns() : clock_.now_ns();
  plant_step_.add(plant_ns);
  write_excl_plant_.add((st != nullptr ? st->duration_ns(fw::Stage::kWrite) : 0) - plant_ns);

  // telemetry publish
  if (ring_ != nullptr) {
    fw::CycleRecord& c = record_.cycle;
    c.cycle = timing.cycle;
    c.t_s = t_s;
    c.q_rad = control_.q();
    c.qd_rad_s = control_.qd();
    c.q_ref_rad = control_.reference().q_rad;
    c.tau_cmd_Nm = commands_.tau_Nm;
    for (int j = 0; j < fw::kNumJoints; ++j) c.tau_meas_Nm[j] = samples_[static_cast<std::size_t>(j)].torque_Nm;
    if (tdvdc_ != nullptr) c.tde_estimate_Nm = tdvdc_->tdeEstimate_Nm();
    c.detector_signal = mo.torque_residual_Nm.cwiseMax(mo.effectiveness_Nm);  // as the flight recorder
    c.mode = static_cast<std::uint8_t>(decision.mode);
    c.passive = control_.passive();
    const fw::FaultEvent& first = control_.firstFault();
    c.fault_code = static_cast<std::uint16_t>(first.code);
    c.fault_joint = static_cast<std::uint8_t>(first.joint + 1);
    for (std::size_t s = 0; s < fw::kNumStages; ++s) {
      record_.stage_ns[s] = st != nullptr ? toU32(st->duration_ns(static_cast<fw::Stage>(s))) : 0;
    }
    record_.cycle_ns = toU32(write_end_ns - timing.wake_ns);
    record_.wakeup_latency_ns = toI32(timing.wakeup_latency_ns);
    record_.period_measured_s = timing.period_measured_s;
    // Known up to the publish: the executive's own overrun test also counts the publish (~0.1 us).
    record_.overrun = write_end_ns > timing.next_deadline_ns ? 1 : 0;
    ring_->tryPush(record_);
  }
  if (timing.cycle < latency_capacity_) latency_buffer_[timing.cycle] = timing.wakeup_latency_ns;
  cycle_excl_plant_.add(clock_.now_ns() - timing.wake_ns - plant_ns);
}

}  // namespace tdvdc::app
