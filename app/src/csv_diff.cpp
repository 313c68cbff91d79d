#include "csv_diff.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

namespace tdvdc::app {

namespace {

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    out.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return out;
    start = comma + 1;
  }
}

double number(const std::string& cell, const std::string& file, std::size_t line) {
  double v = 0.0;
  if (cell == "nan" || cell == "-nan") return std::nan("");
  if (cell == "inf") return HUGE_VAL;
  if (cell == "-inf") return -HUGE_VAL;
  const auto [ptr, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  if (ec != std::errc() || ptr != cell.data() + cell.size()) {
    throw std::runtime_error(file + ":" + std::to_string(line) + ": '" + cell + "' is not a number");
  }
  return v;
}

}  // namespace

CsvDiff diffCsvFiles(const std::string& a, const std::string& b) {
  std::ifstream fa(a), fb(b);
  if (!fa) throw std::runtime_error("cannot open " + a);
  if (!fb) throw std::runtime_error("cannot open " + b);
  std::string la, lb;
  if (!std::getline(fa, la)) throw std::runtime_error(a + ": empty file");
  if (!std::getline(fb, lb)) throw std::runtime_error(b + ": empty file");
  if (la != lb) throw std::runtime_error(a + " and " + b + ": the headers differ");
  CsvDiff d;
  for (const std::string& name : split(la)) d.columns.push_back(CsvColumnDiff{name});
  std::size_t line = 1;
  for (;;) {
    const bool ga = static_cast<bool>(std::getline(fa, la));
    const bool gb = static_cast<bool>(std::getline(fb, lb));
    ++line;
    if (ga != gb) {
      throw std::runtime_error(a + " and " + b + ": different row counts (" + (ga ? b : a) + " ends at line " +
                               std::to_string(line - 1) + ")");
    }
    if (!ga) break;
    ++d.rows;
    const std::vector<std::string> ca = split(la), cb = split(lb);
    if (ca.size() != d.columns.size()) throw std::runtime_error(a + ":" + std::to_string(line) + ": wrong number of cells");
    if (cb.size() != d.columns.size()) throw std::runtime_error(b + ":" + std::to_string(line) + ": wrong number of cells");
    for (std::size_t k = 0; k < ca.size(); ++k) {
      if (ca[k] == cb[k]) continue;
      const double va = number(ca[k], a, line), vb = number(cb[k], b, line);
      if (va == vb || (std::isnan(va) && std::isnan(vb))) continue;
      ++d.differing_cells;
      CsvColumnDiff& c = d.columns[k];
      const double diff = std::isfinite(va) && std::isfinite(vb) ? std::abs(va - vb) : HUGE_VAL;
      if (diff > c.max_abs) {
        c.max_abs = diff;
        c.worst_row = d.rows;
      }
      const double scale = std::max(std::abs(va), std::abs(vb));
      c.max_rel = std::max(c.max_rel, scale > 0.0 ? diff / scale : 0.0);
    }
  }
  return d;
}

int runCsvDiff(const std::string& a, const std::string& b, double abs_tolerance, bool all) {
  const CsvDiff d = diffCsvFiles(a, b);
  double worst = 0.0;
  std::string worst_name = "-";
  for (const CsvColumnDiff& c : d.columns) {
    if (c.max_abs > worst) {
      worst = c.max_abs;
      worst_name = c.name;
    }
    if (all || c.max_abs > 0.0) {
      std::printf("  %-20s max |a-b| %.3e  max rel %.3e  (row %zu)\n", c.name.c_str(), c.max_abs, c.max_rel, c.worst_row);
    }
  }
  std::printf("csvdiff: %zu rows x %zu columns, %zu differing cells, max |a-b| %.3e (%s), tolerance %.3e: %s\n", d.rows,
              d.columns.size(), d.differing_cells, worst, worst_name.c_str(), abs_tolerance,
              worst <= abs_tolerance ? "within" : "EXCEEDED");
  return worst <= abs_tolerance ? 0 : 1;
}

}  // namespace tdvdc::app
