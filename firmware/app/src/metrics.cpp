#include "c3/app/metrics.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace c3::app::metrics {

Stats summarize(std::vector<double> values) {
  Stats s;
  s.n = values.size();
  if (values.empty()) {
    return s;
  }
  double sum = 0.0;
  for (double v : values) {
    sum += v;
  }
  s.mean = sum / static_cast<double>(values.size());
  std::sort(values.begin(), values.end());
  s.max = values.back();
  // Nearest-rank 95th percentile.
  const auto rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(values.size())));
  s.p95 = values[std::min(values.size() - 1, rank == 0 ? 0 : rank - 1)];
  return s;
}

template <class T>
std::size_t Uniform<T>::index_at(double t) const {
  if (v.empty() || t <= t0) {
    return 0;
  }
  const auto i = static_cast<std::size_t>(std::floor((t - t0) / dt + 1e-9));
  return std::min(i, v.size() - 1);
}
template struct Uniform<Vec3>;
template struct Uniform<double>;

namespace {
double dist(const Vec3& a, const Vec3& b) {
  const double dx = a[0] - b[0];
  const double dy = a[1] - b[1];
  const double dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}
}  // namespace

std::vector<double> latency_s(const std::vector<double>& frame_t, const std::vector<Vec3>& desired,
                              const Uniform<Vec3>& commanded, const LatencyOptions& opt) {
  std::vector<double> out;
  out.reserve(frame_t.size());
  if (commanded.v.empty()) {
    return out;
  }
  const auto horizon = static_cast<std::size_t>(std::ceil(opt.window_s / commanded.dt));
  for (std::size_t k = 0; k < frame_t.size() && k < desired.size(); ++k) {
    // First tick at or after the frame.
    std::size_t i0 = commanded.index_at(frame_t[k]);
    if (commanded.t0 + static_cast<double>(i0) * commanded.dt < frame_t[k] - 1e-12 &&
        i0 + 1 < commanded.v.size()) {
      ++i0;
    }
    const std::size_t i1 = std::min(commanded.v.size() - 1, i0 + horizon);
    // Walk forward until the commanded position is within tolerance, or until it has
    // passed its closest approach: the distance has risen clearly above the smallest seen
    // (a smoother path passes by the desired point and moves on). A later revisit of the
    // same point (periodic motion) is another pass, not this frame's.
    std::size_t best = i0;
    double best_d = std::numeric_limits<double>::infinity();
    std::size_t last = i1;
    for (std::size_t i = i0; i <= i1; ++i) {
      const double d = dist(commanded.v[i], desired[k]);
      if (d <= opt.tolerance_m) {
        best = i;
        best_d = d;
        last = i;
        break;
      }
      if (d < best_d) {
        best_d = d;
        best = i;
      } else if (d > best_d + std::max(2.0 * opt.tolerance_m, 0.5 * best_d)) {
        last = i;
        break;
      }
    }
    // The earliest tick of that pass that is as close as the closest (within 5 %): a
    // flat approach counts from when it got there.
    for (std::size_t i = i0; i <= std::min(best, last); ++i) {
      if (dist(commanded.v[i], desired[k]) <= best_d * 1.05 + 1e-9) {
        best = i;
        break;
      }
    }
    const double t_hit = commanded.t0 + static_cast<double>(best) * commanded.dt;
    out.push_back(std::max(0.0, t_hit - frame_t[k]));
  }
  return out;
}

SineFit fit_sine(const std::vector<double>& t, const std::vector<double>& y, double omega) {
  // y = a sin(wt) + b cos(wt) + c, by normal equations (3x3).
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d aty = Eigen::Vector3d::Zero();
  const std::size_t n = std::min(t.size(), y.size());
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d row(std::sin(omega * t[i]), std::cos(omega * t[i]), 1.0);
    ata += row * row.transpose();
    aty += row * y[i];
  }
  const Eigen::Vector3d x = ata.ldlt().solve(aty);
  SineFit f;
  f.amplitude = std::hypot(x[0], x[1]);
  f.phase_rad = std::atan2(x[1], x[0]);  // a sin + b cos = A sin(wt + phase)
  f.offset = x[2];
  return f;
}

Bandwidth bandwidth_3db(const std::vector<double>& omega, const std::vector<double>& gain) {
  const double threshold = 1.0 / std::numbers::sqrt2;
  const std::size_t n = std::min(omega.size(), gain.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (gain[i] < threshold) {
      if (i == 0) {
        return {omega[0], true};
      }
      // Interpolate on log(omega) between i-1 (above) and i (below).
      const double g0 = gain[i - 1];
      const double g1 = gain[i];
      const double f = (g0 - threshold) / (g0 - g1);
      const double lw = std::log(omega[i - 1]) + f * (std::log(omega[i]) - std::log(omega[i - 1]));
      return {std::exp(lw), true};
    }
  }
  return {n > 0 ? omega[n - 1] : 0.0, false};
}

double wrap_pi(double a) {
  a = std::fmod(a + std::numbers::pi, 2.0 * std::numbers::pi);
  if (a <= 0.0) {
    a += 2.0 * std::numbers::pi;
  }
  return a - std::numbers::pi;
}

}  // namespace c3::app::metrics
