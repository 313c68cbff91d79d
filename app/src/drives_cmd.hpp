// `tdvdc drives` and `tdvdc budget`: the run file's bus section seen from the drives' side
// (docs/socketcan.md, docs/run_format.md).
#pragma once

#include <cstdint>

#include "config/run_file.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"

namespace tdvdc::app {

// The drive server's configuration for a run file: each drive on its interface and node, the
// scaling, the drives' heartbeat period, bus-time mode, return on the master's NMT stop. Throws
// ConfigError for a run file that is not backend socketcan.
sim::CanDriveServerConfig driveServerConfig(const config::RunConfig& config);

// Serves the run file's six drives (sim::CanDriveServer around the simulated drives FirmwareLoop
// would build for the sim backend: makeSimulatedDrives) on their interfaces, lockstep (one plant
// step per SYNC round: the SYNC has arrived on every interface), until SIGINT / SIGTERM, the
// master's NMT stop, every interface down, or `max_syncs` SYNC rounds (0: no limit). Prints
// "drives: serving ..." on stdout (flushed) once the sockets are bound, and a summary at the end.
// Returns 0 when stopped, 1 on a socket error. Throws ConfigError / std::runtime_error on a run
// file it cannot serve (not backend socketcan) or a set-up failure.
int serveDrives(const config::RunConfig& config, std::uint64_t max_syncs);

// Prints hal::budget's table for the run file's interfaces; 0 when every one is feasible (ok,
// warn, n/a), 1 otherwise.
int printBudget(const config::DeviceConfig& config);

}  // namespace tdvdc::app
