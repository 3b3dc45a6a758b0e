// Hand basis, Euler XYZ both ways (incl. gimbal lock), the seed's eq. 3.7-3.10, mirrored
// rotations and angular velocities.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

#include "kin_test_util.hpp"

namespace {

using namespace c3::kin;
using c3::Result;
using c3::kin::test::JointSampler;

constexpr double kPi = std::numbers::pi;

Vec3 vec(const c3::Vec3& a) {
  return {a[0], a[1], a[2]};
}
Mat3 rx(double a) {
  return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix();
}
Mat3 ry(double a) {
  return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix();
}
Mat3 rz(double a) {
  return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
}

TEST(HandBasis, FlatRightHandIsIdentityAndBasisIsRightHanded) {
  Result<Mat3, OrientStatus> r = OrientStatus::kInvalidInput;
  {
    c3::test::NoAllocGuard g;
    r = hand_rotation(Vec3(0, -1, 0), Vec3(0, 0, -1));  // palm down, fingers away from user
  }
  ASSERT_TRUE(r.ok());
  EXPECT_LT((r.value() - Mat3::Identity()).norm(), 1e-15);
  // Palm facing left (thumb up for a right hand), fingers away: y_H = +x, z_H = +z.
  r = hand_rotation(Vec3(-1, 0, 0), Vec3(0, 0, -1));
  ASSERT_TRUE(r.ok());
  EXPECT_LT((r.value().col(1) - Vec3(1, 0, 0)).norm(), 1e-15);
  EXPECT_LT((r.value().col(2) - Vec3(0, 0, 1)).norm(), 1e-15);
  EXPECT_LT((r.value().col(0) - Vec3(0, -1, 0)).norm(), 1e-15);
  // Not quite orthogonal, not unit: orthogonalised, normal kept exactly.
  r = hand_rotation(Vec3(0.1, -2.0, 0.0), Vec3(0.0, 0.3, -1.0));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(is_rotation(r.value(), 1e-12));
  EXPECT_LT((r.value().col(1) + Vec3(0.1, -2.0, 0.0).normalized()).norm(), 1e-15);
}

TEST(HandBasis, DegenerateInputIsRefused) {
  EXPECT_FALSE(hand_rotation(Vec3(0, -1, 0), Vec3(0, -1, 0)).ok());     // parallel
  EXPECT_FALSE(hand_rotation(Vec3(0, -1, 0), Vec3(0, -1, 0.05)).ok());  // nearly
  EXPECT_FALSE(hand_rotation(Vec3(0, 0, 0), Vec3(0, 0, -1)).ok());      // zero
  EXPECT_FALSE(hand_rotation(Vec3(NAN, -1, 0), Vec3(0, 0, -1)).ok());   // NaN
  EXPECT_EQ(hand_rotation(Vec3(0, 0, 0), Vec3(0, 0, -1)).error(), OrientStatus::kInvalidInput);
}

TEST(Euler, MatchesTheSeedsProductAndEquations) {
  JointSampler s(c3_default_model(), 31);
  for (int n = 0; n < 2000; ++n) {
    const Vec3 e(s.uniform(-kPi, kPi), s.uniform(-kPi / 2 + 1e-3, kPi / 2 - 1e-3),
                 s.uniform(-kPi, kPi));
    const Mat3 R = rotation_from_euler_xyz(e);
    EXPECT_LT((R - rx(e.x()) * ry(e.y()) * rz(e.z())).norm(), 1e-14);  // eq. 3.5
    Vec3 back;
    {
      c3::test::NoAllocGuard g;
      back = euler_xyz_from_rotation(R);
    }
    EXPECT_LT((back - e).norm(), 1e-9);
    // eq. 3.7-3.9 with atan2
    EXPECT_NEAR(back.x(), std::atan2(-R(1, 2), R(2, 2)), 1e-12);
    EXPECT_NEAR(back.y(), std::atan2(R(0, 2), std::hypot(R(1, 2), R(2, 2))), 1e-12);
    EXPECT_NEAR(back.z(), std::atan2(-R(0, 1), R(0, 0)), 1e-12);
  }
}

TEST(Euler, RoundTripsNearAndAtGimbalLock) {
  JointSampler s(c3_default_model(), 32);
  for (double y :
       {kPi / 2, -kPi / 2, kPi / 2 - 1e-7, -kPi / 2 + 1e-7, kPi / 2 - 1e-10, kPi / 2 - 1e-4}) {
    for (int n = 0; n < 200; ++n) {
      const Vec3 e(s.uniform(-kPi, kPi), y, s.uniform(-kPi, kPi));
      const Mat3 R = rotation_from_euler_xyz(e);
      const double hint = s.uniform(-1, 1);
      const Vec3 back = euler_xyz_from_rotation(R, hint);
      // The angles reproduce the rotation, always.
      EXPECT_LT((rotation_from_euler_xyz(back) - R).norm(), 1e-12) << "y=" << y;
      EXPECT_LE(std::abs(back.y()), kPi / 2);
      if (std::abs(std::cos(y)) < kGimbalEps) {
        EXPECT_EQ(back.x(), hint);  // on the lock, x is the caller's
      }
    }
  }
  // Exactly on the lock, x + z (y = +pi/2) or z - x (y = -pi/2) is what R defines.
  const Mat3 R = rotation_from_euler_xyz(Vec3(0.3, kPi / 2, 0.4));
  const Vec3 b = euler_xyz_from_rotation(R, 0.0);
  EXPECT_NEAR(b.x() + b.z(), 0.7, 1e-12);
}

TEST(Euler, SeedEq310IsTheDeviceToArmFrameChange) {
  // Seed 3.10: the manipulator frame M is the Leap frame turned 90 deg about X, which adds
  // pi/2 to theta_x. Our mapping applies that change as a matrix (HandMapper's axis map A);
  // the angles agree. In direct mode A = B * rx(pi/2), with B = base_from_M taken from the
  // frames of mapping.hpp, not from the mapper: x_M = -y_W, y_M = +x_W, z_M = +z_W and the
  // ceiling-mounted base is RotX(pi) from the world, so base (x, y, z) = (y_M, x_M, -z_M).
  Mat3 base_from_m;
  base_from_m << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  const CellModel cell = make_default_cell();
  MapperConfig cfg;
  cfg.mode = MapMode::kDirect;
  cfg.tilt_max = kPi;  // the seed's mapping has no cone
  HandMapper hm(cfg, cell, c3::kin::Arm::kLeft);
  // Engage on a flat hand, with the TCP oriented as that hand seen in M (eq. 3.10 applied
  // to the reference): then the mapper's target is the hand's current orientation in M.
  HandInput ref;
  ref.palm_position_mm = {0.0, 200.0, 0.0};
  const Mat3 R0 = hand_rotation(vec(ref.palm_normal), vec(ref.direction)).value();
  Pose tcp_ref = fk_tcp(cell.model(c3::kin::Arm::kLeft), default_teleop_home());
  tcp_ref.R = base_from_m * rx(kPi / 2) * R0;
  ASSERT_EQ(hm.capture(ref, tcp_ref), MapStatus::kOk);
  JointSampler s(c3_default_model(), 33);
  for (int n = 0; n < 500; ++n) {
    const Vec3 e(s.uniform(-kPi, kPi), s.uniform(-1.4, 1.4), s.uniform(-kPi, kPi));
    const Mat3 R_leap = rotation_from_euler_xyz(e);
    // The equation itself, on the angles.
    const Vec3 m = euler_xyz_from_rotation(rx(kPi / 2) * R_leap);
    EXPECT_NEAR(wrap_pi(m.x() - (e.x() + kPi / 2)), 0.0, 1e-12);
    EXPECT_NEAR(m.y(), e.y(), 1e-12);
    EXPECT_NEAR(m.z(), e.z(), 1e-12);
    // The mapper: a hand whose basis is R_leap (its tracker vectors turned by R_leap R0^T).
    HandInput h = ref;
    h.timestamp_ns = (n + 1) * 10'000'000LL;
    const Vec3 normal = R_leap * R0.transpose() * vec(ref.palm_normal);
    const Vec3 direction = R_leap * R0.transpose() * vec(ref.direction);
    h.palm_normal = {normal.x(), normal.y(), normal.z()};
    h.direction = {direction.x(), direction.y(), direction.z()};
    const Result<MappedTarget, MapStatus> t = hm.map(h);
    ASSERT_TRUE(t.ok()) << n;
    const Vec3 mapped = euler_xyz_from_rotation(base_from_m.transpose() * t.value().pose.R);
    EXPECT_NEAR(wrap_pi(mapped.x() - (e.x() + kPi / 2)), 0.0, 1e-9) << n;
    EXPECT_NEAR(mapped.y(), e.y(), 1e-9) << n;
    EXPECT_NEAR(wrap_pi(mapped.z() - e.z()), 0.0, 1e-9) << n;
  }
}

TEST(Orientation, MirroredRotationsTurnTheOtherWay) {
  Mat3 S = Mat3::Identity();
  S(0, 0) = -1;  // reflect x
  // About the mirrored axis: unchanged. About the other two: reversed.
  EXPECT_LT((rotation_in(S, rx(0.4)) - rx(0.4)).norm(), 1e-15);
  EXPECT_LT((rotation_in(S, ry(0.4)) - ry(-0.4)).norm(), 1e-15);
  EXPECT_LT((rotation_in(S, rz(0.4)) - rz(-0.4)).norm(), 1e-15);
  EXPECT_TRUE(is_rotation(rotation_in(S, rx(0.1) * ry(0.7)), 1e-14));
}

TEST(Orientation, AngularVelocityMapsLikeTheRotation) {
  JointSampler s(c3_default_model(), 34);
  Mat3 mirror;
  mirror << 0, 0, -1, -1, 0, 0, 0, -1, 0;  // the default mirror-mode map (det -1)
  Mat3 direct;
  direct << 0, 0, -1, 1, 0, 0, 0, -1, 0;  // direct mode (det +1)
  for (const Mat3& A : {mirror, direct}) {
    for (int n = 0; n < 100; ++n) {
      const Vec3 w(s.uniform(-2, 2), s.uniform(-2, 2), s.uniform(-2, 2));
      const Mat3 R0 = rotation_exp(Vec3(s.uniform(-1, 1), s.uniform(-1, 1), s.uniform(-1, 1)));
      constexpr double h = 1e-6;
      const Mat3 Rp = rotation_in(A, rotation_exp(w * h) * R0);
      const Mat3 Rm = rotation_in(A, rotation_exp(-w * h) * R0);
      const Vec3 fd = rotation_log(Rp * Rm.transpose()) / (2 * h);
      EXPECT_LT((fd - angular_velocity_in(A, w)).norm(), 1e-8);
    }
  }
}

TEST(Orientation, ComposeRelativeAndScale) {
  const Mat3 ref = rotation_exp(Vec3(0.2, -0.3, 0.5));
  const Mat3 tcp = rotation_exp(Vec3(-1.0, 0.4, 0.1));
  Mat3 A;
  A << 0, 0, -1, -1, 0, 0, 0, -1, 0;
  // No hand motion: the reference orientation.
  EXPECT_LT((compose_relative(A, ref, ref, tcp) - tcp).norm(), 1e-15);
  // A hand turn about device y (vertical) by 20 deg, mirrored: about base z (det -1 * A y).
  const Mat3 now = ry(deg2rad(20.0)) * ref;
  const Mat3 expect = Eigen::AngleAxisd(deg2rad(20.0), Vec3(0, 0, 1)).toRotationMatrix() * tcp;
  EXPECT_LT((compose_relative(A, now, ref, tcp) - expect).norm(), 1e-14);
  // scale_rotation: halves compose back, zero is identity.
  const Mat3 R = rotation_exp(Vec3(0.7, -1.1, 0.4));
  const Mat3 h = scale_rotation(R, 0.5);
  EXPECT_LT((h * h - R).norm(), 1e-14);
  EXPECT_LT((scale_rotation(R, 0.0) - Mat3::Identity()).norm(), 1e-15);
  EXPECT_LT((rotation_exp(rotation_log(rz(kPi))) - rz(kPi)).norm(), 1e-12);  // at pi
  EXPECT_NEAR(rotation_log(rz(kPi)).norm(), kPi, 1e-12);
}

// limit_tilt: the swing about an axis perpendicular to u is bounded (the compressed curve
// above the knee, never beyond max_tilt), the twist about u kept, for random rotations and
// axes; below the knee the rotation is returned unchanged.
// The tilt limit_tilt gives for a tilt t under max_tilt m (its documented curve).
double bounded_tilt(double t, double m) {
  const double k = kTiltKnee * m;
  return t <= k ? t : k + (m - k) * std::tanh((t - k) / (m - k));
}

TEST(Orientation, LimitTiltClampsTheSwingAndKeepsTheTwist) {
  std::srand(7);
  auto rnd = [] { return 2.0 * std::rand() / RAND_MAX - 1.0; };
  for (int i = 0; i < 500; ++i) {
    const Vec3 u = Vec3(rnd(), rnd(), rnd()).normalized();
    const Mat3 rot = rotation_exp(Vec3(rnd(), rnd(), rnd()) * 3.0);
    const double max_tilt = 0.6 * (1.0 + rnd());
    const TiltLimit lim = limit_tilt(rot, u, max_tilt);
    const double tilt = std::acos(std::clamp((rot * u).dot(u), -1.0, 1.0));
    EXPECT_NEAR(lim.tilt, tilt, 1e-9);
    EXPECT_EQ(lim.limited, tilt > kTiltKnee * max_tilt);
    EXPECT_TRUE(is_rotation(lim.rot));
    const double out = std::acos(std::clamp((lim.rot * u).dot(u), -1.0, 1.0));
    EXPECT_NEAR(out, bounded_tilt(tilt, max_tilt), 1e-7);
    EXPECT_LE(out, max_tilt + 1e-12);
    if (!lim.limited) {
      EXPECT_EQ((lim.rot - rot).norm(), 0.0);
      continue;
    }
    // Same swing direction (u moves in the same plane), same twist: rot = d * lim.rot with d
    // a pure swing (about an axis perpendicular to u).
    const Vec3 a = u.cross(rot * u).normalized();
    const Vec3 b = u.cross(lim.rot * u).normalized();
    EXPECT_LT((a - b).norm(), 1e-6);
    const Vec3 d = rotation_log(rot * lim.rot.transpose());
    EXPECT_NEAR(d.normalized().dot(a), 1.0, 1e-6);
    EXPECT_NEAR(d.norm(), tilt - bounded_tilt(tilt, max_tilt), 1e-7);
  }
  // u reversed (a tilt of pi): still bounded.
  const Mat3 flip = rotation_exp(Vec3(std::numbers::pi, 0.0, 0.0));
  const TiltLimit lim = limit_tilt(flip, Vec3::UnitZ(), 0.5);
  EXPECT_TRUE(lim.limited);
  EXPECT_NEAR(std::acos((lim.rot * Vec3::UnitZ()).z()), bounded_tilt(std::numbers::pi, 0.5), 1e-9);
}

}  // namespace
