// Geometry the safety supervisor needs: 3-vectors, segment-segment distance (capsules),
// the arm's link points from Epson q (a small DH forward kinematics of its own), and
// joint-space polygons.
//
// Why a separate FK here and not kin's: the supervisor must run on every tick for both
// arms within a few microseconds, needs the intermediate link points (not just the
// flange) and must not depend on the IK path it is guarding. It reads the same ArmModel
// (dimensions, q <-> theta mapping) from kin, so there is one model; tests check it
// against kin's FK where available and against an independent implementation.
//
// Units: m, rad. RT safety: pure functions, noexcept, no allocation.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>

#include "c3/core/config.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/core/vec3.hpp"
#include "c3/kin/c3_model.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/sizes.hpp"

namespace c3::rt {

// Rigid transform: p_world = R * p_local + t (R row-major).
struct Pose3 {
  std::array<double, 9> r{1, 0, 0, 0, 1, 0, 0, 0, 1};
  Vec3 t{};
  [[nodiscard]] constexpr Vec3 apply(Vec3 p) const noexcept {
    return {r[0] * p.x + r[1] * p.y + r[2] * p.z + t.x, r[3] * p.x + r[4] * p.y + r[5] * p.z + t.y,
            r[6] * p.x + r[7] * p.y + r[8] * p.z + t.z};
  }
  [[nodiscard]] constexpr Vec3 rotate(Vec3 p) const noexcept {
    return {r[0] * p.x + r[1] * p.y + r[2] * p.z, r[3] * p.x + r[4] * p.y + r[5] * p.z,
            r[6] * p.x + r[7] * p.y + r[8] * p.z};
  }
};

// A ceiling mount: the arm's base frame rotated by pi about the cell's x axis, origin at
// `origin` (z down, y mirrored).
constexpr Pose3 ceiling_mount(Vec3 origin) noexcept {
  Pose3 p;
  p.r = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  p.t = origin;
  return p;
}

// Link points of one arm, cell frame. Index meaning:
enum LinkPoint : std::size_t {
  kBase = 0,  // base plate centre (J1 axis at the mount)
  kJ2Column,  // J1 axis at the height of J2
  kShoulder,  // J2 axis (O1)
  kElbow,     // J3 axis (O2)
  kWrist,     // wrist centre (O4)
  kFlange,    // flange centre (O6)
  kToolTip,   // flange + tool_length along the flange z axis
  kLinkPointCount
};
static_assert(kLinkPointCount <= rt::kLinkPointsPerArm);

using LinkPoints = std::array<Vec3, kLinkPointCount>;

// Tool-tip Jacobian, cell frame: column j = d p_tip / d q_j (m/rad), Epson q.
using TipJacobian = std::array<Vec3, kin::kJointsPerArm>;

// Forward kinematics of the link points (DH per seed Table 4.2, Siciliano convention,
// theta from q via the model's mapping), in the cell frame via `mount`. With `jac`, also
// the tool tip's Jacobian (joint j turns about z_(j-1) through o_(j-1): sign_j z x (tip - o)).
void link_points(const kin::ArmModel& model, const Pose3& mount, double tool_length,
                 const std::array<double, kin::kJointsPerArm>& q, LinkPoints& out,
                 TipJacobian* jac = nullptr) noexcept;

struct Capsule {
  Vec3 a{};
  Vec3 b{};
  double radius = 0.0;
};

// Squared distance between segments [p1,q1] and [p2,q2] (Ericson, Real-Time Collision
// Detection 5.1.9), robust for degenerate (point) segments.
double segment_distance_sq(Vec3 p1, Vec3 q1, Vec3 p2, Vec3 q2) noexcept;

// Surface distance between two capsules (negative when they overlap).
inline double capsule_distance(const Capsule& c1, const Capsule& c2) noexcept {
  return std::sqrt(segment_distance_sq(c1.a, c1.b, c2.a, c2.b)) - c1.radius - c2.radius;
}

// --- Joint-space polygons --------------------------------------------------------------

struct Point2 {
  double u = 0.0;
  double v = 0.0;
};

// Which pair of joints a zone is drawn in (seed Fig. 4.3: (J1, J2); Fig. 4.4: (J2, J3)).
enum class ZonePlane : std::uint8_t { kQ1Q2 = 0, kQ2Q3 = 1 };

struct Zone {
  ZonePlane plane = ZonePlane::kQ1Q2;
  FixedVector<Point2, rt::kMaxZoneVertices> vertices;  // simple polygon, rad, any winding
};

// Even-odd rule; points on the boundary count as inside.
bool point_in_polygon(const Zone& z, Point2 p) noexcept;

// True when the closed axis-aligned rectangle [lo, hi] and the polygon intersect.
bool rect_intersects_polygon(const Zone& z, Point2 lo, Point2 hi) noexcept;

}  // namespace c3::rt
