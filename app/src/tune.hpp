// `tdvdc tune`: the documented gain sweep behind every controller's gains in the scenarios
// (docs/tuning.md). Each controller gets the same treatment: a fixed grid, the same objective.
#pragma once

#include <string>
#include <vector>

#include "config/scenario_file.hpp"

namespace tdvdc::app {

struct TuneOptions {
  std::string controller;
  std::string out_dir;
  bool progress = false;  // a progress line on stderr while the candidates run (progress.hpp)
};

int runTune(const config::Scenario& scenario, const TuneOptions& options);

}  // namespace tdvdc::app
