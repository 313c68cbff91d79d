// `tdvdc csvdiff A.csv B.csv`: compares two numeric CSV files with the same header, row by row,
// and reports per column the largest absolute and relative difference (used to compare the
// release and debug-asan-ubsan builds' simulated-time telemetry, docs/executive.md).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace tdvdc::app {

struct CsvColumnDiff {
  std::string name;
  double max_abs = 0.0;  // max |a - b|
  double max_rel = 0.0;  // max |a - b| / max(|a|, |b|), 0 where both are 0
  std::size_t worst_row = 0;  // 1-based data row of max_abs (0: no difference)
};

struct CsvDiff {
  std::size_t rows = 0;
  std::size_t differing_cells = 0;
  std::vector<CsvColumnDiff> columns;  // in file order
};

// Throws std::runtime_error naming the file and line for a missing file, different headers,
// different row counts or a cell that is not a number (nan and inf compare equal to themselves).
CsvDiff diffCsvFiles(const std::string& a, const std::string& b);

// Prints the columns that differ (all when `all`) and returns 0 if every |a - b| <= abs_tolerance,
// else 1.
int runCsvDiff(const std::string& a, const std::string& b, double abs_tolerance, bool all);

}  // namespace tdvdc::app
