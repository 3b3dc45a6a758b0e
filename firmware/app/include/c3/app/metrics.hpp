// Evaluation metrics of a teleoperation run, as the seed's Chapter 5 computes them:
// tracking error per axis, input-to-output latency per frame (Fig. 5.1) and the x-axis
// frequency response with its -3 dB bandwidth (Fig. 5.15).
//
// Pure functions over recorded series; host code (allocates), not for the RT path.
// Units: s, m, rad (callers convert for display).
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "c3/core/vec3.hpp"

namespace c3::app::metrics {

using c3::Vec3;  // the project's 3-vector (c3/core/vec3.hpp)

struct Stats {
  double mean = 0.0;
  double p95 = 0.0;
  double max = 0.0;
  std::size_t n = 0;
};

// mean / 95th percentile / max of the values as given (callers pass magnitudes).
Stats summarize(std::vector<double> values);

// A series sampled every dt from t0 (the RT ticks).
template <class T>
struct Uniform {
  double t0 = 0.0;
  double dt = 1e-4;
  std::vector<T> v;

  [[nodiscard]] std::size_t index_at(double t) const;  // last sample at or before t (clamped)
};

struct LatencyOptions {
  double tolerance_m = 0.5e-3;  // "reached" when within this distance of the desired position
  double window_s = 0.3;        // search horizon after the frame (the seed saw peaks of 0.25 s)
};

// Seed Fig. 5.1: for each frame k (time frame_t[k], desired position desired[k]), the time
// from the frame until the commanded position first comes within tolerance of desired[k],
// or, if it does not, until its closest approach on the pass that follows the frame (the
// first local minimum of the distance; a later revisit of the point does not count).
std::vector<double> latency_s(const std::vector<double>& frame_t, const std::vector<Vec3>& desired,
                              const Uniform<Vec3>& commanded, const LatencyOptions& opt = {});

// Least-squares fit y(t) = offset + amplitude * sin(omega t + phase).
struct SineFit {
  double amplitude = 0.0;
  double phase_rad = 0.0;
  double offset = 0.0;
};
SineFit fit_sine(const std::vector<double>& t, const std::vector<double>& y, double omega);

// First frequency at which the gain falls below 1/sqrt(2) (-3 dB), interpolated on
// log-frequency between the two bracketing points. `found` is false (and the highest
// frequency is returned) when the gain never drops that far in the measured range.
struct Bandwidth {
  double omega_rad_s = 0.0;
  bool found = false;
};
Bandwidth bandwidth_3db(const std::vector<double>& omega, const std::vector<double>& gain);

// Wrap an angle difference into (-pi, pi].
double wrap_pi(double a);

}  // namespace c3::app::metrics
