// The firmware on its drives, as a box runs it: a drive bus (given), the firmware assembled on it
// (fw::FirmwareAssembly, told the bus's command latency), and the loop joining them
// (hal::ControlLoop), started from the bus's first feedback. The device program builds one on the
// SocketCAN master (makeDeviceBus); the host's FirmwareLoop (app/src/firmware_loop.hpp) builds one
// on simulated drives. Nothing here links the simulator.
#pragma once

#include <memory>
#include <optional>

#include "config/device_file.hpp"
#include "tdvdc/firmware/assembly.hpp"
#include "tdvdc/hal/control_loop.hpp"
#include "tdvdc/hal/drive_bus.hpp"
#include "tdvdc/hal/socketcan_bus.hpp"

namespace tdvdc::app {

struct DeviceLoopOptions {
  fw::ControllerKind controller = fw::ControllerKind::kTdVdc;
  double horizon_s = 0.0;  // the feasibility tables' reach along the path (> 0 with the monitor)
  std::optional<fw::FaultHandling> fault_handling;  // overrides the configuration's
  bool real_time = false;                           // fw::AssemblyOptions::real_time
  bool flight_recorder = false;                     // with FaultHandling::kMonitor
  // false: the constructor starts the bus and the loop; true: start() does, later (a run that
  // must finish its own set-up first: from the bus's start on, the drives expect SYNC and the
  // master's heartbeat without a pause).
  bool defer_start = false;
};

// What the drives round to, as the bus section states it: over CiA 402 one per mille of each
// drive's rated torque (0x6071 / 0x6077: the torque step, detector b's healthy residual) and one
// count of 0x6064 (which runs of identical readings are plausible, detectors d and e; the monitor
// has one count, the coarsest). Raises the monitor's figures, never lowers them.
void applyBusResolution(fw::FirmwareConfig& config, const config::BusConfig& bus);

class DeviceLoop {
 public:
  // Set-up: builds the firmware on `bus`, then (unless options.defer_start) start(). `config` is
  // used as given (the caller has applied the sensing it knows of).
  DeviceLoop(const fw::FirmwareConfig& config, const fw::TaskPath& path, std::unique_ptr<hal::DriveBus> bus,
             const DeviceLoopOptions& options);
  virtual ~DeviceLoop();
  DeviceLoop(const DeviceLoop&) = delete;
  DeviceLoop& operator=(const DeviceLoop&) = delete;

  // Set-up, once: starts the bus (may throw std::runtime_error: a bus that does not come up) and
  // the loop from its first feedback.
  void start();
  [[nodiscard]] bool started() const noexcept { return started_; }

  [[nodiscard]] fw::FirmwareAssembly& firmware() noexcept { return *firmware_; }
  [[nodiscard]] const fw::FirmwareAssembly& firmware() const noexcept { return *firmware_; }
  [[nodiscard]] fw::ControlCycle& cycle() noexcept { return firmware_->cycle(); }
  [[nodiscard]] hal::ControlLoop& loop() noexcept { return *loop_; }
  [[nodiscard]] const hal::ControlLoop& loop() const noexcept { return *loop_; }
  [[nodiscard]] hal::DriveBus& bus() noexcept { return *bus_; }

 private:
  std::unique_ptr<hal::DriveBus> bus_;
  std::unique_ptr<fw::FirmwareAssembly> firmware_;
  std::unique_ptr<hal::ControlLoop> loop_;
  bool started_ = false;
};

// The SocketCAN master's configuration from a bus section and the control period.
hal::SocketCanConfig socketCanConfig(const config::BusConfig& bus, double period_s);
// A box's drives: the SocketCAN master of the bus section (bus.backend socketcan). Throws
// config::ConfigError naming the key for any other backend (a box has no simulated drives).
std::unique_ptr<hal::DriveBus> makeDeviceBus(const config::DeviceConfig& device);

}  // namespace tdvdc::app
