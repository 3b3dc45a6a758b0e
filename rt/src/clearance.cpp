#include "c3/rt/clearance.hpp"

#include <algorithm>
#include <cmath>

#include "c3/kin/reach.hpp"

namespace c3::rt {

namespace {

constexpr std::array<std::size_t, 5> kMoving{kShoulder, kElbow, kWrist, kFlange, kToolTip};

}  // namespace

ArmClearance::ArmClearance(const SafetyConfig& cfg,
                           const std::array<JointVec, kin::kArms>& home) noexcept
    : sup_(cfg), margin_(cfg.min_distance + cfg.distance_soft_margin) {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    link_points(cfg.model, cfg.mount[a], cfg.tool_length, home[a], home_pts_[a]);
  }
  const Vec3 l = cfg.mount[kin::index(kin::Arm::kLeft)].t;
  const Vec3 r = cfg.mount[kin::index(kin::Arm::kRight)].t;
  mid_ = 0.5 * (l + r);
  normal_ = (1.0 / norm(l - r)) * (l - r);
}

bool ArmClearance::in_zone(std::size_t arm, const JointVec& q) const noexcept {
  const double m = sup_.config().zone_margin;
  for (const Zone& z : sup_.config().zones[arm]) {
    const bool p12 = z.plane == ZonePlane::kQ1Q2;
    const double u = p12 ? q[0] : q[1];
    const double v = p12 ? q[1] : q[2];
    if (rect_intersects_polygon(z, Point2{u - m, v - m}, Point2{u + m, v + m})) {
      return true;
    }
  }
  return false;
}

bool ArmClearance::outside_box(const LinkPoints& p) const noexcept {
  const SafetyConfig& c = sup_.config();
  const double m = c.box_soft_margin;
  return std::any_of(kMoving.begin(), kMoving.end(), [&](std::size_t i) {
    const Vec3& x = p[i];
    return x.x < c.box_min.x + m || x.x > c.box_max.x - m || x.y < c.box_min.y + m ||
           x.y > c.box_max.y - m || x.z < c.box_min.z + m || x.z > c.box_max.z - m;
  });
}

double ArmClearance::mid_plane_distance(kin::Arm arm, const JointVec& q) const noexcept {
  const std::size_t a = kin::index(arm);
  const SafetyConfig& c = sup_.config();
  LinkPoints p{};
  link_points(c.model, c.mount[a], c.tool_length, q, p);
  std::array<Capsule, kCapsuleCount> caps{};
  sup_.capsules(p, caps);
  const double side = arm == kin::Arm::kLeft ? 1.0 : -1.0;
  double best = 1e9;
  for (const Capsule& s : caps) {
    // A segment is nearest a plane at one of its ends.
    const double da = side * dot(normal_, s.a - mid_);
    const double db = side * dot(normal_, s.b - mid_);
    best = std::min(best, std::min(da, db) - s.radius);
  }
  return best;
}

std::uint8_t ArmClearance::check(kin::Arm arm, const JointVec& q) const noexcept {
  const std::size_t a = kin::index(arm);
  const SafetyConfig& c = sup_.config();
  std::uint8_t bits = 0;
  if (in_zone(a, q)) {
    bits |= kin::kReachZone;
  }
  LinkPoints p{};
  link_points(c.model, c.mount[a], c.tool_length, q, p);
  if (outside_box(p)) {
    bits |= kin::kReachCellBox;
  }
  if (sup_.arm_distance(p, home_pts_[1 - a]) < margin_) {
    bits |= kin::kReachOtherArm;
  }
  if (mid_plane_distance(arm, q) < 0.5 * margin_) {
    bits |= kin::kReachMidPlane;
  }
  return bits;
}

}  // namespace c3::rt
