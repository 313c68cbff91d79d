#include "tdvdc/firmware/fault_monitor.hpp"

#include "tdvdc/firmware/filters.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace tdvdc::fw {

namespace {

void require(bool ok, const char* key, double v, const char* allowed) {
  if (!ok || !std::isfinite(v)) {
    std::ostringstream os;
    os << "fault monitor parameter " << key << " = " << v << " is not allowed: expected " << allowed;
    throw std::invalid_argument(os.str());
  }
}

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
  require(p.torque_residual_rel >= 0.0 && p.torque_residual_rel < 1.0, "torque_residual_rel", p.torque_residual_rel,
          "a fraction in [0, 1)");
  require(p.torque_residual_cycles >= 1, "torque_residual_cycles", p.torque_residual_cycles,
          "a confirmation count >= 1 (0 would confirm without evidence)");
  require(p.torque_feedback_delay_cycles >= 0 && p.torque_feedback_delay_cycles < 6, "torque_feedback_delay_cycles",
          p.torque_feedback_delay_cycles, "an integer in [0, 5]");
  require(p.stale_cycles >= 1, "stale_cycles", p.stale_cycles, "a count >= 1");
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
  require(p.frozen_cycles >= 2, "frozen_cycles", p.frozen_cycles, "a count >= 2");
  require(p.frozen_min_ref_speed_rad_s > 0.0, "frozen_min_ref_speed_rad_s", p.frozen_min_ref_speed_rad_s,
          "a speed > 0 rad/s");
  require(p.jump_margin_rad > 0.0, "jump_margin_rad", p.jump_margin_rad, "an angle > 0 rad");
}

FaultMonitor::FaultMonitor(const MonitorParams& params) : params_(params) {
  validate(params_);
  alpha_effectiveness_ = lowPassGain(params_.effectiveness_filter_hz, params_.period_s);
  reset();
}

void FaultMonitor::reset() noexcept {
  for (auto& c : cmd_history_) c.setZero();
  cycle_ = 0;
  last_sequence_.fill(0);
  stale_count_.fill(0);
  residual_count_.fill(0);
  frozen_count_.fill(0);
  seen_.fill(false);
  have_prev_.fill(false);
  prev_position_.fill(0.0);
  prev_velocity_.fill(0.0);
  reported_.fill(0);
  for (auto& h : tde_history_) h.setZero();
  tde_filtered_.setZero();
  effectiveness_count_.fill(0);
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
  // d: how far the TDE estimate moved over the last W cycles.
  const auto W = static_cast<std::uint64_t>(params_.effectiveness_window_cycles);
  tde_filtered_ = cycle_ == 0 ? in.tde_estimate_Nm : JointVec(tde_filtered_ + alpha_effectiveness_ * (in.tde_estimate_Nm - tde_filtered_));
  tde_history_[cycle_ % kMaxWindow] = tde_filtered_;
  const bool d_on = params_.actuator_effectiveness && in.tde_valid && cycle_ >= W &&
                    cycle_ >= static_cast<std::uint64_t>(params_.warmup_cycles);
  if (d_on) {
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
      if (effectiveness_count_[k] >= params_.effectiveness_cycles) raise(FaultCode::kActuatorIneffective, j, out);
    }
  }
  // The sample read this cycle answers the command sent 1 + delay cycles ago.
  const int lag = 1 + params_.torque_feedback_delay_cycles;
  const bool have_command = cycle_ >= static_cast<std::uint64_t>(lag);
  const JointVec& answered = cmd_history_[(cycle_ + kCommandHistory - static_cast<std::uint64_t>(lag)) % kCommandHistory];
  for (int j = 0; j < kNumJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const DriveSample& d = in.drive[k];
    const bool passive = inMask(in.passive, j);

    // c: freshness, and a drive that never appears.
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
    if (!fresh) continue;  // nothing new to judge

    // a: what the drive says about itself.
    if (params_.drive_reported && !passive) {
      if (d.drive_fault) {
        raise(FaultCode::kDriveReportedFault, j, out);
      } else if (d.error_code != 0) {
        raise(FaultCode::kDriveEmcy, j, out);
      }
    }

    // b: the drive's own torque measurement against what it was told to produce.
    if (params_.torque_tracking && d.torque_valid && !passive && have_command) {
      const double c = answered[j];
      const double r = std::abs(d.torque_Nm - c);
      out.torque_residual_Nm[j] = r;
      const bool off = r > params_.torque_residual_abs_Nm[j] + params_.torque_residual_rel * std::abs(c);
      residual_count_[k] = off ? residual_count_[k] + 1 : 0;
      if (residual_count_[k] >= params_.torque_residual_cycles) raise(FaultCode::kTorqueTrackingResidual, j, out);
    }

    // e: the encoder against the motion it should show.
    if (params_.encoder_plausibility && have_prev_[k]) {
      const bool must_move = std::abs(in.qd_ref_rad_s[j]) > params_.frozen_min_ref_speed_rad_s;
      frozen_count_[k] = (d.position_rad == prev_position_[k] && must_move) ? frozen_count_[k] + 1 : 0;
      if (frozen_count_[k] >= params_.frozen_cycles) raise(FaultCode::kEncoderFrozen, j, out);
      const double expected = 0.5 * (d.velocity_rad_s + prev_velocity_[k]) * params_.period_s;
      if (std::abs(d.position_rad - prev_position_[k] - expected) > params_.jump_margin_rad) {
        raise(FaultCode::kEncoderJump, j, out);
      }
    }
    have_prev_[k] = true;
    prev_position_[k] = d.position_rad;
    prev_velocity_[k] = d.velocity_rad_s;
  }
  cmd_history_[cycle_ % kCommandHistory] = in.tau_cmd_Nm;
  ++cycle_;
}

}  // namespace tdvdc::fw
