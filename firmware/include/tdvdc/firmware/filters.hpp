// First-order low-pass y += a (x - y), the filter every estimator and task stage here uses.
#pragma once

#include <cmath>
#include <numbers>

namespace tdvdc::fw {

// Gain a for a cut-off of cutoff_hz at sample period period_s; 1 (no filtering) for cutoff <= 0.
inline double lowPassGain(double cutoff_hz, double period_s) noexcept {
  if (cutoff_hz <= 0.0) return 1.0;
  return 1.0 - std::exp(-2.0 * std::numbers::pi * cutoff_hz * period_s);
}

}  // namespace tdvdc::fw
