#include "firmware_loop.hpp"

#include <algorithm>
#include <numbers>
#include <stdexcept>

#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/hal/cia402_codec.hpp"

namespace tdvdc::app {

fw::CartesianTask scenarioTask(const config::Scenario& s, const fw::ControlModel& model) {
  // As fw::FirmwareAssembly builds its task (assembly.cpp).
  fw::CartesianTaskParams params = s.firmware.task;
  params.period_s = s.firmware.period_s;
  return fw::CartesianTask(model, fw::makePath(s.experiment.path), s.experiment.path.flange_orientation_W,
                           s.experiment.path.ik_branch_guess_rad, params);
}

fw::JointVec simulatedStartPosition(const config::Scenario& s, fw::ControllerKind controller) {
  const fw::ControlModel model(s.firmware.nominal_model, fw::modelGamma(s.firmware, controller));
  return scenarioTask(s, model).startJoints() + s.experiment.initial_offset_rad;
}

std::unique_ptr<sim::SimulatedDrives> makeSimulatedDrives(const config::Scenario& s, fw::ControllerKind controller, bool cia402) {
  sim::SimOptions o = s.simOptions();
  if (cia402) o.transport_delay_cycles = 1;
  auto drives = std::make_unique<sim::SimulatedDrives>(s.plant.model, o);
  drives->setInitialState(simulatedStartPosition(s, controller), fw::JointVec::Zero());
  return drives;
}

sim::Cia402DriveConfig cia402DriveConfig(const config::BusConfig& bus, double period_s) {
  sim::Cia402DriveConfig c;
  for (std::size_t j = 0; j < hal::kMaxDrives; ++j) {
    c.nodes[j] = bus.drives[j].node_id;
    c.scaling[j] = bus.drives[j].scaling;
    c.interface[j] = static_cast<std::uint8_t>(bus.drives[j].interface);
  }
  c.bus_time.enabled = bus.bus_time;
  c.bus_time.period_s = period_s;
  c.bus_time.master_heartbeat_s = bus.master_heartbeat_s;
  c.bus_time.drive_heartbeat_s = bus.drive_heartbeat_s;
  c.bus_time.sync_counter = bus.sync_overflow != 0;
  c.layout = bus.layout;
  for (std::size_t i = 0; i < bus.interfaces.size() && i < c.bus_time.bitrate_bps.size(); ++i) {
    c.bus_time.bitrate_bps[i] = bus.interfaces[i].bitrate;
  }
  return c;
}

fw::ControllerKind controllerKind(const config::Scenario& s, const std::string& name) {
  const std::optional<fw::ControllerKind> k = fw::controllerFromName(name);
  if (!k || !s.firmware.controllers.has(*k)) {
    throw std::invalid_argument("scenario " + s.name + " does not list controller '" + name + "'");
  }
  return *k;
}

namespace {

// The monitor told the bus's resolution and the simulated plant's (its encoder count and noise,
// its torque quantum): what the drives round to.
fw::FirmwareConfig sensedConfig(const config::Scenario& s, const LoopOptions& o) {
  fw::FirmwareConfig config = s.firmware;
  applyBusResolution(config, o.bus);
  if (o.bus.backend != config::BusBackend::kSim) return config;
  const sim::SimOptions so = s.simOptions();
  const double count_rad = so.encoder_counts_per_rev > 0 ? 2.0 * std::numbers::pi / static_cast<double>(so.encoder_counts_per_rev) : 0.0;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    config.monitor.torque_resolution_Nm[j] = std::max(config.monitor.torque_resolution_Nm[j], so.torque_quantum_Nm);
  }
  config.monitor.encoder_resolution_rad = std::max(config.monitor.encoder_resolution_rad, count_rad);
  // The encoders' noise is a datasheet figure (no CiA 402 object reports it): over SocketCAN only
  // the fault_monitor key.
  config.monitor.encoder_noise_counts = std::max(config.monitor.encoder_noise_counts, so.encoder_noise_counts);
  return config;
}

DeviceLoopOptions deviceOptions(const config::Scenario& s, const LoopOptions& o) {
  DeviceLoopOptions d = o;
  if (d.horizon_s <= 0.0) d.horizon_s = s.experiment.duration_s;
  return d;
}

}  // namespace

FirmwareLoop::Drives FirmwareLoop::makeDrives(const config::Scenario& s, const LoopOptions& o) {
  Drives out;
  switch (o.bus.backend) {
    case config::BusBackend::kSim: {
      const bool codec = o.bus.codec == config::BusCodec::kCia402;
      // heartbeat_stop, link_down and drive_reset need a bus (the drive server, tdvdc drives).
      sim::refuseBusOnlyFaults(s.simOptions(), codec ? "the in-process backend (bus.backend sim, codec cia402)"
                                                     : "the in-process backend (bus.backend sim, codec none)");
      auto drives = makeSimulatedDrives(s, o.controller, codec);
      drives->setPlantStepClock(o.plant_step_clock);
      out.simulated = drives.get();
      if (codec) {
        out.bus = std::make_unique<sim::Cia402LoopbackBus>(std::move(drives), cia402DriveConfig(o.bus, s.firmware.period_s));
      } else {
        out.bus = std::move(drives);
      }
      break;
    }
    case config::BusBackend::kSocketCan:
      out.bus = std::make_unique<hal::SocketCanBus>(socketCanConfig(o.bus, s.firmware.period_s));
      break;
  }
  return out;
}

FirmwareLoop::FirmwareLoop(const config::Scenario& s, const LoopOptions& o) : FirmwareLoop(s, o, makeDrives(s, o)) {}

FirmwareLoop::FirmwareLoop(const config::Scenario& s, const LoopOptions& o, Drives d)
    : DeviceLoop(sensedConfig(s, o), s.experiment.path, std::move(d.bus), deviceOptions(s, o)), simulated_(d.simulated) {
  if (simulated_ != nullptr && simulated_->initialPosition() != firmware().task().startJoints() + s.experiment.initial_offset_rad) {
    throw std::logic_error("FirmwareLoop: simulatedStartPosition() differs from the firmware's task start");
  }
}

FirmwareLoop::~FirmwareLoop() = default;

}  // namespace tdvdc::app
