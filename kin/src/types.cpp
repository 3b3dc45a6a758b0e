#include "c3/kin/types.hpp"

#include <cmath>

namespace c3::kin {

std::uint8_t Box::clamp(Vec3& p) const noexcept {
  std::uint8_t mask = 0;
  for (int i = 0; i < 3; ++i) {
    if (p[i] < lo[i]) {
      p[i] = lo[i];
      mask = static_cast<std::uint8_t>(mask | (1U << static_cast<unsigned>(i)));
    } else if (p[i] > hi[i]) {
      p[i] = hi[i];
      mask = static_cast<std::uint8_t>(mask | (1U << static_cast<unsigned>(i)));
    }
  }
  return mask;
}

bool is_rotation(const Mat3& rot, double tol) noexcept {
  // Scalar loops: called on every IK input, and fast in debug builds too.
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const double d = rot(0, i) * rot(0, j) + rot(1, i) * rot(1, j) + rot(2, i) * rot(2, j);
      const double e = d - (i == j ? 1.0 : 0.0);
      if (!(std::abs(e) <= tol)) {  // also false for NaN
        return false;
      }
    }
  }
  const double det = rot(0, 0) * (rot(1, 1) * rot(2, 2) - rot(1, 2) * rot(2, 1)) -
                     rot(0, 1) * (rot(1, 0) * rot(2, 2) - rot(1, 2) * rot(2, 0)) +
                     rot(0, 2) * (rot(1, 0) * rot(2, 1) - rot(1, 1) * rot(2, 0));
  return det > 0.0;
}

Mat3 skew(const Vec3& v) noexcept {
  Mat3 s;
  s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return s;
}

Vec3 rotation_log(const Mat3& rot) noexcept {
  // Via the quaternion: accurate near 0 and well defined at pi (Eigen picks a valid axis).
  const Eigen::AngleAxisd aa(rot);
  double angle = aa.angle();
  Vec3 axis = aa.axis();
  if (angle > std::numbers::pi) {  // Eigen returns [0, 2 pi); fold into [0, pi]
    angle = 2.0 * std::numbers::pi - angle;
    axis = -axis;
  }
  return axis * angle;
}

Mat3 rotation_exp(const Vec3& w) noexcept {
  const double angle = w.norm();
  if (angle < 1e-12) {
    return Mat3::Identity() + skew(w);
  }
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

Vec3 orientation_error(const Mat3& rot_target, const Mat3& rot_actual) noexcept {
  return rotation_log(rot_target * rot_actual.transpose());
}

}  // namespace c3::kin
