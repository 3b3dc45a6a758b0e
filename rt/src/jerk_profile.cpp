#include "c3/rt/jerk_profile.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace c3::rt::jerk {
namespace {

// The scan's smallest cruise speed, as a fraction of the cap: the cruise time there is
// huge but finite, so the side of zero toward the line always holds a feasible plan.
constexpr double kNearZero = 1e-6;

// A velocity change: at most three constant-jerk pieces.
struct Change {
  std::array<Piece, 3> p{};
  double t = 0.0;   // duration
  double dp = 0.0;  // distance covered
};

// The minimum-time change from (v0, a0) to velocity v1 at zero acceleration: the
// acceleration ramps at j_max toward a peak ap in the direction of the change, holds
// there if ap reached a_max, and ramps back to 0. The direction is that of v1 seen from
// the velocity the arm settles at if the acceleration is ramped out at once. With that
// direction ap >= d a0, so the first ramp never runs backwards.
Change velocity_change(double v0, double a0, double v1, double a_max, double j_max,
                       double inv_j) noexcept {
  Change c;
  const double v_settle = v0 + 0.5 * a0 * std::fabs(a0) * inv_j;
  const double gap = v1 - v_settle;
  if (gap == 0.0) {
    c.p[0] = {std::fabs(a0) * inv_j, -std::copysign(j_max, a0)};
  } else {
    const double d = gap > 0.0 ? 1.0 : -1.0;
    const double a0d = d * a0;
    const double dv = d * (v1 - v0);
    const double a_lim = std::max(a_max, std::fabs(a0));
    const double ap = std::min(std::sqrt(std::max(0.0, j_max * dv + 0.5 * a0d * a0d)), a_lim);
    const double t1 = std::max(0.0, (ap - a0d) * inv_j);
    const double t3 = ap * inv_j;
    const double ramps = 0.5 * (a0d + ap) * t1 + 0.5 * ap * t3;  // velocity the ramps add
    const double t2 = ap > 0.0 ? std::max(0.0, (dv - ramps) / ap) : 0.0;
    c.p[0] = {t1, d * j_max};
    c.p[1] = {t2, 0.0};
    c.p[2] = {t3, -d * j_max};
  }
  State s{0.0, v0, a0};
  for (const Piece& pc : c.p) {
    s = advance(s, pc.j, pc.t);
    c.t += pc.t;
  }
  c.dp = s.p;
  return c;
}

}  // namespace

State advance(const State& s, double j, double t) noexcept {
  State o;
  o.p = s.p + t * (s.v + t * (0.5 * s.a + t * j * (1.0 / 6.0)));
  o.v = s.v + t * (s.a + 0.5 * j * t);
  o.a = s.a + j * t;
  return o;
}

State eval(const Profile& p, double t) noexcept {
  State s = p.start;
  for (std::size_t i = 0; i < p.n; ++i) {
    const Piece& pc = p.pieces[i];
    if (t <= pc.t) {
      return advance(s, pc.j, std::max(t, 0.0));
    }
    s = advance(s, pc.j, pc.t);
    t -= pc.t;
  }
  // Past the end the plan rests on the line; the round-off of the pieces is dropped.
  return State{s.p, 0.0, 0.0};
}

Scan::Scan(const State& s, const Limits& lim) noexcept : s_(s), lim_(lim), inv_j_(1.0 / lim.j_max) {
  // Cruise velocities in ascending order: v_lo ... -small, +small ... v_hi, and the
  // velocity the start settles at (the first change is shortest there: a kink of the
  // duration that can hold its minimum).
  constexpr std::size_t kSide = kScanPoints / 2;
  std::array<double, kScanPoints + 1> vcs{};
  for (std::size_t k = 0; k < kSide; ++k) {
    const double f = k == 0 ? kNearZero : static_cast<double>(k) / static_cast<double>(kSide - 1);
    vcs[kSide - 1 - k] = lim.v_lo * f;
    vcs[kSide + k] = lim.v_hi * f;
  }
  std::size_t n = kScanPoints;
  const double v_settle = s.v + 0.5 * s.a * std::fabs(s.a) * inv_j_;
  if (v_settle > lim.v_lo && v_settle < lim.v_hi && v_settle != 0.0) {
    std::size_t i = n++;
    for (; i > 0 && vcs[i - 1] > v_settle; --i) {
      vcs[i] = vcs[i - 1];
    }
    vcs[i] = v_settle;
  }
  std::size_t roots = 0;
  Point prev;
  for (std::size_t i = 0; i < n; ++i) {
    const Point pt = at(vcs[i]);
    // A sign change of the remaining distance: a plan with no cruise lies in between.
    if (i > 0 && (pt.rem < 0.0) != (prev.rem < 0.0) && roots < kRoots) {
      add_root(prev, pt);
      ++roots;
    }
    add(pt);
    prev = pt;
  }
  best_ = n_;
  double best_t = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n_; ++i) {
    if (pts_[i].feasible && pts_[i].total < best_t) {
      best_t = pts_[i].total;
      best_ = i;
    }
  }
}

// Regula falsi with the Illinois modification: superlinear on the smooth remaining
// distance, and never leaves the bracket.
void Scan::add_root(Point lo, Point hi) noexcept {
  const double tol = kTolerance * (lim_.v_hi - lim_.v_lo);
  Point mid = lo;
  int side = 0;
  for (int it = 0; it < kBisect && std::fabs(hi.vc - lo.vc) > tol; ++it) {
    const double x = (lo.vc * hi.rem - hi.vc * lo.rem) / (hi.rem - lo.rem);
    mid = at(std::clamp(x, std::min(lo.vc, hi.vc), std::max(lo.vc, hi.vc)));
    if (mid.rem == 0.0) {
      break;
    }
    if ((mid.rem < 0.0) == (lo.rem < 0.0)) {
      lo = mid;
      if (side == -1) {
        hi.rem *= 0.5;
      }
      side = -1;
    } else {
      hi = mid;
      if (side == 1) {
        lo.rem *= 0.5;
      }
      side = 1;
    }
  }
  mid.feasible = true;  // zero cruise, by construction (the residue is round-off)
  add(mid);
}

Scan::Point Scan::at(double vc) const noexcept {
  const Change a = velocity_change(s_.v, s_.a, vc, lim_.a_max, lim_.j_max, inv_j_);
  const Change c = velocity_change(vc, 0.0, 0.0, lim_.a_max, lim_.j_max, inv_j_);
  const double rem = -s_.p - a.dp - c.dp;
  Point pt;
  pt.vc = vc;
  pt.rem = rem;
  pt.feasible = rem * vc >= 0.0;  // the cruise runs forward in time
  pt.total = a.t + c.t + (vc != 0.0 ? std::max(rem / vc, 0.0) : 0.0);
  return pt;
}

void Scan::add(const Point& pt) noexcept {
  if (n_ < pts_.size()) {
    pts_[n_++] = pt;
  }
}

Profile Scan::build(double vc) const noexcept {
  const Change a = velocity_change(s_.v, s_.a, vc, lim_.a_max, lim_.j_max, inv_j_);
  const Change c = velocity_change(vc, 0.0, 0.0, lim_.a_max, lim_.j_max, inv_j_);
  const double tau = vc != 0.0 ? std::max((-s_.p - a.dp - c.dp) / vc, 0.0) : 0.0;
  Profile p;
  p.start = s_;
  p.vc = vc;
  auto push = [&p](const Piece& pc) {
    if (pc.t > 0.0) {
      p.pieces[p.n++] = pc;
      p.duration += pc.t;
    }
  };
  for (const Piece& pc : a.p) {
    push(pc);
  }
  push(Piece{tau, 0.0});
  for (const Piece& pc : c.p) {
    push(pc);
  }
  return p;
}

bool Scan::with_cruise(double vc, Profile& out) const noexcept {
  if (vc == 0.0 || !at(vc).feasible) {
    return false;
  }
  out = build(vc);
  return true;
}

Profile Scan::min_time() const noexcept {
  // best_ == n_ cannot happen: the side of zero toward the line is always feasible.
  return build(best_ < n_ ? pts_[best_].vc : lim_.v_hi);
}

bool Scan::in_time(double duration, Profile& out) const noexcept {
  const double vc_opt = best_ < n_ ? pts_[best_].vc : 0.0;
  bool found = false;
  double best_vc = 0.0;
  for (std::size_t i = 1; i < n_; ++i) {
    const Point& p0 = pts_[i - 1];
    const Point& p1 = pts_[i];
    // Within one sign of vc and between feasible points the duration is continuous.
    if (!p0.feasible || !p1.feasible || (p0.vc < 0.0) != (p1.vc < 0.0) ||
        (p0.total - duration) * (p1.total - duration) > 0.0) {
      continue;
    }
    const double vc = duration_root(p0, p1, duration);
    // Of several solutions, the one nearest the minimum-time plan's cruise velocity.
    if (!found || std::fabs(vc - vc_opt) < std::fabs(best_vc - vc_opt)) {
      best_vc = vc;
      found = true;
    }
  }
  if (found) {
    out = build(best_vc);
  }
  return found;
}

// Regula falsi (Illinois) on the duration, to kDurationTolerance; the duration grows
// without bound toward vc = 0, which the halving of the stale end copes with.
double Scan::duration_root(Point lo, Point hi, double duration) const noexcept {
  const double tol = kTolerance * (lim_.v_hi - lim_.v_lo);
  double f_lo = lo.total - duration;
  double f_hi = hi.total - duration;
  double x = lo.vc;
  int side = 0;
  for (int it = 0; it < kBisect && std::fabs(hi.vc - lo.vc) > tol; ++it) {
    x = (lo.vc * f_hi - hi.vc * f_lo) / (f_hi - f_lo);
    const Point mid = at(x);
    const double f = mid.total - duration;
    if (std::fabs(f) < kDurationTolerance) {
      break;
    }
    if ((f < 0.0) == (f_lo < 0.0)) {
      lo = mid;
      f_lo = f;
      if (side == -1) {
        f_hi *= 0.5;
      }
      side = -1;
    } else {
      hi = mid;
      f_hi = f;
      if (side == 1) {
        f_lo *= 0.5;
      }
      side = 1;
    }
  }
  return x;
}

}  // namespace c3::rt::jerk
