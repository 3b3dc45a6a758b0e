// Reach analysis: where one arm's TCP can go, at the teleop home orientation and within
// the orientation cone, without a singularity, a range end or a collision; and the largest
// axis-aligned box around the home TCP all of whose points are usable. The default safe
// boxes (mapping.safe_box.*) are derived from it (docs/kinematics.md, ADR 0090).
//
// A TCP position p (base frame) is usable when, for every sampled orientation (the home
// orientation and the cone: the tool axis tilted by tilt_max * i / cone_tilts, i = 1..n,
// toward cone_azimuths directions), the closed-form IK has a candidate that
//   - is on the home pose's branch (the selector keeps the branch while teleoperating),
//   - is within the joint ranges,
//   - has every singularity measure above its DLS threshold (warnings.hpp) and every joint
//     more than a margin from its range ends: at the home orientation the operator
//     warnings' margin (no warning at all), over the cone the supervisor's range margin
//     (a full tilt may warn near a range end, but stays reachable and off the limits),
//   - passes the caller's clearance check (ClearanceFn: forbidden zones, the cell box, the
//     other arm; the supervisor's geometry lives in rt, which kin does not depend on).
// Rotation about the tool axis is not sampled: it moves only J4 and J6, whose ranges
// (+-200, +-360 deg) exceed a turn, and leaves the wrist centre, J5 and the tool in place.
//
// The grid: home TCP + step * (i, j, k), covering home +- half_extent per base axis. The
// box grows from the home TCP one grid step at a time: next is the face (x-, x+, y-, y+,
// z-, z+: the first among equals) nearest the home TCP relative to `aspect` (the
// interaction box's extent along its axis, so that one scale k fits every axis as far as
// the workspace allows, and the home TCP stays well inside); a face is blocked for good once its
// new slab has a point that is not usable on the lattice of half the grid step (so points in
// between grid points are checked too). Everything is deterministic: the same inputs give the same
// grid, reasons and box.
//
// Units: m, rad. RT safety: none needed (offline: allocates, calls a std::function); not for
// the RT path. Errors: none; a home TCP that is not usable gives an empty box (lo = hi =
// home TCP) and ArmReach::box_ok = false.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "c3/kin/c3_model.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/types.hpp"
#include "c3/kin/warnings.hpp"

namespace c3::kin {

// Why a point is not usable (0: usable). Several bits may be set.
enum ReachBit : std::uint8_t {
  kReachNoIk = 1U << 0,      // no in-range IK candidate on the home branch
  kReachLimit = 1U << 1,     // every such candidate near a range end (limit margin)
  kReachSingular = 1U << 2,  // ... or with a singularity measure below its DLS threshold
  kReachCone = 1U << 3,      // usable at the home orientation, not over the whole cone
  kReachZone = 1U << 4,      // clearance: a forbidden zone (with its margin)
  kReachCellBox = 1U << 5,   // clearance: a link point outside the cell box less its margin
  kReachOtherArm = 1U << 6,  // clearance: nearer the other arm (at its home) than the margin
  kReachMidPlane = 1U << 7,  // clearance: nearer the plane between the arms than half of it
};
// "no_ik", "limit", "singular", "cone", "zone", "cell_box", "other_arm", "mid_plane".
const char* to_string(ReachBit b) noexcept;
inline constexpr std::array<ReachBit, 8> kReachBits{kReachNoIk,     kReachLimit,   kReachSingular,
                                                    kReachCone,     kReachZone,    kReachCellBox,
                                                    kReachOtherArm, kReachMidPlane};

// Clearance of `arm` at rest at q: 0 when clear, else kReachZone | kReachCellBox |
// kReachOtherArm | kReachMidPlane bits.
using ClearanceFn = std::function<std::uint8_t(Arm, const JointArray&)>;

struct ReachConfig {
  double step = 0.02;                  // m, grid step (> 0)
  Vec3 half_extent{0.40, 0.40, 0.40};  // m, the grid covers home TCP +- this per base axis
  double tilt_max = 0.0;               // rad, the cone (mapping.tilt_max_deg); 0: home only
  int cone_tilts = 2;                  // tilts sampled: tilt_max * i / cone_tilts, i = 1..n
  int cone_azimuths = 8;               // directions sampled per tilt
  WarningThresholds thresholds{};      // warning_thresholds(model, ik.dls, ik.warn_limit_margin)
  Vec3 aspect{1.0, 1.0, 1.0};          // > 0: the box's wanted proportions (base x, y, z)
  double cone_limit_margin = 0.0;      // rad, the range margin over the cone (safety.range_margin)
};

// One arm's problem: its model, home joints, the settings and the clearance check.
struct ReachProblem {
  ArmModel model{};
  Arm arm = Arm::kLeft;
  JointArray home{};
  ReachConfig config{};
  ClearanceFn clearance{};  // empty: every joint vector is clear
};

struct ReachGrid {
  Vec3 origin = Vec3::Zero();  // point (0, 0, 0), base frame, m
  double step = 0.0;           // m
  std::array<int, 3> n{};      // points per axis

  [[nodiscard]] std::size_t size() const noexcept {
    return static_cast<std::size_t>(n[0]) * static_cast<std::size_t>(n[1]) *
           static_cast<std::size_t>(n[2]);
  }
  [[nodiscard]] std::size_t index(int i, int j, int k) const noexcept {
    return (static_cast<std::size_t>(i) * static_cast<std::size_t>(n[1]) +
            static_cast<std::size_t>(j)) *
               static_cast<std::size_t>(n[2]) +
           static_cast<std::size_t>(k);
  }
  [[nodiscard]] Vec3 point(int i, int j, int k) const noexcept {
    return origin + step * Vec3(i, j, k);
  }
};

struct ArmReach {
  Arm arm = Arm::kLeft;
  Pose home_tcp{};               // base frame
  std::uint8_t home_branch = 0;  // kBranch* bits of the home joints
  ReachGrid grid{};
  std::vector<std::uint8_t> reason;  // per grid point (ReachGrid::index), ReachBit mask
  Box box{};                         // the derived box, base frame, m (corners on the grid)
  std::array<int, 3> box_lo{};       // its corners' grid indices
  std::array<int, 3> box_hi{};
  bool box_ok = false;           // the home TCP was usable (else the box is a point)
  std::size_t box_checks = 0;    // points checked while growing (grid and in between)
  std::size_t usable_count = 0;  // grid points with reason 0
};

// The ReachBit mask of TCP position p (base frame) for the problem.
std::uint8_t reach_reason(const ReachProblem& pb, const Vec3& p);

// The ReachBit masks of every point of `box` on a lattice of spacing <= step (both faces
// included), OR-ed together (0: the whole box is usable), and how many points failed.
struct BoxCheck {
  std::uint8_t reasons = 0;
  std::size_t points = 0;
  std::size_t failed = 0;
};
BoxCheck check_box(const ReachProblem& pb, const Box& box, double step);

// The grid, every point's reason and the derived box.
ArmReach analyse_reach(const ReachProblem& pb);

// `box` with every face moved inward by `margin` (m) and then to the next multiple of
// `round` (m, > 0) inside: how a derived box becomes a default (ADR 0090).
Box inset_box(const Box& box, double margin, double round) noexcept;

}  // namespace c3::kin
