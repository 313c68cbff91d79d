#include "tdvdc/sim_hal/sim_options.hpp"

#include <charconv>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>

namespace tdvdc::sim {

namespace {

[[noreturn]] void refuse(const std::string& key, const std::string& value, const std::string& allowed) {
  throw std::invalid_argument("sim option " + key + " = " + value + " is not allowed: expected " + allowed);
}

// Shortest text that reads back as v (0.03, not 0.029999999999999999).
std::string str(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

void requireRange(const std::string& key, double v, double lo, double hi, const std::string& allowed) {
  if (!std::isfinite(v) || v < lo || v > hi) refuse(key, str(v), allowed);
}

}  // namespace

SimOptions SimOptions::ideal() { return SimOptions{}; }

SimOptions SimOptions::realistic() {
  SimOptions o;
  o.integrator = Integrator::kEuler;
  o.encoder_counts_per_rev = 1u << 20;
  o.encoder_noise_counts = 0.5;
  o.velocity_from_encoder = true;
  o.torque_quantum_Nm = 0.01;
  o.transport_delay_cycles = 1;
  o.joint_friction = true;
  // A 2 kg tool the controllers are not told about: 5 cm out along the flange axis, the
  // inertia of a 5 cm-radius solid sphere.
  o.payload.mass_kg = 2.0;
  o.payload.com_flange_m = fw::Vec3(0.0, 0.0, 0.05);
  o.payload.inertia_com_kgm2 = fw::Mat3::Identity() * (0.4 * 2.0 * 0.05 * 0.05);
  return o;
}

void validate(const SimOptions& o) {
  requireRange("period_s", o.period_s, 1e-6, 0.1, "a period in [1e-6, 0.1] s");
  if (o.substeps < 1 || o.substeps > 1000) refuse("substeps", std::to_string(o.substeps), "an integer in [1, 1000]");
  if (o.encoder_counts_per_rev > (1u << 31)) {
    refuse("encoder_counts_per_rev", std::to_string(o.encoder_counts_per_rev), "0 (ideal) or at most 2^31");
  }
  requireRange("encoder_noise_counts", o.encoder_noise_counts, 0.0, 1e6, "a finite RMS >= 0");
  if (o.encoder_noise_counts > 0.0 && o.encoder_counts_per_rev == 0) {
    refuse("encoder_noise_counts", str(o.encoder_noise_counts), "0 when encoder_counts_per_rev is 0 (ideal encoder)");
  }
  if (o.joint_friction && o.integrator == Integrator::kRk4) {
    refuse("integrator", "rk4", "euler or implicit when joint_friction is on (friction is integrated implicitly)");
  }
  requireRange("friction_smoothing_rad_s", o.friction_smoothing_rad_s, 1e-9, 1.0, "a velocity in [1e-9, 1] rad/s");
  requireRange("torque_quantum_Nm", o.torque_quantum_Nm, 0.0, 10.0, "a step in [0, 10] N m (0 = ideal)");
  if (o.transport_delay_cycles < 0 || o.transport_delay_cycles > 100) {
    refuse("transport_delay_cycles", std::to_string(o.transport_delay_cycles), "an integer in [0, 100]");
  }
  if (o.drive_silent_timeout_cycles < 0) {
    refuse("drive_silent_timeout_cycles", std::to_string(o.drive_silent_timeout_cycles), "an integer >= 0");
  }
  requireRange("brake_engage_delay_s", o.brake_engage_delay_s, 0.0, 0.024,
               "a delay in [0, 0.024] s (UR: braking starts within 24 ms)");
  requireRange("brake_torque_fraction", o.brake_torque_fraction, 0.05, 10.0, "a fraction of the torque limit in [0.05, 10]");
  requireRange("payload.mass_kg", o.payload.mass_kg, 0.0, 100.0, "a mass in [0, 100] kg");
  if (!o.payload.com_flange_m.allFinite()) refuse("payload.com_m", "non-finite", "a finite 3-vector");
  if (o.payload.mass_kg > 0.0) {
    const fw::Mat3& I = o.payload.inertia_com_kgm2;
    if (!I.allFinite() || (I - I.transpose()).norm() > 1e-12 * (1.0 + I.norm())) {
      refuse("payload.inertia_kgm2", "non-symmetric or non-finite", "a symmetric positive-definite 3x3 tensor");
    }
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<fw::Mat3>(I).eigenvalues();
    if (ev.minCoeff() <= 0.0 || ev[0] + ev[1] < ev[2]) {
      refuse("payload.inertia_kgm2", "eigenvalues " + str(ev[0]) + ", " + str(ev[1]) + ", " + str(ev[2]),
             "a positive-definite tensor satisfying the triangle inequality");
    }
  }
  for (std::size_t i = 0; i < o.faults.size(); ++i) {
    const FaultSpec& f = o.faults[i];
    const std::string key = "faults[" + std::to_string(i) + "]";
    if (f.joint < 1 || f.joint > fw::kNumJoints) refuse(key + ".joint", std::to_string(f.joint), "a joint number 1..6");
    if (f.at_cycle < -1) refuse(key + ".at_cycle", std::to_string(f.at_cycle), "a cycle >= 0, or -1 to schedule by time");
    if (f.at_cycle < 0) requireRange(key + ".at_s", f.at_s, 0.0, 1e9, "a finite time >= 0 s");
    if (f.kind == FaultKind::kTorqueCapped && !(f.torque_fraction >= 0.0 && f.torque_fraction < 1.0)) {
      refuse(key + ".torque_fraction", str(f.torque_fraction), "a fraction in [0, 1)");
    }
    if (f.kind == FaultKind::kEmcy && f.error_code == 0) {
      refuse(key + ".error_code", "0", "an EMCY error code 0x0001..0xFFFF (0x0000 is 'no error')");
    }
    if (f.kind != FaultKind::kEmcy && f.error_code != 0) {
      refuse(key + ".error_code", std::to_string(f.error_code), "0 unless kind is emcy");
    }
    const bool dead = f.kind == FaultKind::kActuatorDeadReported || f.kind == FaultKind::kActuatorDeadSilent;
    if (f.frictionless && !dead) {
      refuse(key + ".frictionless", "true", "false unless kind is actuator_dead_reported or actuator_dead_silent");
    }
  }
}

std::int64_t faultStartCycle(const FaultSpec& f, double period_s) noexcept {
  if (f.at_cycle >= 0) return f.at_cycle;
  // The small slack keeps 2.0 s / 1e-4 s at cycle 20000 despite rounding in the division.
  return static_cast<std::int64_t>(std::ceil(f.at_s / period_s - 1e-9));
}

bool isBusOnly(FaultKind kind) noexcept {
  return kind == FaultKind::kHeartbeatStop || kind == FaultKind::kLinkDown || kind == FaultKind::kDriveReset;
}

void refuseBusOnlyFaults(const SimOptions& o, const std::string& backend) {
  for (std::size_t i = 0; i < o.faults.size(); ++i) {
    if (!isBusOnly(o.faults[i].kind)) continue;
    throw std::invalid_argument("faults[" + std::to_string(i) + "].kind = " + toString(o.faults[i].kind) +
                                " is not allowed with " + backend +
                                ": it exists only on a CAN bus (the drive server, tdvdc drives, backend socketcan); "
                                "expected one of actuator_dead_reported, actuator_dead_silent, drive_silent, "
                                "encoder_frozen, torque_capped, drive_trip, drive_not_enabled, bus_off, emcy");
  }
}

const char* toString(FaultKind kind) {
  switch (kind) {
    case FaultKind::kActuatorDeadReported: return "actuator_dead_reported";
    case FaultKind::kActuatorDeadSilent: return "actuator_dead_silent";
    case FaultKind::kDriveSilent: return "drive_silent";
    case FaultKind::kEncoderFrozen: return "encoder_frozen";
    case FaultKind::kTorqueCapped: return "torque_capped";
    case FaultKind::kDriveTrip: return "drive_trip";
    case FaultKind::kDriveNotEnabled: return "drive_not_enabled";
    case FaultKind::kBusOff: return "bus_off";
    case FaultKind::kEmcy: return "emcy";
    case FaultKind::kHeartbeatStop: return "heartbeat_stop";
    case FaultKind::kLinkDown: return "link_down";
    case FaultKind::kDriveReset: return "drive_reset";
  }
  return "?";
}

const char* toString(Integrator integrator) {
  switch (integrator) {
    case Integrator::kEuler: return "euler";
    case Integrator::kRk4: return "rk4";
    case Integrator::kImplicit: return "implicit";
  }
  return "?";
}

const char* toString(Disturbance disturbance) {
  switch (disturbance) {
    case Disturbance::kNone: return "none";
    case Disturbance::kPaperEq33: return "paper_eq33";
  }
  return "?";
}

}  // namespace tdvdc::sim
