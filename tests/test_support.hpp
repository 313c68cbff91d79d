// Shared test fixtures: the shipped model files and a few poses.
#pragma once

#include <chrono>
#include <filesystem>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "config/model_file.hpp"
#include "tdvdc/firmware/baselines.hpp"
#include "tdvdc/firmware/cartesian_task.hpp"
#include "tdvdc/firmware/control_model.hpp"
#include "tdvdc/firmware/robot_model.hpp"
#include "tdvdc/firmware/task_feasibility.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/sim_hal/sim_options.hpp"

namespace tdvdc::test {

inline const std::string kDataDir = TDVDC_DATA_DIR;

inline fw::RobotModel cb3Model() { return config::loadRobotModel(kDataDir + "/models/ur10_cb3.yaml"); }
inline fw::RobotModel paperModel() {
  return config::loadRobotModel(kDataDir + "/models/ur10_paper_table1.yaml");
}

// UR's home pose (upright, docs/derivations.md §10).
inline fw::JointVec homePose() {
  constexpr double h = std::numbers::pi / 2.0;
  fw::JointVec q;
  q << 0.0, -h, h, -h, -h, 0.0;
  return q;
}

// A pose in which gravity loads joints 2-5 (axis 5 tilted 0.7 rad from vertical).
inline fw::JointVec loadedPose() {
  fw::JointVec q;
  q << 0.0, -1.2, 1.6, 0.3, -0.8, 0.0;
  return q;
}

// A fresh directory under the system's temp dir for one test, removed with everything in it at
// the end of the scope; the name carries the test's name and a time stamp, so concurrent runs
// (another build's suite) never share one.
class ScopedTempDir {
 public:
  explicit ScopedTempDir(const std::string& prefix) {
    const auto stamp = std::chrono::steady_clock::now().time_since_epoch().count();
    path_ = std::filesystem::temp_directory_path() /
            (prefix + std::to_string(stamp) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(path_);
  }
  ~ScopedTempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScopedTempDir(const ScopedTempDir&) = delete;
  ScopedTempDir& operator=(const ScopedTempDir&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  [[nodiscard]] std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// An injected fault on `joint` (1-based) from cycle `at_cycle`, or from `at_s` when at_cycle < 0;
// a capped torque delivers 30 %.
inline sim::FaultSpec faultSpec(sim::FaultKind kind, int joint, long at_cycle, double at_s = 0.0) {
  sim::FaultSpec f;
  f.kind = kind;
  f.joint = joint;
  f.at_cycle = at_cycle;
  f.at_s = at_s;
  f.torque_fraction = 0.3;
  return f;
}

// A firmware part (controller, task, feasibility check) on its own control model, for unit tests
// of the part: the model lives as long as the part (in the firmware, FirmwareAssembly owns one
// model that every part shares). TD-VDC's model carries its gamma (1 when gamma is out of range,
// so that the controller itself refuses it, with its own message).
struct ModelHolder {
  fw::ControlModel control_model;
  explicit ModelHolder(const fw::RobotModel& m, double gamma) : control_model(m, gamma) {}
};
inline double gammaFor(const fw::TdVdcParams& p) { return p.gamma > 0.0 && p.gamma < 2.0 ? p.gamma : 1.0; }
template <class P>
double gammaFor(const P&) {
  return 1.0;
}

template <class C, class P>
class Standalone : private ModelHolder, public C {
 public:
  Standalone(const fw::RobotModel& m, const P& p) : ModelHolder(m, gammaFor(p)), C(control_model, p) {}
  [[nodiscard]] const fw::ControlModel& model() const noexcept { return control_model; }
};
using TdVdc = Standalone<fw::TdVdcController, fw::TdVdcParams>;
using SmcPflc = Standalone<fw::SmcPflcController, fw::SmcPflcParams>;
using Ctc = Standalone<fw::ComputedTorqueController, fw::ComputedTorqueParams>;
using PdG = Standalone<fw::PdGravityController, fw::PdGravityParams>;

class Task : private ModelHolder, public fw::CartesianTask {
 public:
  Task(const fw::RobotModel& m, const fw::CubicPath& path, const fw::Mat3& R, const fw::JointVec& guess,
       const fw::CartesianTaskParams& p)
      : ModelHolder(m, 1.0), fw::CartesianTask(control_model, path, R, guess, p) {}
  [[nodiscard]] const fw::ControlModel& model() const noexcept { return control_model; }
};

// In the rtcheck preset Eigen itself also asserts on any heap use while this guard is alive.
struct EigenNoMalloc {
#ifdef EIGEN_RUNTIME_NO_MALLOC
  EigenNoMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~EigenNoMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
#endif
};

}  // namespace tdvdc::test
