#include "c3/kin/orientation.hpp"

#include <cmath>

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

Vec3 euler_xyz_from_rotation(const Mat3& R, double x_at_lock) noexcept {
  const double cy = std::hypot(R(1, 2), R(2, 2));  // |cos y|
  const double y = std::atan2(R(0, 2), cy);        // eq. 3.8, in [-pi/2, pi/2]
  double x = 0.0;
  if (cy < kGimbalEps) {
    x = x_at_lock;  // only x + z (or z - x) is defined; keep x
  } else {
    x = std::atan2(-R(1, 2), R(2, 2));  // eq. 3.7 with atan2
  }
  // z from what remains after Rx(x) Ry(y): exact whichever x was chosen (equals eq. 3.9,
  // atan2(-r12, r11), away from the lock).
  const double cx = std::cos(x);
  const double sx = std::sin(x);
  // Rem = Ry(y)^T Rx(x)^T R = Rz(z); z = atan2(Rem(1,0), Rem(0,0)). Rem(1,0) is row 1 of
  // Rx(x)^T R (Ry leaves y untouched) at column 0.
  const double m10 = cx * R(1, 0) + sx * R(2, 0);
  const double row0 = R(0, 0);
  const double row2 = -sx * R(1, 0) + cx * R(2, 0);
  const double m00 = std::cos(y) * row0 - std::sin(y) * row2;
  const double z = std::atan2(m10, m00);
  return Vec3{x, y, z};
}

Mat3 relative_rotation(const Mat3& R_now, const Mat3& R_ref) noexcept {
  return R_now * R_ref.transpose();
}

Mat3 rotation_in(const Mat3& A, const Mat3& R_device) noexcept {
  return A * R_device * A.transpose();
}

Vec3 angular_velocity_in(const Mat3& A, const Vec3& w_device) noexcept {
  const double s = A.determinant() < 0.0 ? -1.0 : 1.0;
  return s * (A * w_device);
}

Mat3 compose_relative(const Mat3& A, const Mat3& R_hand_now, const Mat3& R_hand_ref,
                      const Mat3& R_tcp_ref) noexcept {
  return rotation_in(A, relative_rotation(R_hand_now, R_hand_ref)) * R_tcp_ref;
}

Mat3 scale_rotation(const Mat3& R, double s) noexcept {
  if (s == 1.0) {
    return R;
  }
  return rotation_exp(s * rotation_log(R));
}

}  // namespace c3::kin
