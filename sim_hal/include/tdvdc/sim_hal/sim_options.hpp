// Options of the simulated drives and plant: integration, sensing and actuation realism, payload,
// disturbance and fault injection. Plain data, validated by validate() at set-up.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::sim {

enum class Integrator : std::uint8_t { kEuler, kRk4, kImplicit };

enum class Disturbance : std::uint8_t {
  kNone,
  kPaperEq33,  // tau_d = [exp(-5t) sin 2t, cos 2t, cos 2t, 0, 0, 0] N m  (paper eq. 33)
};

enum class FaultKind : std::uint8_t {
  kActuatorDeadReported,  // zero torque delivered; drive reports Fault + EMCY; measured torque 0
  kActuatorDeadSilent,    // zero torque delivered; drive reports nothing; measured = commanded
  kDriveSilent,           // no feedback at all (sequence stops); drive zeroes torque after its own timeout
  kEncoderFrozen,         // position stuck at its last value, velocity 0; actuator still works
  kTorqueCapped,          // delivers torque_fraction x command; measured torque = delivered
  kDriveTrip,             // a transient drive fault (an over-current trip): Fault + EMCY, disabled,
                          // latched until a fault-reset edge; the actuator works again after it
  kDriveNotEnabled,       // the drive leaves operation enabled (switch on disabled), no fault bit,
                          // no EMCY: it stops powering its actuator and ignores the enable
  kBusOff,                // the whole bus (`joint` is ignored): no frame gets through either way, the
                          // exchange reports kBusError; every drive holds, then brakes on its link timeout
  kEmcy,                  // the drive sends an EMCY with `error_code` and goes to Fault, disabled,
                          // latched until a fault-reset edge: drive_trip with a code of its own
  // Bus-level kinds: only sim::CanDriveServer (`tdvdc drives`) acts on them; the in-process
  // backends refuse them (refuseBusOnlyFaults) and SimulatedDrives ignores them.
  kHeartbeatStop,         // the node stops producing heartbeats (70n); its PDOs continue
  kLinkDown,              // the drive server sets the joint's interface down (SIOCSIFFLAGS)
  kDriveReset,            // the node resets: boot-up 70n#00, pre-operational, switch on disabled,
                          // no PDOs, its brake engaged, until the master restarts it
};

// One injected fault. Times are simulated time from the start of the run; the fault begins at
// the first control cycle whose start time is >= at_s (or at cycle at_cycle when at_cycle >= 0).
struct FaultSpec {
  int joint = 1;                   // 1-based joint number, as in the paper (1..6)
  FaultKind kind = FaultKind::kActuatorDeadReported;
  double at_s = 0.0;
  std::int64_t at_cycle = -1;      // >= 0: schedule by cycle instead of time
  double torque_fraction = 0.5;    // kTorqueCapped only, in [0, 1)
  std::uint16_t error_code = 0;    // kEmcy only: the EMCY / 0x603F code, 0x0001..0xFFFF
  bool frictionless = false;       // dead actuators only: the joint loses its friction too
};

struct Payload {
  double mass_kg = 0.0;
  fw::Vec3 com_flange_m = fw::Vec3::Zero();  // in the flange (DH 6) frame
  fw::Mat3 inertia_com_kgm2 = fw::Mat3::Zero();
};

struct SimOptions {
  double period_s = 1e-4;     // control period: zero-order hold over it
  int substeps = 1;           // plant steps per control period
  Integrator integrator = Integrator::kRk4;

  // Sensing (per drive, same for all joints).
  std::uint32_t encoder_counts_per_rev = 0;  // 0: ideal (no quantization)
  double encoder_noise_counts = 0.0;         // RMS, Gaussian, on the position reading
  bool velocity_from_encoder = false;        // drive velocity = backward difference of the reading
  bool torque_feedback = true;               // drives report measured torque
  std::uint64_t noise_seed = 1;

  // Actuation.
  double torque_quantum_Nm = 0.0;   // 0: ideal; else commands rounded to this step
  int transport_delay_cycles = 0;   // command applied this many periods late
  bool joint_friction = false;      // plant applies the model's Coulomb and viscous friction
  double friction_smoothing_rad_s = 1e-3;  // Coulomb smoothed as tanh(qd / v_s) (see mjcf.hpp)
  int drive_silent_timeout_cycles = 10;  // a silent drive holds its last command this long, then zero + brake
  // Holding brakes (spring-applied, engaged on DriveCommand::brake or a link timeout). The brake
  // bites after brake_engage_delay_s (UR: braking starts within 24 ms) and then acts as a
  // slipping friction of brake_torque_fraction x the joint's torque limit until the joint rests.
  double brake_engage_delay_s = 0.01;
  double brake_torque_fraction = 1.0;

  Payload payload;
  Disturbance disturbance = Disturbance::kNone;
  std::vector<FaultSpec> faults;

  // The presets the scenarios start from. "ideal": RK4, perfect sensing and actuation, no
  // friction. "realistic": semi-implicit Euler (friction needs an implicit damping treatment,
  // and it keeps the plant > 20x real time), 2^20 counts/rev encoders with noise and encoder-
  // differentiated velocity, 0.01 N m torque steps, one period of transport delay, joint
  // friction, and a 2 kg payload the controllers do not know about.
  static SimOptions ideal();
  static SimOptions realistic();
};

// Throws std::invalid_argument naming the option, the value and what is allowed.
void validate(const SimOptions& options);

// The first control cycle at which `fault` is active: at_cycle, or the first cycle whose start
// time is >= at_s. Over CAN in lockstep this is the SYNC count (one plant step per SYNC).
[[nodiscard]] std::int64_t faultStartCycle(const FaultSpec& fault, double period_s) noexcept;
// True for the kinds that exist only on a CAN bus (heartbeat_stop, link_down, drive_reset).
[[nodiscard]] bool isBusOnly(FaultKind kind) noexcept;
// For a backend without a bus (the in-process simulated drives, with or without the codec):
// throws std::invalid_argument naming faults[i].kind, its value and what is allowed, for the
// first bus-only kind. `backend` names the backend in the message.
void refuseBusOnlyFaults(const SimOptions& options, const std::string& backend);

const char* toString(FaultKind kind);
const char* toString(Integrator integrator);
const char* toString(Disturbance disturbance);

}  // namespace tdvdc::sim
