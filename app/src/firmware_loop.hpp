// The firmware on simulated drives, or on a run file's CAN drives: the one place where a host
// program or a test gets a control loop. `tdvdc scenario`, `tdvdc run`, `tdvdc fault-matrix`,
// `tdvdc tune`, `tdvdc-bench` and the tests all construct one of these; the device program builds
// the same DeviceLoop (app/device/device_loop.hpp) on its SocketCAN drives. It builds, in order,
//   1. the drive bus the configuration names (config::BusConfig: the in-process simulated drives
//      on the scenario's plant, with the experiment's faults, as they are (codec none) or behind
//      the CiA 402 codec (codec cia402: sim::Cia402LoopbackBus); or hal::SocketCanBus),
//   2. the device loop on it: the firmware from the scenario's firmware configuration and path,
//      with the monitor told the sensing of the bus and of the simulated plant, started from the
//      bus's first feedback (a simulated arm starts at the path's first IK solution plus the
//      experiment's offset).
#pragma once

#include <memory>
#include <optional>

#include "config/run_file.hpp"
#include "device_loop.hpp"
#include "config/scenario_file.hpp"
#include "tdvdc/firmware/assembly.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/executive.hpp"
#include "tdvdc/hal/control_loop.hpp"
#include "tdvdc/hal/drive_bus.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace tdvdc::app {

struct LoopOptions : DeviceLoopOptions {
  // horizon_s 0: the experiment's duration.
  // The bus section of a run file (default: backend sim, codec none: the simulated drives).
  config::BusConfig bus{};
  // The simulated drives time their plant integration on this clock (DriveBus::simulationStep_ns).
  fw::MonotonicClock* plant_step_clock = nullptr;
};

// The device loop (device_loop.hpp) on the drives a scenario and a bus section name: the
// in-process simulated drives of the scenario's plant with the experiment's faults, as they are or
// behind the CiA 402 codec (sim::Cia402LoopbackBus), or CiA 402 drives over SocketCAN (e.g.
// `tdvdc drives` serving the same simulated drives on a vcan). The monitor is told the sensing of
// the simulated plant too.
class FirmwareLoop final : public DeviceLoop {
 public:
  // Set-up: throws std::invalid_argument (a controller the scenario does not list, ...) or
  // std::runtime_error (a bus that does not come up).
  FirmwareLoop(const config::Scenario& scenario, const LoopOptions& options);
  ~FirmwareLoop() override;

  // The simulated drives (ground truth for results), null on a real bus.
  [[nodiscard]] sim::SimulatedDrives* simulated() noexcept { return simulated_; }
  [[nodiscard]] const sim::SimulatedDrives* simulated() const noexcept { return simulated_; }

 private:
  struct Drives {
    std::unique_ptr<hal::DriveBus> bus;
    sim::SimulatedDrives* simulated = nullptr;
  };
  static Drives makeDrives(const config::Scenario& scenario, const LoopOptions& options);
  FirmwareLoop(const config::Scenario& scenario, const LoopOptions& options, Drives drives);

  sim::SimulatedDrives* simulated_ = nullptr;
};

// The scenario's Cartesian task as fw::FirmwareAssembly builds it (the path, the task parameters at
// the firmware's period) on `model`, which must outlive it. Throws as CartesianTask does
// (PathOutOfReach for a path the IK cannot solve).
fw::CartesianTask scenarioTask(const config::Scenario& s, const fw::ControlModel& model);

// The simulated arm's initial joint positions: the path's first IK solution (the firmware's
// CartesianTask start, computed the same way) plus the experiment's initial offset.
fw::JointVec simulatedStartPosition(const config::Scenario& scenario, fw::ControllerKind controller);
// The simulated drives of a scenario (its plant, sensing and the experiment's faults), at
// simulatedStartPosition and at rest. `cia402`: they sit behind the CiA 402 protocol (codec
// cia402, or served over CAN by `tdvdc drives`), so they run with transport_delay_cycles = 1, the
// synchronous PDO's period (docs/socketcan.md, "Lockstep and the command latency"); the run file
// loader refuses scenarios with more. Used by FirmwareLoop and by `tdvdc drives`: one computation.
std::unique_ptr<sim::SimulatedDrives> makeSimulatedDrives(const config::Scenario& scenario, fw::ControllerKind controller,
                                                          bool cia402);
// The drive side's node-IDs, interfaces, scaling and bus-time mode (codec cia402, the drive
// server) from a bus section and the control period (which bus.bus_time needs).
sim::Cia402DriveConfig cia402DriveConfig(const config::BusConfig& bus, double period_s = 0.0);

// The controller named `name` (a key of the configuration); throws std::invalid_argument naming
// the scenario for a name it does not list.
fw::ControllerKind controllerKind(const config::Scenario& scenario, const std::string& name);

}  // namespace tdvdc::app
