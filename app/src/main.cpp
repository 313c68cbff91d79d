// tdvdc: the command-line program. Sub-commands:
//   demo   the simulated arm under gravity with a joint-5 actuator failure (the main job until
//          the TD-VDC controller lands)
//   mjcf   print the MuJoCo model generated from a model file
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "cli.hpp"
#include "config/config_error.hpp"
#include "config/model_file.hpp"
#include "demo.hpp"
#include "tdvdc/sim_hal/mjcf.hpp"

namespace {

constexpr const char* kUsage =
    "usage: tdvdc <command> [options]\n"
    "commands:\n"
    "  demo [--plant-model F] [--nominal-model F] [--sensing ideal|realistic] [--duration S]\n"
    "       [--fault-time S] [--fault-joint N]\n"
    "       simulated UR10 holding a pose under gravity; joint N's actuator dies at S seconds\n"
    "  mjcf [--model F]   print the MuJoCo model generated from a model file\n"
    "  help               this text\n";

const std::string kDataDir = TDVDC_DATA_DIR;

int run(const std::vector<std::string>& args) {
  if (args.empty() || args[0] == "help" || args[0] == "--help" || args[0] == "-h") {
    std::fputs(kUsage, stdout);
    return args.empty() ? 2 : 0;
  }
  const std::string command = args[0];
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  if (command == "demo") {
    const tdvdc::app::Options opt(rest, {"--plant-model", "--nominal-model", "--sensing", "--duration",
                                         "--fault-time", "--fault-joint"}, {});
    tdvdc::app::DemoOptions d;
    d.plant_model_path = opt.get("--plant-model", kDataDir + "/models/ur10_cb3.yaml");
    d.nominal_model_path = opt.get("--nominal-model", kDataDir + "/models/ur10_paper_table1.yaml");
    const std::string sensing = opt.get("--sensing", "ideal");
    if (sensing != "ideal" && sensing != "realistic") {
      throw tdvdc::app::UsageError("option --sensing = '" + sensing + "': expected ideal or realistic");
    }
    d.realistic = sensing == "realistic";
    d.duration_s = opt.getDouble("--duration", 4.0, 0.0, 3600.0);
    d.fault_time_s = opt.getDouble("--fault-time", 2.0, 0.0, 3600.0);
    const double joint = opt.getDouble("--fault-joint", 5.0, 1.0, 6.0);
    if (joint != static_cast<int>(joint)) {
      throw tdvdc::app::UsageError("option --fault-joint: expected a joint number 1..6");
    }
    d.fault_joint = static_cast<int>(joint);
    return tdvdc::app::runDemo(d);
  }
  if (command == "mjcf") {
    const tdvdc::app::Options opt(rest, {"--model"}, {});
    const auto model = tdvdc::config::loadRobotModel(opt.get("--model", kDataDir + "/models/ur10_cb3.yaml"));
    std::fputs(tdvdc::sim::makeMjcf(model, tdvdc::sim::MjcfOptions{}).c_str(), stdout);
    return 0;
  }
  throw tdvdc::app::UsageError("unknown command '" + command + "'\n" + kUsage);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const tdvdc::app::UsageError& e) {
    std::fprintf(stderr, "tdvdc: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tdvdc: error: %s\n", e.what());
    return 1;
  }
}
