// The real-time cycle of `tdvdc run`: the fw::CycleWork the executive runs every period, over the
// firmware's loop (hal::ControlLoop). Per cycle, each stage marked for the executive's per-stage
// timing:
//   read      ControlLoop::read: the newest hal::BusFeedback -> fw::DriveSamples, the bus's status
//             -> fault events
//   estimate  ControlLoop::estimate, with the MEASURED elapsed period as dt (the TDE's delay)
//   control   ControlLoop::control
//   monitor   ControlLoop::monitor; the executive's K-consecutive-overruns report enters as a
//             FaultEvent{kConsecutiveOverruns, -1, cycle}, a stop asked of the program
//             (requestStop, e.g. from SIGTERM) as FaultEvent{kStopRequested, -1, cycle}: a
//             controlled stop, latched at rest with every drive handed to its brake and
//             disabled (stopDone); once the watchdog has tripped (below)
//             every drive gets zero torque, disable and brake
//   write     ControlLoop::write: hal::DriveBus::cycle(commands, feedback)
//   then the telemetry publish: the cycle's fw::CycleRecord (ControlCycle::record) with the stage
//   times, into the ring, tryPush, never waiting.
// The publish comes after the write so that the command is not delayed by telemetry and the
// record carries the whole cycle's stage times (TelemetryRecord::cycle_ns is wake-up to end of
// write); the executive's whole-cycle figure (wake-up to return) includes the publish.
//
// The watchdog (hal::WatchdogThread, another thread) calls trip(), which only sets an atomic
// flag; the monitor stage obeys it. The bus is touched by the real-time thread alone, never
// concurrently (the simulated drives are not thread-safe, nor is a CAN socket shared this way).
// In-process that is enough: the simulated plant advances only inside write, so a stalled cycle
// stalls the plant too. On a real CAN bus a stalled thread cannot send anything; there the
// drives' own heartbeat consumer (CiA 301 consumer heartbeat time) disables them and applies the
// brake from their side.
//
// Real-time contract: cycle() and trip() are noexcept, allocation-, lock- and I/O-free apart
// from the bus exchange and the clock. The constructor and start() are set-up.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "tdvdc/firmware/control_cycle.hpp"
#include "tdvdc/firmware/executive.hpp"
#include "tdvdc/firmware/telemetry.hpp"
#include "tdvdc/hal/control_loop.hpp"

namespace tdvdc::app {

// A confirmed fault as the run saw it.
struct RtFault {
  fw::FaultEvent event;
  double t_s = 0.0;  // controller time of the cycle that confirmed it
};

inline constexpr std::uint64_t kNever = ~std::uint64_t{0};

class RtCycle final : public fw::CycleWork, public fw::WatchdogAction {
 public:
  static constexpr int kMaxFaultsKept = 16;
  static_assert(std::atomic<bool>::is_always_lock_free, "requestStop is called from a signal handler");

  // All references must outlive the cycle; the loop has been started. `ring` may be null (no
  // telemetry). The bus's simulationStep_ns (the in-process plant, timed on `clock`) lets the
  // cycle report its time without the plant integration; 0 on a real bus.
  RtCycle(hal::ControlLoop& loop, fw::MonotonicClock& clock, fw::TelemetryRing* ring);

  // Set-up: the next cycle is controller time 0.
  void start() noexcept { have_t0_ = false; }
  // Set-up, optional: keep cycle k's raw wake-up latency in buffer[k] for k < n (benchmarks).
  void keepWakeupLatencies(std::int64_t* buffer, std::size_t n) noexcept;

  void cycle(const fw::CycleTiming& timing) noexcept override;
  // The watchdog's action, from its thread: from the next monitor stage on, every drive gets
  // zero torque, disable and brake, latched (recovery is an operator's restart).
  void trip() noexcept override { drives_off_.store(true, std::memory_order_release); }
  // From any thread or a signal handler (a lock-free atomic store): bring the arm to a controlled
  // stop as the mode machine's safe stop does; stopDone() once it is latched at rest and every
  // drive has handed over to its brake and is disabled.
  void requestStop() noexcept { stop_requested_.store(true, std::memory_order_release); }
  [[nodiscard]] bool stopRequested() const noexcept { return stop_requested_.load(std::memory_order_acquire); }
  [[nodiscard]] bool stopDone() const noexcept { return stop_done_.load(std::memory_order_acquire); }
  [[nodiscard]] std::uint64_t stopRaisedCycle() const noexcept { return stop_raised_cycle_; }  // kNever: none

  // Off-cycle accessors (read after the run, or from the RT thread).
  [[nodiscard]] bool drivesOff() const noexcept { return drives_off_.load(std::memory_order_acquire); }
  [[nodiscard]] std::uint64_t drivesOffSinceCycle() const noexcept { return drives_off_cycle_; }
  [[nodiscard]] const fw::TimingStats& plantStep() const noexcept { return plant_step_; }
  [[nodiscard]] const fw::TimingStats& writeExclPlant() const noexcept { return write_excl_plant_; }
  // Wake-up to the end of the publish, minus the plant integration.
  [[nodiscard]] const fw::TimingStats& cycleExclPlant() const noexcept { return cycle_excl_plant_; }
  [[nodiscard]] const std::array<std::uint64_t, 4>& modeCycles() const noexcept { return mode_cycles_; }  // by fw::Mode
  [[nodiscard]] const std::array<RtFault, kMaxFaultsKept>& faults() const noexcept { return faults_; }
  [[nodiscard]] int faultsKept() const noexcept { return faults_kept_; }
  [[nodiscard]] std::uint64_t faultsRaised() const noexcept { return faults_raised_; }
  [[nodiscard]] std::uint64_t safeStopCycle() const noexcept { return safe_stop_cycle_; }  // kNever: none
  [[nodiscard]] fw::FaultCode safeStopCause() const noexcept { return safe_stop_cause_; }
  [[nodiscard]] const fw::ControlCycle& control() const noexcept { return loop_.controlCycle(); }

 private:
  void noteFault(const fw::FaultEvent& e, double t_s) noexcept;

  hal::ControlLoop& loop_;
  fw::MonotonicClock& clock_;
  fw::TelemetryRing* ring_;

  fw::TelemetryRecord record_;
  bool have_t0_ = false;
  std::int64_t t0_ns_ = 0;  // the first wake-up: controller time 0

  std::atomic<bool> drives_off_{false};  // written by the watchdog's thread, read by the monitor stage
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> stop_done_{false};
  std::uint64_t stop_raised_cycle_ = kNever;
  std::uint64_t drives_off_cycle_ = kNever;
  std::int64_t* latency_buffer_ = nullptr;
  std::size_t latency_capacity_ = 0;

  fw::TimingStats plant_step_;
  fw::TimingStats write_excl_plant_;
  fw::TimingStats cycle_excl_plant_;
  std::array<std::uint64_t, 4> mode_cycles_{};
  std::array<RtFault, kMaxFaultsKept> faults_{};
  int faults_kept_ = 0;
  std::uint64_t faults_raised_ = 0;
  std::uint64_t safe_stop_cycle_ = kNever;
  fw::FaultCode safe_stop_cause_ = fw::FaultCode::kNone;
};

}  // namespace tdvdc::app
