// What the fault monitor, the mode machine and the feasibility check cost the control step
// (its bar: docs/benchmarks.md), measured on the paper's case study in simulated time: the same
// ControlCycle step (task, TD-VDC, everything but the plant) with and without them, timed cycle
// by cycle on the real clock, and the switch cycle (the fault confirmed, the controller
// re-seeded) on its own.
#pragma once

#include <string>

#include "config/scenario_file.hpp"

namespace tdvdc::app {

struct MonitorOverhead {
  double step_without_us_median = 0.0;  // ControlCycle::step, no monitor
  double step_with_us_median = 0.0;     // with monitor + mode machine + feasibility + d's probe
  double added_us_median = 0.0;         // the difference of the medians
  double step_with_us_p99 = 0.0;
  double switch_cycle_us = 0.0;         // the cycle that confirms the fault and switches
  long cycles = 0;
};

// Runs `cycles` cycles of the fault-free scenario each way, and the scenario with its faults for
// the switch cycle.
MonitorOverhead measureMonitorOverhead(const config::Scenario& scenario, long cycles);

}  // namespace tdvdc::app
