// Jerk-limited motion of one joint onto a target that moves at constant velocity: the
// planner of the interpolator's catch-up mode (issue 11 item 2, ADR 0091).
//
// Everything is relative to the target line: p = q - q_line(t), v = qd - qd_line, a = qdd
// (the line has no acceleration). A plan brings (p, v, a) to rest at the origin, i.e. onto
// the line, with |a| <= a_max and |jerk| <= j_max, and the absolute speed within its cap,
// which relative to the line is v_lo <= v <= v_hi (v_lo < 0 < v_hi when the line itself is
// slower than the cap).
//
// The profiles are of one family: a velocity change A to a cruise velocity vc (the
// acceleration ramps up at j_max, holds at most a_max and ramps down to 0), a cruise at vc
// for tau >= 0, and a velocity change C from vc to 0. Every time-optimal jerk-limited
// profile from a state with |a| <= a_max to rest has this shape (tau = 0 when the speed cap
// is not reached); a profile of the family exists for every start state (vc toward the
// line from far enough away), so a plan never fails.
//
// Min time: the best of vc = v_lo, vc = v_hi (when the cruise time is >= 0) and every vc
// at which the cruise time is 0 (roots of the remaining distance, found by a scan of
// kScanPoints velocities and bisection). In time: the vc whose total time equals a given
// duration, on the same scan; that is how several joints arrive together.
//
// Units: rad, rad/s, rad/s^2, rad/s^3, s (any consistent unit works). RT safety: noexcept,
// no allocation, bounded loops (a scan is at most ~(kScanPoints + kRoots * kBisect)
// evaluations of a closed form).
#pragma once

#include <array>
#include <cstddef>

namespace c3::rt::jerk {

struct Limits {
  double v_lo = 0.0;   // lowest velocity relative to the line, < 0
  double v_hi = 0.0;   // highest velocity relative to the line, > 0
  double a_max = 0.0;  // > 0
  double j_max = 0.0;  // > 0
};

struct State {
  double p = 0.0;
  double v = 0.0;
  double a = 0.0;
};

// A constant-jerk piece.
struct Piece {
  double t = 0.0;  // duration, >= 0
  double j = 0.0;  // jerk
};

struct Profile {
  State start{};
  std::array<Piece, 7> pieces{};
  std::size_t n = 0;
  double duration = 0.0;
  double vc = 0.0;  // the cruise velocity of the plan
};

// The state after constant jerk j for time t.
State advance(const State& s, double j, double t) noexcept;

// The state at time t of the plan; past its duration, the end state (at rest).
State eval(const Profile& p, double t) noexcept;

inline constexpr std::size_t kScanPoints = 12;      // cruise velocities scanned, both signs
inline constexpr std::size_t kRoots = 6;            // zero-cruise solutions kept
inline constexpr int kBisect = 60;                  // at most, per root or duration
inline constexpr double kTolerance = 1e-13;         // of the velocity range, for a root
inline constexpr double kDurationTolerance = 1e-9;  // s, of a plan in time

// One joint's family of plans: the scanned cruise velocities and the zero-cruise roots.
class Scan {
 public:
  Scan() noexcept = default;
  // lim must have v_lo < 0 < v_hi, a_max > 0, j_max > 0 (asserted by the caller's config);
  // s.a beyond a_max is allowed (the first ramp then starts by reducing it).
  Scan(const State& s, const Limits& lim) noexcept;

  // The minimum-time plan.
  [[nodiscard]] Profile min_time() const noexcept;
  // A plan of exactly `duration` (>= min_time().duration): false when the family has none
  // (out untouched; the caller keeps the minimum-time plan and waits on the line).
  bool in_time(double duration, Profile& out) const noexcept;
  // The plan that cruises at vc: false when its cruise time would be negative.
  bool with_cruise(double vc, Profile& out) const noexcept;

 private:
  struct Point {
    double vc = 0.0;
    double rem = 0.0;    // distance left for the cruise
    double total = 0.0;  // duration; meaningful when feasible
    bool feasible = false;
  };
  [[nodiscard]] Point at(double vc) const noexcept;
  [[nodiscard]] Profile build(double vc) const noexcept;
  void add(const Point& pt) noexcept;
  void add_root(Point lo, Point hi) noexcept;
  [[nodiscard]] double duration_root(Point lo, Point hi, double duration) const noexcept;

  State s_;
  Limits lim_;
  double inv_j_ = 0.0;                                 // 1 / j_max
  std::array<Point, kScanPoints + 1 + kRoots> pts_{};  // sorted by vc
  std::size_t n_ = 0;
  std::size_t best_ = 0;  // the fastest feasible point
};

}  // namespace c3::rt::jerk
