#include "tune.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "json_out.hpp"
#include "parallel_for.hpp"
#include "progress.hpp"
#include "runner.hpp"

namespace tdvdc::app {

namespace {

struct Candidate {
  std::string label;  // the gains, as a YAML flow map
  config::Scenario scenario;
  double objective_rad = std::numeric_limits<double>::infinity();  // max active-joint error over [t_c, end]
  double post_fault_rmse_m = std::numeric_limits<double>::infinity();
  double t_c_s = 0.0;
  bool finite = false;
  bool converged = false;
  bool within_limits = false;
};

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// The grids (docs/tuning.md). Shared lambda and the controllers' other settings stay as in the
// scenario; only the listed gains are swept.
std::vector<Candidate> grid(const config::Scenario& base, const std::string& name) {
  std::vector<Candidate> out;
  auto add = [&](const std::string& label, const std::function<void(fw::ControllerGains&)>& set) {
    Candidate c;
    c.label = label;
    c.scenario = base;
    set(c.scenario.firmware.controllers);
    out.push_back(std::move(c));
  };
  if (name == "td_vdc") {
    for (double g : {0.5, 1.0, 1.5, 1.9}) {
      for (double kv : {10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0}) {
        for (double kj : {0.0, 0.2, 0.5, 1.0, 2.0}) {
          add("{gamma: " + fmt(g) + ", kv_per_s: " + fmt(kv) + ", kj_Nms_per_rad: " + fmt(kj) + "}",
              [=](fw::ControllerGains& c) {
                c.td_vdc->gamma = g;
                c.td_vdc->kv_per_s = kv;
                c.td_vdc->kj_Nms_per_rad = kj;
              });
        }
      }
    }
  } else if (name == "smc_pflc") {
    for (double k : {20.0, 40.0, 80.0, 160.0, 320.0, 640.0}) {
      for (double eta : {12.5, 25.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0}) {
        for (double phi : {0.0005, 0.001, 0.002, 0.005, 0.01, 0.05, 0.2}) {
          add("{k_per_s: " + fmt(k) + ", eta_rad_s2: " + fmt(eta) + ", phi_rad_s: " + fmt(phi) + "}",
              [=](fw::ControllerGains& c) {
                c.smc_pflc->k_per_s = k;
                c.smc_pflc->eta_rad_s2 = eta;
                c.smc_pflc->phi_rad_s = phi;
              });
        }
      }
    }
  } else if (name == "ctc") {
    for (double kp : {100.0, 400.0, 1600.0, 6400.0, 25600.0, 102400.0, 409600.0, 1638400.0}) {
      for (double kd : {20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0, 2560.0, 5120.0, 10240.0}) {
        add("{kp_per_s2: " + fmt(kp) + ", kd_per_s: " + fmt(kd) + "}", [=](fw::ControllerGains& c) {
          c.ctc->kp_per_s2 = kp;
          c.ctc->kd_per_s = kd;
        });
      }
    }
  } else if (name == "pd_g") {
    // Scales of the fixed reference gains (PdGravityParams' defaults), not of the scenario's
    // current ones, so that rerunning the sweep gives the same grid.
    const fw::PdGravityParams ref;
    const fw::JointVec kp0 = ref.kp_Nm_per_rad, kd0 = ref.kd_Nms_per_rad;
    for (double sp : {0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0}) {
      for (double sd : {0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0}) {
        add("{kp scale: " + fmt(sp) + ", kd scale: " + fmt(sd) + "}", [=](fw::ControllerGains& c) {
          c.pd_g->kp_Nm_per_rad = kp0 * sp;
          c.pd_g->kd_Nms_per_rad = kd0 * sd;
        });
      }
    }
  } else {
    throw std::invalid_argument("tune: unknown controller '" + name + "' (td_vdc, smc_pflc, ctc, pd_g)");
  }
  return out;
}

}  // namespace

int runTune(const config::Scenario& s, const TuneOptions& o) {
  const auto listed = s.firmware.controllers.names();
  if (std::find(listed.begin(), listed.end(), o.controller) == listed.end()) {
    throw std::invalid_argument("tune: scenario " + s.name + " does not list controller '" + o.controller + "'");
  }
  std::vector<Candidate> cands = grid(s, o.controller);
  {  // the progress line ends before the table
    Progress progress("tune " + o.controller, cands.size(), "candidates", o.progress);
    parallelFor(cands.size(), [&](std::size_t i) {
      Candidate& c = cands[i];
      const RunResult r = runController(c.scenario, o.controller, 10);
      c.finite = r.metrics.finite;
      c.within_limits = r.metrics.within_torque_limits;
      c.post_fault_rmse_m = r.metrics.post_fault_cart_rmse_m;
      c.converged = r.metrics.converged;
      c.t_c_s = r.metrics.t_c_s;
      c.objective_rad = c.finite ? r.metrics.max_active_err_after_tc_rad : std::numeric_limits<double>::infinity();
      progress.tick();
    });
  }
  std::vector<std::size_t> order(cands.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  // Lexicographic, the same for every controller (docs/tuning.md): finite, then settled before
  // the fault, then (among settled ones) within the torque limits, then the smallest max
  // active-joint error over [t_c, end], then the smallest post-fault Cartesian RMSe.
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const Candidate& x = cands[a];
    const Candidate& y = cands[b];
    if (x.finite != y.finite) return x.finite;
    if (x.converged != y.converged) return x.converged;
    // Staying within the limits is a virtue only in a controller that does the job: among
    // candidates that never settle, a gentle one that loses the path must not beat one that
    // saturates and comes closer.
    if (x.converged && x.within_limits != y.within_limits) return x.within_limits;
    if (x.objective_rad != y.objective_rad) return x.objective_rad < y.objective_rad;
    // NaN (diverged before the fault: nothing to score) ranks last, keeping the order strict.
    const auto score = [](double v) { return std::isnan(v) ? std::numeric_limits<double>::infinity() : v; };
    return score(x.post_fault_rmse_m) < score(y.post_fault_rmse_m);
  });
  std::printf("tune %s on %s: %zu candidates; ranked by finite, settled before the fault, (if settled) within torque limits,\n"
              "then max active-joint error over [t_c, end], then post-fault Cartesian RMSe\n",
              o.controller.c_str(), s.name.c_str(), cands.size());
  std::printf("%-4s %-62s %7s %14s %16s %7s %7s %7s\n", "rank", "gains", "t_c [s]", "max|e_a| [rad]", "post RMSe [mm]",
              "finite", "settled", "in lim");
  for (std::size_t r = 0; r < order.size(); ++r) {
    const Candidate& c = cands[order[r]];
    std::printf("%-4zu %-62s %7.3f %14.3e %16.5f %7s %7s %7s\n", r + 1, c.label.c_str(), c.t_c_s, c.objective_rad,
                1e3 * c.post_fault_rmse_m, c.finite ? "yes" : "NO", c.converged ? "yes" : "no", c.within_limits ? "yes" : "no");
  }
  std::filesystem::create_directories(o.out_dir);
  const std::string path = o.out_dir + "/tuning_" + o.controller + ".json";
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  Json json_cands = Json::array();
  for (std::size_t r = 0; r < order.size(); ++r) {
    const Candidate& c = cands[order[r]];
    json_cands.push_back({
        {"rank", r + 1},
        {"gains", c.label},
        {"objective_rad", jsonNumber(c.objective_rad)},
        {"post_fault_cart_rmse_m", jsonNumber(c.post_fault_rmse_m)},
        {"t_c_s", jsonNumber(c.t_c_s)},
        {"converged", c.converged},
        {"finite", c.finite},
        {"within_torque_limits", c.within_limits},
    });
  }
  const Json j = {{"scenario", s.name}, {"controller", o.controller}, {"candidates", json_cands}};
  f << jsonText(j);
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path);
  std::printf("best: %s (wrote %s)\n", cands[order[0]].label.c_str(), path.c_str());
  return std::isfinite(cands[order[0]].objective_rad) ? 0 : 1;
}

}  // namespace tdvdc::app
