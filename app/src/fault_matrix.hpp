// `tdvdc fault-matrix`: every joint x every fault kind x several fault times along a
// scenario's trajectory, with and without drive-measured torque, plus fault-free runs, all in
// simulated time with the fault monitor and mode machine in the loop (TD-VDC).
#pragma once

#include <string>
#include <vector>

#include "config/scenario_file.hpp"

namespace tdvdc::app {

struct FaultMatrixOptions {
  std::string out_dir;
  std::vector<double> fault_times_s = {2.0, 3.5, 5.0};
  double envelope_m = 0.005;  // "tracking": post-fault max Cartesian error within this
};

// One case of the matrix, judged.
struct FaultCase {
  int joint = 0;  // 1-based; 0: fault-free
  std::string kind = "none";
  bool torque_feedback = true;
  double t_fault_s = 0.0;
  bool detected = false;          // a fault confirmed at or after the injection (fault cases)
  bool false_detection = false;   // fault-free: anything confirmed; fault cases: confirmed before it
  std::string detector = "-";     // letter of the confirming detector
  long detection_latency_cycles = -1;
  std::string fault_code = "none";
  std::string reaction = "none";  // underactuated | safe_stop | none
  std::string outcome = "tracking";  // tracking | stopped | lost
  double post_fault_cart_rmse_m = 0.0;
  double max_cart_err_m = 0.0;
  std::string stop_cause = "none";
  std::string infeasible_reason = "none";
  double stop_time_s = -1.0;      // stop start -> arm at rest; < 0: no stop or never at rest
  double drift_after_stop_m = 0.0;
  std::string error;              // a run that threw
};

struct FaultMatrixSummary {
  int cases = 0, faults = 0, detected = 0, false_detections = 0, lost = 0;
};

// Runs every case (in parallel over the machine's cores) and judges it.
std::vector<FaultCase> computeFaultMatrix(const config::Scenario& scenario, const FaultMatrixOptions& options);
FaultMatrixSummary summarize(const std::vector<FaultCase>& cases);

// `tdvdc fault-matrix`: computeFaultMatrix, the table on stdout, <out_dir>/fault_matrix.json.
int runFaultMatrix(const config::Scenario& scenario, const FaultMatrixOptions& options);

}  // namespace tdvdc::app
