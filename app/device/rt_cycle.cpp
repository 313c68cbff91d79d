#include "rt_cycle.hpp"

#include <algorithm>
#include <limits>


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

RtCycle::RtCycle(hal::ControlLoop& loop, fw::MonotonicClock& clock, fw::TelemetryRing* ring)
    : loop_(loop), clock_(clock), ring_(ring) {}

void RtCycle::keepWakeupLatencies(std::int64_t* buffer, std::size_t n) noexcept {
  latency_buffer_ = buffer;
  latency_capacity_ = buffer != nullptr ? n : 0;
}

void RtCycle::noteFault(const fw::FaultEvent& e, double t_s) noexcept {
  ++faults_raised_;
  if (faults_kept_ < kMaxFaultsKept) faults_[static_cast<std::size_t>(faults_kept_++)] = RtFault{e, t_s};
}

void RtCycle::cycle(const fw::CycleTiming& timing) noexcept {
  loop_.read();
  timing.mark(fw::Stage::kRead);

  // estimate: controller time from the first wake-up, dt the measured wake-to-wake period.
  if (!have_t0_) {
    t0_ns_ = timing.wake_ns;
    have_t0_ = true;
  }
  const double t_s = static_cast<double>(timing.wake_ns - t0_ns_) * 1e-9;
  loop_.estimate(t_s, timing.period_measured_s);
  timing.mark(fw::Stage::kEstimate);

  loop_.control();
  timing.mark(fw::Stage::kControl);

  // The executive's own faults, where they are found: K consecutive overruns, and a stop asked of
  // the program (raised once, in the first cycle after the request).
  std::array<fw::FaultEvent, 2> own{};
  int extra = 0;
  if (timing.consecutive_overruns_fault) own[static_cast<std::size_t>(extra++)] = {fw::FaultCode::kConsecutiveOverruns, -1, timing.cycle};
  if (stop_requested_.load(std::memory_order_acquire) && stop_raised_cycle_ == kNever) {
    stop_raised_cycle_ = timing.cycle;
    own[static_cast<std::size_t>(extra++)] = {fw::FaultCode::kStopRequested, -1, timing.cycle};
  }
  const bool off = drives_off_.load(std::memory_order_acquire);
  if (off && drives_off_cycle_ == kNever) drives_off_cycle_ = timing.cycle;
  loop_.monitor(own.data(), extra, off);
  const fw::ControlCycle& control = loop_.controlCycle();
  for (int i = 0; i < loop_.busEventCount(); ++i) noteFault(loop_.busEvent(i), t_s);
  const fw::MonitorOutput& mo = control.monitorOutput();
  for (int i = 0; i < mo.count; ++i) noteFault(mo.events[static_cast<std::size_t>(i)], t_s);
  for (int i = 0; i < extra; ++i) noteFault(own[static_cast<std::size_t>(i)], t_s);
  const fw::ModeDecision& decision = control.decision();
  if (decision.safe_stop_started && safe_stop_cycle_ == kNever) {
    safe_stop_cycle_ = timing.cycle;
    safe_stop_cause_ = decision.cause;
  }
  // Done once latched and every brake has taken over from its drive (all drives disabled).
  if (stop_raised_cycle_ != kNever && decision.mode == fw::Mode::kLatched && decision.enable == fw::kNoJoints) {
    stop_done_.store(true, std::memory_order_release);
  }
  const auto mode_index = static_cast<std::size_t>(decision.mode);
  if (mode_index < mode_cycles_.size()) ++mode_cycles_[mode_index];
  timing.mark(fw::Stage::kMonitor);

  loop_.write();
  timing.mark(fw::Stage::kWrite);
  const std::int64_t plant_ns = loop_.bus().simulationStep_ns();
  const fw::StageStamper* st = timing.stamper;
  const std::int64_t write_end_ns = st != nullptr ? st->lastMark_ns() : clock_.now_ns();
  plant_step_.add(plant_ns);
  write_excl_plant_.add((st != nullptr ? st->duration_ns(fw::Stage::kWrite) : 0) - plant_ns);

  // telemetry publish
  if (ring_ != nullptr) {
    record_.cycle = control.record();
    record_.cycle.cycle = timing.cycle;  // the executive's count (the same as the cycle's from the start)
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
