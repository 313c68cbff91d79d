// The fault monitor's detectors on the simulated drives: each injected fault kind is confirmed
// with the right code, joint and latency, and a fault-free run with realistic sensing raises
// nothing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <random>
#include <string>

#include "tdvdc/firmware/assembly.hpp"
#include "tdvdc/firmware/fault_monitor.hpp"
#include "tdvdc/firmware/reference_source.hpp"
#include "tdvdc/firmware/tdvdc.hpp"
#include "tdvdc/hal/control_loop.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using testing::HasSubstr;

struct Detection {
  std::optional<fw::FaultEvent> first;  // first confirmed event
  int events = 0;
};

// Every joint moving: a joint sinusoid around a loaded pose, the reference source of these tests
// (the firmware's is the Cartesian task, which leaves some joints still on the paper's path).
class JointSinusoid final : public fw::JointReferenceSource {
 public:
  JointSinusoid(const fw::JointVec& q0, const fw::JointVec& A, double w) : q0_(q0), A_(A), w_(w) {}
  void reset() noexcept override {}
  bool update(double t, fw::JointMask passive, const fw::JointVec& q, const fw::JointVec& qd,
              fw::JointReference& ref) noexcept override {
    ref.q_rad = q0_ + A_ * std::sin(w_ * t);
    ref.qd_rad_s = A_ * w_ * std::cos(w_ * t);
    ref.qdd_rad_s2 = -A_ * w_ * w_ * std::sin(w_ * t);
    for (int j = 0; j < fw::kNumJoints; ++j) {
      if (!fw::inMask(passive, j)) continue;
      ref.q_rad[j] = q[j];
      ref.qd_rad_s[j] = qd[j];
      ref.qdd_rad_s2[j] = 0.0;
    }
    return true;
  }
  void startBlend(const fw::JointVec&, const fw::JointVec&) noexcept override {}

 private:
  fw::JointVec q0_, A_;
  double w_;
};

// TD-VDC tracking the sinusoid on the CB3 plant with the paper model, through the firmware's own
// cycle (fw::FirmwareAssembly: the probe on the command and in the TDE's memory, the monitor,
// the mode machine) and bus adapter (hal::ControlLoop); one fault injected at `fault_cycle`.
Detection watch(sim::SimOptions o, std::optional<sim::FaultSpec> fault, fw::MonitorParams mp, long cycles) {
  const long fault_cycle = fault ? fault->at_cycle : -1;
  if (fault) o.faults.push_back(*fault);
  sim::SimulatedDrives drives(test::cb3Model(), o);
  fw::FirmwareConfig c;
  c.period_s = o.period_s;
  c.nominal_model = test::paperModel();
  fw::TdVdcParams tp;
  tp.period_s = o.period_s;
  if (o.velocity_from_encoder) {
    tp.gamma = 0.5;
    tp.tde_filter_hz = 150;
    c.velocity_filter_hz = 250;
  }
  c.controllers.td_vdc = tp;
  c.fault_handling = fw::FaultHandling::kMonitor;
  c.monitor = mp;
  // The encoder's count and noise, as app::FirmwareLoop gives them to the monitor from the plant.
  if (o.encoder_counts_per_rev > 0) {
    c.monitor.encoder_resolution_rad = std::max(mp.encoder_resolution_rad, 2.0 * std::numbers::pi / o.encoder_counts_per_rev);
  }
  c.monitor.encoder_noise_counts = std::max(mp.encoder_noise_counts, o.encoder_noise_counts);
  fw::TaskPath path;  // the Cartesian task the assembly builds (and its feasibility tables)
  path.flange_orientation_W << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  path.ik_branch_guess_rad << 0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0;
  path.waypoints = {{fw::Vec3(-0.898, -0.164, 0.492), fw::Vec3::Zero(), 0.0},
                    {fw::Vec3(-0.898, -0.164, 0.292), fw::Vec3::Zero(), 1.5}};
  const fw::JointVec q0 = test::loadedPose();
  fw::JointVec A;
  A << 0.2, 0.2, 0.2, 0.3, 0.3, 0.3;
  const double w = 2 * std::numbers::pi * 0.5;
  JointSinusoid reference(q0, A, w);
  fw::AssemblyOptions ao;
  ao.horizon_s = static_cast<double>(cycles) * o.period_s;
  ao.command_latency_cycles = drives.commandLatencyCycles();
  ao.reference = &reference;
  fw::FirmwareAssembly firmware(c, path, ao);
  hal::ControlLoop loop(firmware.cycle(), drives);
  hal::BusFeedback fb;
  drives.reset(q0, A * w, fb);
  loop.start(fb);
  Detection det;
  for (long k = 0; k < cycles; ++k) {
    loop.step(static_cast<double>(k) * o.period_s, o.period_s);
    const fw::MonitorOutput& mo = firmware.cycle().monitorOutput();
    for (int e = 0; e < mo.count; ++e) {
      if (!det.first) det.first = mo.events[static_cast<std::size_t>(e)];
      ++det.events;
    }
  }
  if (det.first && fault_cycle >= 0) {
    std::printf("detected %s on joint %d after %ld cycles\n", fw::faultName(det.first->code), det.first->joint + 1,
                static_cast<long>(det.first->cycle) - fault_cycle);
  }
  return det;
}

sim::FaultSpec fault(sim::FaultKind kind, int joint, long at_cycle) { return test::faultSpec(kind, joint, at_cycle); }

void expectDetected(const Detection& d, fw::FaultCode code, int joint, long at, long max_latency) {
  ASSERT_TRUE(d.first.has_value()) << "not detected";
  EXPECT_EQ(d.first->code, code) << fw::faultName(d.first->code);
  EXPECT_EQ(d.first->joint, joint - 1);
  const long latency = static_cast<long>(d.first->cycle) - at;
  EXPECT_GE(latency, 0) << "raised before the fault";
  EXPECT_LE(latency, max_latency);
}

constexpr long kAt = 5000;  // 0.5 s

TEST(FaultMonitor, DriveReportedDeadActuatorIsDetectedAtOnce) {
  const auto d = watch(sim::SimOptions::ideal(), fault(sim::FaultKind::kActuatorDeadReported, 5, kAt), {}, 6000);
  expectDetected(d, fw::FaultCode::kDriveReportedFault, 5, kAt, 10);
}

TEST(FaultMonitor, SilentDeadActuatorIsCaughtByTheTdeEffectivenessResidualIdealSensing) {
  // Measured = commanded (the current loop believes it), so a-c see nothing: detector d's case,
  // on every joint (the wrists through the probe), within the 200 cycles the issue allows.
  fw::MonitorParams mp;
  mp.actuator_effectiveness = true;
  for (int joint = 1; joint <= 6; ++joint) {
    const auto d = watch(sim::SimOptions::ideal(), fault(sim::FaultKind::kActuatorDeadSilent, joint, kAt), mp, 7000);
    expectDetected(d, fw::FaultCode::kActuatorIneffective, joint, kAt, 200);
  }
}

TEST(FaultMonitor, ProbeCatchesATorqueCappedWristWithoutTorqueFeedback) {
  // 30 % of the torque delivered: the TDE boosts the command until the joint moves as before,
  // so only the probe's command-boost test (or the response test) can tell.
  sim::SimOptions o = sim::SimOptions::ideal();
  o.torque_feedback = false;
  fw::MonitorParams mp;
  mp.actuator_effectiveness = true;
  for (int joint : {5, 6}) {
    const auto d = watch(o, fault(sim::FaultKind::kTorqueCapped, joint, kAt), mp, 7000);
    expectDetected(d, fw::FaultCode::kActuatorIneffective, joint, kAt, 200);
  }
}

TEST(FaultMonitor, ProbedFrozenEncoderIsBlamedOnTheEncoder) {
  // A frozen wrist encoder makes the probe response vanish too; the unchanged reading turns it
  // into kEncoderFrozen (the joint is unobservable: a stop, not a passive joint).
  fw::MonitorParams mp;
  mp.actuator_effectiveness = true;
  for (int joint : {5, 6}) {
    const auto d = watch(sim::SimOptions::ideal(), fault(sim::FaultKind::kEncoderFrozen, joint, kAt), mp, 7000);
    expectDetected(d, fw::FaultCode::kEncoderFrozen, joint, kAt, 50);
  }
}

TEST(FaultMonitor, ProbeIsOffWithoutDetectorD) {
  fw::MonitorParams mp;  // actuator_effectiveness off
  const fw::FaultMonitor m(mp);
  fw::JointVec p = fw::JointVec::Constant(1.0);
  m.probeTorques(p);
  EXPECT_TRUE(p.isZero(0.0));
  mp.actuator_effectiveness = true;
  double peak = 0.0;
  fw::FaultMonitor running(mp);
  fw::MonitorOutput out;
  for (int k = 0; k < mp.probe_window_cycles; ++k) {
    running.probeTorques(p);
    peak = std::max(peak, p.cwiseAbs().maxCoeff());
    running.update(fw::MonitorInput{}, out);
  }
  EXPECT_NEAR(peak, mp.probe_amplitude_Nm.maxCoeff(), 0.05 * mp.probe_amplitude_Nm.maxCoeff());
}

// Detector d with realistic sensing and no torque feedback: no false alarm over 2 s fault-free,
// and the silent dead actuator caught on joints 2, 3, 5. Realistic sensing needs the wrist-only
// probe at 4 N m (docs/fault_monitor.md: the heavy joints' response drowns in encoder noise).
TEST(FaultMonitor, DetectorDRealisticSensingNoFalseAlarmAndLoadedJoints) {
  sim::SimOptions o = sim::SimOptions::realistic();
  o.disturbance = sim::Disturbance::kPaperEq33;
  o.torque_feedback = false;
  fw::MonitorParams mp;
  mp.actuator_effectiveness = true;
  mp.probe_amplitude_Nm << 0.0, 0.0, 0.0, 4.0, 4.0, 4.0;
  const auto clean = watch(o, std::nullopt, mp, 20000);
  EXPECT_FALSE(clean.first.has_value()) << (clean.first ? fw::faultName(clean.first->code) : "") << " on joint "
                                        << (clean.first ? clean.first->joint + 1 : 0) << " at cycle "
                                        << (clean.first ? clean.first->cycle : 0);
  for (int joint : {2, 3, 5, 6}) {
    const auto d = watch(o, fault(sim::FaultKind::kActuatorDeadSilent, joint, kAt), mp, 8000);
    expectDetected(d, fw::FaultCode::kActuatorIneffective, joint, kAt, 200);
  }
}

TEST(FaultMonitor, TorqueCappedIsCaughtByTheTorqueResidual) {
  const auto d = watch(sim::SimOptions::ideal(), fault(sim::FaultKind::kTorqueCapped, 2, kAt), {}, 6000);
  expectDetected(d, fw::FaultCode::kTorqueTrackingResidual, 2, kAt, 10);
}

TEST(FaultMonitor, SilentDriveIsCaughtByFreshness) {
  const auto d = watch(sim::SimOptions::ideal(), fault(sim::FaultKind::kDriveSilent, 3, kAt), {}, 6000);
  expectDetected(d, fw::FaultCode::kFeedbackStale, 3, kAt, 10);
}

TEST(FaultMonitor, FrozenEncoderIsCaughtByPlausibility) {
  const auto d = watch(sim::SimOptions::ideal(), fault(sim::FaultKind::kEncoderFrozen, 4, kAt), {}, 6000);
  expectDetected(d, fw::FaultCode::kEncoderFrozen, 4, kAt, 200);
}

TEST(FaultMonitor, NoFalseDetectionFaultFreeWithRealisticSensing) {
  sim::SimOptions o = sim::SimOptions::realistic();
  o.disturbance = sim::Disturbance::kPaperEq33;
  fw::MonitorParams mp;
  const auto d = watch(o, std::nullopt, mp, 20000);
  EXPECT_FALSE(d.first.has_value()) << (d.first ? fw::faultName(d.first->code) : "") << " on joint "
                                    << (d.first ? d.first->joint + 1 : 0) << " at cycle " << (d.first ? d.first->cycle : 0);
}

TEST(FaultMonitor, InconsistentThresholdsAreRefused) {
  auto refusal = [](fw::MonitorParams p) -> std::string {
    try {
      fw::FaultMonitor m(p);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "accepted";
  };
  fw::MonitorParams p;
  p.torque_residual_cycles = 0;
  EXPECT_THAT(refusal(p), HasSubstr("torque_residual_cycles = 0"));
  p = {};
  p.boot_timeout_cycles = 2;
  EXPECT_THAT(refusal(p), HasSubstr("boot_timeout_cycles = 2"));
  p = {};
  p.torque_residual_rel = std::nan("");
  EXPECT_THAT(refusal(p), HasSubstr("torque_residual_rel = nan"));
  p = {};
  p.torque_residual_abs_Nm[2] = -1;
  EXPECT_THAT(refusal(p), HasSubstr("torque_residual_abs_Nm = -1"));
  p = {};
  p.torque_resolution_Nm[0] = -0.01;
  EXPECT_THAT(refusal(p), HasSubstr("torque_resolution_Nm = -0.01"));
  p = {};
  p.probe_ratio_margin = 0.6;  // above 1 - probe_min_ratio: the response test could never be judged
  EXPECT_THAT(refusal(p), HasSubstr("probe_ratio_margin = 0.6"));
  p = {};
  p.probe_noise_sigmas = 0.5;
  EXPECT_THAT(refusal(p), HasSubstr("probe_noise_sigmas = 0.5"));
}

// b's bound is abs + one torque step + rel |command|: a residual of one step (command and reading
// each rounded by half a step) is healthy, a residual just beyond the bound confirms after N cycles.
TEST(FaultMonitor, TorqueResidualBoundIncludesTheTorqueStep) {
  fw::MonitorParams p;
  p.torque_resolution_Nm = fw::JointVec::Constant(0.05);
  const double bound_Nm = p.torque_residual_abs_Nm[1] + 0.05 + p.torque_residual_rel * 2.0;  // at 2 N m commanded
  auto confirmedAfter = [&](double residual_Nm) {
    fw::FaultMonitor m(p);
    fw::MonitorInput in;
    fw::MonitorOutput out;
    in.tau_cmd_Nm = fw::JointVec::Constant(2.0);
    for (int k = 0; k < 20; ++k) {
      for (auto& d : in.drive) {
        d.torque_valid = true;
        d.torque_Nm = 2.0;
        d.sequence = static_cast<std::uint32_t>(k + 1);
      }
      in.drive[1].torque_Nm = 2.0 - residual_Nm;
      m.update(in, out);
      for (int e = 0; e < out.count; ++e) {
        if (out.events[static_cast<std::size_t>(e)].code == fw::FaultCode::kTorqueTrackingResidual) return k;
      }
    }
    return -1;
  };
  EXPECT_EQ(confirmedAfter(bound_Nm - 0.01), -1);
  // Cycle 0 has no command to answer (and is the enable wait's one sample); N = 3 from cycle 1.
  EXPECT_EQ(confirmedAfter(bound_Nm + 0.01), 3);
}

}  // namespace
}  // namespace tdvdc

namespace tdvdc {
namespace {

// d's probe against its friction regimes, on a synthetic joint: the monitor alone, fed a wrist
// whose velocity is its reference plus gain times the probe torque it was sent a cycle earlier.
// A healthy wrist coming to rest loses 30 % of its response while its velocity reverses within
// a probe period (Coulomb friction); a dead one loses all of it.
struct ProbeRun {
  long first_event_cycle = -1;
  fw::FaultCode code = fw::FaultCode::kNone;
  int events = 0;
};

// qd_ref: 0.3 rad/s until cycle 20000, down to rest by 20500, at rest after. `healthy_drop`:
// the response while the reference speed is below 4 probe amplitudes (0.7: a healthy wrist
// coming to rest; 1: no drop). `dead_at`: the response is 0 from that cycle on (-1: never).
// `drift_at`: from that cycle the healthy response drifts linearly down by `drift` over `drift_cycles`
// (a wrist at rest whose static torque wanders into the Coulomb band: stick-slip).
ProbeRun runProbeOnSyntheticWrist(double healthy_drop, long dead_at, long cycles, long drift_at = -1, double drift = 0.0,
                                  long drift_cycles = 1) {
  constexpr int kJ = 4;                   // joint 5, the paper's
  constexpr double kGain = 0.003;         // rad/s per N m at the probe's frequency
  fw::MonitorParams p;
  p.actuator_effectiveness = true;
  p.probe_amplitude_Nm = fw::JointVec::Zero();
  p.probe_amplitude_Nm[kJ] = 2.0;         // the probe's velocity amplitude: 0.006 rad/s
  p.torque_tracking = false;
  fw::FaultMonitor m(p);
  fw::MonitorInput in;
  fw::MonitorOutput out;
  ProbeRun r;
  double q_rad = 0.0, last_probe_Nm = 0.0;
  for (long c = 0; c < cycles; ++c) {
    const double qd_ref = c < 20000 ? 0.3 : c < 20500 ? 0.3 * static_cast<double>(20500 - c) / 500.0 : 0.0;
    double gain = std::abs(qd_ref) < 4.0 * kGain * p.probe_amplitude_Nm[kJ] ? healthy_drop * kGain : kGain;
    if (drift_at >= 0 && c >= drift_at) {
      gain *= 1.0 - drift * std::min(1.0, static_cast<double>(c - drift_at) / static_cast<double>(drift_cycles));
    }
    const bool dead = dead_at >= 0 && c >= dead_at;
    if (dead) gain = 0.0;
    // A dead joint sags a little under its load (at rest its encoder would otherwise freeze, and
    // a frozen reading is blamed on the encoder).
    const double qd = qd_ref + gain * last_probe_Nm + (dead ? 1e-3 : 0.0);
    q_rad += qd * p.period_s;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      auto& d = in.drive[static_cast<std::size_t>(j)];
      d.sequence = static_cast<std::uint32_t>(c + 1);
      d.position_rad = j == kJ ? q_rad : 0.0;
      d.velocity_rad_s = j == kJ ? qd : 0.0;
    }
    in.qd_ref_rad_s = fw::JointVec::Zero();
    in.qd_ref_rad_s[kJ] = qd_ref;
    fw::JointVec probe = fw::JointVec::Zero();
    m.probeTorques(probe);
    in.tau_cmd_Nm = probe;
    m.update(in, out);
    last_probe_Nm = probe[kJ];
    for (int e = 0; e < out.count; ++e) {
      if (r.events++ == 0) {
        r.first_event_cycle = c;
        r.code = out.events[static_cast<std::size_t>(e)].code;
      }
    }
  }
  return r;
}

TEST(FaultMonitorProbe, AHealthyWristComingToRestRaisesNothing) {
  // The response drops to 0.7 through the reversal and stays there at rest: below the tight
  // 0.8, above the 0.5 floor that holds until the rest is steady, and learned by then.
  const ProbeRun r = runProbeOnSyntheticWrist(0.7, -1, 40000);
  EXPECT_EQ(r.events, 0) << "first at cycle " << r.first_event_cycle << ": " << fw::faultName(r.code);
}

TEST(FaultMonitorProbe, ADeadWristIsConfirmedInEveryRegimeAtTheTightMarginWhereSteady) {
  fw::MonitorParams p;
  const ProbeRun slid = runProbeOnSyntheticWrist(1.0, -1, 20000);  // healthy, sliding throughout
  EXPECT_EQ(slid.events, 0);
  // A dead joint in each regime: sliding (cycle 10000), at rest for long (35000), and while coming
  // to rest (20300, the 0.5 floor, the reference following the response: slower).
  const ProbeRun sliding = runProbeOnSyntheticWrist(0.7, 10000, 20000);
  ASSERT_GE(sliding.first_event_cycle, 10000);
  EXPECT_EQ(sliding.code, fw::FaultCode::kActuatorIneffective);
  // The window loses 1/160 per cycle: the tight 0.8 is crossed after 32, plus N = 5 to confirm
  // (at the 0.5 floor it would take 85: these bounds fail if the steady regimes lose the margin).
  EXPECT_LE(sliding.first_event_cycle - 10000, 0.2 * p.probe_window_cycles + p.effectiveness_cycles + 3);
  const ProbeRun resting = runProbeOnSyntheticWrist(0.7, 35000, 40000);
  ASSERT_GE(resting.first_event_cycle, 35000);
  EXPECT_EQ(resting.code, fw::FaultCode::kActuatorIneffective);
  EXPECT_LE(resting.first_event_cycle - 35000, 0.2 * p.probe_window_cycles + p.effectiveness_cycles + 3);
  const ProbeRun stopping = runProbeOnSyntheticWrist(0.7, 20300, 40000);
  ASSERT_GE(stopping.first_event_cycle, 20300);
  EXPECT_EQ(stopping.code, fw::FaultCode::kActuatorIneffective);
  EXPECT_LE(stopping.first_event_cycle - 20300, 2 * p.probe_window_cycles);
  std::printf("dead wrist confirmed after %ld (sliding), %ld (resting), %ld (coming to rest) cycles\n",
              sliding.first_event_cycle - 10000, resting.first_event_cycle - 35000, stopping.first_event_cycle - 20300);
}

TEST(FaultMonitorProbe, ASlowDriftAtRestIsNotADeadActuator) {
  // At rest for long (steady), the response drifts down by 30 % over 300 cycles: past the tight
  // 0.8, but it left the comfortable 0.9 more than probe_drop_fraction N = 32 cycles before; only
  // the floor judges it. The 10 h soak's healthy wrist 3 did this at the path's stops (0.794).
  const ProbeRun drift = runProbeOnSyntheticWrist(0.7, -1, 40000, 32000, 0.3, 300);
  EXPECT_EQ(drift.events, 0) << "first at cycle " << drift.first_event_cycle << ": " << fw::faultName(drift.code);
  // The same joint dying after the drift has been learned: abrupt, so the tight margin holds.
  fw::MonitorParams p;
  const ProbeRun dead = runProbeOnSyntheticWrist(0.7, 37000, 40000, 32000, 0.3, 300);
  ASSERT_GE(dead.first_event_cycle, 37000);
  EXPECT_EQ(dead.code, fw::FaultCode::kActuatorIneffective);
  EXPECT_LE(dead.first_event_cycle - 37000, 0.2 * p.probe_window_cycles + p.effectiveness_cycles + 3);
}

TEST(FaultMonitorNoise, ALiveEncodersRunFollowsItsNoise) {
  // L = 1 + ceil(ln p / ln erf(1 / (2 sqrt 2 sigma))): 0.5 counts, p = 1e-6: erf(0.7071) = 0.6827.
  EXPECT_EQ(fw::noiseRunCycles(0.0, 1e-6), 0);
  EXPECT_EQ(fw::noiseRunCycles(0.5, 1e-6), 1 + static_cast<int>(std::ceil(std::log(1e-6) / std::log(std::erf(0.5 / (std::sqrt(2.0) * 0.5))))));
  EXPECT_EQ(fw::noiseRunCycles(0.5, 1e-6), 38);
  EXPECT_EQ(fw::noiseRunCycles(1.0, 1e-6), 16);
  EXPECT_LT(fw::noiseRunCycles(1.0, 1e-6), fw::noiseRunCycles(0.5, 1e-6)) << "more noise, more flicker, a shorter run";
  // Monte Carlo check of the worst case it assumes: a joint at a count's centre, 0.5 counts of noise.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 0.5);
  long stays = 0, trials = 200000;
  for (long i = 0; i < trials; ++i) stays += std::lround(n(rng)) == 0 ? 1 : 0;
  EXPECT_NEAR(static_cast<double>(stays) / static_cast<double>(trials), std::erf(0.5 / (std::sqrt(2.0) * 0.5)), 0.005);
}

// e alone on wrist 3, its reference moving at 0.05 rad/s (three 2^20 counts in 4 cycles): the joint
// stuck (a capped actuator held by friction) under a live encoder with 0.5 counts of noise until
// `freeze_at`, then the reading frozen. Returns the first event's cycle and code.
ProbeRun runStuckThenFrozenWrist(double noise_counts, long freeze_at, long cycles) {
  constexpr int kJ = 5;
  fw::MonitorParams p;
  p.torque_tracking = false;
  p.encoder_resolution_rad = 2.0 * std::numbers::pi / (1u << 20);
  p.encoder_noise_counts = noise_counts;
  fw::FaultMonitor m(p);
  fw::MonitorInput in;
  fw::MonitorOutput out;
  ProbeRun r;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 0.5);
  double reading_rad = 0.0;
  for (long c = 0; c < cycles; ++c) {
    // At a count's centre: the worst case for the flicker (a reading stays put 68 % of samples).
    const double prev_rad = reading_rad;
    if (c < freeze_at) reading_rad = std::round(1000.0 + noise(rng)) * p.encoder_resolution_rad;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      auto& d = in.drive[static_cast<std::size_t>(j)];
      d.sequence = static_cast<std::uint32_t>(c + 1);
      d.position_rad = j == kJ ? reading_rad : 0.0;
      d.velocity_rad_s = j == kJ && c > 0 ? (reading_rad - prev_rad) / p.period_s : 0.0;
    }
    in.qd_ref_rad_s = fw::JointVec::Zero();
    in.qd_ref_rad_s[kJ] = 0.05;
    m.update(in, out);
    for (int e = 0; e < out.count; ++e) {
      if (r.events++ == 0) {
        r.first_event_cycle = c;
        r.code = out.events[static_cast<std::size_t>(e)].code;
      }
    }
  }
  return r;
}

TEST(FaultMonitorNoise, AStuckWristUnderALiveNoisyEncoderIsNotAFrozenEncoder) {
  // 20000 cycles stuck: runs of e's own 8 identical readings come every ~100 cycles (0.68^7), runs
  // of L = 38 with probability ~1e-6 each. Then frozen: confirmed after the L run, not after 8.
  fw::MonitorParams p;
  const int L = fw::noiseRunCycles(0.5, p.frozen_noise_probability);
  const ProbeRun r = runStuckThenFrozenWrist(0.5, 20000, 21000);
  ASSERT_GE(r.first_event_cycle, 20000) << "raised while stuck: " << fw::faultName(r.code);
  EXPECT_EQ(r.code, fw::FaultCode::kEncoderFrozen);
  // The run may have begun a few samples before the freeze (a reading that happened to repeat).
  EXPECT_GE(r.first_event_cycle - 20000, L - 10);
  EXPECT_LE(r.first_event_cycle - 20000, L);
  // Without the noise configured, e cannot tell the two apart and calls the stuck joint frozen.
  const ProbeRun blind = runStuckThenFrozenWrist(0.0, 20000, 21000);
  EXPECT_LT(blind.first_event_cycle, 20000);
  EXPECT_EQ(blind.code, fw::FaultCode::kEncoderFrozen);
}

// d's TDE test and its isolation, on synthetic joints: the monitor alone. Joint 3 (heavy, no probe)
// gets a step of `step_Nm` in its TDE estimate at `step_at` (through d's 20 Hz filter: 3 N m of a
// 10 N m step after ~28 cycles); wrist 1 is probed and responds like runProbeOnSyntheticWrist's
// wrist until `wrist_dead_at`. Returns the first event.
struct IsolationRun {
  long cycle = -1;
  fw::FaultCode code = fw::FaultCode::kNone;
  int joint = -1;
};

IsolationRun runNeighbourStep(long wrist_dead_at, long step_at, double step_Nm, long cycles) {
  constexpr int kHeavy = 2, kWrist = 3;
  constexpr double kGain = 0.003;  // rad/s per N m at the probe's frequency
  fw::MonitorParams p;
  p.actuator_effectiveness = true;
  p.probe_amplitude_Nm = fw::JointVec::Zero();
  p.probe_amplitude_Nm[kWrist] = 2.0;
  p.torque_tracking = false;
  fw::FaultMonitor m(p);
  fw::MonitorInput in;
  in.tde_valid = true;
  fw::MonitorOutput out;
  IsolationRun r;
  double q_rad = 0.0, last_probe_Nm = 0.0;
  for (long c = 0; c < cycles && r.cycle < 0; ++c) {
    const bool dead = wrist_dead_at >= 0 && c >= wrist_dead_at;
    const double qd = 0.3 + (dead ? 1e-3 : kGain * last_probe_Nm);  // sliding; a dead wrist sags
    q_rad += qd * p.period_s;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      auto& d = in.drive[static_cast<std::size_t>(j)];
      d.sequence = static_cast<std::uint32_t>(c + 1);
      d.position_rad = j == kWrist ? q_rad : 0.0;
      d.velocity_rad_s = j == kWrist ? qd : 0.0;
    }
    in.qd_ref_rad_s = fw::JointVec::Zero();
    in.qd_ref_rad_s[kWrist] = 0.3;
    in.tde_estimate_Nm = fw::JointVec::Zero();
    in.tde_estimate_Nm[kHeavy] = c >= step_at ? step_Nm : 0.0;
    fw::JointVec probe = fw::JointVec::Zero();
    m.probeTorques(probe);
    in.tau_cmd_Nm = probe;
    m.update(in, out);
    last_probe_Nm = probe[kWrist];
    if (out.count > 0) r = {c, out.events[0].code, out.events[0].joint};
  }
  return r;
}

TEST(FaultMonitorIsolation, ATdeJumpOnAHeavyNeighbourWaitsForTheWristProbeThatIsLosingIt) {
  // The realistic matrix's case: a wrist-1 actuator loses its torque, and through the inertia the
  // model lacks (an unknown payload) the heavy neighbour's TDE estimate crosses its threshold
  // first. Here both at 10000, joint 3's estimate by 10 N m (threshold 3): its verdict would come
  // after ~33 cycles, when the wrist's emptying window has left its comfortable level (0.9, after
  // 16); the verdict waits and the probe names the wrist.
  fw::MonitorParams p;
  const IsolationRun both = runNeighbourStep(10000, 10000, 10.0, 12000);
  ASSERT_GE(both.cycle, 10000);
  EXPECT_EQ(both.code, fw::FaultCode::kActuatorIneffective);
  EXPECT_EQ(both.joint, 3) << "named the heavy neighbour, whose estimate crossed first";
  EXPECT_LE(both.cycle - 10000, 0.2 * p.probe_window_cycles + p.effectiveness_cycles + 3);
  // A healthy wrist does not hold the heavy joint's verdict: the filtered step plus N = 5.
  const IsolationRun heavy = runNeighbourStep(-1, 10000, 10.0, 12000);
  ASSERT_GE(heavy.cycle, 10000);
  EXPECT_EQ(heavy.code, fw::FaultCode::kActuatorIneffective);
  EXPECT_EQ(heavy.joint, 2);
  EXPECT_LE(heavy.cycle - 10000, 40);
  std::printf("heavy neighbour's jump: wrist named after %ld cycles; alone, joint 3 after %ld\n", both.cycle - 10000,
              heavy.cycle - 10000);
}

TEST(FaultMonitorIsolation, ATdeVerdictWaitsForASlowJointsReadingToTellAFrozenEncoder) {
  // Joint 1 moves at 0.012 rad/s (three 2^20 counts in 16 cycles); its reading freezes at 10000
  // and joint 3's TDE estimate jumps (the frozen reading's effect) at once. After d's N = 5 the run
  // spans only one count of that motion: too short to tell. The verdict waits, and names the
  // encoder once the run spans three counts, well before e's own F = 50.
  fw::MonitorParams p;
  p.actuator_effectiveness = true;
  p.effectiveness_filter_hz = 0.0;
  p.probe_amplitude_Nm = fw::JointVec::Zero();
  p.torque_tracking = false;
  p.encoder_resolution_rad = 2.0 * std::numbers::pi / (1u << 20);
  fw::FaultMonitor m(p);
  fw::MonitorInput in;
  in.tde_valid = true;
  fw::MonitorOutput out;
  constexpr double kSpeed = 0.012;
  long cycle = -1;
  fw::FaultEvent first;
  for (long c = 0; c < 11000 && cycle < 0; ++c) {
    const bool frozen = c >= 10000;
    const double q_rad = std::floor(kSpeed * static_cast<double>(std::min(c, 10000L)) * p.period_s / p.encoder_resolution_rad) *
                         p.encoder_resolution_rad;
    for (int j = 0; j < fw::kNumJoints; ++j) {
      auto& d = in.drive[static_cast<std::size_t>(j)];
      d.sequence = static_cast<std::uint32_t>(c + 1);
      d.position_rad = j == 0 ? q_rad : 0.0;
      d.velocity_rad_s = j == 0 && !frozen ? kSpeed : 0.0;
    }
    in.qd_ref_rad_s = fw::JointVec::Zero();
    in.qd_ref_rad_s[0] = kSpeed;
    in.tde_estimate_Nm = fw::JointVec::Zero();
    in.tde_estimate_Nm[2] = frozen ? 10.0 : 0.0;
    m.update(in, out);
    if (out.count > 0) {
      cycle = c;
      first = out.events[0];
    }
  }
  ASSERT_GE(cycle, 10000);
  EXPECT_EQ(first.code, fw::FaultCode::kEncoderFrozen);
  EXPECT_EQ(first.joint, 0) << "blamed joint " << first.joint << "'s actuator";
  const double counts_per_cycle = kSpeed * p.period_s / p.encoder_resolution_rad;
  EXPECT_GE(cycle - 10000, static_cast<long>(p.frozen_min_counts / counts_per_cycle) - 10) << "judged on too short a run";
  EXPECT_LT(cycle - 10000, p.frozen_cycles[0]) << "no sooner than e alone";
}

TEST(FaultMonitorProbe, ProbeAndNoiseKeysOutOfRangeAreRefused) {
  // Each: one key set out of its range; the refusal names it and its value.
  struct Bad {
    const char* key;
    void (*set)(fw::MonitorParams&);
  };
  const Bad cases[] = {
      {"probe_regime_factor = 1", [](fw::MonitorParams& p) { p.probe_regime_factor = 1.0; }},
      {"probe_drop_fraction = 0", [](fw::MonitorParams& p) { p.probe_drop_fraction = 0.0; }},
      {"encoder_noise_counts = -1", [](fw::MonitorParams& p) { p.encoder_noise_counts = -1.0; }},
      {"frozen_noise_probability = 0", [](fw::MonitorParams& p) { p.frozen_noise_probability = 0.0; }},
      {"frozen_noise_probability = 0.5", [](fw::MonitorParams& p) { p.frozen_noise_probability = 0.5; }},
  };
  for (const Bad& k : cases) {
    fw::MonitorParams p;
    k.set(p);
    try {
      fw::validate(p);
      ADD_FAILURE() << k.key << " accepted";
    } catch (const std::exception& ex) {
      EXPECT_THAT(ex.what(), HasSubstr(k.key));
    }
  }
}

}  // namespace
}  // namespace tdvdc
