#include "tdvdc/sim_hal/plant.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>

#include <mujoco/mujoco.h>

namespace tdvdc::sim {

namespace {

constexpr const char* kModelFileName = "tdvdc_arm.xml";

mjModel* compile(const std::string& mjcf) {
  // mjVFS holds 2000 file names inline (~2 MB): keep it off the stack.
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  if (mj_makeEmptyFileVFS(vfs.get(), kModelFileName, static_cast<int>(mjcf.size())) != 0) {
    throw std::runtime_error("MuJoCo: cannot create the in-memory model file");
  }
  const int index = mj_findFileVFS(vfs.get(), kModelFileName);
  std::memcpy(vfs->filedata[index], mjcf.data(), mjcf.size());
  char error[1024] = {0};
  mjModel* m = mj_loadXML(kModelFileName, vfs.get(), error, sizeof(error));
  mj_deleteVFS(vfs.get());
  if (m == nullptr) {
    throw std::runtime_error(std::string("MuJoCo rejected the generated arm model: ") + error);
  }
  return m;
}

}  // namespace

struct MujocoPlant::Impl {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  mjData* scratch = nullptr;  // for inverse dynamics / inertia queries
  int flange_site = -1;
  bool friction = false;
  double smoothing_rad_s = 1e-3;
  fw::JointVec coulomb_Nm = fw::JointVec::Zero();
  fw::JointVec viscous_Nms_per_rad = fw::JointVec::Zero();
  fw::JointVec brake_Nm = fw::JointVec::Zero();  // holding torque of each engaged brake, 0 = released
  int base_integrator = mjINT_EULER;
  ~Impl() {
    if (scratch != nullptr) mj_deleteData(scratch);
    if (d != nullptr) mj_deleteData(d);
    if (m != nullptr) mj_deleteModel(m);
  }
};

MujocoPlant::MujocoPlant(const fw::RobotModel& model, const MjcfOptions& options)
    : impl_(std::make_unique<Impl>()), mjcf_(makeMjcf(model, options)) {
  if (options.joint_friction && options.integrator == Integrator::kRk4) {
    throw std::invalid_argument(
        "joint friction with integrator rk4 is refused: the smoothed Coulomb law's slope at rest is far "
        "too stiff for an explicit damping term; use integrator euler or implicit");
  }
  if (options.joint_friction && !(options.friction_smoothing_rad_s > 0.0 && std::isfinite(options.friction_smoothing_rad_s))) {
    throw std::invalid_argument("friction_smoothing_rad_s must be a finite velocity > 0");
  }
  impl_->m = compile(mjcf_);
  impl_->friction = options.joint_friction;
  impl_->smoothing_rad_s = options.friction_smoothing_rad_s;
  for (int i = 0; i < fw::kNumJoints; ++i) {
    impl_->coulomb_Nm[i] = model.drives[static_cast<std::size_t>(i)].coulomb_friction_Nm;
    impl_->viscous_Nms_per_rad[i] = model.drives[static_cast<std::size_t>(i)].viscous_friction_Nms_per_rad;
  }
  if (impl_->m->nv != fw::kNumJoints) {
    throw std::runtime_error("MuJoCo model has " + std::to_string(impl_->m->nv) +
                             " degrees of freedom, expected 6");
  }
  impl_->d = mj_makeData(impl_->m);
  impl_->scratch = mj_makeData(impl_->m);
  impl_->flange_site = mj_name2id(impl_->m, mjOBJ_SITE, "flange");
  impl_->base_integrator = impl_->m->opt.integrator;
  reset(fw::JointVec::Zero(), fw::JointVec::Zero());
}

MujocoPlant::~MujocoPlant() = default;

void MujocoPlant::reset(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s) noexcept {
  mj_resetData(impl_->m, impl_->d);
  impl_->brake_Nm.setZero();
  impl_->m->opt.integrator = impl_->base_integrator;
  if (!impl_->friction) {
    for (int i = 0; i < fw::kNumJoints; ++i) impl_->m->dof_damping[i] = 0.0;
  }
  for (int i = 0; i < fw::kNumJoints; ++i) {
    impl_->d->qpos[i] = q_rad[i];
    impl_->d->qvel[i] = qd_rad_s[i];
  }
  mj_forward(impl_->m, impl_->d);
}

void MujocoPlant::step(const fw::JointVec& tau_Nm) noexcept {
  mjModel* m = impl_->m;
  mjData* d = impl_->d;
  for (int i = 0; i < fw::kNumJoints; ++i) d->qfrc_applied[i] = tau_Nm[i];
  if (impl_->friction) {
    // f(qd) = -xi tanh(qd / v_s) - b_v qd as a joint damping b = xi tanh(|qd| / v_s) / |qd| + b_v
    // (the secant of f through 0, -> xi / v_s at rest), which MuJoCo applies implicitly at the
    // new velocity: stable at any step and never reversing a joint by friction alone. It lags
    // the true law by the fraction of velocity lost in one step (a few % on a joint that stops
    // within a few steps). A tangent linearisation was tried: it chatters at +-h xi / (2 M).
    for (int i = 0; i < fw::kNumJoints; ++i) {
      const double speed = std::abs(d->qvel[i]);
      const double x = speed / impl_->smoothing_rad_s;
      const double coulomb = x < 1e-8 ? impl_->coulomb_Nm[i] / impl_->smoothing_rad_s
                                      : impl_->coulomb_Nm[i] * std::tanh(x) / speed;
      m->dof_damping[i] = coulomb + impl_->viscous_Nms_per_rad[i];
    }
  }
  bool any_brake = false;
  for (int i = 0; i < fw::kNumJoints; ++i) {
    const double hold = impl_->brake_Nm[i];
    if (hold <= 0.0) {
      if (!impl_->friction) m->dof_damping[i] = 0.0;
      continue;
    }
    // The same secant trick: a slipping brake gives hold / |qd| (its full torque against the
    // motion); near rest the damping saturates at a stiff hold.
    constexpr double kHoldDamping_Nms_per_rad = 1e7;
    const double speed = std::abs(d->qvel[i]);
    const double b = speed * kHoldDamping_Nms_per_rad > hold ? hold / speed : kHoldDamping_Nms_per_rad;
    m->dof_damping[i] = (impl_->friction ? m->dof_damping[i] : 0.0) + b;
    any_brake = true;
  }
  m->opt.integrator = any_brake && impl_->base_integrator == mjINT_RK4 ? mjINT_EULER : impl_->base_integrator;
  mj_step(m, d);
}

void MujocoPlant::setBrake(int joint_index, double holding_torque_Nm) noexcept {
  if (joint_index < 0 || joint_index >= fw::kNumJoints) return;
  impl_->brake_Nm[joint_index] = std::isfinite(holding_torque_Nm) && holding_torque_Nm > 0.0 ? holding_torque_Nm : 0.0;
}

bool MujocoPlant::braked(int joint_index) const noexcept {
  return joint_index >= 0 && joint_index < fw::kNumJoints && impl_->brake_Nm[joint_index] > 0.0;
}

fw::JointVec MujocoPlant::frictionTorque() const noexcept {
  fw::JointVec tau = fw::JointVec::Zero();
  for (int i = 0; i < fw::kNumJoints; ++i) tau[i] = -impl_->m->dof_damping[i] * impl_->d->qvel[i];
  return tau;
}

fw::JointVec MujocoPlant::position() const noexcept {
  return Eigen::Map<const fw::JointVec>(impl_->d->qpos);
}
fw::JointVec MujocoPlant::velocity() const noexcept {
  return Eigen::Map<const fw::JointVec>(impl_->d->qvel);
}
fw::JointVec MujocoPlant::acceleration() const noexcept {
  return Eigen::Map<const fw::JointVec>(impl_->d->qacc);
}
double MujocoPlant::time_s() const noexcept { return impl_->d->time; }
double MujocoPlant::timestep_s() const noexcept { return impl_->m->opt.timestep; }

bool MujocoPlant::finite() const noexcept {
  for (int i = 0; i < fw::kNumJoints; ++i) {
    if (!std::isfinite(impl_->d->qpos[i]) || !std::isfinite(impl_->d->qvel[i])) return false;
  }
  return true;
}

double MujocoPlant::totalEnergy_J() const noexcept {
  // mj_step leaves energy[] of the state it started from: recompute for the current state.
  mj_energyPos(impl_->m, impl_->d);
  mj_energyVel(impl_->m, impl_->d);
  return impl_->d->energy[0] + impl_->d->energy[1];
}

Eigen::Isometry3d MujocoPlant::flangePose() const noexcept {
  mj_kinematics(impl_->m, impl_->d);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const int s = impl_->flange_site;
  T.translation() = Eigen::Map<const Eigen::Vector3d>(impl_->d->site_xpos + 3 * s);
  T.linear() =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(impl_->d->site_xmat + 9 * s);
  return T;
}

void MujocoPlant::setJointFriction(int joint_index, double coulomb_Nm,
                                   double viscous_Nms_per_rad) noexcept {
  if (joint_index < 0 || joint_index >= fw::kNumJoints) return;
  impl_->coulomb_Nm[joint_index] = coulomb_Nm;
  impl_->viscous_Nms_per_rad[joint_index] = viscous_Nms_per_rad;
  if (!impl_->friction) return;
  impl_->m->dof_damping[joint_index] = 0.0;  // set afresh by the next step
}

void MujocoPlant::inverseDynamics(const fw::JointVec& q_rad, const fw::JointVec& qd_rad_s,
                                  const fw::JointVec& qdd_rad_s2,
                                  fw::JointVec& tau_Nm) const noexcept {
  mjData* s = impl_->scratch;
  for (int i = 0; i < fw::kNumJoints; ++i) {
    s->qpos[i] = q_rad[i];
    s->qvel[i] = qd_rad_s[i];
    s->qacc[i] = qdd_rad_s2[i];
  }
  // Validation queries ask for the rigid body (plus armature) alone: no friction.
  double damping[fw::kNumJoints];
  for (int i = 0; i < fw::kNumJoints; ++i) {
    damping[i] = impl_->m->dof_damping[i];
    impl_->m->dof_damping[i] = 0.0;
  }
  mj_inverse(impl_->m, s);
  for (int i = 0; i < fw::kNumJoints; ++i) impl_->m->dof_damping[i] = damping[i];
  for (int i = 0; i < fw::kNumJoints; ++i) tau_Nm[i] = s->qfrc_inverse[i];
}

void MujocoPlant::massMatrix(const fw::JointVec& q_rad, fw::JointMat& M_kgm2) const noexcept {
  mjData* s = impl_->scratch;
  for (int i = 0; i < fw::kNumJoints; ++i) s->qpos[i] = q_rad[i];
  mj_kinematics(impl_->m, s);
  mj_comPos(impl_->m, s);
  mj_crb(impl_->m, s);
  double dense[fw::kNumJoints * fw::kNumJoints];
  mj_fullM(impl_->m, dense, s->qM);
  M_kgm2 = Eigen::Map<const Eigen::Matrix<double, fw::kNumJoints, fw::kNumJoints, Eigen::RowMajor>>(dense);
}

}  // namespace tdvdc::sim
