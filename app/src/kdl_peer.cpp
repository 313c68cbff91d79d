#include "kdl_peer.hpp"

#include <stdexcept>
#include <string>
#include <vector>

#include <kdl/chain.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/joint.hpp>
#include <kdl/rigidbodyinertia.hpp>
#include <kdl/rotationalinertia.hpp>
#include <kdl/segment.hpp>

namespace tdvdc::bench {
namespace {

KDL::Chain makeKdlChain(const fw::RobotModel& m) {
  KDL::Chain chain;
  for (std::size_t i = 0; i < fw::kNumJoints; ++i) {
    const fw::DhRow& dh = m.dh[i];
    const fw::LinkInertia& l = m.links[i];
    const fw::Mat3& I = l.inertia_com_DH_kgm2;
    const KDL::Joint joint(KDL::Joint::RotZ, 1.0, 0.0, m.drives[i].rotor_inertia_kgm2);
    const KDL::RigidBodyInertia inertia(
        l.mass_kg, KDL::Vector(l.com_DH_m.x(), l.com_DH_m.y(), l.com_DH_m.z()),
        KDL::RotationalInertia(I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(0, 2), I(1, 2)));
    chain.addSegment(KDL::Segment(joint, KDL::Frame::DH(dh.a_m, dh.alpha_rad, dh.d_m, 0.0), inertia));
  }
  return chain;
}

}  // namespace

struct KdlInverseDynamics::Impl {
  explicit Impl(const fw::RobotModel& m)
      : chain(makeKdlChain(m)),
        solver(chain, KDL::Vector(m.gravity_W_m_s2.x(), m.gravity_W_m_s2.y(), m.gravity_W_m_s2.z())),
        q(fw::kNumJoints), qd(fw::kNumJoints), qdd(fw::kNumJoints), tau(fw::kNumJoints),
        f_ext(fw::kNumJoints, KDL::Wrench::Zero()) {}
  KDL::Chain chain;
  KDL::ChainIdSolver_RNE solver;  // holds a reference to chain (declared first)
  KDL::JntArray q, qd, qdd, tau;
  KDL::Wrenches f_ext;
};

KdlInverseDynamics::KdlInverseDynamics(const fw::RobotModel& model) : impl_(std::make_unique<Impl>(model)) {}

KdlInverseDynamics::~KdlInverseDynamics() = default;

void KdlInverseDynamics::inverseDynamics(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s,
                                         const fw::JointVec& qdd_rad_s2, fw::JointVec& tau_Nm) {
  Impl& d = *impl_;
  d.q.data = q_rad;
  d.qd.data = qd_rad_s;
  d.qdd.data = qdd_rad_s2;
  const int rc = d.solver.CartToJnt(d.q, d.qd, d.qdd, d.f_ext, d.tau);
  if (rc < 0) throw std::runtime_error("KDL ChainIdSolver_RNE failed: " + std::string(d.solver.strError(rc)));
  tau_Nm = d.tau.data;
}

}  // namespace tdvdc::bench
