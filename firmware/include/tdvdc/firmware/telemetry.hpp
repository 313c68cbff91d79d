// Telemetry: what the real-time thread publishes every control cycle (one TelemetryRecord into a
// TelemetryRing, never blocking; docs/telemetry.md). The non-real-time logger that drains the
// ring and writes CSV / tdlog files is app/device/telemetry_log.hpp.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "tdvdc/firmware/flight_recorder.hpp"
#include "tdvdc/firmware/spsc_ring.hpp"

namespace tdvdc::fw {

// The timed stages of one control cycle, in execution order.
enum class Stage : std::uint8_t { kRead, kEstimate, kControl, kMonitor, kWrite };
inline constexpr std::size_t kNumStages = 5;

// "read", "estimate", "control", "monitor", "write" ("?" for an out-of-range value).
constexpr const char* stageName(Stage s) noexcept {
  switch (s) {
    case Stage::kRead: return "read";
    case Stage::kEstimate: return "estimate";
    case Stage::kControl: return "control";
    case Stage::kMonitor: return "monitor";
    case Stage::kWrite: return "write";
  }
  return "?";
}

// One control cycle as published. Plain data, copied whole into the ring.
struct TelemetryRecord {
  CycleRecord cycle;                                // state, commands, estimates, mode (flight_recorder.hpp)
  std::array<std::uint32_t, kNumStages> stage_ns{};  // time in each Stage, indexed by Stage
  std::uint32_t cycle_ns = 0;                        // the whole cycle, wake-up to end of write
  std::int32_t wakeup_latency_ns = 0;                // actual wake-up minus deadline (negative: early)
  double period_measured_s = 0.0;                    // elapsed since the previous cycle's wake-up
  std::uint8_t overrun = 0;                          // 1 if this cycle overran its period, else 0
};

// TelemetryRecord is trivially destructible and standard-layout, and its copy is member-wise
// with no allocation; it is not "trivially copyable" only because Eigen's fixed-size matrices
// (CycleRecord's JointVecs) have a user-provided copy constructor that copies their 6 doubles.
template <>
inline constexpr bool kSpscRingElement<TelemetryRecord> = true;
static_assert(std::is_trivially_destructible_v<TelemetryRecord> && std::is_standard_layout_v<TelemetryRecord>);
static_assert(std::is_trivially_copyable_v<double> && sizeof(JointVec) == kNumJoints * sizeof(double),
              "JointVec must be 6 packed doubles for the opt-in above to hold");

// 8192 records = 0.82 s at 10 kHz: the logger may stall that long before anything is dropped.
using TelemetryRing = SpscRing<TelemetryRecord, 8192>;

}  // namespace tdvdc::fw
