// Shared test fixtures: the shipped model files and a few poses.
#pragma once

#include <numbers>
#include <string>

#include "config/model_file.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::test {

inline const std::string kDataDir = TDVDC_DATA_DIR;

inline fw::RobotModel cb3Model() { return config::loadRobotModel(kDataDir + "/models/ur10_cb3.yaml"); }
inline fw::RobotModel paperModel() {
  return config::loadRobotModel(kDataDir + "/models/ur10_paper_table1.yaml");
}

// UR's home pose (upright, control.md §10).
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

}  // namespace tdvdc::test
