#include "tdvdc/sim_hal/mjcf.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "tdvdc/firmware/chain.hpp"

namespace tdvdc::sim {

namespace {

// Writes doubles so that they read back bit-identical.
struct Writer {
  std::ostringstream os;
  Writer() { os.precision(17); }
  void vec(const fw::Vec3& v) { os << v.x() << ' ' << v.y() << ' ' << v.z(); }
  void quat(const fw::Mat3& R) {
    const Eigen::Quaterniond q(R);
    os << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z();
  }
  // ' pos=".." quat=".." mass=".." diaginertia=".."' of a body's inertial element. We give
  // MuJoCo the principal axes (Eigen's direct 3x3 solver, exact to rounding) rather than a
  // fullinertia, which MuJoCo's compiler diagonalises iteratively to only ~1e-10.
  void inertial(double mass_kg, const fw::Vec3& com_m, const fw::Mat3& inertia_com_kgm2) {
    const Eigen::SelfAdjointEigenSolver<fw::Mat3> eig(inertia_com_kgm2);
    fw::Mat3 axes = eig.eigenvectors();
    if (axes.determinant() < 0.0) axes.col(2) = -axes.col(2);  // a proper rotation
    os << "pos=\"";
    vec(com_m);
    os << "\" quat=\"";
    quat(axes);
    os << "\" mass=\"" << mass_kg << "\" diaginertia=\"";
    vec(eig.eigenvalues());
    os << '"';
  }
};

const char* integratorName(Integrator i) {
  switch (i) {
    case Integrator::kEuler: return "Euler";
    case Integrator::kRk4: return "RK4";
    case Integrator::kImplicit: return "implicit";
  }
  return "RK4";
}

}  // namespace

std::string makeMjcf(const fw::RobotModel& model, const MjcfOptions& options) {
  // The same {B_i} frames and inertial conversion the firmware uses (one piece of code); the
  // kinematics are cross-checked against an independent DH product in the tests.
  const fw::Chain chain = fw::makeChain(model);
  Writer w;
  auto& os = w.os;
  os << "<mujoco model=\"" << (model.name.empty() ? "arm" : model.name) << "\">\n";
  os << "  <compiler angle=\"radian\"/>\n";
  os << "  <option timestep=\"" << options.timestep_s << "\" integrator=\""
     << integratorName(options.integrator) << "\" gravity=\"";
  w.vec(model.gravity_W_m_s2);
  os << "\">\n";
  // No geometry, hence no contacts: the arm is a pure multibody.
  os << "    <flag contact=\"disable\" energy=\"" << (options.energy ? "enable" : "disable")
     << "\"/>\n";
  os << "  </option>\n  <worldbody>\n";
  std::string indent = "    ";
  for (int i = 0; i < fw::kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const fw::ChainLink& l = chain.link[k];
    const fw::JointDrive& drive = model.drives[k];
    os << indent << "<body name=\"link" << i + 1 << "\" pos=\"";
    w.vec(l.p_parent_m);
    os << "\" quat=\"";
    w.quat(l.R_parent);
    os << "\">\n";
    os << indent << "  <joint name=\"joint" << i + 1
       << "\" type=\"hinge\" axis=\"0 0 1\" pos=\"0 0 0\" limited=\"false\" armature=\""
       << drive.rotor_inertia_kgm2 << "\"/>\n";  // friction: see MjcfOptions::joint_friction
    os << indent << "  <inertial ";
    w.inertial(l.mass_kg, l.com_B_m, l.inertia_com_B_kgm2);
    os << "/>\n";
    indent += "  ";
  }
  os << indent << "<site name=\"flange\" pos=\"";
  w.vec(chain.p_flange_B6_m);
  os << "\" quat=\"";
  w.quat(chain.R_flange_B6);
  os << "\"/>\n";
  if (options.payload.mass_kg > 0.0) {
    const fw::Vec3 com_B6 = chain.p_flange_B6_m + chain.R_flange_B6 * options.payload.com_flange_m;
    const fw::Mat3 I_B6 =
        chain.R_flange_B6 * options.payload.inertia_com_kgm2 * chain.R_flange_B6.transpose();
    os << indent << "<body name=\"payload\">\n" << indent << "  <inertial ";
    w.inertial(options.payload.mass_kg, com_B6, I_B6);
    os << "/>\n" << indent << "</body>\n";
  }
  for (int i = fw::kNumJoints - 1; i >= 0; --i) {
    indent.resize(indent.size() - 2);
    os << indent << "</body>\n";
  }
  os << "  </worldbody>\n</mujoco>\n";
  return os.str();
}

}  // namespace tdvdc::sim
