// What the main job prints and writes: a table like the paper's Table 2, results.json, one CSV
// time series per controller, and gnuplot figures like the paper's Figures 5-7.
#pragma once

#include <string>
#include <vector>

#include "config/scenario_file.hpp"
#include "json_out.hpp"
#include "runner.hpp"

namespace tdvdc::app {

// A length in m for a table, in mm with `decimals` decimals; NaN (nothing to measure, e.g. no
// post-fault window) as "-".
std::string millimetresOrDash(double v_m, int decimals);

void printTable(const config::Scenario& s, const std::vector<RunResult>& results);
// One controller's entry of results.json (docs/results_format.md), also robustness.json's.
Json metricsJson(const RunMetrics& m);
// Keys documented in docs/results_format.md; written with nlohmann-json (json_out.hpp).
void writeResultsJson(const config::Scenario& s, const std::vector<RunResult>& results, const std::string& path);
// Columns in docs/results_format.md; numbers to 10 significant digits (csv_writer.hpp).
void writeSeriesCsv(const RunResult& r, const std::string& path);
// Runs gnuplot (pngcairo); returns false with a message on stderr if it fails.
bool writePlots(const config::Scenario& s, const std::vector<RunResult>& results, const std::string& out_dir);

}  // namespace tdvdc::app
