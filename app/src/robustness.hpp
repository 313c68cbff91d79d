// The robustness family (docs/scenarios/robustness_family.yaml, format in docs/scenario_format.md
// "Robustness family"): members drawn reproducibly from a seed around shipped base scenarios, and
// `tdvdc robustness`, which runs every listed controller on every member across cores and writes
// DIR/robustness.json (docs/results_format.md).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "config/scenario_file.hpp"
#include "tdvdc/firmware/tde_margin.hpp"

namespace tdvdc::app {

struct FamilyBase {
  double period_s = 1e-4;
  std::string scenario_path;
  config::Scenario scenario;  // loaded at set-up; members copy and perturb it
};

struct RobustnessFamily {
  std::string name;
  std::string description;
  std::string source_path;
  std::uint64_t seed = 1;
  int members = 50;
  std::vector<std::string> controllers;
  std::vector<FamilyBase> bases;                 // one drawn per member, uniformly
  fw::InertiaErrorBox nominal_error;             // on the controllers' nominal model, per link
  double payload_min_kg = 0.0, payload_max_kg = 3.0;
  int encoder_bits_min = 18, encoder_bits_max = 20;  // counts/rev = 2^bits
  double encoder_noise_min_counts = 0.5, encoder_noise_max_counts = 1.0;
  double torque_quantum_min_Nm = 0.0, torque_quantum_max_Nm = 0.05;
  int delay_min_cycles = 0, delay_max_cycles = 2;
  std::vector<int> dead_joints{4, 5, 6};         // 1-based
  double fault_min_s = 0.5, fault_max_s = 6.0;
  double second_fault_share = 0.2;               // members with a second dead actuator
  std::vector<std::string> paths{"paper"};       // paper, further_out, lower, faster
  // Optional: how every member's firmware learns of the dead actuators (default: the base's).
  // known_instant_checked: told at the instant, the feasibility check decides between
  // underactuated and a safe stop.
  std::optional<fw::FaultHandling> fault_handling;
};

// Throws ConfigError naming the file, line, key, value and what is allowed. Base scenario paths
// are relative to the family file's directory.
RobustnessFamily loadFamily(const std::string& path);

struct FamilyMember {
  std::string name;     // "m07_T1e-04_j5@2.31_faster" and the like
  std::uint64_t seed = 0;
  std::string summary;  // what was drawn, one line
  config::Scenario scenario;
};

// The members, member k from its own seed (the family's seed and k): the same file gives the
// same members. Throws ConfigError if a drawn path leaves the workspace (naming the member).
std::vector<FamilyMember> drawMembers(const RobustnessFamily& family);

// The members a `--members` list names (docs/cli.md "robustness"): comma-separated, each an index
// k (0-based), a range a-b of indices, a member's "mNN" prefix or its full name; in family order,
// each once. Throws UsageError naming the item and what is allowed.
// `option` names the option in the message.
std::vector<std::size_t> selectMembers(const std::vector<FamilyMember>& members, const std::string& list,
                                       const std::string& option = "robustness: --members");

// The controllers a `--controllers` list names, in the family's order; each must be one of the
// family's `controllers`. Throws UsageError naming the item and the family's list.
std::vector<std::string> selectControllers(const RobustnessFamily& family, const std::string& list);

struct RobustnessOptions {
  std::string out_dir;
  std::string controllers;  // --controllers: a subset of the family's (empty: all)
  std::string members;      // --members: a subset of the members (empty: all), selectMembers()
  bool series = false;      // --series: DIR/<member>/<controller>.csv, every 10th cycle
  std::size_t jobs = 0;     // --jobs: worker threads (0: one per core)
  bool progress = false;  // a progress line on stderr (Progress::wanted)
  bool json = false;      // robustness.json's document on stdout instead of the table (notes on stderr)
};

// Runs the family; prints the table, writes DIR/robustness.json. Returns 0, or 1 if a controller
// failed to run (an exception) on some member.
int runRobustness(const RobustnessFamily& family, const RobustnessOptions& options);

}  // namespace tdvdc::app
