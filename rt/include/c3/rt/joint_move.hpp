// JointMove: a jerk-limited, synchronised joint-space move of one arm from rest to rest
// (move-home, issue 10; ADR 0096). Each joint gets the minimum-time jerk-limited plan of
// jerk_profile.hpp onto its goal (a target line of zero velocity); the slowest joint sets
// the duration T and every other joint takes its family's plan of exactly T, so all six
// start and finish together. A joint already at its goal stays there.
//
// plan() is made off the RT thread (it runs about a thousand closed-form evaluations per
// joint); sample() is what the RT task calls every tick.
//
// Units: rad, rad/s, rad/s^2, rad/s^3, s. RT safety: noexcept, no allocation; sample() is
// O(joints x pieces). Errors: plan() returns a MovePlanError (nothing planned).
#pragma once

#include <array>
#include <cstdint>

#include "c3/kin/robot.hpp"
#include "c3/rt/interpolator.hpp"
#include "c3/rt/jerk_profile.hpp"

namespace c3::rt {

struct JointMoveLimits {
  JointVec v_max{};  // rad/s, > 0
  JointVec a_max{};  // rad/s^2, > 0
  JointVec j_max{};  // rad/s^3, > 0
};

enum class MovePlanError : std::uint8_t { kNone = 0, kNonFinite, kBadLimits };
const char* to_string(MovePlanError e) noexcept;

class JointMove {
 public:
  // Plans from `from` (at rest) to `to` (at rest) within the limits.
  MovePlanError plan(const JointVec& from, const JointVec& to, const JointMoveLimits& lim) noexcept;
  // The commanded position and velocity t s after the start; before 0 the start, past the
  // duration the goal (at rest).
  void sample(double t, JointVec& q, JointVec& qd) const noexcept;
  [[nodiscard]] double duration() const noexcept { return duration_; }
  [[nodiscard]] const JointVec& from() const noexcept { return from_; }
  [[nodiscard]] const JointVec& goal() const noexcept { return to_; }

 private:
  JointVec from_{};
  JointVec to_{};
  std::array<jerk::Profile, kin::kJointsPerArm> prof_{};
  double duration_ = 0.0;
};

}  // namespace c3::rt
