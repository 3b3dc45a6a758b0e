#include "c3/kin/orientation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace c3::kin {

const char* to_string(OrientStatus s) noexcept {
  switch (s) {
    case OrientStatus::kOk: return "ok";
    case OrientStatus::kInvalidInput: return "invalid palm normal/direction";
  }
  return "?";
}

Result<Mat3, OrientStatus> hand_rotation(const Vec3& palm_normal, const Vec3& direction) noexcept {
  if (!palm_normal.allFinite() || !direction.allFinite()) {
    return OrientStatus::kInvalidInput;
  }
  const double nn = palm_normal.norm();
  const double dn = direction.norm();
  if (nn < 1e-6 || dn < 1e-6) {
    return OrientStatus::kInvalidInput;
  }
  const Vec3 n = palm_normal / nn;
  const Vec3 d = direction / dn;
  if (n.cross(d).norm() < kMinHandBasisSine) {
    return OrientStatus::kInvalidInput;
  }
  const Vec3 y = -n;
  const Vec3 z = -(d - d.dot(n) * n).normalized();
  Mat3 r;
  r.col(0) = y.cross(z);
  r.col(1) = y;
  r.col(2) = z;
  return r;
}

Mat3 rotation_from_euler_xyz(const Vec3& e) noexcept {
  const double cx = std::cos(e.x());
  const double sx = std::sin(e.x());
  const double cy = std::cos(e.y());
  const double sy = std::sin(e.y());
  const double cz = std::cos(e.z());
  const double sz = std::sin(e.z());
  Mat3 r;                                                        // seed eq. 3.5
  r << cy * cz, -cy * sz, sy,                                    //
      cx * sz + sx * sy * cz, cx * cz - sx * sy * sz, -sx * cy,  //
      sx * sz - cx * sy * cz, sx * cz + cx * sy * sz, cx * cy;
  return r;
}

Vec3 euler_xyz_from_rotation(const Mat3& rot, double x_at_lock) noexcept {
  const double cy = std::hypot(rot(1, 2), rot(2, 2));  // |cos y|
  const double y = std::atan2(rot(0, 2), cy);          // eq. 3.8, in [-pi/2, pi/2]
  double x = 0.0;
  if (cy < kGimbalEps) {
    x = x_at_lock;  // only x + z (or z - x) is defined; keep x
  } else {
    x = std::atan2(-rot(1, 2), rot(2, 2));  // eq. 3.7 with atan2
  }
  // z from what remains after Rx(x) Ry(y): exact whichever x was chosen (equals eq. 3.9,
  // atan2(-r12, r11), away from the lock).
  const double cx = std::cos(x);
  const double sx = std::sin(x);
  // Rem = Ry(y)^T Rx(x)^T R = Rz(z); z = atan2(Rem(1,0), Rem(0,0)). Rem(1,0) is row 1 of
  // Rx(x)^T R (Ry leaves y untouched) at column 0.
  const double m10 = cx * rot(1, 0) + sx * rot(2, 0);
  const double row0 = rot(0, 0);
  const double row2 = -sx * rot(1, 0) + cx * rot(2, 0);
  const double m00 = std::cos(y) * row0 - std::sin(y) * row2;
  const double z = std::atan2(m10, m00);
  return Vec3{x, y, z};
}

Mat3 relative_rotation(const Mat3& rot_now, const Mat3& rot_ref) noexcept {
  return rot_now * rot_ref.transpose();
}

Mat3 rotation_in(const Mat3& axes, const Mat3& rot_device) noexcept {
  return axes * rot_device * axes.transpose();
}

Vec3 angular_velocity_in(const Mat3& axes, const Vec3& w_device) noexcept {
  const double s = axes.determinant() < 0.0 ? -1.0 : 1.0;
  return s * (axes * w_device);
}

Mat3 compose_relative(const Mat3& axes, const Mat3& rot_hand_now, const Mat3& rot_hand_ref,
                      const Mat3& rot_tcp_ref) noexcept {
  return rotation_in(axes, relative_rotation(rot_hand_now, rot_hand_ref)) * rot_tcp_ref;
}

TiltLimit limit_tilt(const Mat3& rot, const Vec3& u, double max_tilt) noexcept {
  TiltLimit out;
  out.rot = rot;
  const Vec3 ru = rot * u;
  out.tilt = std::acos(std::clamp(u.dot(ru), -1.0, 1.0));
  const double knee = kTiltKnee * max_tilt;
  if (!(out.tilt > knee) || max_tilt >= std::numbers::pi) {
    return out;
  }
  // Above the knee the tilt is compressed smoothly toward max_tilt (slope 1 at the knee, so
  // entering the cone's band is no kink in the angular velocity the joints must follow).
  const double band = max_tilt - knee;
  const double tilt_out = band > 0.0 ? knee + band * std::tanh((out.tilt - knee) / band) : knee;
  Vec3 axis = u.cross(ru);
  const double sn = axis.norm();
  if (sn > 1e-12) {
    axis /= sn;
  } else {
    // u reversed: swing about any axis perpendicular to u (the one nearest a unit axis).
    axis = u.cross(std::fabs(u.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).normalized();
  }
  const Mat3 twist = rotation_exp(-out.tilt * axis) * rot;
  out.rot = rotation_exp(tilt_out * axis) * twist;
  out.limited = true;
  return out;
}

Mat3 scale_rotation(const Mat3& rot, double s) noexcept {
  if (s == 1.0) {
    return rot;
  }
  return rotation_exp(s * rotation_log(rot));
}

}  // namespace c3::kin
