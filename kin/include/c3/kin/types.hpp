// Small geometric types shared by the kinematics: fixed-size Eigen vectors and matrices, a
// rigid transform (Pose) and an axis-aligned box. Every validate() of kin returns the one
// config error type, c3::ConfigError (c3/core/config_error.hpp, start-up only).
//
// Units: m, rad, m/s, rad/s unless a name says otherwise.
// RT safety: plain fixed-size data; every function here is noexcept and never allocates.
// Errors: none (pure math); callers validate inputs where they enter kin.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <cstdint>

#include "c3/core/config_error.hpp"  // every validate() returns a c3::ConfigError

namespace c3::kin {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;  // twist: (v_x, v_y, v_z, w_x, w_y, w_z)
using Mat6 = Eigen::Matrix<double, 6, 6>;  // Jacobian: rows (v; w), columns joints 1..6

// A rigid transform a_T_b: maps coordinates in frame b to frame a (p_a = R p_b + t).
// Named as a_from_b at call sites (world_from_base, base_from_tcp, ...).
struct Pose {
  // R and t are the textbook names (rotation, translation); kept short on purpose.
  Mat3 R = Mat3::Identity();  // NOLINT(readability-identifier-naming): columns = b's axes in a
  Vec3 t = Vec3::Zero();      // origin of b expressed in a (m)

  static Pose identity() noexcept { return Pose{}; }
  static Pose from(const Mat3& r, const Vec3& p) noexcept { return Pose{r, p}; }
  Pose operator*(const Pose& o) const noexcept { return Pose{R * o.R, R * o.t + t}; }
  Vec3 operator*(const Vec3& p) const noexcept { return R * p + t; }
  Pose inverse() const noexcept { return Pose{R.transpose(), -(R.transpose() * t)}; }
};

// Axis-aligned box [lo, hi] per axis, in the units of the frame it lives in.
struct Box {
  Vec3 lo = Vec3::Zero();
  Vec3 hi = Vec3::Zero();

  Vec3 size() const noexcept { return hi - lo; }
  Vec3 centre() const noexcept { return 0.5 * (lo + hi); }
  bool contains(const Vec3& p) const noexcept {
    return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
  }
  // Clamps p into the box; bit i of the returned mask is set when axis i was clamped.
  std::uint8_t clamp(Vec3& p) const noexcept;
};

// True when R is a proper rotation to within tol (||R^T R - I||_max <= tol, det > 0) and
// every entry is finite.
bool is_rotation(const Mat3& rot, double tol = 1e-6) noexcept;

// Skew-symmetric matrix of v (so that skew(v) * u == v.cross(u)).
Mat3 skew(const Vec3& v) noexcept;

// Rotation vector (axis * angle, angle in [0, pi]) of a rotation matrix, and its inverse.
// Robust at 0 and at pi.
Vec3 rotation_log(const Mat3& rot) noexcept;
Mat3 rotation_exp(const Vec3& w) noexcept;

// Orientation error e with R_target = exp(e) * R_actual (spatial frame), |e| in [0, pi].
Vec3 orientation_error(const Mat3& rot_target, const Mat3& rot_actual) noexcept;

}  // namespace c3::kin
