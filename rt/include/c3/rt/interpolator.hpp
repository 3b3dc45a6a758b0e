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
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/jerk_profile.hpp"

namespace c3::rt {

using JointVec = std::array<double, kin::kJointsPerArm>;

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
  // Deceleration of the after-segment ramp (rad/s^2, per joint): how the arm stops past a
  // target when the next frame is late. 0 = accel_limit (below the supervisor's caps, so
  // the ramp is never clipped): the shortest overshoot the caps allow.
  JointVec hold_decel{};
  // End-velocity shaping (rad/s^2 per joint, 0 = off): the end velocity of a segment is
  // moved, as little as possible, so that the cubic's acceleration stays within this
  // limit; the end position (3.17) is always kept. The Controller sets it to
  // accel_limit_fraction x the supervisor's acceleration caps when left at 0.
  JointVec accel_limit{};
  double accel_limit_fraction = 0.9;
  // A shaped end velocity may differ from the target's by at most what the acceleration
  // limit brakes within this distance (rad); a segment that needs more is stretched or
  // caught up, so a fast arm never meets a stopping target at speed (ADR 0091).
  double end_overshoot_rad = 0.5e-3;
  // Feasibility (ADR 0046). A segment whose cubic would exceed vel_limit or accel_limit on
  // any joint is first stretched, all joints together (the path keeps its shape), by the
  // smallest factor up to max_stretch that makes it feasible. A target further away than
  // that (the hand outran the arm) is approached in catch-up mode instead (ADR 0091): the
  // target line q_f + qd_f (t - t_f) is reached in minimum time by a jerk-limited plan of
  // all six joints that arrive on it together (jerk_profile.hpp), with |qdd| <=
  // accel_limit, |qd| <= vel_limit and |jerk| <= accel_limit / catch_up_jerk_time_s, and
  // re-planned from the commanded state at every frame. Without this the supervisor's caps
  // would clip an infeasible cubic mid-segment, and the arm, no longer on its plan,
  // overshoots and rings. vel_limit 0 = vel_limit_fraction x the supervisor's velocity caps.
  JointVec vel_limit{};
  double vel_limit_fraction = 0.95;
  double max_stretch = 3.0;
  double catch_up_jerk_time_s = 0.002;
  // What a catch-up plan aims at (ADR 0107). false: the frame's moving target line, the
  // shortest catch-up when the hand keeps moving; when it stops dead the arm, on the line
  // at speed v, passes the stop by about v^2 / (2 accel_limit). true: the frame's target at
  // rest, so the arm never passes a target the hand stops at, and trails a moving hand by
  // its braking distance until a frame's own cubic fits again. No causal plan can have
  // both (ADR 0107). Catch-up ends, either way, at a plan's arrival or at the first frame
  // whose cubic fits unstretched.
  bool catch_up_to_rest = false;
  // The ranges of kInterpolatorParams, max >= min segment, and the per-joint limits the
  // Controller fills in (accel_limit, vel_limit: >= 0).
  [[nodiscard]] ConfigError validate() const noexcept;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kInterpolatorParams{
    params::number<&InterpolatorConfig::min_segment_s>("interp.min_segment_ms", "ms", params::closed(0.1, 1000.0), "a shorter frame interval is treated as this").scaled(params::kMs),
    params::number<&InterpolatorConfig::max_segment_s>("interp.max_segment_ms", "ms", params::closed(0.1, 5000.0), "a longer frame interval (dropped frames) is spread over at most this").scaled(params::kMs),
    params::numbers<&InterpolatorConfig::hold_decel>("interp.hold_decel_rad_s2", "rad/s^2", params::closed(0.0, 1e5), "per joint: deceleration of the after-segment ramp (0: the acceleration limit)"),
    params::number<&InterpolatorConfig::accel_limit_fraction>("interp.accel_limit_fraction", "", params::above(0.0, 1.0), "end-velocity shaping keeps the cubic's acceleration within this fraction of the supervisor's caps"),
    params::number<&InterpolatorConfig::end_overshoot_rad>("interp.end_overshoot_mrad", "mrad", params::closed(0.01, 100.0), "a segment may end faster than its target by at most what brakes within this (else it is slowed down or caught up)").scaled(params::kMilli),
    params::number<&InterpolatorConfig::vel_limit_fraction>("interp.vel_limit_fraction", "", params::above(0.0, 1.0), "a segment's planned joint speed stays within this fraction of the supervisor's caps"),
    params::number<&InterpolatorConfig::catch_up_jerk_time_s>("interp.catch_up_jerk_time_ms", "ms", params::closed(0.5, 500.0), "catch-up plans ramp the acceleration from 0 to the limit in at least this (jerk cap = acceleration limit / this; ADR 0091)").scaled(params::kMs),
    params::flag<&InterpolatorConfig::catch_up_to_rest>("interp.catch_up_to_rest", "catch-up plans aim at the frame's target at rest (never passing a hand that stops) instead of onto its moving line (the shortest catch-up); ADR 0107"),
    params::number<&InterpolatorConfig::max_stretch>("interp.max_stretch", "", params::closed(1.0, 1000.0), "an infeasible segment is slowed down, all joints together, by up to this factor before catch-up tracking takes over (ADR 0046)"),
};
// clang-format on

enum class SegmentPhase : std::uint8_t {
  kHold = 0,  // at rest at hold position
  kCubic,     // following a cubic toward a target
  kRamp,      // segment ended without a new target: velocity ramping to zero
  kCatchUp,   // target out of the cubic's reach: a jerk-limited plan onto its line
  kOnLine,    // the catch-up plan arrived: on the target line until it stops
};
// "hold", "cubic", "ramp", "catch_up", "on_line" (telemetry.csv's <arm>_phase).
const char* to_string(SegmentPhase p) noexcept;

// Peak |velocity| and |acceleration| of a cubic over [0, tf].
struct CubicPeaks {
  double v = 0.0;
  double a = 0.0;
};
CubicPeaks peaks(const Cubic& c) noexcept;

// How often a frame asked for more than the caps allow (counted once per segment).
struct PlanLimitCounts {
  std::uint64_t segments = 0;   // segments planned
  std::uint64_t stretched = 0;  // slowed down by time scaling (stretch > 1)
  std::uint64_t catch_ups = 0;  // beyond max_stretch: catch-up plans
  // Joints of a catch-up plan that could not be timed to arrive with the slowest one (they
  // arrive early and then follow their line).
  std::uint64_t unsynchronised = 0;
  // Per joint: the joint and cap (acceleration or velocity) that made the unstretched
  // cubic infeasible, counted for the worst joint of each such segment.
  std::array<std::uint64_t, kin::kJointsPerArm> accel_limited{};
  std::array<std::uint64_t, kin::kJointsPerArm> vel_limited{};
};

// One arm's interpolator: 6 joints.
class ArmInterpolator {
 public:
  explicit ArmInterpolator(const InterpolatorConfig& cfg = {}) noexcept;

  // Rest at q (servo on, reset, after a stop).
  void reset(const JointVec& q) noexcept;

  // New target: segment from the current commanded state (q0, qd0, qdd0) at now_ns to
  // (qf, qdf) over duration_s (clamped). The acceleration is where a catch-up plan starts.
  void start_segment(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0,
                     const JointVec& qdd0, const JointVec& qf, const JointVec& qdf,
                     double duration_s) noexcept;

  // Stop following: ramp the given current state to rest (used when a target is invalid).
  void start_ramp(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0) noexcept;

  // Position (and velocity) wanted at now_ns. Switches to the ramp when a cubic has ended.
  void sample(std::int64_t now_ns, JointVec& q, JointVec& qd) noexcept;

  [[nodiscard]] SegmentPhase phase() const noexcept { return phase_; }
  // Which caps shaped the plans since construction.
  [[nodiscard]] const PlanLimitCounts& plan_limits() const noexcept { return limits_; }
  [[nodiscard]] const InterpolatorConfig& config() const noexcept { return cfg_; }

 private:
  void start_catch_up(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0,
                      const JointVec& qdd0, const JointVec& qf, const JointVec& qdf,
                      double tf) noexcept;
  void plan_onto_line(const JointVec& q0, const JointVec& qd0, const JointVec& qdd0) noexcept;
  void catch_up_state(double t, JointVec& q, JointVec& qd, JointVec* qdd) const noexcept;
  void step_catch_up(std::int64_t now_ns, JointVec& q, JointVec& qd) noexcept;

  InterpolatorConfig cfg_;
  SegmentPhase phase_ = SegmentPhase::kHold;
  std::int64_t t0_ns_ = 0;
  std::array<Cubic, kin::kJointsPerArm> seg_{};
  JointVec hold_q_{};
  // Catch-up state: per joint the plan relative to the target line, which is at cu_line_q_
  // at t0_ns_ and moves at cu_line_v_ until cu_line_end_s_ after it; all joints arrive on
  // it cu_arrive_s_ after t0_ns_.
  std::array<jerk::Profile, kin::kJointsPerArm> cu_plan_{};
  JointVec cu_line_q_{};
  JointVec cu_line_v_{};
  double cu_line_end_s_ = 0.0;
  double cu_arrive_s_ = 0.0;
  PlanLimitCounts limits_{};
};

}  // namespace c3::rt
