#include "tdvdc/firmware/baselines.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>

#include "tdvdc/firmware/dynamics.hpp"

namespace tdvdc::fw {

namespace {

// The reduced (passive-set) system: at most 6 x 6, never on the heap.
using ReducedMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kNumJoints, kNumJoints>;
using ReducedVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kNumJoints, 1>;

constexpr JointMask kAllJoints = static_cast<JointMask>((1u << kNumJoints) - 1u);

// Set-up only: "<name> = <value> is out of range: must be <range>".
[[noreturn]] void refuse(const std::string& name, double value, const char* range) {
  std::ostringstream msg;
  msg << name << " = " << value << " is out of range: must be " << range;
  throw std::invalid_argument(msg.str());
}

void requirePositive(const std::string& name, double value) {
  if (!std::isfinite(value) || !(value > 0.0)) refuse(name, value, "finite and > 0");
}

void requireNonNegative(const std::string& name, double value) {
  if (!std::isfinite(value) || !(value >= 0.0)) refuse(name, value, "finite and >= 0");
}

std::string jointName(const char* what, int j) { return std::string(what) + "[" + std::to_string(j) + "]"; }

inline double sat(double x) noexcept { return std::clamp(x, -1.0, 1.0); }

}  // namespace

namespace detail {

BaselineBase::BaselineBase(const ControlModel& control_model) : chain_(&control_model.chain()) {
  const RobotModel& model = control_model.model();
  for (int j = 0; j < kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const double tmax = model.limits[k].torque_max_Nm;
    const double xi = model.drives[k].coulomb_friction_Nm;
    requirePositive("model.limits[" + std::to_string(j) + "].torque_max_Nm", tmax);
    requireNonNegative("model.drives[" + std::to_string(j) + "].coulomb_friction_Nm", xi);
    torque_max_Nm_[j] = tmax;
    coulomb_Nm_[j] = xi;
  }
}

void BaselineBase::reset(const JointVec& /*q_rad*/, const JointVec& /*qd_rad_s*/,
                         const JointVec& /*tau_applied_Nm*/) noexcept {
  // These laws are static maps of the current sample: there is no history to re-seed. Like
  // TdVdcController::reset, a reset starts fully actuated; the caller re-applies setPassive.
  passive_ = kNoJoints;
  braked_ = kNoJoints;
}

void BaselineBase::setPassive(JointMask passive, const JointVec& /*q_rad*/, const JointVec& /*qd_rad_s*/) noexcept {
  passive_ = static_cast<JointMask>(passive & kAllJoints);
  braked_ = kNoJoints;
}

void BaselineBase::finish(const JointVec& tau_required_Nm, ControlOutput& out) const noexcept {
  out.saturated = kNoJoints;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive_, j)) {
      out.tau_required_Nm[j] = 0.0;
      out.tau_Nm[j] = 0.0;
      continue;
    }
    const double req = tau_required_Nm[j];
    const double lim = torque_max_Nm_[j];
    out.tau_required_Nm[j] = req;
    double cmd = 0.0;
    if (std::isfinite(req)) cmd = std::clamp(req, -lim, lim);
    if (!(cmd == req)) out.saturated = static_cast<JointMask>(out.saturated | (1u << j));
    out.tau_Nm[j] = cmd;
  }
  out.passive_required_torque_max_Nm = 0.0;
}

void BaselineBase::pflTorque(const JointVec& q_rad, const JointVec& qd_rad_s, const JointVec& v_rad_s2,
                             JointVec& tau_Nm) const noexcept {
  // Passive entries of v are dropped (whatever reference the caller left there). A braked joint
  // is at rest (qdd = 0, as an active joint told to hold): only the free ones are solved for.
  const auto free = static_cast<JointMask>(passive_ & ~braked_);
  JointVec qdd = v_rad_s2;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive_, j)) qdd[j] = 0.0;
  }
  const int n_free = maskCount(free);
  if (n_free == 0) {
    // tau = M^ qdd + h^ in one Newton-Euler pass.
    inverseDynamics(*chain_, q_rad, qd_rad_s, qdd, tau_Nm);
    for (int j = 0; j < kNumJoints; ++j) {
      if (inMask(passive_, j)) tau_Nm[j] = 0.0;
    }
    return;
  }
  if (n_free == kNumJoints) {
    tau_Nm.setZero();
    return;
  }
  JointMat M;
  massMatrix(*chain_, q_rad, M);
  JointVec h;
  inverseDynamics(*chain_, q_rad, qd_rad_s, JointVec::Zero(), h);

  // Collocated PFL written through the accelerations: with qdd_A = v_A, the passive rows
  // M_PA v_A + M_PP qdd_P + h_P = 0 give qdd_P = -M_PP^-1 (M_PA v_A + h_P), and then the active rows
  // of M qdd + h are M_AA v_A - M_AP M_PP^-1 (M_PA v_A + h_P) + h_A = M~ v_A + h~ exactly, while
  // the passive rows vanish. Only the |P| x |P| block has to be factorised.
  std::array<int, kNumJoints> P{};
  int np = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(free, j)) P[static_cast<std::size_t>(np++)] = j;
  }
  JointVec b;
  b.noalias() = M * qdd;
  b += h;  // passive rows: M_PA v_A + h_P
  ReducedMat Mpp(np, np);
  ReducedVec r(np);
  for (int i = 0; i < np; ++i) {
    const auto pi = static_cast<std::size_t>(i);
    r[i] = b[P[pi]];
    for (int k = 0; k < np; ++k) Mpp(i, k) = M(P[pi], P[static_cast<std::size_t>(k)]);
  }
  const Eigen::LLT<ReducedMat> llt(Mpp);  // M_PP is a principal block of an SPD matrix
  const ReducedVec qdd_p = llt.solve(r);
  for (int i = 0; i < np; ++i) qdd[P[static_cast<std::size_t>(i)]] = -qdd_p[i];
  tau_Nm.noalias() = M * qdd;
  tau_Nm += h;
  for (int j = 0; j < kNumJoints; ++j) {
    if (inMask(passive_, j)) tau_Nm[j] = 0.0;
  }
}

void BaselineBase::addFrictionFeedForward(const JointVec& qd_r_rad_s, double eps_rad_s,
                                          JointVec& tau_Nm) const noexcept {
  for (int j = 0; j < kNumJoints; ++j) {
    if (!inMask(passive_, j)) tau_Nm[j] += coulomb_Nm_[j] * std::tanh(qd_r_rad_s[j] / eps_rad_s);
  }
}

}  // namespace detail

// ---- SMC-PFLC ----------------------------------------------------------------------------------

SmcPflcController::SmcPflcController(const ControlModel& nominal_model, const SmcPflcParams& params)
    : BaselineBase(nominal_model), p_(params) {
  requirePositive("SmcPflcParams.lambda_per_s", p_.lambda_per_s);
  requireNonNegative("SmcPflcParams.k_per_s", p_.k_per_s);
  requireNonNegative("SmcPflcParams.eta_rad_s2", p_.eta_rad_s2);
  requirePositive("SmcPflcParams.phi_rad_s", p_.phi_rad_s);
  requirePositive("SmcPflcParams.friction_smoothing_rad_s", p_.friction_smoothing_rad_s);
}

void SmcPflcController::step(const ControlInput& in, ControlOutput& out) noexcept {
  const double lambda = p_.lambda_per_s;
  const JointVec e = in.ref.q_rad - in.q_rad;
  const JointVec ed = in.ref.qd_rad_s - in.qd_rad_s;
  const JointVec s = ed + lambda * e;
  JointVec v;
  for (int j = 0; j < kNumJoints; ++j) {
    v[j] = in.ref.qdd_rad_s2[j] + lambda * ed[j] + p_.k_per_s * s[j] + p_.eta_rad_s2 * sat(s[j] / p_.phi_rad_s);
  }
  JointVec tau;
  pflTorque(in.q_rad, in.qd_rad_s, v, tau);
  if (p_.friction_compensation) {
    const JointVec qd_r = in.ref.qd_rad_s + lambda * e;
    addFrictionFeedForward(qd_r, p_.friction_smoothing_rad_s, tau);
  }
  finish(tau, out);
}

// ---- computed torque ---------------------------------------------------------------------------

ComputedTorqueController::ComputedTorqueController(const ControlModel& nominal_model,
                                                   const ComputedTorqueParams& params)
    : BaselineBase(nominal_model), p_(params) {
  requireNonNegative("ComputedTorqueParams.kp_per_s2", p_.kp_per_s2);
  requirePositive("ComputedTorqueParams.kd_per_s", p_.kd_per_s);
  requirePositive("ComputedTorqueParams.friction_smoothing_rad_s", p_.friction_smoothing_rad_s);
}

void ComputedTorqueController::step(const ControlInput& in, ControlOutput& out) noexcept {
  const JointVec e = in.ref.q_rad - in.q_rad;
  const JointVec ed = in.ref.qd_rad_s - in.qd_rad_s;
  const JointVec v = in.ref.qdd_rad_s2 + p_.kd_per_s * ed + p_.kp_per_s2 * e;
  JointVec tau;
  pflTorque(in.q_rad, in.qd_rad_s, v, tau);
  if (p_.friction_compensation) {
    const JointVec qd_r = in.ref.qd_rad_s + (p_.kp_per_s2 / p_.kd_per_s) * e;
    addFrictionFeedForward(qd_r, p_.friction_smoothing_rad_s, tau);
  }
  finish(tau, out);
}

// ---- PD + gravity ------------------------------------------------------------------------------

PdGravityController::PdGravityController(const ControlModel& nominal_model, const PdGravityParams& params)
    : BaselineBase(nominal_model), p_(params) {
  for (int j = 0; j < kNumJoints; ++j) {
    requireNonNegative(jointName("PdGravityParams.kp_Nm_per_rad", j), p_.kp_Nm_per_rad[j]);
    requireNonNegative(jointName("PdGravityParams.kd_Nms_per_rad", j), p_.kd_Nms_per_rad[j]);
  }
}

void PdGravityController::step(const ControlInput& in, ControlOutput& out) noexcept {
  JointVec g;
  gravityTorques(*chain_, in.q_rad, g);
  JointVec tau;
  for (int j = 0; j < kNumJoints; ++j) {
    tau[j] = p_.kp_Nm_per_rad[j] * (in.ref.q_rad[j] - in.q_rad[j]) +
             p_.kd_Nms_per_rad[j] * (in.ref.qd_rad_s[j] - in.qd_rad_s[j]) + g[j];
  }
  finish(tau, out);  // zeroes the passive joints
}

}  // namespace tdvdc::fw
