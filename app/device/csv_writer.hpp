// The one CSV writer behind every CSV the programs write: the telemetry CSV (telemetry_log.cpp),
// the flight recordings (flight_recorder_writer.cpp) and the scenario time series (report.cpp).
// A CSV is a header line of column names, then rows of numbers; cells separated by ',', every
// line ending in '\n', no quoting (names are identifiers, cells are numbers).
//
// Numbers: integers in decimal (u8 too, as a number); doubles in shortest round-trip form
// (std::to_chars: parsing the text gives back the same double; nan, inf, -inf, -0 as such), or,
// for a writer that asks for it, to N significant digits exactly as printf's %.Ng.
//
// CsvLine appends one line to a caller-owned string (the callers buffer and write the files
// themselves: the telemetry logger in large blocks, the flight recorder via a rename).
#pragma once

#include <charconv>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>

namespace tdvdc::app {

class CsvLine {
 public:
  // Appends to `out`. significant_digits > 0: doubles as %.<significant_digits>g; 0: shortest
  // round-trip form.
  explicit CsvLine(std::string& out, int significant_digits = 0) noexcept
      : out_(out), significant_digits_(significant_digits) {}

  // Header cells: a column name; `prefix`1`suffix` .. `prefix`n`suffix` (e.g. q1..q6, e1_rad..e6_rad).
  CsvLine& name(std::string_view column) {
    separate();
    out_.append(column);
    return *this;
  }
  CsvLine& names(std::string_view prefix, std::size_t n, std::string_view suffix = {}) {
    for (std::size_t i = 1; i <= n; ++i) {
      separate();
      out_.append(prefix).append(std::to_string(i)).append(suffix);
    }
    return *this;
  }

  // Row cells.
  CsvLine& number(double v) {
    separate();
    char buf[32];
    const std::to_chars_result r = significant_digits_ > 0
                                       ? std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general,
                                                       significant_digits_)
                                       : std::to_chars(buf, buf + sizeof buf, v);
    out_.append(buf, r.ptr);
    return *this;
  }
  template <std::integral I>
  CsvLine& number(I v) {
    separate();
    char buf[24];
    std::to_chars_result r{};
    if constexpr (std::is_signed_v<I>) {
      r = std::to_chars(buf, buf + sizeof buf, static_cast<std::int64_t>(v));
    } else {
      r = std::to_chars(buf, buf + sizeof buf, static_cast<std::uint64_t>(v));
    }
    out_.append(buf, r.ptr);
    return *this;
  }
  // Every element of a range (std::array, a JointVec, ...), in order.
  template <class Range>
  CsvLine& numbers(const Range& values) {
    for (const auto& v : values) number(v);
    return *this;
  }

  // Ends the line ('\n').
  void end() { out_ += '\n'; }

 private:
  void separate() {
    if (!first_) out_ += ',';
    first_ = false;
  }

  std::string& out_;
  const int significant_digits_;
  bool first_ = true;
};

}  // namespace tdvdc::app
