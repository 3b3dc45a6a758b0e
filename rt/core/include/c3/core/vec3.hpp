// Vec3: the one plain 3-vector of the project (positions, velocities, directions), shared by
// every module: the hand frames of comms, the supervisor's own geometry in rt, the report's
// metrics. Coordinates by name (x, y, z) or by index ([0..2], for per-axis loops and
// parameter tables).
//
// kin computes with Eigen (Eigen::Vector3d, kin::Vec3): that is the math library's type, not
// a second definition of ours; kin's API converts at its edge (ADR 0084).
//
// Units: whatever the field's name says (SI unless suffixed, e.g. _mm). RT safety: plain
// data, constexpr, no allocation; safe anywhere. Errors: none (an index outside 0..2 reads
// and writes z, and is a programming error a C3_ASSERT-free hot path does not check).
#pragma once

#include <cmath>
#include <cstddef>

namespace c3 {

struct Vec3 {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;

  [[nodiscard]] static constexpr std::size_t size() noexcept { return 3; }
  [[nodiscard]] constexpr double& operator[](std::size_t i) noexcept {
    return i == 0 ? x : (i == 1 ? y : z);
  }
  [[nodiscard]] constexpr const double& operator[](std::size_t i) const noexcept {
    return i == 0 ? x : (i == 1 ? y : z);
  }
  friend constexpr bool operator==(const Vec3&, const Vec3&) noexcept = default;
};

constexpr Vec3 operator+(Vec3 a, Vec3 b) noexcept {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
constexpr Vec3 operator-(Vec3 a, Vec3 b) noexcept {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
constexpr Vec3 operator*(double s, Vec3 a) noexcept {
  return {s * a.x, s * a.y, s * a.z};
}
constexpr double dot(Vec3 a, Vec3 b) noexcept {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
inline double norm(Vec3 a) noexcept {
  return std::sqrt(dot(a, a));
}
inline double distance(Vec3 a, Vec3 b) noexcept {
  return norm(a - b);
}
inline bool finite3(Vec3 v) noexcept {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

}  // namespace c3
