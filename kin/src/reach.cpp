#include "c3/kin/reach.hpp"

#include <bit>
#include <cmath>
#include <numbers>
#include <unordered_map>

#include "c3/kin/fk.hpp"
#include "c3/kin/ik.hpp"

namespace c3::kin {

namespace {

// The ReachBit mask of one target pose: 0 as soon as a candidate on the branch passes
// every check; else the mask of the candidate that failed the fewest checks (the first
// among equals), kReachNoIk when there is none on the branch.
std::uint8_t pose_reason(const ReachProblem& pb, const WarningThresholds& thr, std::uint8_t branch,
                         const Pose& target, IkResult& r) {
  if (solve_ik(pb.model, target, pb.home, r) != IkStatus::kOk) {
    return kReachNoIk;
  }
  std::uint8_t best = kReachNoIk;
  int best_count = 9;
  for (const IkCandidate& c : r.candidates) {
    if (!c.valid || c.branch != branch) {
      continue;
    }
    const ArmWarnings w = arm_warnings(pb.model, c.q, thr);
    std::uint8_t bits = 0;
    if (w.singular != 0) {
      bits |= kReachSingular;
    }
    if (w.near_limit != 0) {
      bits |= kReachLimit;
    }
    if (bits == 0 && pb.clearance) {
      bits = pb.clearance(pb.arm, c.q);
    }
    if (bits == 0) {
      return 0;
    }
    const int count = std::popcount(bits);
    if (count < best_count) {
      best = bits;
      best_count = count;
    }
  }
  return best;
}

// Checks a grid of the box on a lattice of half the grid step, growing it face by face.
class BoxGrower {
 public:
  BoxGrower(const ReachProblem& pb, const ArmReach& out) : pb_(pb), out_(out) {
    for (int d = 0; d < 3; ++d) {
      dims_[static_cast<std::size_t>(d)] = 2 * out.grid.n[static_cast<std::size_t>(d)] - 1;
    }
  }

  // Grows [lo, hi] (grid indices, from the point `home`) one face at a time until every face
  // is blocked: next is the open face nearest home relative to the aspect (the first face
  // among equals).
  void grow(std::array<int, 3>& lo, std::array<int, 3>& hi, const std::array<int, 3>& home,
            const Vec3& aspect) {
    std::array<bool, 6> blocked{};
    for (;;) {
      std::size_t next = blocked.size();
      double best = 0.0;
      for (std::size_t f = 0; f < blocked.size(); ++f) {
        const std::size_t d = f / 2;
        const int reach = (f % 2) == 1 ? hi[d] - home[d] : home[d] - lo[d];
        const double e = (reach + 1) / aspect[static_cast<Eigen::Index>(d)];
        if (!blocked[f] && (next == blocked.size() || e < best)) {
          next = f;
          best = e;
        }
      }
      if (next == blocked.size()) {
        return;
      }
      const std::size_t d = next / 2;
      const bool up = (next % 2) == 1;
      if (slab_ok(lo, hi, d, up)) {
        (up ? hi : lo)[d] += up ? 1 : -1;
      } else {
        blocked[next] = true;
      }
    }
  }

  [[nodiscard]] std::size_t checks() const noexcept { return checks_; }

 private:
  // Every lattice point of the slab that moving face (d, up) by one grid step adds.
  bool slab_ok(const std::array<int, 3>& lo, const std::array<int, 3>& hi, std::size_t d, bool up) {
    const int g = up ? hi[d] + 1 : lo[d] - 1;
    if (g < 0 || g >= out_.grid.n[d]) {
      return false;
    }
    std::array<int, 3> a{2 * lo[0], 2 * lo[1], 2 * lo[2]};
    std::array<int, 3> b{2 * hi[0], 2 * hi[1], 2 * hi[2]};
    a[d] = up ? 2 * hi[d] + 1 : 2 * g;
    b[d] = up ? 2 * g : 2 * lo[d] - 1;
    for (int i = a[0]; i <= b[0]; ++i) {
      for (int j = a[1]; j <= b[1]; ++j) {
        for (int k = a[2]; k <= b[2]; ++k) {
          if (lattice_reason({i, j, k}) != 0) {
            return false;
          }
        }
      }
    }
    return true;
  }

  std::uint8_t lattice_reason(const std::array<int, 3>& l) {
    ++checks_;
    if (l[0] % 2 == 0 && l[1] % 2 == 0 && l[2] % 2 == 0) {
      return out_.reason[out_.grid.index(l[0] / 2, l[1] / 2, l[2] / 2)];
    }
    const std::int64_t key = (static_cast<std::int64_t>(l[0]) * dims_[1] + l[1]) * dims_[2] + l[2];
    const auto it = cache_.find(key);
    if (it != cache_.end()) {
      return it->second;
    }
    const Vec3 p = out_.grid.origin + 0.5 * out_.grid.step * Vec3(l[0], l[1], l[2]);
    const std::uint8_t r = reach_reason(pb_, p);
    cache_.emplace(key, r);
    return r;
  }

  const ReachProblem& pb_;
  const ArmReach& out_;
  std::array<std::int64_t, 3> dims_{};
  std::unordered_map<std::int64_t, std::uint8_t> cache_;
  std::size_t checks_ = 0;
};

ReachGrid make_grid(const ReachConfig& c, const Vec3& centre, std::array<int, 3>& home) {
  ReachGrid g;
  g.step = c.step;
  for (std::size_t d = 0; d < 3; ++d) {
    const auto e = static_cast<Eigen::Index>(d);
    const int half = static_cast<int>(std::floor(c.half_extent[e] / c.step + 1e-9));
    home[d] = std::max(half, 0);
    g.n[d] = 2 * home[d] + 1;
    g.origin[e] = centre[e] - c.step * home[d];
  }
  return g;
}

}  // namespace

const char* to_string(ReachBit b) noexcept {
  switch (b) {
    case kReachNoIk: return "no_ik";
    case kReachLimit: return "limit";
    case kReachSingular: return "singular";
    case kReachCone: return "cone";
    case kReachZone: return "zone";
    case kReachCellBox: return "cell_box";
    case kReachOtherArm: return "other_arm";
    case kReachMidPlane: return "mid_plane";
  }
  return "";
}

std::uint8_t reach_reason(const ReachProblem& pb, const Vec3& p) {
  const Pose home = fk_tcp(pb.model, pb.home);
  const std::uint8_t branch = branch_of(pb.model, pb.home);
  IkResult r;
  if (const std::uint8_t bits = pose_reason(pb, pb.config.thresholds, branch, Pose{home.R, p}, r);
      bits != 0) {
    return bits;
  }
  const ReachConfig& c = pb.config;
  if (!(c.tilt_max > 0.0) || c.cone_tilts < 1 || c.cone_azimuths < 1) {
    return 0;
  }
  // Tilting about an axis normal to the tool axis (z of the home TCP) tilts the tool axis.
  WarningThresholds cone_thr = c.thresholds;
  cone_thr.limit_margin = c.cone_limit_margin;
  const Vec3 u = home.R.col(0);
  const Vec3 v = home.R.col(1);
  for (int t = 1; t <= c.cone_tilts; ++t) {
    const double tilt = c.tilt_max * t / c.cone_tilts;
    for (int a = 0; a < c.cone_azimuths; ++a) {
      const double az = 2.0 * std::numbers::pi * a / c.cone_azimuths;
      const Mat3 rot = rotation_exp((std::cos(az) * u + std::sin(az) * v) * tilt) * home.R;
      if (const std::uint8_t bits = pose_reason(pb, cone_thr, branch, Pose{rot, p}, r); bits != 0) {
        return static_cast<std::uint8_t>(bits | kReachCone);
      }
    }
  }
  return 0;
}

BoxCheck check_box(const ReachProblem& pb, const Box& box, double step) {
  std::array<int, 3> m{};
  const Vec3 size = box.size();
  for (std::size_t d = 0; d < 3; ++d) {
    const double s = size[static_cast<Eigen::Index>(d)];
    m[d] = std::max(1, static_cast<int>(std::ceil(s / step - 1e-9)));
  }
  BoxCheck out;
  for (int i = 0; i <= m[0]; ++i) {
    for (int j = 0; j <= m[1]; ++j) {
      for (int k = 0; k <= m[2]; ++k) {
        const Vec3 f(static_cast<double>(i) / m[0], static_cast<double>(j) / m[1],
                     static_cast<double>(k) / m[2]);
        const std::uint8_t r = reach_reason(pb, box.lo + size.cwiseProduct(f));
        out.reasons |= r;
        out.failed += r != 0 ? 1U : 0U;
        ++out.points;
      }
    }
  }
  return out;
}

ArmReach analyse_reach(const ReachProblem& pb) {
  ArmReach out;
  out.arm = pb.arm;
  out.home_tcp = fk_tcp(pb.model, pb.home);
  out.home_branch = branch_of(pb.model, pb.home);
  std::array<int, 3> home{};
  out.grid = make_grid(pb.config, out.home_tcp.t, home);
  out.reason.assign(out.grid.size(), 0);
  for (int i = 0; i < out.grid.n[0]; ++i) {
    for (int j = 0; j < out.grid.n[1]; ++j) {
      for (int k = 0; k < out.grid.n[2]; ++k) {
        const std::uint8_t r = reach_reason(pb, out.grid.point(i, j, k));
        out.reason[out.grid.index(i, j, k)] = r;
        out.usable_count += r == 0 ? 1U : 0U;
      }
    }
  }
  out.box_lo = home;
  out.box_hi = home;
  out.box_ok = out.reason[out.grid.index(home[0], home[1], home[2])] == 0;
  if (out.box_ok) {
    BoxGrower grower(pb, out);
    grower.grow(out.box_lo, out.box_hi, home, pb.config.aspect);
    out.box_checks = grower.checks();
  }
  out.box.lo = out.grid.point(out.box_lo[0], out.box_lo[1], out.box_lo[2]);
  out.box.hi = out.grid.point(out.box_hi[0], out.box_hi[1], out.box_hi[2]);
  return out;
}

Box inset_box(const Box& box, double margin, double round) noexcept {
  // A micrometre of slack so that a corner already on a multiple stays there.
  constexpr double kSlack = 1e-6;
  Box out;
  for (Eigen::Index d = 0; d < 3; ++d) {
    out.lo[d] = std::ceil((box.lo[d] + margin) / round - kSlack) * round;
    out.hi[d] = std::floor((box.hi[d] - margin) / round + kSlack) * round;
  }
  return out;
}

}  // namespace c3::kin
