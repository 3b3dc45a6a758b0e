#include "c3/kin/ik.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "dh.hpp"

namespace c3::kin {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr std::size_t kJ4 = 3;
constexpr std::size_t kJ6 = 5;

bool finite(const JointArray& q) noexcept {
  return std::all_of(q.begin(), q.end(), [](double v) { return std::isfinite(v); });
}

// The representative of angle a in [lo, lo + 2 pi).
double wrap_from(double a, double lo) noexcept {
  return a - kTwoPi * std::floor((a - lo) / kTwoPi);
}

// How many of lo, lo + 2 pi, lo + 4 pi (at most 3) are <= hi.
int count_equivalents(double lo, double hi) noexcept {
  int n = 0;
  for (int k = 0; k < 3; ++k) {
    if (lo + kTwoPi * k <= hi) {
      ++n;
    }
  }
  return n;
}

// Emits the candidates of one branch given its (unwrapped) Epson angles.
void emit_branch(const JointLimits& lim, const JointArray& q_raw, std::uint8_t branch,
                 IkResult& out) noexcept {
  JointArray q = q_raw;
  unsigned violations = 0;
  for (std::size_t i = 0; i < kDof; ++i) {
    if (i == kJ4 || i == kJ6) {
      continue;
    }
    const double w = wrap_from(q_raw[i], lim.q_min[i]);
    if (w <= lim.q_max[i]) {
      q[i] = w;
    } else {
      q[i] = wrap_pi(q_raw[i]);
      violations |= 1U << i;
    }
  }
  if (violations != 0) {
    q[kJ4] = wrap_pi(q_raw[kJ4]);
    q[kJ6] = wrap_pi(q_raw[kJ6]);
    IkCandidate c{q, branch, static_cast<std::uint8_t>(violations), false};
    (void)out.candidates.push_back(c);  // capacity 48 >= 8 x 6: cannot fail
    return;
  }
  // Every in-range 2 pi-equivalent of J4 and J6 (ranges spanning >= 360 deg always give
  // at least one). Integer counts (at most 2 and 3) keep the loops bounded.
  const double q4_lo = wrap_from(q_raw[kJ4], lim.q_min[kJ4]);
  const double q6_lo = wrap_from(q_raw[kJ6], lim.q_min[kJ6]);
  const int n4 = count_equivalents(q4_lo, lim.q_max[kJ4]);
  const int n6 = count_equivalents(q6_lo, lim.q_max[kJ6]);
  for (int i4 = 0; i4 < n4; ++i4) {
    const double q4 = q4_lo + kTwoPi * i4;
    for (int i6 = 0; i6 < n6; ++i6) {
      const double q6 = q6_lo + kTwoPi * i6;
      q[kJ4] = q4;
      q[kJ6] = q6;
      const std::uint8_t v = limit_violations(lim, q);
      IkCandidate c{q, branch, v, v == 0};
      if (out.candidates.push_back(c) && c.valid) {
        ++out.n_valid;
      }
    }
  }
}

using Rows3 = std::array<std::array<double, 3>, 3>;

// R36 = R03^T R: the wrist's rotation once J1-J3 are known (scalar: see dh.hpp on
// debug-build speed).
Rows3 wrist_rotation(const std::array<DhRow, kDof>& table, double c1, double s1, double th2,
                     double th3, const Mat3& rot) noexcept {
  Pose t03;
  detail::dh_step(t03, c1, s1, table[0], detail::twist_trig(table[0].alpha));
  detail::dh_step(t03, std::cos(th2), std::sin(th2), table[1], detail::twist_trig(table[1].alpha));
  detail::dh_step(t03, std::cos(th3), std::sin(th3), table[2], detail::twist_trig(table[2].alpha));
  Rows3 r36{};
  const double* a03 = t03.R.data();  // column-major
  const double* rt = rot.data();
  for (std::size_t i = 0; i < 3; ++i) {
    for (std::size_t j = 0; j < 3; ++j) {
      r36[i][j] =
          a03[3 * i] * rt[3 * j] + a03[3 * i + 1] * rt[3 * j + 1] + a03[3 * i + 2] * rt[3 * j + 2];
    }
  }
  return r36;
}

struct WristAngles {
  double th4 = 0.0;
  double th5 = 0.0;
  double th6 = 0.0;
};

// R36 = Rz(theta4) Ry(-theta5) Rz(theta6) for one wrist branch (flip: sin theta5 > 0, i.e.
// sin q5 < 0 by default). At the wrist singularity J4 and J6 are aligned: J4 stays at
// th4_ref (the flip branch turns it by pi) and J6 takes the rest.
WristAngles solve_wrist(const Rows3& r36, bool flip, bool wrist_singular, double s5_abs,
                        double th4_ref) noexcept {
  const double c5 = r36[2][2];
  WristAngles w;
  double c4 = 0.0;
  double s4 = 0.0;
  double s5 = 0.0;
  if (wrist_singular) {
    w.th4 = flip ? th4_ref + kPi : th4_ref;
    c4 = std::cos(w.th4);
    s4 = std::sin(w.th4);
    w.th5 = std::atan2(0.0, c5);  // theta5 is 0 or pi
    if (flip) {
      w.th5 = -w.th5;
    }
  } else {
    // r13 = -c4 s5, r23 = -s4 s5
    s5 = flip ? s5_abs : -s5_abs;
    w.th5 = std::atan2(s5, c5);
    c4 = -r36[0][2] / s5;
    s4 = -r36[1][2] / s5;
    w.th4 = std::atan2(s4, c4);
  }
  // theta6 from what remains, Rz(theta6) = Ry(theta5) Rz(-theta4) R36, so that the pose is
  // exact whatever theta4 is.
  const double n00 = c4 * r36[0][0] + s4 * r36[1][0];
  const double n10 = -s4 * r36[0][0] + c4 * r36[1][0];
  w.th6 = std::atan2(n10, c5 * n00 + s5 * r36[2][0]);
  return w;
}

IkStatus status_of(const IkResult& out) noexcept {
  if (out.candidates.empty()) {
    return IkStatus::kUnreachable;
  }
  return out.n_valid == 0 ? IkStatus::kNoValidCandidate : IkStatus::kOk;
}

}  // namespace

const char* to_string(IkStatus s) noexcept {
  switch (s) {
    case IkStatus::kOk: return "ok";
    case IkStatus::kInvalidInput: return "invalid input";
    case IkStatus::kUnreachable: return "unreachable";
    case IkStatus::kNoValidCandidate: return "no candidate within the joint ranges";
  }
  return "?";
}

std::uint8_t branch_of(const ArmModel& m, const JointArray& q) noexcept {
  const JointArray th = dh_from_epson(m.mapping, q);
  const double x1 = m.dim.a2 * std::cos(th[1]) - m.dim.d4 * std::sin(th[1] + th[2]);
  unsigned b = 0;
  if (m.dim.a1 + x1 < 0.0) {
    b |= kBranchBack;
  }
  if (std::cos(th[2]) < 0.0) {
    b |= kBranchElbowB;
  }
  if (std::sin(th[4]) > 0.0) {
    b |= kBranchFlip;
  }
  return static_cast<std::uint8_t>(b);
}

IkStatus solve_ik(const ArmModel& m, const Pose& tcp_in_base, const JointArray& q_ref,
                  IkResult& out) noexcept {
  out.candidates.clear();
  out.n_valid = 0;
  out.singular = 0;
  if (!tcp_in_base.t.allFinite() || !is_rotation(tcp_in_base.R) || !finite(q_ref)) {
    out.status = IkStatus::kInvalidInput;
    return out.status;
  }

  const C3Dimensions& d = m.dim;
  const auto table = dh_table(d);
  const Pose flange = detail::compose_inverse(tcp_in_base, m.tool);
  const Mat3& rot = flange.R;
  const Vec3 wc = flange.t - d.d6 * rot.col(2);
  const JointArray th_ref = dh_from_epson(m.mapping, q_ref);

  // --- J1: two shoulder branches (front: the J2 offset a1 points toward the wrist centre).
  const double rho = std::hypot(wc.x(), wc.y());
  double th1_front = 0.0;
  unsigned singular = 0;
  if (rho < kShoulderSingularEps) {
    singular |= kSingularShoulder;
    th1_front = th_ref[0];  // on the J1 axis: any theta1 works; keep J1 where it is
  } else {
    th1_front = std::atan2(wc.y(), wc.x());
  }
  const double y1 = d.d1 - wc.z();  // wrist centre along y1 (frame 1) from the J2 axis
  const double a2sq = d.a2 * d.a2;
  const double d4sq = d.d4 * d.d4;
  const double two_a2d4 = 2.0 * d.a2 * d.d4;

  for (unsigned sb = 0; sb < 2; ++sb) {
    const bool back = sb == 1;
    const double th1 = back ? th1_front + kPi : th1_front;
    const double x1 = (back ? -rho : rho) - d.a1;
    // --- J3: planar two-link (a2, d4) to (x1, y1); phi3 = theta3 + pi/2.
    double cphi = (x1 * x1 + y1 * y1 - a2sq - d4sq) / two_a2d4;
    if (cphi > 1.0 + kReachEps || cphi < -1.0 - kReachEps) {
      continue;  // this shoulder branch cannot reach the wrist centre
    }
    cphi = std::clamp(cphi, -1.0, 1.0);
    const double sphi_abs = std::sqrt(std::max(0.0, 1.0 - cphi * cphi));
    if (sphi_abs < kElbowSingularEps) {
      singular |= kSingularElbow;
    }
    const double c1 = std::cos(th1);
    const double s1 = std::sin(th1);
    for (unsigned eb = 0; eb < 2; ++eb) {
      const double sphi = eb == 0 ? sphi_abs : -sphi_abs;  // elbow A: cos theta3 >= 0
      const double th3 = std::atan2(sphi, cphi) - kPi / 2.0;
      const double th2 = std::atan2(y1, x1) - std::atan2(d.d4 * sphi, d.a2 + d.d4 * cphi);
      const Rows3 r36 = wrist_rotation(table, c1, s1, th2, th3, rot);
      const double s5_abs = std::hypot(r36[0][2], r36[1][2]);
      const bool wrist_singular = s5_abs < kWristSingularEps;
      if (wrist_singular) {
        singular |= kSingularWrist;
      }
      for (unsigned wb = 0; wb < 2; ++wb) {
        const bool flip = wb == 1;
        const WristAngles w = solve_wrist(r36, flip, wrist_singular, s5_abs, th_ref[3]);
        const JointArray th{th1, th2, th3, w.th4, w.th5, w.th6};
        const std::uint8_t branch = static_cast<std::uint8_t>(
            (back ? kBranchBack : 0U) | (eb == 1 ? kBranchElbowB : 0U) | (flip ? kBranchFlip : 0U));
        emit_branch(m.limits, epson_from_dh(m.mapping, th), branch, out);
      }
    }
  }
  out.singular = static_cast<std::uint8_t>(singular);
  out.status = status_of(out);
  return out.status;
}

}  // namespace c3::kin
