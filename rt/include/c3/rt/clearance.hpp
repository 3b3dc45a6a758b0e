// Clearance of one arm at rest, with the supervisor's geometry and soft margins: the check
// the reach analysis (kin/reach.hpp) calls for every candidate joint vector. An arm is clear
// at q when
//   zone       (q1,q2) and (q2,q3) are more than safety.zone_margin_deg from every zone,
//   cell box   its moving link points are inside the cell box less safety.box_soft_margin_m,
//   other arm  its capsules are at least the inter-arm margin (safety.min_distance_m +
//              safety.distance_soft_margin_m) from the other arm's at that arm's home,
//   mid plane  its capsules are at least half that margin from the plane midway between
//              the two mounts, on its own side: so two arms that are each clear keep the
//              inter-arm margin wherever in their boxes both are.
// These are the static, at-rest forms of the supervisor's layers 6-8 (braking travel zero).
//
// Units: m, rad. RT safety: not for the RT path (an offline analysis), though check() is
// noexcept and allocation-free. Errors: none; `cfg` must be valid.
#pragma once

#include <array>
#include <cstdint>

#include "c3/kin/robot.hpp"
#include "c3/rt/geometry.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::rt {

class ArmClearance {
 public:
  // `home[a]`: where arm a rests while the other is checked.
  ArmClearance(const SafetyConfig& cfg, const std::array<JointVec, kin::kArms>& home) noexcept;

  // 0 when clear, else kin::kReachZone | kReachCellBox | kReachOtherArm | kReachMidPlane.
  [[nodiscard]] std::uint8_t check(kin::Arm arm, const JointVec& q) const noexcept;

  // m: safety.min_distance_m + safety.distance_soft_margin_m.
  [[nodiscard]] double inter_arm_margin() const noexcept { return margin_; }
  // m: signed distance of arm `arm`'s capsules' surfaces from the mid plane (positive on its
  // own side), at q.
  [[nodiscard]] double mid_plane_distance(kin::Arm arm, const JointVec& q) const noexcept;
  [[nodiscard]] const Supervisor& supervisor() const noexcept { return sup_; }

 private:
  [[nodiscard]] bool in_zone(std::size_t arm, const JointVec& q) const noexcept;
  [[nodiscard]] bool outside_box(const LinkPoints& p) const noexcept;

  Supervisor sup_;
  std::array<LinkPoints, kin::kArms> home_pts_{};
  Vec3 mid_{};     // the point midway between the mounts
  Vec3 normal_{};  // unit, from the right arm's mount toward the left's
  double margin_ = 0.0;
};

}  // namespace c3::rt
