// What the lockstep HIL tests (test_can_lockstep, test_socketcan_faults) share: the six drives'
// CiA 402 scaling and the command pattern they drive them with.
#pragma once

#include <cmath>
#include <cstddef>
#include <numbers>

#include "tdvdc/firmware/robot_model.hpp"
#include "tdvdc/hal/drive_bus.hpp"
#include "tdvdc/sim_hal/can_drive_server.hpp"

namespace tdvdc::test {

// UR10 torque limits 330, 330, 150, 56, 56, 56 N.m: 50 N.m rated (0.05 N.m per mille) on the big
// joints, 10 N.m (0.01 N.m) on the wrist; 2^20 counts per revolution.
inline sim::Cia402DriveConfig driveConfig() {
  sim::Cia402DriveConfig c;
  for (std::size_t j = 0; j < 6; ++j) {
    hal::cia402::DriveScaling& s = c.scaling[j];
    s.counts_per_rev = 1u << 20;
    s.rated_torque_mNm = j < 3 ? 50000 : 10000;
    s.max_torque_permille = j < 3 ? 7000 : 6000;
  }
  return c;
}

// Gravity at the loaded pose plus a slow sinusoid per joint: a fixed pattern, enable all.
inline hal::BusCommands commandAt(int k, const fw::JointVec& g) {
  hal::BusCommands c;
  for (int j = 0; j < 6; ++j) {
    hal::DriveCommand& d = c.drive[static_cast<std::size_t>(j)];
    d.torque_Nm = g[j] + (j < 3 ? 5.0 : 1.0) * std::sin(2.0 * std::numbers::pi * (k + 50 * j) / 400.0);
    d.enable = true;
  }
  return c;
}

}  // namespace tdvdc::test
