// The MuJoCo plant of the arm: rigid-body dynamics integrated by MuJoCo 2.2.2 from an MJCF model
// generated out of the robot model. MuJoCo types stay out of this header, so nothing but sim_hal
// compiles or links against MuJoCo.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Geometry>

#include "tdvdc/firmware/robot_model.hpp"
#include "tdvdc/sim_hal/mjcf.hpp"

namespace tdvdc::sim {

class MujocoPlant {
 public:
  // Throws std::runtime_error carrying MuJoCo's own message if the model does not compile, and
  // std::invalid_argument for joint friction with the RK4 integrator (see MjcfOptions).
  MujocoPlant(const fw::RobotModel& model, const MjcfOptions& options);
  ~MujocoPlant();
  MujocoPlant(const MujocoPlant&) = delete;
  MujocoPlant& operator=(const MujocoPlant&) = delete;

  // Sets time 0 and the joint state, and recomputes everything derived from it.
  void reset(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s) noexcept;
  // One integrator step of timestep_s with the joint torques held constant over it (friction,
  // when enabled, comes on top).
  void step(const fw::JointVec& tau_Nm) noexcept;

  [[nodiscard]] fw::JointVec position() const noexcept;
  [[nodiscard]] fw::JointVec velocity() const noexcept;
  [[nodiscard]] fw::JointVec acceleration() const noexcept;  // of the last step
  [[nodiscard]] double time_s() const noexcept;
  [[nodiscard]] double timestep_s() const noexcept;
  [[nodiscard]] bool finite() const noexcept;  // false once the state has blown up
  // Kinetic + potential energy of the current state (needs MjcfOptions::energy).
  [[nodiscard]] double totalEnergy_J() const noexcept;
  [[nodiscard]] Eigen::Isometry3d flangePose() const noexcept;

  // Changes a joint's friction online (a dead actuator can leave its joint frictionless).
  // No effect unless the plant was built with joint_friction.
  void setJointFriction(int joint_index, double coulomb_Nm, double viscous_Nms_per_rad) noexcept;
  // Holding brake: 0 releases it; > 0 makes it a slipping friction of that many N m until the
  // joint rests, then a stiff hold (creep ~ load / 1e7 rad/s). Integrated implicitly as a joint
  // damping, like the friction; while any brake acts, an RK4 plant steps with semi-implicit
  // Euler (RK4 treats damping explicitly).
  void setBrake(int joint_index, double holding_torque_Nm) noexcept;
  [[nodiscard]] bool braked(int joint_index) const noexcept;
  // Friction (and brake) torque acting on the joints over the last step (zero without either).
  [[nodiscard]] fw::JointVec frictionTorque() const noexcept;

  // MuJoCo's own inverse dynamics and inertia at a given state, on scratch data (validation).
  void inverseDynamics(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s,
                       const fw::JointVec& qdd_rad_s2, fw::JointVec& tau_Nm) const noexcept;
  void massMatrix(const fw::JointVec& q_rad, fw::JointMat& M_kgm2) const noexcept;

  [[nodiscard]] const std::string& mjcf() const noexcept { return mjcf_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string mjcf_;
};

}  // namespace tdvdc::sim
