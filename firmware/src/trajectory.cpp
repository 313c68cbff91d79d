#include "tdvdc/firmware/trajectory.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace tdvdc::fw {

void CubicPath::add(const Waypoint& w) {
  if (n_ >= kMaxWaypoints) {
    throw std::invalid_argument("trajectory: more than " + std::to_string(kMaxWaypoints) + " waypoints");
  }
  const std::string name = "trajectory waypoint " + std::to_string(n_);
  if (!w.p_W_m.allFinite() || !w.v_W_m_s.allFinite() || !std::isfinite(w.t_s)) {
    throw std::invalid_argument(name + ": position, velocity and time must be finite");
  }
  if (n_ > 0 && !(w.t_s > wp_[static_cast<std::size_t>(n_ - 1)].t_s)) {
    throw std::invalid_argument(name + ": time " + std::to_string(w.t_s) + " s is not after the previous waypoint's " +
                                std::to_string(wp_[static_cast<std::size_t>(n_ - 1)].t_s) + " s (times must increase)");
  }
  wp_[static_cast<std::size_t>(n_++)] = w;
}

void CubicPath::finish() {
  if (n_ < 2) throw std::invalid_argument("trajectory: needs at least 2 waypoints (a start and a goal)");
  // The path holds its ends, so it must arrive at them at rest.
  if (wp_[0].v_W_m_s.norm() != 0.0) throw std::invalid_argument("trajectory waypoint 0: velocity must be 0 (the arm starts at rest)");
  if (wp_[static_cast<std::size_t>(n_ - 1)].v_W_m_s.norm() != 0.0) {
    throw std::invalid_argument("trajectory waypoint " + std::to_string(n_ - 1) +
                                ": velocity must be 0 (the path holds its last point)");
  }
  for (int k = 1; k < n_; ++k) {
    const Waypoint& a = wp_[static_cast<std::size_t>(k - 1)];
    const Waypoint& b = wp_[static_cast<std::size_t>(k)];
    const double tf = b.t_s - a.t_s;
    const Vec3 dp = b.p_W_m - a.p_W_m;
    auto& c = coeff_[static_cast<std::size_t>(k)];
    c[0] = a.p_W_m;
    c[1] = a.v_W_m_s;
    c[2] = 3.0 * dp / (tf * tf) - (2.0 * a.v_W_m_s + b.v_W_m_s) / tf;
    c[3] = -2.0 * dp / (tf * tf * tf) + (a.v_W_m_s + b.v_W_m_s) / (tf * tf);
  }
}

void CubicPath::setRepeats(int repeats) {
  if (repeats < 1 || repeats > 100000) {
    throw std::invalid_argument("trajectory repeat = " + std::to_string(repeats) + " is not allowed: expected an integer in [1, 100000]");
  }
  if (repeats > 1 && (wp_[static_cast<std::size_t>(n_ - 1)].p_W_m - wp_[0].p_W_m).norm() > 1e-9) {
    throw std::invalid_argument("trajectory repeat = " + std::to_string(repeats) +
                                " needs a closed path: the last waypoint must be the first (the cycle starts where it ended)");
  }
  repeats_ = repeats;
}

double CubicPath::endTime() const noexcept {
  return wp_[0].t_s + static_cast<double>(repeats_) * (wp_[static_cast<std::size_t>(n_ - 1)].t_s - wp_[0].t_s);
}

PathSample CubicPath::sample(double t_s) const noexcept {
  PathSample out;
  if (repeats_ > 1 && n_ >= 2 && t_s > wp_[0].t_s) {
    // A closed path run `repeats_` times: fold t into the first cycle (the ends are at rest, so
    // the joins are smooth); after the last cycle, hold the end.
    const double cycle = wp_[static_cast<std::size_t>(n_ - 1)].t_s - wp_[0].t_s;
    const double k = std::floor((t_s - wp_[0].t_s) / cycle);
    if (k < static_cast<double>(repeats_)) t_s -= k * cycle;
  }
  if (n_ < 2 || t_s <= wp_[0].t_s) {
    out.p_W_m = wp_[0].p_W_m;
    return out;  // holding the start (its velocity is the start of segment 1)
  }
  const Waypoint& last = wp_[static_cast<std::size_t>(n_ - 1)];
  if (t_s >= last.t_s) {
    out.p_W_m = last.p_W_m;
    return out;
  }
  int k = 1;
  while (k < n_ - 1 && t_s > wp_[static_cast<std::size_t>(k)].t_s) ++k;
  const auto& c = coeff_[static_cast<std::size_t>(k)];
  const double s = t_s - wp_[static_cast<std::size_t>(k - 1)].t_s;
  out.p_W_m = ((c[3] * s + c[2]) * s + c[1]) * s + c[0];
  out.v_W_m_s = (3.0 * c[3] * s + 2.0 * c[2]) * s + c[1];
  out.a_W_m_s2 = 6.0 * c[3] * s + 2.0 * c[2];
  return out;
}

}  // namespace tdvdc::fw
