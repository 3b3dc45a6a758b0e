// Joint-space interpolation (seed 3.7): one cubic segment per joint and tracker frame,
// evaluated every RT tick.
//
//   theta(t) = a0 + a1 t + a2 t^2 + a3 t^3,  0 <= t <= tf               (3.20)
//   a0 = theta0, a1 = thetadot0                                         (3.21, 3.22)
//   a2 = 3 (thetaf - theta0) / tf^2 - (2 thetadot0 + thetadotf) / tf     (3.23, CORRECTED)
//   a3 = -2 (thetaf - theta0) / tf^3 + (thetadotf + thetadot0) / tf^2   (3.24)
// The seed prints a2 without its velocity term; with non-zero end velocities that cubic
// misses theta(tf) by (2 thetadot0 + thetadotf) tf (../shared/design/C3.md, errata).
//
// End-velocity shaping: a tracker's velocity is filtered and noisy, so the IK's end
// velocity often disagrees with the displacement; the resulting cubic would need more
// acceleration than the joint may have and the supervisor would clip it (lag). Where
// accel_limit is set, the end velocity is moved into the interval for which both end
// accelerations |2 a2| and |2 a2 + 6 a3 tf| stay within the limit (the acceleration of
// a cubic is linear in t, so its extremes are at the ends); if no end velocity can make
// it, the one with the smallest peak acceleration is taken. theta(tf) = thetaf always.
//
// Start state = the current commanded state (position and velocity after the supervisor),
// so a clipped tick never accumulates drift; end velocity from the IK task; duration =
// the measured frame interval, clamped to [min_segment_s, max_segment_s].
// When a segment ends and no new target has come, the arm does not extrapolate: each
// joint ramps its velocity linearly to zero at hold_decel (or faster if its end velocity
// is tiny: within one nominal segment), then holds. The extra travel is bounded by
// qd^2 / (2 hold_decel) per joint.
//
// Units: rad, rad/s, rad/s^2, s. RT safety: all functions noexcept, no allocation.
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config.hpp"

namespace c3::rt {

using JointVec = std::array<double, cfg::kJointsPerArm>;

struct Cubic {
  double a0 = 0.0;
  double a1 = 0.0;
  double a2 = 0.0;
  double a3 = 0.0;
  double tf = 0.0;  // s, > 0
};

// Coefficients per eq. 3.21-3.24 with the corrected a2. tf must be > 0.
Cubic make_cubic(double theta0, double thetadot0, double thetaf, double thetadotf,
                 double tf) noexcept;

struct CubicSample {
  double q = 0.0;
  double qd = 0.0;
  double qdd = 0.0;
};

// Evaluates at t (clamped to [0, tf]).
CubicSample eval(const Cubic& c, double t) noexcept;

// The end velocity closest to thetadotf for which the cubic's peak |acceleration| is at
// most accel_limit (see the file comment). accel_limit <= 0 returns thetadotf.
double shape_end_velocity(double theta0, double thetadot0, double thetaf, double thetadotf,
                          double tf, double accel_limit) noexcept;

struct InterpolatorConfig {
  double min_segment_s = 0.002;  // a frame interval shorter than this is treated as this
  double max_segment_s = 0.050;  // longer gaps (dropped frames) are spread over at most this
  // Deceleration of the after-segment ramp (rad/s^2, per joint). Default: 25 rad/s^2,
  // below every joint's acceleration cap (docs/safety.md), so the ramp is never clipped.
  JointVec hold_decel{25.0, 25.0, 25.0, 25.0, 25.0, 25.0};
  // End-velocity shaping (rad/s^2 per joint, 0 = off): the end velocity of a segment is
  // moved, as little as possible, so that the cubic's acceleration stays within this
  // limit; the end position (3.17) is always kept. The Controller sets it to
  // accel_limit_fraction x the supervisor's acceleration caps when left at 0.
  JointVec accel_limit{};
  double accel_limit_fraction = 0.9;
  // Returns nullptr when valid, else the name of the offending key with its reason.
  [[nodiscard]] const char* validate() const noexcept;
};

enum class SegmentPhase : std::uint8_t {
  kHold = 0,  // at rest at hold position
  kCubic,     // following a cubic toward a target
  kRamp,      // segment ended without a new target: velocity ramping to zero
};

// One arm's interpolator: 6 joints.
class ArmInterpolator {
 public:
  explicit ArmInterpolator(const InterpolatorConfig& cfg = {}) noexcept;

  // Rest at q (servo on, reset, after a stop).
  void reset(const JointVec& q) noexcept;

  // New target: segment from the current commanded state (q0, qd0) at now_ns to (qf, qdf)
  // over duration_s (clamped).
  void start_segment(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0,
                     const JointVec& qf, const JointVec& qdf, double duration_s) noexcept;

  // Stop following: ramp the given current state to rest (used when a target is invalid).
  void start_ramp(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0) noexcept;

  // Position (and velocity) wanted at now_ns. Switches to the ramp when a cubic has ended.
  void sample(std::int64_t now_ns, JointVec& q, JointVec& qd) noexcept;

  [[nodiscard]] SegmentPhase phase() const noexcept { return phase_; }
  [[nodiscard]] const InterpolatorConfig& config() const noexcept { return cfg_; }

 private:
  InterpolatorConfig cfg_;
  SegmentPhase phase_ = SegmentPhase::kHold;
  std::int64_t t0_ns_ = 0;
  std::array<Cubic, cfg::kJointsPerArm> seg_{};
  JointVec hold_q_{};
};

}  // namespace c3::rt
