#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

#include "csv_writer.hpp"
#include "json_out.hpp"

namespace tdvdc::app {

std::string millimetresOrDash(double v_m, int decimals) {
  if (std::isnan(v_m)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, 1e3 * v_m);
  return buf;
}

namespace {

// The series CSVs keep 10 significant digits (the 1 ms samples are for plots and comparisons).
constexpr int kSeriesDigits = 10;

std::ofstream openOut(const std::string& path) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  return f;
}

// A number in the gnuplot script: as the series CSV writes it.
std::string plotNumber(double v) {
  std::string s;
  CsvLine(s, kSeriesDigits).number(v);
  return s;
}

}  // namespace

void printTable(const config::Scenario& s, const std::vector<RunResult>& results) {
  std::printf("\nscenario %s: %s\n", s.name.c_str(), s.description.c_str());
  std::printf("period %.0e s, %.1f s simulated, lambda = %.1f 1/s, plant %s, nominal %s\n\n", s.firmware.period_s, s.experiment.duration_s,
              s.firmware.lambda_per_s, s.plant.model.name.c_str(), s.firmware.nominal_model.name.c_str());
  std::printf("%-9s %9s %9s %9s %7s %12s %12s %12s %12s %7s %7s %7s\n", "control", "RMSe x", "RMSe y", "RMSe z", "t_c",
              "max|e_a|", "post RMSe", "post max", "passive", "finite", "in lim", "wall");
  std::printf("%-9s %9s %9s %9s %7s %12s %12s %12s %12s %7s %7s %7s\n", "", "[mm]", "[mm]", "[mm]", "[s]",
              "t>=t_c [rad]", "[mm]", "[mm]", "exc. [rad]", "", "", "[s]");
  for (const RunResult& r : results) {
    const RunMetrics& m = r.metrics;
    std::printf("%-9s %9.4f %9.4f %9.4f %7.3f %12.3e %12s %12s %12.3e %7s %7s %7.2f\n", r.controller.c_str(),
                1e3 * m.rmse_m[0], 1e3 * m.rmse_m[1], 1e3 * m.rmse_m[2], m.t_c_s, m.max_active_err_after_tc_rad,
                millimetresOrDash(m.post_fault_cart_rmse_m, 5).c_str(), millimetresOrDash(m.post_fault_cart_max_m, 5).c_str(), m.max_passive_excursion_rad,
                m.finite ? "yes" : "NO", m.within_torque_limits ? "yes" : "no", m.wall_s);
  }
  for (const RunResult& r : results) {
    const RunMetrics& m = r.metrics;
    std::printf("%-9s peak |tau| [N m]: %.1f %.1f %.1f %.2f %.2f %.2f", r.controller.c_str(), m.peak_torque_Nm[0],
                m.peak_torque_Nm[1], m.peak_torque_Nm[2], m.peak_torque_Nm[3], m.peak_torque_Nm[4], m.peak_torque_Nm[5]);
    if (!m.finite) std::printf("  DIVERGED at t = %.4f s", m.diverged_at_s);
    if (!m.converged) std::printf("  (did not settle within 2 %% before the fault)");
    if (m.detected_at_s >= 0.0) {
      std::printf("  detected %s on joint %d at %.4f s, final mode %s", m.detected_code.c_str(), m.detected_joint,
                  m.detected_at_s, m.final_mode.c_str());
    }
    if (r.controller == "td_vdc" && m.fault_time_s >= 0.0) {
      std::printf("  Theorem-1 residual max %.1e N m", m.max_passive_required_torque_Nm);
    }
    std::printf("\n");
  }
  // Beside the paper's Table 2, which compares these two on the whole-run RMSe.
  const RunResult* td = nullptr;
  const RunResult* smc = nullptr;
  for (const RunResult& r : results) {
    if (r.controller == "td_vdc") td = &r;
    if (r.controller == "smc_pflc") smc = &r;
  }
  if (td != nullptr && smc != nullptr) {
    const auto& a = td->metrics.rmse_m;
    const auto& b = smc->metrics.rmse_m;
    std::printf("whole-run RMSe td_vdc / smc_pflc: %.3f / %.3f / %.3f (x / y / z; the paper: 0.94 / 0.91 / 0.83)\n",
                a[0] / b[0], a[1] / b[1], a[2] / b[2]);
  }
}

Json metricsJson(const RunMetrics& m) {
  return {
      {"rmse_m", jsonNumbers(m.rmse_m)},
      {"t_c_s", jsonNumber(m.t_c_s)},
      {"converged", m.converged},
      {"max_active_err_after_tc_rad", jsonNumber(m.max_active_err_after_tc_rad)},
      {"max_active_err_after_fault_rad", m.fault_time_s < 0.0 ? Json(nullptr) : jsonNumber(m.max_active_err_after_fault_rad)},
      {"max_passive_excursion_rad", jsonNumber(m.max_passive_excursion_rad)},
      {"peak_torque_Nm", jsonNumbers(m.peak_torque_Nm)},
      {"post_fault_cart_rmse_m", jsonNumber(m.post_fault_cart_rmse_m)},
      {"post_fault_cart_max_m", jsonNumber(m.post_fault_cart_max_m)},
      {"max_passive_required_torque_Nm", jsonNumber(m.max_passive_required_torque_Nm)},
      {"qdd_estimate_rms_rad_s2", m.qdd_estimate_rms_rad_s2 < 0.0 ? Json(nullptr) : jsonNumber(m.qdd_estimate_rms_rad_s2)},
      {"finite", m.finite},
      {"diverged_at_s", m.finite ? Json(nullptr) : jsonNumber(m.diverged_at_s)},
      {"within_torque_limits", m.within_torque_limits},
      {"first_clamp_s", m.first_clamp_s < 0.0 ? Json(nullptr) : jsonNumber(m.first_clamp_s)},
      {"first_clamp_joint", m.first_clamp_joint},
      {"fault_time_s", m.fault_time_s < 0.0 ? Json(nullptr) : jsonNumber(m.fault_time_s)},
      {"detected_at_s", m.detected_at_s < 0.0 ? Json(nullptr) : jsonNumber(m.detected_at_s)},
      {"detected_code", m.detected_code},
      {"detected_joint", m.detected_joint},
      {"final_mode", m.final_mode},
      {"wall_s", jsonNumber(m.wall_s)},
  };
}

void writeResultsJson(const config::Scenario& s, const std::vector<RunResult>& results, const std::string& path) {
  Json controllers = Json::object();
  for (const RunResult& r : results) {
    controllers[r.controller] = metricsJson(r.metrics);
  }
  const Json j = {
      {"scenario", s.name},
      {"period_s", jsonNumber(s.firmware.period_s)},
      {"duration_s", jsonNumber(s.experiment.duration_s)},
      {"lambda_per_s", jsonNumber(s.firmware.lambda_per_s)},
      {"controllers", controllers},
  };
  writeJsonFile(j, path);
}

void writeSeriesCsv(const RunResult& r, const std::string& path) {
  std::ofstream f = openOut(path);
  std::string text;
  CsvLine header(text);
  header.name("t_s").name("pd_x_m").name("pd_y_m").name("pd_z_m").name("p_x_m").name("p_y_m").name("p_z_m");
  header.names("e", 6, "_rad").names("q", 6, "_rad").names("tau", 6, "_Nm").name("passive_mask").end();
  const RunSeries& s = r.series;
  for (std::size_t i = 0; i < s.t_s.size(); ++i) {
    CsvLine row(text, kSeriesDigits);
    row.number(s.t_s[i]).numbers(s.p_desired_m[i]).numbers(s.p_actual_m[i]).numbers(s.joint_err_rad[i]);
    row.numbers(s.q_rad[i]).numbers(s.tau_Nm[i]).number(s.passive_mask[i]).end();
    if (text.size() >= (std::size_t{1} << 20)) {  // written in blocks, not held whole
      f << text;
      text.clear();
    }
  }
  f << text;
  if (!f.flush()) throw std::runtime_error("cannot write " + path);
}

bool writePlots(const config::Scenario& s, const std::vector<RunResult>& results, const std::string& out_dir) {
  const std::string script_path = out_dir + "/plots.gp";
  {
    std::ofstream g = openOut(script_path);
    g << "set terminal pngcairo size 1200,800 font ',10' noenhanced\nset datafile separator ','\nset key outside right\n"
         "set grid\nset xlabel 't [s]'\n";
    for (const RunResult& r : results) {
      const std::string csv = out_dir + "/" + r.controller + ".csv";
      const double tf = r.metrics.fault_time_s;
      const std::string fault_line =
          tf >= 0.0 ? "set arrow 1 from " + plotNumber(tf) + ", graph 0 to " + plotNumber(tf) + ", graph 1 nohead dt 2 lc rgb 'red'\n"
                    : "unset arrow 1\n";
      g << fault_line;
      // Figure 5/6 analogue: joint errors.
      g << "set output '" << out_dir << "/" << r.controller << "_joint_errors.png'\n"
        << "set title '" << s.name << ": " << r.controller << " joint errors q_ref - q (fault: dashed red)'\n"
        << "set ylabel 'error [rad]'\nplot";
      for (int j = 1; j <= 6; ++j) g << (j > 1 ? "," : "") << " '" << csv << "' using 1:" << 7 + j << " every ::1 with lines title 'e" << j << "'";
      g << "\n";
      // Figure 7 analogue: Cartesian path, desired vs actual.
      g << "set output '" << out_dir << "/" << r.controller << "_cartesian.png'\n"
        << "set title '" << s.name << ": " << r.controller << " flange position, desired (dashed) vs actual'\n"
        << "set ylabel 'position [m]'\nplot";
      const char* axis[3] = {"x", "y", "z"};
      for (int a = 0; a < 3; ++a) {
        g << (a ? "," : "") << " '" << csv << "' using 1:" << 2 + a << " every ::1 with lines dt 2 title '" << axis[a]
          << " desired', '" << csv << "' using 1:" << 5 + a << " every ::1 with lines title '" << axis[a] << " actual'";
      }
      g << "\n";
      g << "set output '" << out_dir << "/" << r.controller << "_torques.png'\n"
        << "set title '" << s.name << ": " << r.controller << " joint torque commands'\nset ylabel 'torque [N m]'\nplot";
      for (int j = 1; j <= 6; ++j) g << (j > 1 ? "," : "") << " '" << csv << "' using 1:" << 19 + j << " every ::1 with lines title 'tau" << j << "'";
      g << "\n";
    }
    // The fault instant (the scenario's, the same for every controller) as on each controller's plots.
    double tf_all = -1.0;
    for (const RunResult& r : results) tf_all = std::max(tf_all, r.metrics.fault_time_s);
    g << (tf_all >= 0.0 ? "set arrow 1 from " + plotNumber(tf_all) + ", graph 0 to " + plotNumber(tf_all) + ", graph 1 nohead dt 2 lc rgb 'red'\n"
                        : std::string("unset arrow 1\n"));
    g << "set output '" << out_dir << "/cartesian_error_all.png'\n"
      << "set title '" << s.name << ": Cartesian error norm, all controllers (fault: dashed red)'\nset ylabel '|p_d - p| [m]'\nset logscale y\nplot";
    for (std::size_t i = 0; i < results.size(); ++i) {
      const std::string csv = out_dir + "/" + results[i].controller + ".csv";
      g << (i ? "," : "") << " '" << csv << "' using 1:(sqrt(($2-$5)**2+($3-$6)**2+($4-$7)**2)) every ::1 with lines title '"
        << results[i].controller << "'";
    }
    g << "\n";
  }
  const std::string cmd = "gnuplot '" + script_path + "' 2>'" + out_dir + "/plots.log'";
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "tdvdc: gnuplot failed (see %s/plots.log); results.json and the CSVs are written\n", out_dir.c_str());
    return false;
  }
  return true;
}

}  // namespace tdvdc::app
