#include "device_loop.hpp"

#include <algorithm>
#include <stdexcept>

#include "config/config_error.hpp"
#include "tdvdc/hal/cia402_codec.hpp"

namespace tdvdc::app {

void applyBusResolution(fw::FirmwareConfig& config, const config::BusConfig& bus) {
  const bool cia402 = bus.backend == config::BusBackend::kSocketCan || bus.codec == config::BusCodec::kCia402;
  if (!cia402) return;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const hal::cia402::DriveScale scale(bus.drives[static_cast<std::size_t>(j)].scaling);
    config.monitor.torque_resolution_Nm[j] = std::max(config.monitor.torque_resolution_Nm[j], scale.torqueNm(1));
    config.monitor.encoder_resolution_rad = std::max(config.monitor.encoder_resolution_rad, scale.positionRad(1));
  }
}

DeviceLoop::DeviceLoop(const fw::FirmwareConfig& config, const fw::TaskPath& path, std::unique_ptr<hal::DriveBus> bus,
                       const DeviceLoopOptions& o)
    : bus_(std::move(bus)) {
  if (!bus_) throw std::invalid_argument("DeviceLoop: no drive bus");
  fw::FirmwareConfig c = config;
  if (o.fault_handling) c.fault_handling = *o.fault_handling;
  fw::AssemblyOptions ao;
  ao.controller = o.controller;
  ao.horizon_s = o.horizon_s;
  ao.command_latency_cycles = bus_->commandLatencyCycles();
  ao.real_time = o.real_time;
  ao.flight_recorder = o.flight_recorder;
  firmware_ = std::make_unique<fw::FirmwareAssembly>(c, path, ao);
  loop_ = std::make_unique<hal::ControlLoop>(firmware_->cycle(), *bus_);
  if (!o.defer_start) start();
}

void DeviceLoop::start() {
  if (started_) throw std::logic_error("DeviceLoop::start(): called twice");
  hal::BusFeedback first;
  bus_->start(first);
  loop_->start(first);
  started_ = true;
}

DeviceLoop::~DeviceLoop() = default;

hal::SocketCanConfig socketCanConfig(const config::BusConfig& bus, double period_s) {
  hal::SocketCanConfig c;
  c.interfaces.clear();
  for (const config::BusInterfaceConfig& i : bus.interfaces) c.interfaces.push_back(hal::SocketCanInterface{i.name, i.fd});
  for (std::size_t j = 0; j < hal::kMaxDrives; ++j) {
    c.drives[j].interface = bus.drives[j].interface;
    c.drives[j].node = bus.drives[j].node_id;
    c.drives[j].scaling = bus.drives[j].scaling;
  }
  c.period_s = period_s;
  c.reply_timeout_s = bus.reply_timeout_s;
  c.heartbeat_period_s = bus.master_heartbeat_s;
  c.boot_timeout_s = bus.boot_timeout_s;
  c.lockstep = bus.lockstep;
  c.heartbeat_timeout_s = bus.heartbeat_timeout_s;
  c.tx_drop_fault_cycles = bus.tx_drop_fault_cycles;
  c.node_conflict_syncs = bus.node_conflict_syncs;
  c.node_conflict_window_syncs = bus.node_conflict_window_syncs;
  c.sync_overflow = bus.sync_overflow;
  c.layout = bus.layout;
  return c;
}

std::unique_ptr<hal::DriveBus> makeDeviceBus(const config::DeviceConfig& d) {
  if (d.bus.backend != config::BusBackend::kSocketCan) {
    throw config::ConfigError(d.source_path + ": bus.backend: got '" + config::toString(d.bus.backend) +
                              "': a box has no simulated drives; allowed: socketcan (tdvdc run runs a device file on "
                              "simulated drives, with a run file that adds the plant)");
  }
  return std::make_unique<hal::SocketCanBus>(socketCanConfig(d.bus, d.firmware.period_s));
}

}  // namespace tdvdc::app
