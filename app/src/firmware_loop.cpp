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

fw::ControllerKind controllerKind(const config::Scenario& s, const std::string& name) {
  const std::optional<fw::ControllerKind> k = fw::controllerFromName(name);
  if (!k || !s.firmware.controllers.has(*k)) {
    throw std::invalid_argument("scenario " + s.name + " does not list controller '" + name + "'");
  }
  return *k;
}

FirmwareLoop::FirmwareLoop(const config::Scenario& s, const LoopOptions& o) {
  switch (o.bus.backend) {
    case config::BusBackend::kSim: {
      const bool codec = o.bus.codec == config::BusCodec::kCia402;
      // heartbeat_stop, link_down and drive_reset need a bus (the drive server, tdvdc drives).
      sim::refuseBusOnlyFaults(s.simOptions(), codec ? "the in-process backend (bus.backend sim, codec cia402)"
                                                     : "the in-process backend (bus.backend sim, codec none)");
      auto drives = makeSimulatedDrives(s, o.controller, codec);
      drives->setPlantStepClock(o.plant_step_clock);
      simulated_ = drives.get();
      if (codec) {
        owned_drives_ = std::move(drives);
        bus_ = std::make_unique<sim::Cia402LoopbackBus>(*owned_drives_, cia402DriveConfig(o.bus, s.firmware.period_s));
      } else {
        bus_ = std::move(drives);
      }
      break;
    }
    case config::BusBackend::kSocketCan:
      bus_ = std::make_unique<hal::SocketCanBus>(socketCanConfig(o.bus, s.firmware.period_s));
      break;
  }
  fw::FirmwareConfig config = s.firmware;
  if (o.fault_handling) config.fault_handling = *o.fault_handling;
  // What the drives round to. The torque step (detector b's healthy residual) and the encoder's
  // count (which runs of identical readings are plausible, detectors d and e): the simulated
  // plant's quantum and count, and over CiA 402 each drive's scaling (one per mille of its rated
  // torque, 0x6071 / 0x6077; one count of 0x6064). The monitor has one count: the coarsest.
  const bool cia402 = o.bus.backend == config::BusBackend::kSocketCan || o.bus.codec == config::BusCodec::kCia402;
  const bool sim_plant = o.bus.backend == config::BusBackend::kSim;
  const auto counts = s.simOptions().encoder_counts_per_rev;
  double count_rad = sim_plant && counts > 0 ? 2.0 * std::numbers::pi / static_cast<double>(counts) : 0.0;
  for (int j = 0; j < fw::kNumJoints; ++j) {
    double step_Nm = sim_plant ? s.simOptions().torque_quantum_Nm : 0.0;
    if (cia402) {
      const hal::cia402::DriveScale scale(o.bus.drives[static_cast<std::size_t>(j)].scaling);
      step_Nm = std::max(step_Nm, scale.torqueNm(1));
      count_rad = std::max(count_rad, scale.positionRad(1));
    }
    config.monitor.torque_resolution_Nm[j] = std::max(config.monitor.torque_resolution_Nm[j], step_Nm);
  }
  config.monitor.encoder_resolution_rad = std::max(config.monitor.encoder_resolution_rad, count_rad);
  // The encoders' noise (a datasheet figure: no CiA 402 object reports it): the simulated plant's
  // when the drives are simulated; over SocketCAN only the fault_monitor key.
  if (sim_plant) config.monitor.encoder_noise_counts = std::max(config.monitor.encoder_noise_counts, s.simOptions().encoder_noise_counts);
  fw::AssemblyOptions ao;
  ao.controller = o.controller;
  ao.horizon_s = o.horizon_s > 0.0 ? o.horizon_s : s.experiment.duration_s;
  ao.command_latency_cycles = bus_->commandLatencyCycles();
  ao.real_time = o.real_time;
  ao.flight_recorder = o.flight_recorder;
  firmware_ = std::make_unique<fw::FirmwareAssembly>(config, s.experiment.path, ao);
  if (simulated_ != nullptr &&
      simulated_->initialPosition() != firmware_->task().startJoints() + s.experiment.initial_offset_rad) {
    throw std::logic_error("FirmwareLoop: simulatedStartPosition() differs from the firmware's task start");
  }
  loop_ = std::make_unique<hal::ControlLoop>(firmware_->cycle(), *bus_);
  hal::BusFeedback first;
  bus_->start(first);
  loop_->start(first);
}

FirmwareLoop::~FirmwareLoop() = default;

}  // namespace tdvdc::app
