// The fault monitor: per-joint detectors that look at what the drives report and at what the
// controller estimates, each with its own thresholds and confirmation counts, each raising a
// code of the one table (fault_codes.hpp). Real-time: update() is noexcept and allocation-free;
// confirmed faults come out as data.
//
// Detectors (the letters of the fault-monitor issue):
//   a  drive-reported: CiA 402 statusword fault bit, or a non-zero EMCY / 0x603F error code; a
//      drive commanded enabled that stays out of operation enabled, without its fault bit, for
//      more than enable_timeout_cycles (a drive being enabled is given that long)
//   b  torque tracking: |drive-measured torque - torque the drive was commanded| beyond
//      abs + rel |command| for N consecutive cycles (drives with torque feedback only), from the
//      (latency + 2)-th sample in operation enabled on (not while a drive is being enabled)
//   c  feedback freshness: no new sample (sequence unchanged) for K consecutive cycles; a drive
//      that never produced a sample within the boot timeout
//   d  actuator effectiveness (TDE based), for actuators that fail silently: when a joint stops
//      receiving the torque it is commanded, the TDE sees the missing torque as a disturbance
//      every cycle, H_hat(k+1) - H_hat(k) = n(k) + H(k) instead of ~0 (n: the required torque),
//      so its estimate runs away; flagged when H_hat moves by more than a per-joint threshold
//      within a window of W cycles, for N consecutive cycles
//      plus, on the joints given a probe amplitude, an active test that also sees actuators the
//      task never loads (an unloaded wrist): a small sinusoidal probe torque, one orthogonal
//      frequency per joint, is added to the command (and to what the TDE believes was applied,
//      so the controller does not cancel it); the joint's velocity and its commanded torque are
//      demodulated over a sliding window of N cycles into the response to the probe g = V / P
//      (complex) and the command boost b = |T| / |P|, whose healthy values the monitor learns
//      online (model-free). Both are needed: a weak actuator makes the TDE boost its command
//      until the joint moves as before, so the response alone can look healthy. Flagged when Re(g conj(g0)) / |g0|^2 < probe_min_ratio for N
//      consecutive cycles, or b / b0 > probe_max_boost: the joint stopped responding to its torque
//      (dead, or delivering a fraction of it).
//      The TDE test names the joint whose estimate moved, but a loss on one joint moves its
//      neighbours' estimates too (through the inertia the model lacks: an unknown payload), and a
//      heavy neighbour's may cross its threshold first. The probe's verdict is joint-specific: a TDE
//      verdict waits while another joint's probe window is uneasy (below its comfortable level, at
//      most one window since it left it), and the probe names the joint.
//   e  encoder plausibility: reading frozen for F cycles while the joint must move (its
//      reference moves, or it is being probed); a jump between two readings larger than the
//      velocity can explain. When d's probe test flags a joint whose reading has not changed for
//      frozen_confirm_cycles, the encoder is blamed (kEncoderFrozen), not the actuator.
#pragma once

#include <array>
#include <cstdint>

#include "tdvdc/firmware/controller.hpp"
#include "tdvdc/firmware/fault_codes.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::fw {

// What the monitor sees of one drive each cycle (the HAL's DriveFeedback, minus HAL types, so
// that firmware/ stays free of hal/).
struct DriveSample {
  double position_rad = 0.0;
  double velocity_rad_s = 0.0;
  double torque_Nm = 0.0;
  bool torque_valid = false;
  bool drive_fault = false;       // statusword fault bit
  bool operation_enabled = true;  // the CiA 402 state is operation enabled (the drive powers its actuator)
  std::uint16_t error_code = 0;   // EMCY / 0x603F, 0 = none
  std::uint32_t sequence = 0;     // advances with every new sample
  double sample_age_s = 0.0;      // from taking the sample to the bus handing it over
};

struct MonitorInput {
  std::array<DriveSample, kNumJoints> drive{};
  JointVec tau_cmd_Nm = JointVec::Zero();    // commanded in THIS cycle (sent after the update)
  JointVec qd_ref_rad_s = JointVec::Zero();  // the joints' reference velocity this cycle
  JointVec tde_estimate_Nm = JointVec::Zero();  // the controller's H_hat this cycle (detector d)
  bool tde_valid = false;                       // false: the controller has no TDE (d is off)
  JointMask passive = kNoJoints;             // joints already known passive (not re-reported)
  JointMask saturated = kNoJoints;           // joints whose command was clamped this cycle (d's probe waits)
};

struct MonitorParams {
  double period_s = 1e-4;
  // a
  bool drive_reported = true;
  // Cycles a drive commanded enabled may stay out of operation enabled (the CiA 402 enable
  // handshake, a brake release) before kDriveNotEnabled: 2000 = 0.2 s at 10 kHz.
  int enable_timeout_cycles = 2000;
  // b
  bool torque_tracking = true;
  // abs: the torque measurement's own accuracy (offset) per joint; the bound the residual is
  // judged against is abs + torque_resolution_Nm + rel |command| (docs/fault_monitor.md).
  JointVec torque_residual_abs_Nm = JointVec::Constant(0.1);
  double torque_residual_rel = 0.2;
  // The drives' torque step [N m] per joint (0: ideal): the command and the measurement are each
  // rounded to it, so a healthy residual reaches one step. The assembly raises it to what the bus
  // declares (hal::DriveBus::torqueResolutionNm: the plant's quantum, CiA 402's per mille).
  JointVec torque_resolution_Nm = JointVec::Zero();
  int torque_residual_cycles = 3;
  int torque_feedback_delay_cycles = 0;  // the command a measurement answers was sent this many cycles earlier
  // c
  int stale_cycles = 3;
  int boot_timeout_cycles = 10000;  // 1 s at 10 kHz
  // d (off by default for now: it misses an unloaded dead wrist-3 joint and a frozen encoder trips
  // it on a neighbouring joint before e confirms; tests/test_fault_monitor.cpp has the figures)
  bool actuator_effectiveness = false;
  int effectiveness_window_cycles = 100;             // W
  double effectiveness_filter_hz = 20.0;             // low-pass on H_hat before differencing (0 = off)
  JointVec effectiveness_threshold_Nm = JointVec(6.6, 6.6, 3.0, 1.12, 1.12, 1.12);  // 2 % of the UR10 limits
  int effectiveness_cycles = 5;                      // N
  int warmup_cycles = 2000;                          // d ignores the start-up transient
  // d's probe (active only with actuator_effectiveness). 0 N m: no probe on that joint. The
  // defaults probe the wrist joints, whose actuators the task may never load: 2 N m is four times
  // the UR10 wrist's Coulomb friction (a joint at rest still breaks away, so its response hardly
  // changes between sticking and sliding) and moves the flange by ~1 um at these frequencies.
  JointVec probe_amplitude_Nm = JointVec::Constant(2.0);
  // The response test per joint. Off on the heavy joints: their response to a 2 N m probe
  // (~1e-4 rad/s) drowns in what the path's own acceleration leaks into the window; the boost
  // test (which needs no motion) still covers them.
  std::array<bool, kNumJoints> probe_response_test{false, false, false, true, true, true};
  int probe_window_cycles = 160;   // N: the demodulation window
  int probe_first_harmonic = 4;    // joint j's probe makes (first + j) periods per window (250-560 Hz)
  double probe_learn_time_s = 0.02; // time constant of the learned healthy gain g0 (tracks friction regimes)
  // The thresholds follow the tests' learned noise (docs/fault_monitor.md, "Thresholds from the
  // noise"): the response is flagged below 1 - max(probe_ratio_margin, k sigma_ratio), the boost
  // above 1 + max(probe_boost_margin, k sigma_boost), k = probe_noise_sigmas, sigma learned from
  // the healthy windows over probe_noise_time_s. A test whose threshold would pass probe_min_ratio
  // (a dead joint's response, 0, is then within k sigma of it) or probe_max_boost (a 30 % cap's
  // 3.3x is no longer clear of it) cannot tell healthy from failed: it is not judged.
  double probe_min_ratio = 0.5;    // the lowest response threshold
  double probe_max_boost = 2.0;    // the highest boost threshold
  double probe_ratio_margin = 0.2;  // the response's systematic variation (friction regimes, path)
  // The boost's: the heavy joints' boost swings to 1.8x on a healthy path (the path's own
  // acceleration at the probe frequency), so its floor stays at probe_max_boost.
  double probe_boost_margin = 1.0;
  // k: the sliding window makes r a slow process whose worst healthy excursion, a wrist that
  // comes to rest with realistic sensing (4 N m probe: r 0.70), is ~6 sigma of its moving spread.
  double probe_noise_sigmas = 7.0;
  double probe_noise_time_s = 0.2;  // the noise's learning time constant
  // The tight response margin holds only in a steady friction regime: the joint slid throughout
  // (reference speed above this factor times the probe's own velocity amplitude |g0| A) or rested
  // throughout (below that amplitude over the factor), for a whole window plus two learning times.
  // In between the velocity reverses within a probe period: Coulomb friction absorbs part of the
  // probe and a healthy response moves by up to a third. There the floor is probe_min_ratio, and
  // the reference follows every window that is not flagged (docs/fault_monitor.md, "Regimes").
  double probe_regime_factor = 2.0;
  // ...and only for an abrupt loss: a dead actuator empties the window's response at ~1/N per
  // cycle, so it falls from the comfortable level (half the margin) to the threshold in ~N margin/2
  // cycles; a healthy response at rest takes 44-290 (1 h logged; stick-slip as the net static
  // torque wanders through the Coulomb band). A fall that takes longer than this fraction of the
  // window is judged against the floor, probe_min_ratio.
  double probe_drop_fraction = 0.2;
  // e
  bool encoder_plausibility = true;
  // F per joint. Short on the light wrist: with its encoder frozen the TDE sees no acceleration
  // and integrates its own command, which spins wrist 3 past 5x its speed limit in ~25 cycles.
  // A probed joint moves every cycle (wrist 3's probe: ~+-4 encoder counts at 2^20 counts/rev).
  std::array<int, kNumJoints> frozen_cycles{50, 50, 50, 20, 20, 8};
  int frozen_confirm_cycles = 20;  // unchanged reading that turns a probe failure into kEncoderFrozen
  // e's run must also span this many counts of expected motion (encoder_resolution_rad; 0 with
  // an ideal encoder): 8 identical readings of a probed 2^20-count wrist are not implausible.
  double frozen_min_counts = 3.0;
  double frozen_min_ref_speed_rad_s = 0.01;  // the joint must move faster than this for "frozen"
  double jump_margin_rad = 0.01;             // |dq - qd T| beyond this is a jump
  // The encoders' resolution (one count) [rad]; 0: ideal. When d confirms, a joint whose reading
  // stayed identical for a run spanning frozen_min_counts counts of its speed is blamed on its
  // encoder (kEncoderFrozen, FaultMonitor::frozenReading).
  double encoder_resolution_rad = 0.0;
  // The encoders' noise [counts RMS] before rounding; 0: none (or not known). A live encoder on a
  // joint that is stuck (a capped or dead actuator held by friction) still flickers between
  // counts; a frozen one never does. e's frozen test and the probe's "still" test then also need
  // a run of identical readings that a live encoder at this noise shows with probability below
  // frozen_noise_probability, at its worst (the joint at a count's centre): 38 cycles at 0.5
  // counts, 16 at 1 (docs/fault_monitor.md, "Stuck or frozen"). d's TDE test does not wait for it:
  // there a jump has just happened, and a reading that stopped while its joint moved is its cause.
  double encoder_noise_counts = 0.0;
  double frozen_noise_probability = 1e-6;
};

// The shortest run of identical readings that a live encoder with this noise [counts RMS] shows
// with probability below p when its joint does not move (0 without noise).
[[nodiscard]] int noiseRunCycles(double noise_counts, double p);

// Throws std::invalid_argument naming the parameter, the value and the allowed range.
void validate(const MonitorParams& params);

struct FaultEvent {
  FaultCode code = FaultCode::kNone;
  int joint = -1;  // 0-based, -1 for none
  std::uint64_t cycle = 0;
};

struct MonitorOutput {
  static constexpr int kMaxEvents = 2 * kNumJoints;
  std::array<FaultEvent, kMaxEvents> events{};  // newly confirmed this cycle
  int count = 0;
  JointVec torque_residual_Nm = JointVec::Zero();  // detector b's signal (for the flight recorder)
  JointVec effectiveness_Nm = JointVec::Zero();    // detector d's: |H_hat(k) - H_hat(k - W)|
  JointVec probe_ratio = JointVec::Ones();         // d's probe: response / learned healthy response
  JointVec probe_boost = JointVec::Ones();         // d's probe: command boost / learned healthy boost
};

class FaultMonitor {
 public:
  explicit FaultMonitor(const MonitorParams& params);  // throws on bad parameters
  void reset() noexcept;
  // One cycle; a fault is reported once per joint and code until reset().
  void update(const MonitorInput& in, MonitorOutput& out) noexcept;
  // The probe torque to add to the command of the coming update()'s cycle (0 where no probe,
  // or with d off). The caller adds it to the drives' command and to the TDE's applied torque.
  void probeTorques(JointVec& tau_Nm) const noexcept;
  [[nodiscard]] const MonitorParams& params() const noexcept { return params_; }

 private:
  void raise(FaultCode code, int joint, MonitorOutput& out) noexcept;
  // The detectors, in the order update() calls them (all but the first once per joint).
  // d: the TDE estimate's movement over the window, every joint (runs before the per-joint loop).
  void detectEffectiveness(const MonitorInput& in, MonitorOutput& out) noexcept;
  // c: stale feedback and boot timeout; returns whether joint j's sample is new.
  // The joint (0-based) whose reading has stayed identical through d's confirmation for a run
  // spanning frozen_min_counts counts of its speed, the longest such run first; -1 if none.
  // `pending`: a joint whose reference moves has read the same that long, too briefly yet to tell.
  [[nodiscard]] int frozenReading(const MonitorInput& in, bool& pending) const noexcept;
  // Whether another joint than j (not passive, with the response test) has a probe window that
  // left its comfortable level less than one window ago: its joint-specific verdict is due first.
  [[nodiscard]] bool probeUneasy(const MonitorInput& in, int j) const noexcept;
  bool detectFreshness(int j, const DriveSample& d, MonitorOutput& out) noexcept;
  // a: the drive's fault bit or EMCY / error code.
  void detectDriveReported(int j, const DriveSample& d, bool passive, MonitorOutput& out) noexcept;
  // b: measured torque against the command it answers (`answered`, sent 1 + delay cycles ago).
  void detectTorqueTracking(int j, const DriveSample& d, bool passive, bool have_command, const JointVec& answered,
                            MonitorOutput& out) noexcept;
  // d's probe: demodulates (when `judge`), counts unchanged readings, raises on a flagged window.
  void detectProbe(const MonitorInput& in, int j, const DriveSample& d, bool judge, int lag, const JointVec& answered,
                   MonitorOutput& out) noexcept;
  // d's probe over one whole unclamped window: ratio and boost, learning, true when confirmed bad.
  bool judgeProbeWindow(int j, MonitorOutput& out) noexcept;
  // e: frozen reading while the joint must move (reference speed or `probing`), and jumps.
  void detectEncoder(int j, const DriveSample& d, double qd_ref_rad_s, bool probing, MonitorOutput& out) noexcept;

  MonitorParams params_;
  static constexpr int kCommandHistory = 8;
  std::array<JointVec, kCommandHistory> cmd_history_{};
  std::uint64_t cycle_ = 0;
  std::array<std::uint32_t, kNumJoints> last_sequence_{};
  std::array<int, kNumJoints> stale_count_{};
  std::array<int, kNumJoints> not_enabled_count_{};
  static constexpr int kEnabledSaturation = 1 << 30;  // the enable counters stop here (never overflow)
  std::array<int, kNumJoints> enabled_samples_{};  // consecutive fresh samples in operation enabled (b waits)
  std::array<int, kNumJoints> residual_count_{};
  std::array<double, kNumJoints> moving_velocity_{};  // velocity at the last sample whose position changed
  std::array<int, kNumJoints> frozen_count_{};
  std::array<double, kNumJoints> frozen_motion_rad_{};  // the motion the current unchanged run should have shown
  std::array<bool, kNumJoints> seen_{};
  std::array<bool, kNumJoints> have_prev_{};
  std::array<double, kNumJoints> prev_position_{};
  std::array<double, kNumJoints> prev_velocity_{};
  static constexpr int kMaxWindow = 1024;
  std::array<JointVec, kMaxWindow> tde_history_{};  // ring of filtered H_hat, W + 1 deep
  JointVec tde_filtered_ = JointVec::Zero();
  double alpha_effectiveness_ = 1.0;
  std::array<int, kNumJoints> effectiveness_count_{};
  // d's probe: ring of the (velocity, commanded torque) x (sin, cos) products and their sums,
  // the learned gain.
  static constexpr int kMaxProbeWindow = 512;
  std::array<std::array<std::array<double, 4>, kMaxProbeWindow>, kNumJoints> probe_ring_{};
  std::array<std::array<double, 4>, kNumJoints> probe_sum_{};
  std::array<double, kNumJoints> g0_re_{}, g0_im_{};
  std::array<int, kNumJoints> probe_filled_{};  // cycles in the window since the last saturated one
  std::array<bool, kNumJoints> g0_known_{};
  std::array<double, kNumJoints> boost0_{};
  std::array<int, kNumJoints> probe_count_{};
  std::array<double, kNumJoints> ratio_var_{}, boost_var_{};  // learned noise: EWMA of (x - 1)^2
  std::array<double, kNumJoints> noise_weight_{};             // 1 - (1 - alpha)^n: the EWMA's bias correction
  std::array<int, kNumJoints> unchanged_count_{};
  std::array<int, kNumJoints> regime_{};        // this cycle's friction regime: +1 sliding, -1 resting, 0 between
  std::array<int, kNumJoints> steady_count_{};  // cycles in a row in the same (non-zero) regime
  int steady_cycles_ = 0;                       // the count at which the regime is steady
  std::array<std::uint64_t, kNumJoints> comfortable_cycle_{};  // the last window whose response was comfortable
  std::array<int, kNumJoints> drop_{};  // this fall below the tight threshold: 0 none yet, 1 abrupt, -1 slow
  // The last cycle whose window was comfortable (response and boost), and whether the last judged
  // window (noise learned) was not: d's TDE verdicts wait for a wrist probe that is losing it.
  std::array<std::uint64_t, kNumJoints> settled_cycle_{};
  std::array<bool, kNumJoints> uneasy_{};
  int drop_cycles_ = 0;                 // probe_drop_fraction of the window
  int noise_run_cycles_ = 0;            // noiseRunCycles(encoder_noise_counts, frozen_noise_probability)
  double probe_learn_alpha_ = 0.0;
  double probe_noise_alpha_ = 0.0;
  std::array<double, kMaxProbeWindow> sin_table_{}, cos_table_{};  // sin, cos(2 pi i / N)
  // reported[joint] bit set per code index, so each fault is confirmed once
  std::array<std::uint32_t, kNumJoints> reported_{};
};

}  // namespace tdvdc::fw
