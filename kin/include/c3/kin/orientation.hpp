// Orientation tools: the hand's rotation from the tracker's palm normal and direction,
// Euler XYZ angles both ways (seed eq. 3.2-3.9, with atan2), and the composition of a
// hand's rotation relative to its reference into an arm's frame.
//
// Hand basis (right-handed for both hands; cf. the Leap SDK's Hand::basis, which is
// left-handed for left hands):
//   y_H = -palm_normal                    (out of the back of the hand)
//   z_H = -direction, made orthogonal to y_H  (from the fingers toward the wrist)
//   x_H = y_H x z_H                        (toward the pinky for a right hand, the thumb
//                                          for a left hand)
// so a right hand held flat, palm down, fingers pointing away from the user, has
// R_device_hand = I in the Leap frame (+x right, +y up, +z toward the user).
//
// Euler XYZ (seed 3.5): R = Rx(x) * Ry(y) * Rz(z), i.e. about X, then the new Y', then Z''.
// From R: x = atan2(-r23, r33), y = atan2(r13, sqrt(r23^2 + r33^2)) in [-pi/2, pi/2],
// z = atan2(-r12, r11) (seed 3.7-3.9 with atan2 for the quadrants). Near gimbal lock
// (cos y < kGimbalEps) only x + z (y > 0) or z - x (y < 0) is defined: x is then set to
// x_at_lock and z takes the rest, so the angles still reproduce R exactly. The seed's eq.
// 3.10 (+pi/2 on x) is its device-to-arm frame change; here that change is a matrix
// (see relative_rotation_in / mapping.hpp), which covers it (tests/kin shows the equality).
//
// Units: rad. RT safety: noexcept, no allocation. Errors: OrientStatus for degenerate input.
#pragma once

#include <cstdint>

#include "c3/core/result.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

enum class [[nodiscard]] OrientStatus : std::uint8_t{
    kOk = 0,
    kInvalidInput,  // non-finite, near-zero, or (near-)parallel normal and direction
};
const char* to_string(OrientStatus s) noexcept;

// Minimum |normal x direction| (after normalising both) for a usable hand basis.
inline constexpr double kMinHandBasisSine = 0.1;
inline constexpr double kGimbalEps = 1e-12;  // |cos y| below: on the lock (the error of
                                             // keeping x is <= 2 pi |cos y|)

// R_device_hand (columns x_H, y_H, z_H in device coordinates) from the tracker's unit vectors.
Result<Mat3, OrientStatus> hand_rotation(const Vec3& palm_normal, const Vec3& direction) noexcept;

Mat3 rotation_from_euler_xyz(const Vec3& xyz) noexcept;
Vec3 euler_xyz_from_rotation(const Mat3& rot, double x_at_lock = 0.0) noexcept;

// Rotation of the hand now relative to its reference, in the device frame (spatial):
// R_now = R_rel * R_ref.
Mat3 relative_rotation(const Mat3& rot_now, const Mat3& rot_ref) noexcept;

// A device-frame rotation expressed in another frame by the linear map A (target_from_device;
// a proper rotation, or a reflection for mirror modes): A R A^-1 with A^-1 = A^T. The result
// is a proper rotation in both cases (a mirrored rotation turns the other way).
Mat3 rotation_in(const Mat3& axes, const Mat3& rot_device) noexcept;
// An angular velocity under the same map: det(A) * A * w (a pseudovector).
Vec3 angular_velocity_in(const Mat3& axes, const Vec3& w_device) noexcept;

// The arm's target orientation: the hand's rotation relative to its reference, mapped by A
// into the arm base frame and applied (spatially) to the TCP's reference orientation:
// R_target = rotation_in(A, relative_rotation(R_now, R_ref)) * R_tcp_ref.
Mat3 compose_relative(const Mat3& axes, const Mat3& rot_hand_now, const Mat3& rot_hand_ref,
                      const Mat3& rot_tcp_ref) noexcept;

// Scales a rotation's angle about its own axis (exp(s * log(R))); s = 1 returns R.
Mat3 scale_rotation(const Mat3& rot, double s) noexcept;

// A rotation with the tilt of an axis bounded: the swing-twist decomposition about the unit
// axis u, rot = swing * twist (twist about u; swing about an axis perpendicular to u, taking
// u to rot * u), with the swing's angle, the tilt t of u, bounded by max_tilt (rad, >= 0)
// and the twist kept. Up to the knee k = kTiltKnee * max_tilt the tilt is kept; beyond it,
// compressed smoothly, k + (max_tilt - k) tanh((t - k) / (max_tilt - k)): slope 1 at the
// knee and max_tilt as the asymptote, so the bound adds no kink to the motion. max_tilt >=
// pi: no bound (rot is returned). A tilt of pi (u reversed) swings about an arbitrary
// perpendicular axis.
inline constexpr double kTiltKnee = 0.5;
struct TiltLimit {
  Mat3 rot = Mat3::Identity();
  double tilt = 0.0;     // rad, the tilt of u under the input rotation
  bool limited = false;  // tilt > the knee: rot's tilt is the compressed one
};
TiltLimit limit_tilt(const Mat3& rot, const Vec3& u, double max_tilt) noexcept;

}  // namespace c3::kin
