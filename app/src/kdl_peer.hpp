// Orocos KDL as a peer of our dynamics (benchmark and cross-check only; firmware never links it):
// the same UR10 as a KDL::Chain, inverse dynamics by KDL::ChainIdSolver_RNE.
#pragma once

#include <memory>

#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::bench {

// One KDL segment per joint: a RotZ joint followed by Frame::DH(a_i, alpha_i, d_i, 0), so the
// segment's tip frame is DH frame i, the frame the model file gives each link's COM and inertia
// in (used as given, not via fw::makeChain, so the check also covers that conversion). Joint i's
// KDL inertia is the model's rotor inertia I_m, which ChainIdSolver_RNE adds as I_m qdd_i, the
// same term fw::inverseDynamics adds. Gravity: the model's, in the base frame.
class KdlInverseDynamics {
 public:
  explicit KdlInverseDynamics(const fw::RobotModel& model);
  ~KdlInverseDynamics();
  // The solver keeps a reference to the chain: neither may move.
  KdlInverseDynamics(const KdlInverseDynamics&) = delete;
  KdlInverseDynamics& operator=(const KdlInverseDynamics&) = delete;

  // tau = M(q) qdd + c(q, qd) + g(q) + I_m qdd, as fw::inverseDynamics. Throws on a KDL error.
  void inverseDynamics(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s, const fw::JointVec& qdd_rad_s2,
                       fw::JointVec& tau_Nm);

 private:
  struct Impl;  // keeps KDL's headers out of this one
  std::unique_ptr<Impl> impl_;
};

}  // namespace tdvdc::bench
