// Hand-to-robot mapping against hand-computed cases in both modes, clamps, statuses,
// the velocity and orientation paths, and the allocation guard.
#include <algorithm>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

#include "kin_test_util.hpp"

namespace {

using namespace c3::kin;
using c3::Result;
using c3::kin::Arm;
using c3::kin::Hand;

HandInput hand_at(double x, double y, double z, std::int64_t t_ns = 0) {
  HandInput h;
  h.palm_position_mm = {x, y, z};
  h.timestamp_ns = t_ns;
  return h;
}

// A flat hand (palm down, fingers away) at (x, 200, 0) mm turned by R in the device frame.
HandInput turned_hand(const Mat3& R, double x, std::int64_t t_ns) {
  HandInput h = hand_at(x, 200, 0, t_ns);
  const Vec3 n = R * Vec3(0, -1, 0);
  const Vec3 d = R * Vec3(0, 0, -1);
  h.palm_normal = {n.x(), n.y(), n.z()};
  h.direction = {d.x(), d.y(), d.z()};
  return h;
}

Pose home_tcp(const ArmModel& m) {
  return fk_tcp(m, default_teleop_home());
}

// The hand-computed cases use the safe box before ADR 0090 (0.30..0.42 x +-0.12 x
// 0.57..0.69 m), whose scales are round numbers: k = 1.0 across, 0.5 up, 0.75 forward.
MapperConfig round_scale_config() {
  MapperConfig c;
  for (Box& b : c.safe_box) {
    b = Box{Vec3{0.30, -0.12, 0.57}, Vec3{0.42, 0.12, 0.69}};
  }
  return c;
}

TEST(Mapping, HandToArmAssignment) {
  EXPECT_EQ(hand_for_arm(MapMode::kMirror, Arm::kLeft), Hand::kRight);
  EXPECT_EQ(hand_for_arm(MapMode::kMirror, Arm::kRight), Hand::kLeft);
  EXPECT_EQ(hand_for_arm(MapMode::kDirect, Arm::kLeft), Hand::kLeft);
  EXPECT_EQ(hand_for_arm(MapMode::kDirect, Arm::kRight), Hand::kRight);
}

TEST(Mapping, AxisMapsAndScalesOfTheDefaults) {
  const CellModel cell = make_default_cell();
  MapperConfig cfg;
  ASSERT_TRUE(cfg.validate().ok());
  Mat3 mirror;  // base (x, y, z) = (-z_L, -x_L, -y_L)
  mirror << 0, 0, -1, -1, 0, 0, 0, -1, 0;
  Mat3 direct;  // base (x, y, z) = (-z_L, +x_L, -y_L)
  direct << 0, 0, -1, 1, 0, 0, 0, -1, 0;
  for (Arm a : {Arm::kLeft, Arm::kRight}) {
    cfg.mode = MapMode::kMirror;
    const HandMapper hm(cfg, cell, a);
    EXPECT_EQ((hm.axis_map() - mirror).norm(), 0.0);
    EXPECT_NEAR(hm.axis_map().determinant(), -1.0, 1e-15);
    // eq. 3.11-3.13: lateral 240 mm -> 0.26 m, vertical 240 mm -> 0.12 m, depth 160 -> 0.18
    // (the derived boxes, ADR 0090: k >= 1 scales the hand up).
    EXPECT_NEAR(hm.scale().x(), 0.26 / 0.24, 1e-12);
    EXPECT_NEAR(hm.scale().y(), 0.5, 1e-12);
    EXPECT_NEAR(hm.scale().z(), 1.125, 1e-12);
    cfg.mode = MapMode::kDirect;
    const HandMapper hd(cfg, cell, a);
    EXPECT_EQ((hd.axis_map() - direct).norm(), 0.0);
  }
}

TEST(Mapping, MirrorModeHandComputed) {
  const CellModel cell = make_default_cell();
  MapperConfig cfg = round_scale_config();
  cfg.mode = MapMode::kMirror;
  HandMapper hm(cfg, cell, Arm::kLeft);  // driven by the right hand
  ASSERT_EQ(hm.hand(), Hand::kRight);
  const ArmModel& m = cell.model(Arm::kLeft);
  const Pose ref = home_tcp(m);  // (0.350, 0, 0.635), flange down
  ASSERT_EQ(hm.capture(hand_at(0, 200, 0), ref), MapStatus::kOk);
  // Right 50 mm, up 30 mm, away from the user (toward the robot) 40 mm.
  HandInput h = hand_at(50, 230, -40, 10'000'000);
  h.palm_velocity_mm_s = {100, 0, 0};
  Result<MappedTarget, MapStatus> r = MapStatus::kInvalidInput;
  {
    c3::test::NoAllocGuard g;
    r = hm.map(h);
  }
  ASSERT_TRUE(r.ok());
  // base x = -dz * 0.75 = +30 mm; base y = -dx * 1.0 = -50 mm; base z = -dy * 0.5 = -15 mm.
  EXPECT_LT((r.value().pose.t - (ref.t + Vec3(0.030, -0.050, -0.015))).norm(), 1e-15);
  EXPECT_EQ(r.value().hand_clamped, 0);
  EXPECT_EQ(r.value().target_clamped, 0);
  // In the world: toward the operator (+x), to the operator's right (+y), up (+z): a mirror.
  const Vec3 d_world = cell.base(Arm::kLeft).R * (r.value().pose.t - ref.t);
  EXPECT_LT((d_world - Vec3(0.030, 0.050, 0.015)).norm(), 1e-15);
  // No rotation, so the orientation is the reference's and the twist is v only.
  EXPECT_LT((r.value().pose.R - ref.R).norm(), 1e-15);
  EXPECT_LT((r.value().twist - (Vec6() << 0, -0.1, 0, 0, 0, 0).finished()).norm(), 1e-15);
}

TEST(Mapping, DirectModeHandComputed) {
  const CellModel cell = make_default_cell();
  MapperConfig cfg = round_scale_config();
  cfg.mode = MapMode::kDirect;
  HandMapper hm(cfg, cell, Arm::kRight);  // driven by the right hand
  ASSERT_EQ(hm.hand(), Hand::kRight);
  const Pose ref = home_tcp(cell.model(Arm::kRight));
  ASSERT_EQ(hm.capture(hand_at(0, 200, 0), ref), MapStatus::kOk);
  HandInput h = hand_at(50, 230, -40, 10'000'000);
  h.palm_velocity_mm_s = {0, 100, -200};
  const auto r = hm.map(h);
  ASSERT_TRUE(r.ok());
  // base x = -dz * 0.75 = +30 mm; base y = +dx = +50 mm; base z = -dy * 0.5 = -15 mm.
  EXPECT_LT((r.value().pose.t - (ref.t + Vec3(0.030, 0.050, -0.015))).norm(), 1e-15);
  // World: forward (+x, the robot's forward), the robot's right (-y), up: the operator's
  // own directions, as if they were the robot.
  const Vec3 d_world = cell.base(Arm::kRight).R * (r.value().pose.t - ref.t);
  EXPECT_LT((d_world - Vec3(0.030, -0.050, 0.015)).norm(), 1e-15);
  // Twist: (0, 100, -200) mm/s -> base (0.15, 0, -0.05) m/s.
  EXPECT_LT((r.value().twist.head<3>() - Vec3(0.15, 0.0, -0.05)).norm(), 1e-15);
}

TEST(Mapping, HandsApartMoveArmsApartInBothModes) {
  const CellModel cell = make_default_cell();
  for (MapMode mode : {MapMode::kMirror, MapMode::kDirect}) {
    MapperConfig cfg;
    cfg.mode = mode;
    HandMapper left(cfg, cell, Arm::kLeft);
    HandMapper right(cfg, cell, Arm::kRight);
    const Pose ref = home_tcp(cell.model(Arm::kLeft));
    ASSERT_EQ(left.capture(hand_at(0, 200, 0), ref), MapStatus::kOk);
    ASSERT_EQ(right.capture(hand_at(0, 200, 0), ref), MapStatus::kOk);
    // Each hand moves outward (left hand to -x, right hand to +x of the device).
    const double out_left_hand = -60.0;
    const double out_right_hand = +60.0;
    auto hand_dx = [&](Hand h) { return h == Hand::kLeft ? out_left_hand : out_right_hand; };
    const auto tl = left.map(hand_at(hand_dx(left.hand()), 200, 0));
    const auto tr = right.map(hand_at(hand_dx(right.hand()), 200, 0));
    ASSERT_TRUE(tl.ok() && tr.ok());
    const double yl = (cell.base(Arm::kLeft) * tl.value().pose.t).y();
    const double yr = (cell.base(Arm::kRight) * tr.value().pose.t).y();
    const double y0 = (cell.base(Arm::kLeft) * ref.t).y() - (cell.base(Arm::kRight) * ref.t).y();
    EXPECT_GT(yl - yr, y0) << to_string(mode);
  }
}

TEST(Mapping, ClampsToInteractionBoxAndSafeBox) {
  const CellModel cell = make_default_cell();
  MapperConfig cfg = round_scale_config();
  HandMapper hm(cfg, cell, Arm::kLeft);
  const Pose ref = home_tcp(cell.model(Arm::kLeft));
  // Reference hand outside the box is clamped too (x = 300 -> 120).
  ASSERT_EQ(hm.capture(hand_at(0, 200, 0), ref), MapStatus::kOk);
  HandInput h = hand_at(300, 200, 0);
  h.palm_velocity_mm_s = {500, 0, 0};
  auto r = hm.map(h);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.value().hand_clamped, 0b001);
  // 120 mm lateral -> base y -0.120 from 0: exactly the safe box face (y lo = -0.12).
  EXPECT_NEAR(r.value().pose.t.y(), -0.12, 1e-15);
  EXPECT_EQ(r.value().twist.head<3>().norm(), 0.0);  // clamped axis: no velocity
  // Down by the whole interaction box (y 340 -> 100): base z +0.5 * 0.1 = 0.685 (inside);
  // further the safe box clamps.
  ASSERT_EQ(hm.capture(hand_at(0, 340, 0), ref), MapStatus::kOk);
  h = hand_at(0, 100, 0);
  h.palm_velocity_mm_s = {0, -300, 0};
  r = hm.map(h);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.value().hand_clamped, 0);
  EXPECT_EQ(r.value().target_clamped, 0b100);
  EXPECT_NEAR(r.value().pose.t.z(), cfg.safe_box[0].hi.z(), 1e-15);
  EXPECT_EQ(r.value().twist[2], 0.0);
  EXPECT_TRUE(cfg.safe_box[0].contains(r.value().pose.t));
}

TEST(Mapping, StatusesAndNoStateChangeOnBadInput) {
  const CellModel cell = make_default_cell();
  HandMapper hm(MapperConfig{}, cell, Arm::kRight);
  EXPECT_EQ(hm.map(hand_at(0, 200, 0)).error(), MapStatus::kNoReference);
  // Reference TCP outside the safe box (q2 = -30 deg: the arm leans forward, x = 0.5 m).
  const Pose outside = fk_tcp(cell.model(Arm::kRight), JointArray{0, deg2rad(-30.0), 0, 0, 0, 0});
  ASSERT_FALSE(MapperConfig{}.safe_box[1].contains(outside.t));
  EXPECT_EQ(hm.capture(hand_at(0, 200, 0), outside), MapStatus::kReferenceOutsideBox);
  EXPECT_FALSE(hm.has_reference());
  const Pose ref = home_tcp(cell.model(Arm::kRight));
  HandInput bad = hand_at(NAN, 200, 0);
  EXPECT_EQ(hm.capture(bad, ref), MapStatus::kInvalidInput);
  ASSERT_EQ(hm.capture(hand_at(0, 200, 0, 0), ref), MapStatus::kOk);
  const auto good1 = hm.map(hand_at(10, 210, 5, 10'000'000));
  ASSERT_TRUE(good1.ok());
  bad = hand_at(10, 210, 5, 20'000'000);
  bad.palm_normal = {0, 0, -1};  // parallel to the direction
  EXPECT_EQ(hm.map(bad).error(), MapStatus::kInvalidInput);
  bad = hand_at(10, 210, 5, 20'000'000);
  bad.palm_velocity_mm_s[1] = INFINITY;
  EXPECT_EQ(hm.map(bad).error(), MapStatus::kInvalidInput);
  const auto good2 = hm.map(hand_at(10, 210, 5, 20'000'000));
  ASSERT_TRUE(good2.ok());
  EXPECT_LT((good2.value().pose.t - good1.value().pose.t).norm(), 1e-15);
  hm.reset();
  EXPECT_EQ(hm.map(hand_at(0, 200, 0)).error(), MapStatus::kNoReference);
}

TEST(Mapping, OrientationAndAngularVelocity) {
  const CellModel cell = make_default_cell();
  for (MapMode mode : {MapMode::kMirror, MapMode::kDirect}) {
    MapperConfig cfg;
    cfg.mode = mode;
    HandMapper hm(cfg, cell, Arm::kLeft);
    const Pose ref = home_tcp(cell.model(Arm::kLeft));
    ASSERT_EQ(hm.capture(hand_at(0, 200, 0, 0), ref), MapStatus::kOk);
    // The hand turns about the device's vertical (y) at 1 rad/s, 10 ms per sample.
    auto sample = [](double angle, std::int64_t t) {
      return turned_hand(Eigen::AngleAxisd(angle, Vec3::UnitY()).toRotationMatrix(), 0.0, t);
    };
    MappedTarget prev;
    for (int k = 1; k <= 20; ++k) {
      const auto r = hm.map(sample(0.01 * k, 10'000'000LL * k));
      ASSERT_TRUE(r.ok());
      // Mirror: a yaw to the left (counter-clockwise from above) becomes clockwise from
      // above: about +z_B (down). Direct: the same sense: about -z_B (up).
      const Vec3 axis = mode == MapMode::kMirror ? Vec3(0, 0, 1) : Vec3(0, 0, -1);
      const Mat3 expect = Eigen::AngleAxisd(0.01 * k, axis).toRotationMatrix() * ref.R;
      EXPECT_LT((r.value().pose.R - expect).norm(), 1e-12);
      EXPECT_LT((r.value().twist.tail<3>() - axis).norm(), 1e-9);  // 1 rad/s
      if (k > 1) {
        const Vec3 fd = rotation_log(r.value().pose.R * prev.pose.R.transpose()) / 0.01;
        EXPECT_LT((fd - r.value().twist.tail<3>()).norm(), 1e-9);
      }
      prev = r.value();
    }
    // A long gap gives no angular velocity (cannot difference across it).
    const auto r = hm.map(sample(0.3, 10'000'000LL * 20 + 500'000'000LL));
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r.value().twist.tail<3>().norm(), 0.0);
  }
  // Orientation off: the reference orientation, no angular velocity.
  MapperConfig cfg;
  cfg.orientation_enabled = false;
  HandMapper hm(cfg, cell, Arm::kLeft);
  const Pose ref = home_tcp(cell.model(Arm::kLeft));
  ASSERT_EQ(hm.capture(hand_at(0, 200, 0, 0), ref), MapStatus::kOk);
  HandInput h = hand_at(0, 200, 0, 10'000'000);
  h.palm_normal = {0.3, -0.9, 0.0};
  const auto r = hm.map(h);
  ASSERT_TRUE(r.ok());
  EXPECT_LT((r.value().pose.R - ref.R).norm(), 1e-15);
  EXPECT_EQ(r.value().twist.tail<3>().norm(), 0.0);
}

// The cone (mapping.tilt_max_deg): the palm pitches forward; the tool axis tilts as much up
// to the knee, then less (never beyond tilt_max), in the palm's direction of tilt, and a
// turn about the tool axis is kept whole. Position is never given up for it.
TEST(Mapping, ConeBoundsTheToolAxisTiltAndKeepsTheTwist) {
  const CellModel cell = make_default_cell();
  for (MapMode mode : {MapMode::kMirror, MapMode::kDirect}) {
    MapperConfig cfg;
    cfg.mode = mode;
    HandMapper hm(cfg, cell, Arm::kRight);
    const Pose ref = home_tcp(cell.model(Arm::kRight));
    ASSERT_EQ(hm.capture(hand_at(0, 200, 0, 0), ref), MapStatus::kOk);
    const Vec3 z_ref = ref.R.col(2);
    for (const double pitch_deg : {10.0, 22.0, 29.0, 31.0, 80.0, 179.0}) {
      SCOPED_TRACE(pitch_deg);
      const Mat3 pitch = Eigen::AngleAxisd(deg2rad(pitch_deg), Vec3::UnitX()).toRotationMatrix();
      const auto r = hm.map(turned_hand(pitch, 50.0, 10'000'000));
      ASSERT_TRUE(r.ok());
      const double tilt = std::acos(std::clamp(r.value().pose.R.col(2).dot(z_ref), -1.0, 1.0));
      const double t = deg2rad(pitch_deg);
      const double k = kTiltKnee * cfg.tilt_max;
      const double band = cfg.tilt_max - k;
      EXPECT_NEAR(tilt, t <= k ? t : k + band * std::tanh((t - k) / band), 1e-9);
      EXPECT_LT(tilt, cfg.tilt_max);
      EXPECT_EQ(r.value().tilt_limited, t > k);
      // The position is the hand's, whatever the cone did.
      const auto plain = hm.map(turned_hand(Mat3::Identity(), 50.0, 20'000'000));
      ASSERT_TRUE(plain.ok());
      EXPECT_LT((r.value().pose.t - plain.value().pose.t).norm(), 1e-15);
    }
    // A turn about the vertical (the tool axis at home) is not a tilt: kept whole.
    const Mat3 yaw = Eigen::AngleAxisd(1.2, Vec3::UnitY()).toRotationMatrix();
    const auto r = hm.map(turned_hand(yaw, 0.0, 30'000'000));
    ASSERT_TRUE(r.ok());
    EXPECT_FALSE(r.value().tilt_limited);
    EXPECT_NEAR(rotation_log(r.value().pose.R * ref.R.transpose()).norm(), 1.2, 1e-9);
  }
  // 180 deg: no cone at all (not even the knee).
  MapperConfig wide;
  wide.tilt_max = std::numbers::pi;
  HandMapper hm(wide, cell, Arm::kLeft);
  ASSERT_EQ(hm.capture(hand_at(0, 200, 0, 0), home_tcp(cell.model(Arm::kLeft))), MapStatus::kOk);
  HandInput h = hand_at(0, 200, 0, 10'000'000);
  h.palm_normal = {0.0, 0.0, 1.0};  // pitched by 90 deg
  h.direction = {0.0, -1.0, 0.0};
  const auto r = hm.map(h);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r.value().tilt_limited);
}

TEST(Mapping, ConfigValidation) {
  MapperConfig c;
  EXPECT_TRUE(c.validate().ok());
  c.safe_box[1].lo.x() = 0.5;  // lo > hi
  EXPECT_EQ(c.validate().key, "mapping.safe_box.right.lo_m");
  c = MapperConfig{};
  c.interaction_box_mm[0].hi.z() = NAN;
  EXPECT_EQ(c.validate().key, "mapping.interaction_box.left.hi_mm");
  c = MapperConfig{};
  c.orientation_scale = 3.0;
  EXPECT_EQ(c.validate().key, "mapping.orientation_scale");
  c = MapperConfig{};
  c.max_sample_gap_s = 0.0;
  EXPECT_EQ(c.validate().key, "mapping.max_sample_gap_ms");
  c = MapperConfig{};
  c.max_angular_rate = -1.0;
  EXPECT_EQ(c.validate().key, "mapping.max_angular_rate_rad_s");
  c = MapperConfig{};
  c.tilt_max = deg2rad(181.0);
  EXPECT_EQ(c.validate().key, "mapping.tilt_max_deg");
  c = MapperConfig{};
  c.mode = static_cast<MapMode>(7);
  EXPECT_EQ(c.validate().key, "mapping.mode");
  EXPECT_FALSE(c.validate().reason.empty());
}

TEST(Mapping, DefaultSafeBoxIsReachableAwayFromSingularitiesAndArmsApart) {
  // The assumption documented in mapping.hpp and docs/kinematics.md, checked on a grid:
  // positions over the box, the flange within the cone (mapping.tilt_max_deg, 30 deg) of
  // pointing down, any turn about it.
  const CellModel cell = make_default_cell();
  const MapperConfig cfg;
  const ArmModel& m = cell.model(Arm::kLeft);
  const DlsTuning tune = dls_tuning(m, DlsConfig{});
  const Box& box = cfg.safe_box[0];
  EXPECT_TRUE(box.contains(home_tcp(m).t));
  Mat3 down;  // flange z along +z_B (toward the floor)
  down << -1, 0, 0, 0, -1, 0, 0, 0, 1;
  IkResult r;
  int checked = 0;
  for (int i = 0; i <= 4; ++i) {
    for (int j = 0; j <= 4; ++j) {
      for (int k = 0; k <= 4; ++k) {
        const Vec3 p = box.lo + (box.hi - box.lo).cwiseProduct(Vec3(i, j, k) / 4.0);
        for (int a = 0; a < 8; ++a) {
          for (double tilt : {0.0, cfg.tilt_max / 2, cfg.tilt_max}) {
            for (double yaw : {-1.5, 0.0, 1.5}) {
              const double az = a * std::numbers::pi / 4;
              const Mat3 R = rotation_exp(Vec3(std::cos(az), std::sin(az), 0) * tilt) * down *
                             rotation_exp(Vec3(0, 0, yaw));
              ASSERT_EQ(solve_ik(m, Pose{R, p}, default_teleop_home(), r), IkStatus::kOk);
              bool ok = false;
              for (const IkCandidate& c : r.candidates) {
                if (c.valid && c.branch == 0) {
                  const SingularityMeasures s = singularity_measures(m, c.q);
                  ok = ok || (s.wrist > tune.m0_wrist && s.elbow > tune.m0_elbow &&
                              s.shoulder > tune.m0_shoulder);
                }
              }
              EXPECT_TRUE(ok) << p.transpose() << " az " << a << " tilt " << tilt;
              ++checked;
            }
          }
        }
      }
    }
  }
  EXPECT_EQ(checked, 125 * 8 * 3 * 3);
  // The two boxes in the world: 0.34 m apart across y.
  const Vec3 l_lo = cell.base(Arm::kLeft) * cfg.safe_box[0].lo;
  const Vec3 l_hi = cell.base(Arm::kLeft) * cfg.safe_box[0].hi;
  const Vec3 r_lo = cell.base(Arm::kRight) * cfg.safe_box[1].lo;
  const Vec3 r_hi = cell.base(Arm::kRight) * cfg.safe_box[1].hi;
  const double left_min_y = std::min(l_lo.y(), l_hi.y());
  const double right_max_y = std::max(r_lo.y(), r_hi.y());
  EXPECT_NEAR(left_min_y - right_max_y, 0.34, 1e-12);
}

}  // namespace
