// `tdvdc fault-matrix`: every joint x every fault kind x several fault times along a
// scenario's trajectory, with and without drive-measured torque, plus fault-free runs, all in
// simulated time with the fault monitor and mode machine in the loop (TD-VDC).
#pragma once

#include <string>

#include "config/scenario_file.hpp"

namespace tdvdc::app {

struct FaultMatrixOptions {
  std::string out_dir;
  std::vector<double> fault_times_s = {2.0, 3.5, 5.0};
  double envelope_m = 0.005;  // "tracking": post-fault max Cartesian error within this
};

int runFaultMatrix(const config::Scenario& scenario, const FaultMatrixOptions& options);

}  // namespace tdvdc::app
