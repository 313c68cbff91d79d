// `tdvdc run` on the host: the device's RtRun (app/device/rt_run.hpp) on the drives a run file
// names: the in-process simulated drives of its scenario's plant (as they are, or behind the
// CiA 402 codec), or its CAN drives (e.g. `tdvdc drives` on a vcan). The same loop, threads and
// stop as `tdvdcd`; only the drives differ.
#pragma once

#include <cstdint>

#include "config/run_file.hpp"
#include "firmware_loop.hpp"
#include "rt_run.hpp"

namespace tdvdc::app {

// The run file's FirmwareLoop: its composed scenario (the device's firmware and path, the plant and
// experiment), its bus, the feasibility tables over its duration, the plant timed on the clock.
[[nodiscard]] LoopFactory hostLoopFactory(const config::RunConfig& config);

class HostRtRun final : public RtRun {
 public:
  HostRtRun(const config::RunConfig& config, fw::MonotonicClock& clock, RtRunOptions options = {});
  [[nodiscard]] FirmwareLoop& firmwareLoop() noexcept { return static_cast<FirmwareLoop&>(deviceLoop()); }
  [[nodiscard]] const config::RunConfig& runConfig() const noexcept { return run_config_; }

 private:
  config::RunConfig run_config_;
};

// The wall-clock run of a run file (RealtimeOptions::cycles 0: its duration; a SIGTERM / SIGINT
// stops the arm first, as on the box).
RtRunSummary runRealtime(const config::RunConfig& config, const RealtimeOptions& options = {});
// Simulated time (hal::SimClock), lossless.
RtRunSummary runSimulated(const config::RunConfig& config, std::uint64_t cycles);

}  // namespace tdvdc::app
