#include "tdvdc/firmware/fault_monitor.hpp"

#include <algorithm>

#include "tdvdc/firmware/param_check.hpp"
#include "tdvdc/firmware/filters.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace tdvdc::fw {

namespace {

void require(bool ok, const char* key, double v, const char* allowed) { requireParam("fault monitor", ok, key, v, allowed); }

constexpr int kMaxProbeWindowCycles = 512;
constexpr double kTwoPi = 6.283185307179586;

int codeIndex(FaultCode code) noexcept {
  int i = 0;
  for (FaultCode c : kAllFaultCodes) {
    if (c == code) return i;
    ++i;
  }
  return 0;
}

}  // namespace

void validate(const MonitorParams& p) {
  require(p.period_s > 0.0 && p.period_s <= 0.1, "period_s", p.period_s, "a period in (0, 0.1] s");
  for (int j = 0; j < kNumJoints; ++j) {
    require(p.torque_residual_abs_Nm[j] >= 0.0, "torque_residual_abs_Nm", p.torque_residual_abs_Nm[j],
            "a torque >= 0 N m per joint");
  }
  for (int j = 0; j < kNumJoints; ++j) {
    require(p.torque_resolution_Nm[j] >= 0.0 && p.torque_resolution_Nm[j] < 10.0, "torque_resolution_Nm",
            p.torque_resolution_Nm[j], "a torque step in [0, 10) N m per joint (0 = ideal)");
  }
  require(p.torque_residual_rel >= 0.0 && p.torque_residual_rel < 1.0, "torque_residual_rel", p.torque_residual_rel,
          "a fraction in [0, 1)");
  require(p.torque_residual_cycles >= 1, "torque_residual_cycles", p.torque_residual_cycles,
          "a confirmation count >= 1 (0 would confirm without evidence)");
  require(p.torque_feedback_delay_cycles >= 0 && p.torque_feedback_delay_cycles < 6, "torque_feedback_delay_cycles",
          p.torque_feedback_delay_cycles, "an integer in [0, 5]");
  require(p.stale_cycles >= 1, "stale_cycles", p.stale_cycles, "a count >= 1");
  require(p.enable_timeout_cycles >= 1 && p.enable_timeout_cycles < (1 << 30), "enable_timeout_cycles", p.enable_timeout_cycles,
          "a count >= 1 (the cycles a drive may take to reach operation enabled)");
  require(p.boot_timeout_cycles > p.stale_cycles, "boot_timeout_cycles", p.boot_timeout_cycles,
          "more cycles than stale_cycles (a boot timeout shorter than the freshness timeout is inconsistent)");
  require(p.effectiveness_window_cycles >= 1 && p.effectiveness_window_cycles < 1023, "effectiveness_window_cycles",
          p.effectiveness_window_cycles, "a window in [1, 1022] cycles");
  for (int j = 0; j < kNumJoints; ++j) {
    require(p.effectiveness_threshold_Nm[j] > 0.0, "effectiveness_threshold_Nm", p.effectiveness_threshold_Nm[j],
            "a torque > 0 N m per joint");
  }
  require(p.effectiveness_filter_hz >= 0.0 && p.effectiveness_filter_hz < 0.5 / p.period_s, "effectiveness_filter_hz",
          p.effectiveness_filter_hz, "0 (off) or a cut-off below the Nyquist frequency 0.5 / period_s");
  require(p.effectiveness_cycles >= 1, "effectiveness_cycles", p.effectiveness_cycles, "a confirmation count >= 1");
  require(p.warmup_cycles >= 0, "warmup_cycles", p.warmup_cycles, "a count >= 0");
  for (int j = 0; j < kNumJoints; ++j) {
    require(p.frozen_cycles[static_cast<std::size_t>(j)] >= 2, "frozen_cycles", p.frozen_cycles[static_cast<std::size_t>(j)],
            "a count >= 2 per joint");
  }
  require(p.frozen_confirm_cycles >= 2, "frozen_confirm_cycles", p.frozen_confirm_cycles, "a count >= 2");
  for (int j = 0; j < kNumJoints; ++j) {
    require(p.probe_amplitude_Nm[j] >= 0.0, "probe_amplitude_Nm", p.probe_amplitude_Nm[j], "a torque >= 0 N m per joint (0 = no probe)");
  }
  require(p.probe_window_cycles >= 16 && p.probe_window_cycles <= kMaxProbeWindowCycles, "probe_window_cycles",
          p.probe_window_cycles, "a window in [16, 512] cycles");
  require(p.probe_first_harmonic >= 1 && 2 * (p.probe_first_harmonic + kNumJoints - 1) < p.probe_window_cycles,
          "probe_first_harmonic", p.probe_first_harmonic,
          "an integer >= 1 whose highest joint harmonic (first + 5) stays below half the window (Nyquist)");
  require(p.probe_learn_time_s > 0.0, "probe_learn_time_s", p.probe_learn_time_s, "a time > 0 s");
  require(p.probe_min_ratio > 0.0 && p.probe_min_ratio < 1.0, "probe_min_ratio", p.probe_min_ratio, "a fraction in (0, 1)");
  require(p.probe_max_boost > 1.5, "probe_max_boost", p.probe_max_boost, "a factor > 1.5");
  require(p.probe_ratio_margin > 0.0 && p.probe_ratio_margin <= 1.0 - p.probe_min_ratio, "probe_ratio_margin",
          p.probe_ratio_margin, "a fraction in (0, 1 - probe_min_ratio]");
  require(p.probe_boost_margin > 0.0 && p.probe_boost_margin <= p.probe_max_boost - 1.0, "probe_boost_margin",
          p.probe_boost_margin, "a fraction in (0, probe_max_boost - 1]");
  require(p.probe_noise_sigmas >= 1.0, "probe_noise_sigmas", p.probe_noise_sigmas, "a multiple >= 1 of the learned sigma");
  require(p.probe_noise_time_s > 0.0, "probe_noise_time_s", p.probe_noise_time_s, "a time > 0 s");
  require(p.probe_regime_factor > 1.0 && p.probe_regime_factor <= 100.0, "probe_regime_factor",
          p.probe_regime_factor, "a factor in (1, 100] on the probe's velocity amplitude");
  require(p.probe_drop_fraction > 0.0 && p.probe_drop_fraction <= 1.0, "probe_drop_fraction", p.probe_drop_fraction,
          "a fraction of the probe window in (0, 1]");
  require(p.frozen_min_ref_speed_rad_s > 0.0, "frozen_min_ref_speed_rad_s", p.frozen_min_ref_speed_rad_s,
          "a speed > 0 rad/s");
  require(p.frozen_min_counts >= 0.0 && p.frozen_min_counts <= 1000.0, "frozen_min_counts", p.frozen_min_counts,
          "a number of encoder counts in [0, 1000]");
  require(p.encoder_noise_counts >= 0.0 && p.encoder_noise_counts <= 100.0, "encoder_noise_counts", p.encoder_noise_counts,
          "an RMS in [0, 100] counts (0 = none)");
  require(p.frozen_noise_probability > 0.0 && p.frozen_noise_probability < 0.5, "frozen_noise_probability",
          p.frozen_noise_probability, "a probability in (0, 0.5)");
  require(noiseRunCycles(p.encoder_noise_counts, p.frozen_noise_probability) <= 100000, "encoder_noise_counts",
          p.encoder_noise_counts, "a noise whose live-encoder run (frozen_noise_probability) is at most 100000 cycles");
  require(p.jump_margin_rad > 0.0, "jump_margin_rad", p.jump_margin_rad, "an angle > 0 rad");
  require(p.encoder_resolution_rad >= 0.0 && p.encoder_resolution_rad < 0.1, "encoder_resolution_rad", p.encoder_resolution_rad,
          "an angle in [0, 0.1) rad (one encoder count; 0 = ideal)");
}

int noiseRunCycles(double noise_counts, double p) {
  if (!(noise_counts > 0.0)) return 0;
  // At a count's centre a reading stays put while |noise| < 1/2: P = erf(1 / (2 sqrt(2) sigma)).
  const double p_stay = std::erf(0.5 / (std::sqrt(2.0) * noise_counts));
  if (p_stay <= 0.0) return 2;
  if (p_stay >= 1.0) return std::numeric_limits<int>::max();
  // A run of L identical readings: L - 1 stays in a row.
  return 1 + static_cast<int>(std::ceil(std::log(p) / std::log(p_stay)));
}

FaultMonitor::FaultMonitor(const MonitorParams& params) : params_(params) {
  validate(params_);
  alpha_effectiveness_ = lowPassGain(params_.effectiveness_filter_hz, params_.period_s);
  static_assert(kMaxProbeWindow == kMaxProbeWindowCycles);
  probe_learn_alpha_ = std::min(1.0, params_.period_s / params_.probe_learn_time_s);
  probe_noise_alpha_ = std::min(1.0, params_.period_s / params_.probe_noise_time_s);
  steady_cycles_ = params_.probe_window_cycles + static_cast<int>(std::ceil(2.0 * params_.probe_learn_time_s / params_.period_s));
  drop_cycles_ = static_cast<int>(std::ceil(params_.probe_drop_fraction * params_.probe_window_cycles));
  noise_run_cycles_ = noiseRunCycles(params_.encoder_noise_counts, params_.frozen_noise_probability);
  // The probe's phases are multiples of 2 pi / N: one table, no trigonometry per cycle.
  for (int i = 0; i < params_.probe_window_cycles; ++i) {
    const double phase = kTwoPi * static_cast<double>(i) / static_cast<double>(params_.probe_window_cycles);
    sin_table_[static_cast<std::size_t>(i)] = std::sin(phase);
    cos_table_[static_cast<std::size_t>(i)] = std::cos(phase);
  }
  reset();
}

void FaultMonitor::reset() noexcept {
  for (auto& c : cmd_history_) c.setZero();
  cycle_ = 0;
  last_sequence_.fill(0);
  stale_count_.fill(0);
  not_enabled_count_.fill(0);
  enabled_samples_.fill(0);
  residual_count_.fill(0);
  frozen_count_.fill(0);
  frozen_motion_rad_.fill(0.0);
  moving_velocity_.fill(0.0);
  seen_.fill(false);
  have_prev_.fill(false);
  prev_position_.fill(0.0);
  prev_velocity_.fill(0.0);
  reported_.fill(0);
  for (auto& h : tde_history_) h.setZero();
  tde_filtered_.setZero();
  effectiveness_count_.fill(0);
  for (auto& r : probe_ring_) r.fill({});
  probe_sum_.fill({});
  g0_re_.fill(0.0);
  g0_im_.fill(0.0);
  probe_filled_.fill(0);
  g0_known_.fill(false);
  boost0_.fill(0.0);
  probe_count_.fill(0);
  ratio_var_.fill(0.0);
  boost_var_.fill(0.0);
  noise_weight_.fill(0.0);
  unchanged_count_.fill(0);
  regime_.fill(0);
  steady_count_.fill(0);
  comfortable_cycle_.fill(0);
  drop_.fill(0);
  settled_cycle_.fill(0);
  uneasy_.fill(false);
}

void FaultMonitor::probeTorques(JointVec& tau_Nm) const noexcept {
  tau_Nm.setZero();
  if (!params_.actuator_effectiveness) return;
  const auto N = static_cast<std::uint64_t>(params_.probe_window_cycles);
  for (int j = 0; j < kNumJoints; ++j) {
    if (params_.probe_amplitude_Nm[j] <= 0.0) continue;
    // Integer harmonics of the window: the phase repeats exactly every N cycles.
    const auto m = static_cast<std::uint64_t>(params_.probe_first_harmonic + j);
    tau_Nm[j] = params_.probe_amplitude_Nm[j] * sin_table_[static_cast<std::size_t>((m * cycle_) % N)];
  }
}

void FaultMonitor::raise(FaultCode code, int joint, MonitorOutput& out) noexcept {
  const std::uint32_t bit = 1u << codeIndex(code);
  if ((reported_[static_cast<std::size_t>(joint)] & bit) != 0) return;
  reported_[static_cast<std::size_t>(joint)] |= bit;
  if (out.count < MonitorOutput::kMaxEvents) out.events[static_cast<std::size_t>(out.count++)] = {code, joint, cycle_};
}

void FaultMonitor::update(const MonitorInput& in, MonitorOutput& out) noexcept {
  out.count = 0;
  out.torque_residual_Nm.setZero();
  out.effectiveness_Nm.setZero();
  out.probe_ratio.setOnes();
  out.probe_boost.setOnes();
  detectEffectiveness(in, out);
  // The sample read this cycle answers the command sent 1 + delay cycles ago.
  const int lag = 1 + params_.torque_feedback_delay_cycles;
  const bool have_command = cycle_ >= static_cast<std::uint64_t>(lag);
  const JointVec& answered = cmd_history_[(cycle_ + kCommandHistory - static_cast<std::uint64_t>(lag)) % kCommandHistory];
  for (int j = 0; j < kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const DriveSample& d = in.drive[k];
    const bool passive = inMask(in.passive, j);
    if (!detectFreshness(j, d, out)) continue;  // nothing new to judge
    detectDriveReported(j, d, passive, out);
    detectTorqueTracking(j, d, passive, have_command, answered, out);
    const bool probing = params_.actuator_effectiveness && params_.probe_amplitude_Nm[j] > 0.0 && !passive;
    detectProbe(in, j, d, probing && have_command, lag, answered, out);
    detectEncoder(j, d, in.qd_ref_rad_s[j], probing, out);
    if (!have_prev_[k] || d.position_rad != prev_position_[k]) moving_velocity_[k] = d.velocity_rad_s;
    have_prev_[k] = true;
    prev_position_[k] = d.position_rad;
    prev_velocity_[k] = d.velocity_rad_s;
  }
  cmd_history_[cycle_ % kCommandHistory] = in.tau_cmd_Nm;
  ++cycle_;
}

void FaultMonitor::detectEffectiveness(const MonitorInput& in, MonitorOutput& out) noexcept {
  // d: how far the TDE estimate moved over the last W cycles.
  const auto W = static_cast<std::uint64_t>(params_.effectiveness_window_cycles);
  tde_filtered_ = cycle_ == 0 ? in.tde_estimate_Nm : JointVec(tde_filtered_ + alpha_effectiveness_ * (in.tde_estimate_Nm - tde_filtered_));
  tde_history_[cycle_ % kMaxWindow] = tde_filtered_;
  const bool d_on = params_.actuator_effectiveness && in.tde_valid && cycle_ >= W &&
                    cycle_ >= static_cast<std::uint64_t>(params_.warmup_cycles);
  if (!d_on) return;
  const JointVec& old = tde_history_[(cycle_ - W) % kMaxWindow];
  for (int j = 0; j < kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const double moved = std::abs(tde_filtered_[j] - old[j]);
    out.effectiveness_Nm[j] = moved;
    if (inMask(in.passive, j)) {
      effectiveness_count_[k] = 0;
      continue;
    }
    effectiveness_count_[k] = moved > params_.effectiveness_threshold_Nm[j] ? effectiveness_count_[k] + 1 : 0;
    if (effectiveness_count_[k] >= params_.effectiveness_cycles) {
      // The TDE estimate jumps for a dead actuator and for a frozen encoder alike: a frozen
      // reading says its joint stopped dead, and through the coupled inertia the estimate of a
      // neighbouring joint jumps too. Tell them apart by the readings: a joint that should move
      // and whose position has not changed in any sample of d's confirmation is a sensing fault
      // (unobservable: stop), not joint j's actuator (passive: continue without it).
      // A joint that should move and has read the same since before the confirmation, but not
      // long enough to tell a frozen encoder from a stuck joint: wait (the count stays).
      // A probed neighbour that is losing its response: its probe names the joint (wait for it).
      bool pending = false;
      const int frozen = frozenReading(in, pending);
      if (frozen >= 0) {
        raise(FaultCode::kEncoderFrozen, frozen, out);
      } else if (!pending && !probeUneasy(in, j)) {
        raise(FaultCode::kActuatorIneffective, j, out);
      }
    }
  }
}

int FaultMonitor::frozenReading(const MonitorInput& in, bool& pending) const noexcept {
  pending = false;
  if (!params_.encoder_plausibility) return -1;
  int best = -1;
  for (int i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    // Should its reading have changed? Its reference, or its speed when its reading last changed
    // (a joint cannot stop dead in one sample), covers three counts within d's confirmation. A
    // speed read off a differentiated encoder counts only above its two-counts-per-cycle noise.
    const double res = params_.encoder_resolution_rad;
    const double mv = std::abs(moving_velocity_[k]);
    const double speed = std::max(std::abs(in.qd_ref_rad_s[i]), mv > 2.0 * res / params_.period_s ? mv : 0.0);
    if (inMask(in.passive, i)) continue;
    // unchanged_count_ is this joint's run of identical readings up to the last sample (updated
    // after this detector in update()): +1 for the sample of this cycle.
    const int run = unchanged_count_[k] + 1;
    if (run < params_.effectiveness_cycles) continue;
    // Implausible once the run spans three counts of that motion. No wait for the noise's flicker
    // here: an actuator verdict is pending, and the freeze is its cause when the reading stopped
    // while the joint moved (a joint whose actuator fails decelerates and keeps reading).
    const double run_s = static_cast<double>(run) * params_.period_s;
    if (speed * run_s > params_.frozen_min_counts * res) {
      if (best < 0 || unchanged_count_[k] > unchanged_count_[static_cast<std::size_t>(best)]) best = i;
    } else if (std::abs(in.qd_ref_rad_s[i]) > params_.frozen_min_ref_speed_rad_s) {
      pending = true;
    }
  }
  return best;
}

bool FaultMonitor::probeUneasy(const MonitorInput& in, int j) const noexcept {
  const auto window = static_cast<std::uint64_t>(params_.probe_window_cycles);
  for (int k = 0; k < kNumJoints; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    if (k == j || inMask(in.passive, k) || !params_.probe_response_test[kk] || !uneasy_[kk]) continue;
    if (cycle_ - settled_cycle_[kk] <= window) return true;
  }
  return false;
}

bool FaultMonitor::detectFreshness(int j, const DriveSample& d, MonitorOutput& out) noexcept {
  // c: freshness, and a drive that never appears.
  const auto k = static_cast<std::size_t>(j);
  const bool fresh = d.sequence != last_sequence_[k];
  if (fresh) {
    stale_count_[k] = 0;
    seen_[k] = true;
    last_sequence_[k] = d.sequence;
  } else if (seen_[k] && ++stale_count_[k] >= params_.stale_cycles) {
    raise(FaultCode::kFeedbackStale, j, out);
  }
  if (!seen_[k] && cycle_ >= static_cast<std::uint64_t>(params_.boot_timeout_cycles)) {
    raise(FaultCode::kBootTimeout, j, out);
  }
  return fresh;
}

void FaultMonitor::detectDriveReported(int j, const DriveSample& d, bool passive, MonitorOutput& out) noexcept {
  // a: what the drive says about itself. A drive off (passive, stopped) or faulted starts its
  // enable timeout afresh when it is commanded on again.
  const auto k = static_cast<std::size_t>(j);
  if (!params_.drive_reported || passive) {
    not_enabled_count_[k] = 0;
    return;
  }
  if (d.drive_fault) {
    not_enabled_count_[k] = 0;
    raise(FaultCode::kDriveReportedFault, j, out);
    return;
  }
  if (d.error_code != 0) raise(FaultCode::kDriveEmcy, j, out);
  not_enabled_count_[k] = d.operation_enabled ? 0 : std::min(not_enabled_count_[k] + 1, kEnabledSaturation);
  if (not_enabled_count_[k] > params_.enable_timeout_cycles) raise(FaultCode::kDriveNotEnabled, j, out);
}

void FaultMonitor::detectTorqueTracking(int j, const DriveSample& d, bool passive, bool have_command,
                                        const JointVec& answered, MonitorOutput& out) noexcept {
  // b: the drive's own torque measurement against what it was told to produce.
  const auto k = static_cast<std::size_t>(j);
  // A drive being enabled (the CiA 402 handshake) measures no torque yet: no evidence until it
  // has been in operation enabled for longer than the command latency. Saturating: no overflow.
  enabled_samples_[k] = d.operation_enabled ? std::min(enabled_samples_[k] + 1, kEnabledSaturation) : 0;
  if (!params_.torque_tracking || !d.torque_valid || passive || !have_command) return;
  const double c = answered[j];
  const double r = std::abs(d.torque_Nm - c);
  out.torque_residual_Nm[j] = r;
  if (enabled_samples_[k] <= params_.torque_feedback_delay_cycles + 1) {
    residual_count_[k] = 0;
    return;
  }
  // Healthy, the residual is the sensor's offset (abs), one torque step (the command and the
  // measurement each rounded by half a step) and the drive's gain error (rel).
  const bool off = r > params_.torque_residual_abs_Nm[j] + params_.torque_resolution_Nm[j] +
                           params_.torque_residual_rel * std::abs(c);
  residual_count_[k] = off ? residual_count_[k] + 1 : 0;
  if (residual_count_[k] >= params_.torque_residual_cycles) raise(FaultCode::kTorqueTrackingResidual, j, out);
}

void FaultMonitor::detectProbe(const MonitorInput& in, int j, const DriveSample& d, bool judge, int lag,
                               const JointVec& answered, MonitorOutput& out) noexcept {
  const double qd_ref_rad_s = in.qd_ref_rad_s[j];
  const JointMask saturated = in.saturated;
  // d's probe: demodulate the velocity against the probe phase of the command it answers.
  const auto k = static_cast<std::size_t>(j);
  bool probe_flags = false;
  // The friction regime against the probe's own velocity amplitude (the learned healthy response).
  const double probe_speed_rad_s = std::hypot(g0_re_[k], g0_im_[k]) * params_.probe_amplitude_Nm[j];
  const double speed_rad_s = std::abs(qd_ref_rad_s);
  const int regime = !g0_known_[k]                                                  ? 0
                     : speed_rad_s > params_.probe_regime_factor * probe_speed_rad_s ? 1
                     : speed_rad_s < probe_speed_rad_s / params_.probe_regime_factor ? -1
                                                                                     : 0;
  steady_count_[k] = regime != 0 && regime == regime_[k] ? std::min(steady_count_[k] + 1, steady_cycles_) : 0;
  regime_[k] = regime;
  if (judge) {
    const auto N = static_cast<std::uint64_t>(params_.probe_window_cycles);
    const auto m = static_cast<std::uint64_t>(params_.probe_first_harmonic + j);
    const std::uint64_t answered_cycle = cycle_ - static_cast<std::uint64_t>(lag);
    const auto phase_index = static_cast<std::size_t>((m * answered_cycle) % N);
    const auto slot = static_cast<std::size_t>(cycle_ % N);
    const double sn = sin_table_[phase_index], cs = cos_table_[phase_index];
    // The velocity and the torque the drive was commanded (the probe plus whatever the
    // controller adds at that frequency: the TDE boosts its command when the actuator
    // delivers less), each at the probe's frequency, over the window.
    // The velocity less its reference: the path's own motion leaks into a window's response
    // (a joint decelerating at a rad/s^2 by ~a T N / (pi m A)), the tracking error and the
    // probe's response do not; the noise is the velocity's own.
    const double dv = d.velocity_rad_s - qd_ref_rad_s;
    const std::array<double, 4> p{dv * sn, dv * cs, answered[j] * sn, answered[j] * cs};
    for (std::size_t c = 0; c < 4; ++c) {
      probe_sum_[k][c] += p[c] - probe_ring_[k][slot][c];
      probe_ring_[k][slot][c] = p[c];
    }
    if (slot == k * N / kNumJoints) {
      // Once per window: re-add the sums from the ring, so rounding never accumulates. Each
      // joint in its own cycle, so no one cycle carries all six O(N) passes.
      std::array<double, 4> sum{};
      for (std::size_t i = 0; i < N; ++i) {
        for (std::size_t c = 0; c < 4; ++c) sum[c] += probe_ring_[k][i][c];
      }
      probe_sum_[k] = sum;
    }
    // A clamped command clips the probe too: judge (and learn from) whole unclamped windows only.
    if (inMask(saturated, j)) {
      probe_filled_[k] = 0;
      probe_count_[k] = 0;
    } else if (probe_filled_[k] < params_.probe_window_cycles) {
      ++probe_filled_[k];
    }
    if (probe_filled_[k] >= params_.probe_window_cycles && cycle_ >= static_cast<std::uint64_t>(params_.warmup_cycles)) {
      probe_flags = judgeProbeWindow(j, out);
    }
  }
  if (have_prev_[k]) unchanged_count_[k] = d.position_rad == prev_position_[k] ? unchanged_count_[k] + 1 : 0;
  if (probe_flags) {
    // No response: a dead actuator, or an encoder that stopped reporting the motion. A reading
    // that has not changed since the last sample may be either: wait (the window stays flagged)
    // until it moves (the actuator) or stays put for frozen_confirm_cycles (the encoder).
    // Another joint's frozen encoder upsets this one's response too: blame (or wait for) that first.
    const bool still = params_.encoder_plausibility && unchanged_count_[k] > 0;
    bool pending = false;
    const int frozen = frozenReading(in, pending);
    if (params_.encoder_plausibility && unchanged_count_[k] >= std::max(params_.frozen_confirm_cycles, noise_run_cycles_)) {
      raise(FaultCode::kEncoderFrozen, j, out);
    } else if (frozen >= 0 && frozen != j) {
      raise(FaultCode::kEncoderFrozen, frozen, out);
    } else if (!still && !pending) {
      raise(FaultCode::kActuatorIneffective, j, out);
    }
  }
}

bool FaultMonitor::judgeProbeWindow(int j, MonitorOutput& out) noexcept {
  const auto k = static_cast<std::size_t>(j);
  const auto N = static_cast<std::uint64_t>(params_.probe_window_cycles);
  // Over a whole window the probe A sin() demodulates to exactly (N A / 2, 0).
  const double p_amp = 0.5 * static_cast<double>(N) * params_.probe_amplitude_Nm[j];
  // 1. Response to the probe (rad/s per N m, complex). Referenced to the known probe,
  //    not to the command, so that the controller's reaction to sensor noise (correlated
  //    with the velocity noise) cannot bias it.
  const double g_re = probe_sum_[k][0] / p_amp, g_im = probe_sum_[k][1] / p_amp;
  // 2. Command boost: the command's content at the probe frequency over the probe. A
  //    weak actuator makes the TDE boost its command until the joint moves as before.
  const double boost = std::hypot(probe_sum_[k][2], probe_sum_[k][3]) / p_amp;
  if (!g0_known_[k]) {
    g0_re_[k] = g_re;
    g0_im_[k] = g_im;
    boost0_[k] = boost;
    g0_known_[k] = true;
  }
  const double g0_sq = g0_re_[k] * g0_re_[k] + g0_im_[k] * g0_im_[k];
  const double ratio = g0_sq > 0.0 ? (g_re * g0_re_[k] + g_im * g0_im_[k]) / g0_sq : 1.0;
  const double boost_ratio = boost0_[k] > 0.0 ? boost / boost0_[k] : 1.0;
  out.probe_ratio[j] = ratio;
  out.probe_boost[j] = boost_ratio;
  // The thresholds from the learned noise (a bias-corrected EWMA).
  const bool noise_known = noise_weight_[k] > 0.0;
  const double sd_ratio = noise_known ? std::sqrt(ratio_var_[k] / noise_weight_[k]) : 0.0;
  const double sd_boost = noise_known ? std::sqrt(boost_var_[k] / noise_weight_[k]) : 0.0;
  // The tight margin only in a steady friction regime (probe_regime_factor), and only for a fall
  // from the comfortable level (half the tight margin) within drop_cycles_ (probe_drop_fraction):
  // each fall is classed once, when it first passes the tight threshold, until it recovers.
  const bool steady = steady_count_[k] >= steady_cycles_;
  const double tight_threshold = 1.0 - std::max(params_.probe_ratio_margin, params_.probe_noise_sigmas * sd_ratio);
  if (ratio >= 1.0 - 0.5 * (1.0 - tight_threshold)) {
    comfortable_cycle_[k] = cycle_;
    drop_[k] = 0;
  } else if (ratio < tight_threshold && drop_[k] == 0) {
    drop_[k] = cycle_ - comfortable_cycle_[k] <= static_cast<std::uint64_t>(drop_cycles_) ? 1 : -1;
  }
  const double ratio_margin = steady && drop_[k] >= 0 ? params_.probe_ratio_margin : 1.0 - params_.probe_min_ratio;
  const double ratio_threshold = 1.0 - std::max(ratio_margin, params_.probe_noise_sigmas * sd_ratio);
  const double boost_threshold = 1.0 + std::max(params_.probe_boost_margin, params_.probe_noise_sigmas * sd_boost);
  // Known once it has averaged over probe_noise_time_s of windows (weight 1 - 1/e).
  const bool learned = noise_weight_[k] >= 0.632;
  const bool response_usable = learned && params_.probe_response_test[k] && ratio_threshold >= params_.probe_min_ratio;
  const bool boost_usable = learned && boost_threshold <= params_.probe_max_boost;
  const bool response_bad = response_usable && ratio < ratio_threshold;
  const bool bad = response_bad || (boost_usable && boost_ratio > boost_threshold);
  // Learn from every window until the noise is known, then from those that pass comfortably
  // (within half the threshold's distance): a failing joint never drags its own reference along.
  // Between regimes the response moves on its own: its reference follows every window whose
  // response is not flagged. The boost's reference and the noise (a property of the steady regime)
  // keep the comfortable rule, so a cap's slowly growing boost is never learned away.
  const bool comfortable = (!params_.probe_response_test[k] || ratio >= 1.0 - 0.5 * (1.0 - ratio_threshold)) &&
                           boost_ratio <= 1.0 + 0.5 * (boost_threshold - 1.0);
  if (!learned || comfortable || (!steady && !response_bad)) {
    g0_re_[k] += probe_learn_alpha_ * (g_re - g0_re_[k]);
    g0_im_[k] += probe_learn_alpha_ * (g_im - g0_im_[k]);
  }
  if (!learned || comfortable) boost0_[k] += probe_learn_alpha_ * (boost - boost0_[k]);
  uneasy_[k] = learned && !comfortable;
  if (comfortable) settled_cycle_[k] = cycle_;
  const bool learn_noise = !learned || (steady && comfortable);
  if (learn_noise) {
    ratio_var_[k] += probe_noise_alpha_ * ((ratio - 1.0) * (ratio - 1.0) - ratio_var_[k]);
    boost_var_[k] += probe_noise_alpha_ * ((boost_ratio - 1.0) * (boost_ratio - 1.0) - boost_var_[k]);
    noise_weight_[k] += probe_noise_alpha_ * (1.0 - noise_weight_[k]);
  }
  probe_count_[k] = bad ? probe_count_[k] + 1 : 0;
  return probe_count_[k] >= params_.effectiveness_cycles;
}

void FaultMonitor::detectEncoder(int j, const DriveSample& d, double qd_ref_rad_s, bool probing, MonitorOutput& out) noexcept {
  // e: the encoder against the motion it should show.
  const auto k = static_cast<std::size_t>(j);
  if (!params_.encoder_plausibility || !have_prev_[k]) return;
  const bool must_move = std::abs(qd_ref_rad_s) > params_.frozen_min_ref_speed_rad_s || probing;
  const bool unchanged = d.position_rad == prev_position_[k] && must_move;
  frozen_count_[k] = unchanged ? frozen_count_[k] + 1 : 0;
  // The motion the run should have shown: the reference's, or the probe's own (its mean speed,
  // 2/pi of its amplitude |g0| A). A run of identical readings is implausible only once that
  // spans frozen_min_counts counts: a slow or merely probed joint stays on one count for a while.
  const double probe_speed_rad_s =
      probing && g0_known_[k] ? 2.0 / std::numbers::pi * std::hypot(g0_re_[k], g0_im_[k]) * params_.probe_amplitude_Nm[j] : 0.0;
  frozen_motion_rad_[k] = unchanged ? frozen_motion_rad_[k] + std::max(std::abs(qd_ref_rad_s), probe_speed_rad_s) * params_.period_s : 0.0;
  const bool spans_counts = frozen_motion_rad_[k] >= params_.frozen_min_counts * params_.encoder_resolution_rad;
  if (frozen_count_[k] >= std::max(params_.frozen_cycles[k], noise_run_cycles_) && spans_counts) {
    raise(FaultCode::kEncoderFrozen, j, out);
  }
  const double expected = 0.5 * (d.velocity_rad_s + prev_velocity_[k]) * params_.period_s;
  if (std::abs(d.position_rad - prev_position_[k] - expected) > params_.jump_margin_rad) {
    raise(FaultCode::kEncoderJump, j, out);
  }
}

}  // namespace tdvdc::fw
