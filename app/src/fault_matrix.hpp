// `tdvdc fault-matrix`: every joint x every fault kind x several fault times along a
// scenario's trajectory, with and without drive-measured torque, plus fault-free runs, all in
// simulated time with the fault monitor and mode machine in the loop (TD-VDC).
#pragma once

#include <string>
#include <vector>

#include "config/scenario_file.hpp"
#include "runner.hpp"

namespace tdvdc::app {

struct FaultMatrixOptions {
  std::string out_dir;
  std::vector<double> fault_times_s = {2.0, 3.5, 5.0};
  double envelope_m = 0.005;  // "tracking": post-fault max Cartesian error within this
  bool progress = false;      // a progress line on stderr while the cases run (progress.hpp)
  bool json = false;          // runFaultMatrix: fault_matrix.json's document on stdout instead of the table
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
  // Isolation: the first confirmed (hard) code and its joint against what the injected kind must
  // produce (faultClassOf / expectedCodes): a code of the kind's class, on the injected joint.
  int isolated_joint = 0;         // 1-based joint of the first confirmed code, 0 = none
  std::string fault_class = "none";  // actuation | sensing | communication | none
  std::vector<std::string> expected_codes;
  bool isolation_correct = false; // fault cases: detected, right joint, a code of the right class
  // Reaction: what the firmware did with its first code against what the kind calls for.
  //   passive    the joint goes passive (underactuated, or then a stop the feasibility check asks for)
  //   safe_stop  a stop for the fault itself (the joint is unobservable or the bus is gone)
  //   none       nothing (fault-free runs)
  std::string reaction_expected = "none";
  std::string reaction_taken = "none";
  bool reaction_correct = false;
  double stop_drift_rad = -1.0;   // max |q_j(t) - q_j(stop start)| over joints, true positions; < 0: no stop
  long detection_latency_cycles = -1;
  std::string fault_code = "none";
  std::string reaction = "none";  // underactuated | safe_stop | none
  std::string outcome = "tracking";  // tracking | stopped | lost
  double post_fault_cart_rmse_m = 0.0;
  double max_cart_err_m = 0.0;
  std::string stop_cause = "none";
  std::string final_mode = "fully_actuated";  // the mode machine's mode at the end of the run
  std::string infeasible_reason = "none";
  double stop_time_s = -1.0;      // stop start -> arm at rest; < 0: no stop or never at rest
  double drift_after_stop_m = 0.0;
  std::string error;              // a run that threw
};

struct FaultMatrixSummary {
  int cases = 0, faults = 0, detected = 0, false_detections = 0, lost = 0;
  int isolated_correctly = 0;  // fault cases: right joint and a code of the right class
  int isolated_wrongly = 0;    // fault cases detected after the fault with a wrong joint or class
  int missed = 0;              // fault cases with nothing confirmed at or after the fault
  int reactions_wrong = 0;     // any case whose reaction is not the expected one
};

// The class of fault an injected kind is, and the codes that isolate it correctly.
[[nodiscard]] std::string faultClassOf(const std::string& kind);
[[nodiscard]] std::vector<std::string> codesOfClass(const std::string& fault_class);

// What one case injects: joint 0 is a fault-free run.
struct FaultCaseSpec {
  int joint = 0;  // 1-based (sim::FaultSpec::joint); 0: fault-free
  sim::FaultKind kind = sim::FaultKind::kActuatorDeadReported;
  bool torque_feedback = true;
  double t_fault_s = 0.0;
};

// Runs one case as the matrix does: the scenario's TD-VDC with fault_handling monitor, every
// detector the scenario configures plus detector d with its probe, torque feedback as the spec
// says, the scenario's faults replaced by the spec's (none for joint 0); samples every 1000
// cycles. With a flight_dir, the flight recorder is written there (runController). Throws what
// runController throws. `tdvdc soak` runs its fault-free segments through this.
RunMetrics runFaultCase(const config::Scenario& base, const FaultCaseSpec& spec, const std::string& flight_dir = "");

// Runs every case (in parallel over the machine's cores) and judges it.
std::vector<FaultCase> computeFaultMatrix(const config::Scenario& scenario, const FaultMatrixOptions& options);
FaultMatrixSummary summarize(const std::vector<FaultCase>& cases);

// <out_dir>/fault_matrix.png (via <out_dir>/fault_matrix.gp, gnuplot's messages in
// fault_matrix_plot.log): per torque-feedback setting a joint x (kind, fault time) grid, each cell
// coloured by detection latency [cycles] and labelled with it and the final mode; wrong
// isolations circled. Returns false with a message on stderr if gnuplot fails (as writePlots).
bool writeFaultMatrixPlot(const std::string& scenario_name, const std::vector<FaultCase>& cases, const std::string& out_dir);

// `tdvdc fault-matrix`: computeFaultMatrix, the table (or with json the JSON document) on stdout,
// <out_dir>/fault_matrix.json and the plot; exit status 1 if the plot could not be made (the JSON
// is written first).
int runFaultMatrix(const config::Scenario& scenario, const FaultMatrixOptions& options);

}  // namespace tdvdc::app
