// The robot model as plain data: the one description of the arm that the controllers, the
// estimators and the simulated plant are all built from. It is filled once at start-up (by the
// model-file loader outside firmware/) and is const afterwards.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

namespace tdvdc::fw {

inline constexpr int kNumJoints = 6;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using JointVec = Eigen::Matrix<double, kNumJoints, 1>;
using JointMat = Eigen::Matrix<double, kNumJoints, kNumJoints>;

// Standard Denavit-Hartenberg row i: T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
struct DhRow {
  double a_m = 0.0;
  double d_m = 0.0;
  double alpha_rad = 0.0;
};

// Rigid-body data of link i, expressed in DH frame i (the convention UR publishes in).
struct LinkInertia {
  double mass_kg = 0.0;
  Vec3 com_DH_m = Vec3::Zero();             // centre of mass in DH frame i
  Mat3 inertia_com_DH_kgm2 = Mat3::Zero();  // about the centre of mass, DH-frame-i axes
};

struct JointLimits {
  double position_min_rad = 0.0;
  double position_max_rad = 0.0;
  double velocity_max_rad_s = 0.0;
  double torque_max_Nm = 0.0;
};

// Joint (actuator) side: reflected rotor inertia and friction seen at the joint.
struct JointDrive {
  double rotor_inertia_kgm2 = 0.0;
  double coulomb_friction_Nm = 0.0;
  double viscous_friction_Nms_per_rad = 0.0;
};

struct RobotModel {
  std::string name;
  Vec3 gravity_W_m_s2 = Vec3(0.0, 0.0, -9.81);  // gravity in the base (world) frame
  std::array<DhRow, kNumJoints> dh{};
  std::array<LinkInertia, kNumJoints> links{};
  std::array<JointLimits, kNumJoints> limits{};
  std::array<JointDrive, kNumJoints> drives{};
};

}  // namespace tdvdc::fw
