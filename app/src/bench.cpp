// tdvdc-bench: the project's benchmark program. Prints median / p99 / max figures measured on
// this machine (never asserted by a test: the VM is noisy and not real-time).
//   plant: simulated-drive cycles (plant included) per wall second, as a real-time factor,
//          median of --runs runs of --sim-seconds simulated seconds each.
//   inverse dynamics: our RNEA vs MuJoCo's mj_inverse on the same UR10.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "cli.hpp"
#include "config/model_file.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/firmware/dynamics.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using namespace tdvdc;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const auto idx = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(idx, v.size() - 1)];
}

// Real-time factor of the simulated drives: simulated seconds per wall second.
double plantRealTimeFactor(const fw::RobotModel& plant_model, const sim::SimOptions& options,
                           double sim_seconds) {
  sim::SimOptions o = options;
  o.disturbance = sim::Disturbance::kPaperEq33;
  sim::SimulatedDrives drives(plant_model, o);
  const fw::Chain chain = fw::makeChain(plant_model);
  fw::JointVec q_hold;
  q_hold << 0.0, -1.2, 1.6, 0.3, -0.8, 0.0;
  hal::BusFeedback fb;
  drives.reset(q_hold, fw::JointVec::Zero(), fb);
  fw::JointVec g;
  fw::gravityTorques(chain, q_hold, g);
  const double kp[6] = {4000, 4000, 2000, 400, 400, 50};
  const double kd[6] = {200, 200, 100, 10, 10, 1};
  hal::BusCommands cmd;
  const auto cycles = static_cast<long>(sim_seconds / o.period_s);
  const auto t0 = Clock::now();
  for (long k = 0; k < cycles; ++k) {
    for (std::size_t j = 0; j < 6; ++j) {
      const auto& d = fb.drive[j];
      cmd.drive[j] = {g[static_cast<int>(j)] + kp[j] * (q_hold[static_cast<int>(j)] - d.position_rad) -
                          kd[j] * d.velocity_rad_s,
                      true, false};
    }
    drives.cycle(cmd, fb);
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  return sim_seconds / wall;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const app::Options opt(std::vector<std::string>(argv + 1, argv + argc),
                           {"--runs", "--sim-seconds", "--plant-model"}, {"--json"});
    const int runs = static_cast<int>(opt.getDouble("--runs", 5, 1, 1000));
    const double sim_seconds = opt.getDouble("--sim-seconds", 2.0, 0.01, 3600);
    const std::string data = TDVDC_DATA_DIR;
    const fw::RobotModel plant_model =
        config::loadRobotModel(opt.get("--plant-model", data + "/models/ur10_cb3.yaml"));

    struct Case { const char* name; sim::SimOptions options; };
    std::vector<Case> cases = {{"ideal", sim::SimOptions::ideal()}, {"realistic", sim::SimOptions::realistic()}};
    std::vector<double> rtf_median;
    for (const Case& c : cases) {
      std::vector<double> rtf;
      for (int r = 0; r < runs; ++r) rtf.push_back(plantRealTimeFactor(plant_model, c.options, sim_seconds));
      rtf_median.push_back(median(rtf));
      if (!opt.has("--json")) {
        std::printf("plant %-9s (integrator %s, %d substep(s), period %.0e s): real-time factor median %.1f"
                    " (min %.1f, max %.1f) over %d runs of %.1f s\n",
                    c.name, sim::toString(c.options.integrator), c.options.substeps, c.options.period_s,
                    median(rtf), *std::min_element(rtf.begin(), rtf.end()),
                    *std::max_element(rtf.begin(), rtf.end()), runs, sim_seconds);
      }
    }

    // Inverse dynamics, ours vs MuJoCo's, at the same random states.
    const fw::Chain chain = fw::makeChain(plant_model);
    const sim::MujocoPlant plant(plant_model, sim::MjcfOptions{});
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    constexpr int kStates = 256, kReps = 200;
    std::vector<fw::JointVec> q(kStates), qd(kStates), qdd(kStates);
    for (int s = 0; s < kStates; ++s) {
      for (int j = 0; j < 6; ++j) {
        q[static_cast<std::size_t>(s)][j] = u(rng);
        qd[static_cast<std::size_t>(s)][j] = u(rng);
        qdd[static_cast<std::size_t>(s)][j] = u(rng);
      }
    }
    auto timeIt = [&](auto&& f) {
      std::vector<double> per_call_us;
      fw::JointVec tau;
      double sink = 0.0;
      for (int rep = 0; rep < kReps; ++rep) {
        const auto t0 = Clock::now();
        for (std::size_t s = 0; s < kStates; ++s) {
          f(q[s], qd[s], qdd[s], tau);
          sink += tau[0];
        }
        per_call_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / kStates);
      }
      if (sink == 12345.678) std::puts("");  // keeps the calls from being optimised away
      return per_call_us;
    };
    const auto ours = timeIt([&](const auto& a, const auto& b, const auto& c, auto& t) {
      fw::inverseDynamics(chain, a, b, c, t);
    });
    const auto mj = timeIt([&](const auto& a, const auto& b, const auto& c, auto& t) {
      plant.inverseDynamics(a, b, c, t);
    });
    if (opt.has("--json")) {
      std::printf("{\"plant_realtime_factor\": {\"ideal\": %.3f, \"realistic\": %.3f}, "
                  "\"peers_inverse_dynamics_us\": {\"ours\": %.4f, \"mujoco\": %.4f}}\n",
                  rtf_median[0], rtf_median[1], median(ours), median(mj));
    } else {
      std::printf("inverse dynamics [us per call]: ours median %.3f p99 %.3f max %.3f; MuJoCo mj_inverse"
                  " median %.3f p99 %.3f max %.3f; ratio ours/MuJoCo %.2f\n",
                  median(ours), percentile(ours, 0.99), *std::max_element(ours.begin(), ours.end()),
                  median(mj), percentile(mj, 0.99), *std::max_element(mj.begin(), mj.end()),
                  median(ours) / median(mj));
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tdvdc-bench: %s\n", e.what());
    return 1;
  }
}
