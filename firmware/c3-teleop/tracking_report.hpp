// What the arm could follow and what it could not (issue 11 items 2 and 5): the report's
// split of the frames by whether their motion fitted the caps, the catch-up episodes timed
// against a non-causal bound, and the overshoot of the commanded TCP past the desired path.
//
// Host code over a recorded simulation (allocates; not for the RT path). Units: s, m, rad.
#pragma once

#include <cstddef>
#include <vector>

#include "c3/core/vec3.hpp"
#include "c3/rt/interpolator.hpp"
#include "c3/rt/types.hpp"

namespace c3::teleop {

// Per IK row: true when the interpolator planned its segment as a cubic within the caps
// (possibly stretched), false when the target did not fit and a catch-up plan took over.
// Rows the RT task never took (or not in Teleop) are false and left out by the callers.
std::vector<bool> frames_within_caps(const std::vector<rt::RtTelemetry>& rt,
                                     const std::vector<rt::IkTelemetry>& ik, std::size_t arm);

// One catch-up episode: from the tick whose frame did not fit until the arm is on its
// target line again: a catch-up plan arrived on it, or a frame's cubic took over and ended
// on its target (the interpolator re-plans at every frame meanwhile; ADR 0107).
struct CatchUpEpisode {
  double t_start = 0.0;   // s, the state the first plan started from
  double duration = 0.0;  // s, the causal controller's catch-up time
  // s, the non-causal bound: the earliest time any plan within the same caps (speed,
  // acceleration, jerk of the interpolator) could be on the desired joint trajectory (the
  // frames' target lines as the controller received them), the whole future known; < 0
  // when no target line within the horizon can be reached (the episode is left out).
  double bound = -1.0;
};

// The episodes of one arm. The bound takes, per later frame line, the slowest joint's
// minimum time onto it (jerk_profile.hpp) and keeps the first line reached while it is
// the current one; lines are taken from the IK rows' targets and segment durations.
std::vector<CatchUpEpisode> catch_up_episodes(const std::vector<rt::RtTelemetry>& rt,
                                              const std::vector<rt::IkTelemetry>& ik,
                                              std::size_t arm, const rt::InterpolatorConfig& cfg,
                                              double dt);

// Per frame: how far the commanded TCP was outside the box the desired positions spanned
// over the last `window_s` (per axis, combined): passing the end of a motion or ringing
// around a target counts, cutting the corner of a reversal the arm could not follow does
// not. A lateral offset from a straight desired path counts too (conservative).
std::vector<double> overshoot_m(const std::vector<double>& frame_t,
                                const std::vector<c3::Vec3>& desired,
                                const std::vector<c3::Vec3>& commanded, double window_s);

}  // namespace c3::teleop
