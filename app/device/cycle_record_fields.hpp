// The one list of fw::CycleRecord's fields and their column names, in file order. The telemetry
// CSV and tdlog (telemetry_log.cpp: a TelemetryRecord is a CycleRecord plus timing) and the
// flight recordings (flight_recorder_writer.cpp) are written from it, so one quantity has one
// column name in every file: a flight recording's columns are the telemetry CSV's first 48.
#pragma once

#include <cstddef>
#include <type_traits>
#include <utility>

#include "csv_writer.hpp"
#include "tdvdc/firmware/flight_recorder.hpp"

namespace tdvdc::app {

// Calls f(name, member) for every field of c, in file/CSV order. Rec is fw::CycleRecord, maybe const.
template <class Rec, class F>
void forEachCycleRecordField(Rec& c, F&& f) {
  f("cycle", c.cycle);
  f("t_s", c.t_s);
  f("mode", c.mode);
  f("passive", c.passive);
  f("fault_code", c.fault_code);
  f("fault_joint", c.fault_joint);
  f("q", c.q_rad);
  f("qd", c.qd_rad_s);
  f("q_ref", c.q_ref_rad);
  f("tau_cmd", c.tau_cmd_Nm);
  f("tau_meas", c.tau_meas_Nm);
  f("tde", c.tde_estimate_Nm);
  f("det", c.detector_signal);
}

// A field as (pointer to its first element, element count): scalars, JointVec, std::array.
template <class M>
auto fieldElements(M& m) {
  if constexpr (std::is_arithmetic_v<std::remove_const_t<M>>) {
    return std::pair{&m, std::size_t{1}};
  } else {
    return std::pair{m.data(), static_cast<std::size_t>(m.size())};
  }
}

// The CSV columns of one field: `name` for a scalar, name1..nameN for a vector.
inline void fieldColumns(CsvLine& line, const char* name, std::size_t n) {
  if (n == 1) {
    line.name(name);
  } else {
    line.names(name, n);
  }
}

// The CSV cells of one field, element by element.
template <class M>
void fieldCells(CsvLine& line, const M& m) {
  const auto [p, n] = fieldElements(m);
  for (std::size_t i = 0; i < n; ++i) line.number(p[i]);
}

}  // namespace tdvdc::app
