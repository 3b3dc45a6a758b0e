// Controlled stop: per joint, an acceleration- and jerk-limited deceleration from the
// current (velocity, acceleration) to rest. Used in state Stopping and for one arm whose
// hand was lost in Teleop.
//
// Per tick: the wanted deceleration is a_stop, reduced near the end so that velocity and
// acceleration reach zero together (a = -sign(v) sqrt(2 j |v|)); the acceleration moves
// toward it by at most jerk * dt; velocity that would change sign is set to zero (rest).
// Stopping distance from (v, a=0) is at most v^2 / (2 a_stop) + |v| a_stop / jerk.
// Units: rad, rad/s, rad/s^2, rad/s^3, s. RT safety: noexcept, no allocation.
#pragma once

#include <algorithm>
#include <cmath>

namespace c3::rt {

struct StopJoint {
  double q = 0.0;
  double v = 0.0;
  double a = 0.0;
};

inline StopJoint stop_step(StopJoint s, double a_stop, double jerk, double dt) noexcept {
  if (s.v == 0.0) {
    return StopJoint{s.q, 0.0, 0.0};
  }
  const double dir = s.v > 0.0 ? 1.0 : -1.0;
  const double a_des = -dir * std::min(a_stop, std::sqrt(2.0 * jerk * std::fabs(s.v)));
  const double da = std::clamp(a_des - s.a, -jerk * dt, jerk * dt);
  double a = std::clamp(s.a + da, -a_stop, a_stop);
  double v = s.v + a * dt;
  if (v * dir <= 0.0 || std::fabs(v) < 1e-9) {
    v = 0.0;
    a = 0.0;
  }
  return StopJoint{s.q + v * dt, v, a};
}

}  // namespace c3::rt
