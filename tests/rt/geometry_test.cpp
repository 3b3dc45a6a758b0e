// Geometry: capsule distance against brute force, polygons, and the supervisor's own link
// points against kin's forward kinematics (a separate implementation).
#include "c3/rt/geometry.hpp"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "c3/kin/fk.hpp"

namespace c3::rt {
namespace {

double brute_segment_distance(Vec3 p1, Vec3 q1, Vec3 p2, Vec3 q2) {
  // Dense sampling then local refinement on a fine grid around the best pair.
  double best = 1e9, bs = 0, bt = 0;
  constexpr int n = 200;
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; j <= n; ++j) {
      const double s = i / double(n), t = j / double(n);
      const double d = norm((p1 + s * (q1 - p1)) - (p2 + t * (q2 - p2)));
      if (d < best) {
        best = d, bs = s, bt = t;
      }
    }
  }
  for (int i = -50; i <= 50; ++i) {
    for (int j = -50; j <= 50; ++j) {
      const double s = std::clamp(bs + i / (50.0 * n), 0.0, 1.0);
      const double t = std::clamp(bt + j / (50.0 * n), 0.0, 1.0);
      best = std::min(best, norm((p1 + s * (q1 - p1)) - (p2 + t * (q2 - p2))));
    }
  }
  return best;
}

TEST(Geometry, SegmentDistanceMatchesBruteForce) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto rv = [&] { return Vec3{u(rng), u(rng), u(rng)}; };
  for (int i = 0; i < 300; ++i) {
    Vec3 p1 = rv(), q1 = rv(), p2 = rv(), q2 = rv();
    if (i % 10 == 0)
      q1 = p1;  // degenerate: point
    if (i % 10 == 1)
      q2 = p2 + 1e-3 * (q1 - p1);  // near-parallel
    if (i % 10 == 2) {
      p2 = p1 + Vec3{0, 0, 0.1};
      q2 = q1 + Vec3{0, 0, 0.1};
    }  // parallel
    const double d = std::sqrt(segment_distance_sq(p1, q1, p2, q2));
    const double b = brute_segment_distance(p1, q1, p2, q2);
    ASSERT_LE(d, b + 1e-9) << i;  // never larger than a sampled pair
    ASSERT_NEAR(d, b, 2e-5) << i;
  }
}

TEST(Geometry, CapsuleDistance) {
  const Capsule a{{0, 0, 0}, {1, 0, 0}, 0.1};
  const Capsule b{{0.5, 0.5, 0}, {0.5, 1.0, 0}, 0.05};
  EXPECT_NEAR(capsule_distance(a, b), 0.5 - 0.15, 1e-12);
  const Capsule c{{0.5, 0.1, 0}, {0.5, 1.0, 0}, 0.05};
  EXPECT_LT(capsule_distance(a, c), 0.0);  // overlap
}

Zone square(double lo, double hi) {
  Zone z;
  (void)z.vertices.push_back({lo, lo});
  (void)z.vertices.push_back({hi, lo});
  (void)z.vertices.push_back({hi, hi});
  (void)z.vertices.push_back({lo, hi});
  return z;
}

TEST(Zones, PointInPolygon) {
  const Zone z = square(0.0, 1.0);
  EXPECT_TRUE(point_in_polygon(z, {0.5, 0.5}));
  EXPECT_TRUE(point_in_polygon(z, {1.0, 0.5}));  // boundary counts as inside
  EXPECT_TRUE(point_in_polygon(z, {0.0, 0.0}));
  EXPECT_FALSE(point_in_polygon(z, {1.0001, 0.5}));
  EXPECT_FALSE(point_in_polygon(z, {-0.5, 0.5}));
  // Concave (L-shape): the notch is outside.
  Zone l;
  for (Point2 p :
       {Point2{0, 0}, Point2{2, 0}, Point2{2, 1}, Point2{1, 1}, Point2{1, 2}, Point2{0, 2}}) {
    (void)l.vertices.push_back(p);
  }
  EXPECT_TRUE(point_in_polygon(l, {0.5, 1.5}));
  EXPECT_TRUE(point_in_polygon(l, {1.5, 0.5}));
  EXPECT_FALSE(point_in_polygon(l, {1.5, 1.5}));
}

TEST(Zones, RectangleIntersection) {
  const Zone z = square(0.0, 1.0);
  EXPECT_TRUE(rect_intersects_polygon(z, {0.2, 0.2}, {0.3, 0.3}));    // inside
  EXPECT_TRUE(rect_intersects_polygon(z, {-1.0, -1.0}, {2.0, 2.0}));  // contains
  EXPECT_TRUE(rect_intersects_polygon(z, {0.9, -1.0}, {1.5, 2.0}));   // crosses an edge
  EXPECT_TRUE(rect_intersects_polygon(z, {-0.5, 0.4}, {1.5, 0.6}));   // bar through, no vertex
  EXPECT_FALSE(rect_intersects_polygon(z, {1.1, 0.0}, {2.0, 1.0}));
  // Triangle: the bounding box overlaps but the shape does not.
  Zone t;
  for (Point2 p : {Point2{0, 0}, Point2{1, 0}, Point2{0, 1}}) {
    (void)t.vertices.push_back(p);
  }
  EXPECT_FALSE(rect_intersects_polygon(t, {0.8, 0.8}, {0.9, 0.9}));
  EXPECT_TRUE(rect_intersects_polygon(t, {0.4, 0.4}, {0.9, 0.9}));
  // Random rectangles against brute-force sampling of the rectangle.
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  for (int i = 0; i < 2000; ++i) {
    double a = u(rng), b = u(rng), c = u(rng), d = u(rng);
    const Point2 lo{std::min(a, b), std::min(c, d)}, hi{std::max(a, b), std::max(c, d)};
    bool any = false;
    for (int x = 0; x <= 40 && !any; ++x) {
      for (int y = 0; y <= 40 && !any; ++y) {
        any =
            point_in_polygon(t, {lo.u + (hi.u - lo.u) * x / 40.0, lo.v + (hi.v - lo.v) * y / 40.0});
      }
    }
    if (any) {
      ASSERT_TRUE(rect_intersects_polygon(t, lo, hi)) << i;  // sampled hit => intersect
    }
  }
}

TEST(LinkPoints, AgreeWithKinForwardKinematics) {
  const kin::ArmModel m = kin::c3_default_model();
  const Pose3 mount = ceiling_mount({0.0, 0.3, 0.0});
  kin::Pose wb;
  wb.R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  wb.t = kin::Vec3(0.0, 0.3, 0.0);
  std::mt19937_64 rng(5);
  for (int i = 0; i < 500; ++i) {
    kin::JointArray q{};
    for (std::size_t j = 0; j < 6; ++j) {
      std::uniform_real_distribution<double> u(m.limits.q_min[j], m.limits.q_max[j]);
      q[j] = u(rng);
    }
    LinkPoints p{};
    link_points(m, mount, 0.0, q, p);
    const kin::ArmKinematics k = kin::fk_all_world(m, wb, q);
    auto near = [](Vec3 a, const kin::Vec3& b) {
      return std::fabs(a.x - b.x()) < 1e-9 && std::fabs(a.y - b.y()) < 1e-9 &&
             std::fabs(a.z - b.z()) < 1e-9;
    };
    ASSERT_TRUE(near(p[kBase], k.at(kin::KeyPoint::kBase))) << i;
    ASSERT_TRUE(near(p[kShoulder], k.at(kin::KeyPoint::kShoulder))) << i;
    ASSERT_TRUE(near(p[kElbow], k.at(kin::KeyPoint::kElbow))) << i;
    ASSERT_TRUE(near(p[kWrist], k.at(kin::KeyPoint::kWrist))) << i;
    ASSERT_TRUE(near(p[kFlange], k.at(kin::KeyPoint::kFlange))) << i;
  }
  // Epson zero puts the flange at (415, 0, 570) mm in the base frame (C3.md).
  LinkPoints p{};
  link_points(m, Pose3{}, 0.0, kin::JointArray{}, p);
  EXPECT_NEAR(p[kFlange].x, 0.415, 1e-12);
  EXPECT_NEAR(p[kFlange].y, 0.0, 1e-12);
  EXPECT_NEAR(p[kFlange].z, 0.570, 1e-12);
}

TEST(LinkPoints, TipJacobianMatchesFiniteDifferences) {
  // The supervisor's TCP speed bound (ADR 0060) rests on this Jacobian.
  const kin::ArmModel m = kin::c3_default_model();
  const Pose3 mount = ceiling_mount({0.0, -0.3, 0.0});
  std::mt19937_64 rng(9);
  for (int i = 0; i < 300; ++i) {
    kin::JointArray q{};
    for (std::size_t j = 0; j < 6; ++j) {
      std::uniform_real_distribution<double> u(m.limits.q_min[j], m.limits.q_max[j]);
      q[j] = u(rng);
    }
    LinkPoints p{};
    TipJacobian jac{};
    link_points(m, mount, 0.1, q, p, &jac);
    for (std::size_t j = 0; j < 6; ++j) {
      const double h = 1e-6;
      kin::JointArray qa = q, qb = q;
      qa[j] += h;
      qb[j] -= h;
      LinkPoints pa{}, pb{};
      link_points(m, mount, 0.1, qa, pa);
      link_points(m, mount, 0.1, qb, pb);
      const Vec3 fd = (1.0 / (2.0 * h)) * (pa[kToolTip] - pb[kToolTip]);
      ASSERT_LT(norm(fd - jac[j]), 1e-7) << i << " joint " << j + 1;
    }
  }
}

}  // namespace
}  // namespace c3::rt
