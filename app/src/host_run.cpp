#include "host_run.hpp"

#include <cmath>

namespace tdvdc::app {

LoopFactory hostLoopFactory(const config::RunConfig& config) {
  return [&config](const DeviceLoopOptions& device_options, fw::MonotonicClock& clock) -> std::unique_ptr<DeviceLoop> {
    LoopOptions lo;
    static_cast<DeviceLoopOptions&>(lo) = device_options;
    lo.bus = config.bus;
    lo.horizon_s = config.duration_s;
    lo.plant_step_clock = &clock;
    return std::make_unique<FirmwareLoop>(config.scenario(), lo);
  };
}

HostRtRun::HostRtRun(const config::RunConfig& config, fw::MonotonicClock& clock, RtRunOptions options)
    : RtRun(config, hostLoopFactory(config), clock, options), run_config_(config) {}

RtRunSummary runRealtime(const config::RunConfig& config, const RealtimeOptions& options) {
  RealtimeOptions o = options;
  if (o.cycles == 0) o.cycles = static_cast<std::uint64_t>(std::llround(config.duration_s / config.firmware.period_s));
  return runRealtime(static_cast<const config::DeviceConfig&>(config), hostLoopFactory(config), o);
}

RtRunSummary runSimulated(const config::RunConfig& config, std::uint64_t cycles) {
  return runSimulated(static_cast<const config::DeviceConfig&>(config), hostLoopFactory(config), cycles);
}

}  // namespace tdvdc::app
