#include "c3/rt/interpolator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "c3/kin/robot.hpp"

namespace c3::rt {

const char* to_string(SegmentPhase p) noexcept {
  switch (p) {
    case SegmentPhase::kHold: return "hold";
    case SegmentPhase::kCubic: return "cubic";
    case SegmentPhase::kRamp: return "ramp";
    case SegmentPhase::kCatchUp: return "catch_up";
    case SegmentPhase::kOnLine: return "on_line";
  }
  return "unknown";
}

Cubic make_cubic(double theta0, double thetadot0, double thetaf, double thetadotf,
                 double tf) noexcept {
  const double d = thetaf - theta0;
  Cubic c;
  c.tf = tf;
  c.a0 = theta0;                                                           // 3.21
  c.a1 = thetadot0;                                                        // 3.22
  c.a2 = 3.0 * d / (tf * tf) - (2.0 * thetadot0 + thetadotf) / tf;         // 3.23 corrected
  c.a3 = -2.0 * d / (tf * tf * tf) + (thetadotf + thetadot0) / (tf * tf);  // 3.24
  return c;
}

CubicSample eval(const Cubic& c, double t) noexcept {
  t = std::clamp(t, 0.0, c.tf);
  CubicSample s;
  s.q = c.a0 + t * (c.a1 + t * (c.a2 + t * c.a3));
  s.qd = c.a1 + t * (2.0 * c.a2 + 3.0 * t * c.a3);
  s.qdd = 2.0 * c.a2 + 6.0 * t * c.a3;
  return s;
}

double shape_end_velocity(double theta0, double thetadot0, double thetaf, double thetadotf,
                          double tf, double accel_limit) noexcept {
  if (!(accel_limit > 0.0)) {
    return thetadotf;
  }
  // qdd(0) = c0 - 2 vf / tf,  qdd(tf) = c_t + 4 vf / tf.
  const double d = thetaf - theta0;
  const double c0 = 6.0 * d / (tf * tf) - 4.0 * thetadot0 / tf;
  const double c_t = -6.0 * d / (tf * tf) + 2.0 * thetadot0 / tf;
  const double lo = std::max((c0 - accel_limit) * tf / 2.0, (-accel_limit - c_t) * tf / 4.0);
  const double hi = std::min((c0 + accel_limit) * tf / 2.0, (accel_limit - c_t) * tf / 4.0);
  if (lo <= hi) {
    return std::clamp(thetadotf, lo, hi);
  }
  // Infeasible: the end velocity with the smallest peak acceleration.
  const double v1 = -(c0 + c_t) * tf / 2.0;
  const double v2 = (c0 - c_t) * tf / 6.0;
  auto peak = [&](double vf) {
    return std::max(std::fabs(c0 - 2.0 * vf / tf), std::fabs(c_t + 4.0 * vf / tf));
  };
  return peak(v1) <= peak(v2) ? v1 : v2;
}

CubicPeaks peaks(const Cubic& c) noexcept {
  CubicPeaks p;
  const double a_start = 2.0 * c.a2;
  const double a_end = 2.0 * c.a2 + 6.0 * c.a3 * c.tf;  // qdd is linear: extremes at the ends
  p.a = std::max(std::fabs(a_start), std::fabs(a_end));
  const double v_end = c.a1 + c.tf * (2.0 * c.a2 + 3.0 * c.tf * c.a3);
  p.v = std::max(std::fabs(c.a1), std::fabs(v_end));
  if (c.a3 != 0.0) {
    const double t_star = -c.a2 / (3.0 * c.a3);  // qdd(t*) = 0: the velocity extremum
    if (t_star > 0.0 && t_star < c.tf) {
      p.v = std::max(p.v, std::fabs(c.a1 + t_star * (2.0 * c.a2 + 3.0 * t_star * c.a3)));
    }
  }
  return p;
}

ConfigError InterpolatorConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kInterpolatorParams, *this); !e.ok()) {
    return e;
  }
  if (!(max_segment_s >= min_segment_s)) {
    return ConfigError::bad(params::key(kInterpolatorParams, "interp.max_segment_ms"),
                            "must be >= interp.min_segment_ms");
  }
  // Not keys: the Controller derives them from the supervisor's caps (0 = derive).
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if (!(accel_limit[j] >= 0.0) || !std::isfinite(accel_limit[j]) || !(vel_limit[j] >= 0.0) ||
        !std::isfinite(vel_limit[j])) {
      return ConfigError::bad("InterpolatorConfig::accel_limit/vel_limit",
                              "every joint must be finite and >= 0 (0 = from the supervisor)");
    }
  }
  return ConfigError::none();
}

ArmInterpolator::ArmInterpolator(const InterpolatorConfig& cfg) noexcept : cfg_(cfg) {
  // hold_decel 0 means "as accel_limit"; with no limit either, a gentle 25 rad/s^2.
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if (!(cfg_.hold_decel[j] > 0.0)) {
      cfg_.hold_decel[j] = cfg_.accel_limit[j] > 0.0 ? cfg_.accel_limit[j] : 25.0;
    }
  }
}

void ArmInterpolator::reset(const JointVec& q) noexcept {
  phase_ = SegmentPhase::kHold;
  hold_q_ = q;
}

namespace {

// The cubics of one stretch k of a segment, and how far its worst joint exceeds a limit.
struct Candidate {
  std::array<Cubic, kin::kJointsPerArm> cubic{};
  double excess = 0.0;  // worst ratio peak / limit (> 1: infeasible)
  std::size_t worst_joint = 0;
  bool worst_is_accel = true;
};

Candidate stretched_cubics(const InterpolatorConfig& cfg, const JointVec& q0, const JointVec& qd0,
                           const JointVec& qf, const JointVec& qdf, double tf0, double k) noexcept {
  const double tf = tf0 * k;
  Candidate c;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    // Time scaling by k scales the target's velocity by 1/k as well: arriving k times
    // later at the same point at the full end velocity would overshoot it.
    const double vf = shape_end_velocity(q0[j], qd0[j], qf[j], qdf[j] / k, tf, cfg.accel_limit[j]);
    c.cubic[j] = make_cubic(q0[j], qd0[j], qf[j], vf, tf);
    const CubicPeaks p = peaks(c.cubic[j]);
    if (cfg.accel_limit[j] > 0.0) {
      // Shaping may not buy feasibility by arriving much faster than the target moves:
      // the arm would pass it by (dv)^2 / (2 a) after the segment (the overshoot after
      // every fast stop). Braking the difference must take at most end_overshoot.
      const double dv = vf - qdf[j] / k;
      const double pass = dv * dv / (2.0 * cfg.accel_limit[j]);
      const double ratio = std::max(p.a / cfg.accel_limit[j], pass / cfg.end_overshoot_rad);
      if (ratio > c.excess) {
        c.excess = ratio;
        c.worst_joint = j;
        c.worst_is_accel = true;
      }
    }
    if (cfg.vel_limit[j] > 0.0) {
      // The start velocity is where the arm is now; only what the plan adds counts.
      const double v_lim = std::max(cfg.vel_limit[j], std::fabs(qd0[j]));
      if (p.v / v_lim > c.excess) {
        c.excess = p.v / v_lim;
        c.worst_joint = j;
        c.worst_is_accel = false;
      }
    }
  }
  return c;
}

}  // namespace

void ArmInterpolator::start_segment(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0,
                                    const JointVec& qdd0, const JointVec& qf, const JointVec& qdf,
                                    double duration_s) noexcept {
  const double tf0 = std::clamp(duration_s, cfg_.min_segment_s, cfg_.max_segment_s);
  if (phase_ == SegmentPhase::kCatchUp) {
    // Once behind, the arm catches up until it is on a target line again (ADR 0091), or
    // until a frame's own cubic fits the caps unstretched (ADR 0107): that cubic ends on
    // its target at the frame's time, so it puts the arm on the desired trajectory as
    // surely as a plan's arrival. A stretched cubic would lag; it does not end catch-up.
    ++limits_.segments;
    const Candidate c = stretched_cubics(cfg_, q0, qd0, qf, qdf, tf0, 1.0);
    if (c.excess <= 1.0 + 1e-9) {
      t0_ns_ = now_ns;
      seg_ = c.cubic;
      phase_ = SegmentPhase::kCubic;
      return;
    }
    start_catch_up(now_ns, q0, qd0, qdd0, qf, qdf, tf0);
    return;
  }
  // The smallest stretch (geometric steps of 10 %) for which every joint's cubic keeps
  // within its limits; if none up to max_stretch does, the least infeasible one (the
  // supervisor then clips what remains). A limit of 0 is not checked.
  constexpr double kStep = 1.1;
  std::array<Cubic, kin::kJointsPerArm> best{};
  double best_excess = std::numeric_limits<double>::infinity();
  double best_stretch = 1.0;
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter): a geometric sweep, not a count
  for (double k = 1.0; k <= cfg_.max_stretch * (1.0 + 1e-9); k *= kStep) {
    const Candidate c = stretched_cubics(cfg_, q0, qd0, qf, qdf, tf0, k);
    if (k == 1.0) {
      ++limits_.segments;
      if (c.excess > 1.0 + 1e-9) {
        // The frame asked for more than the caps give: which joint and which cap.
        ++(c.worst_is_accel ? limits_.accel_limited : limits_.vel_limited)[c.worst_joint];
      }
    }
    if (c.excess < best_excess) {
      best_excess = c.excess;
      best = c.cubic;
      best_stretch = k;
    }
    if (c.excess <= 1.0 + 1e-9 || cfg_.max_stretch <= 1.0) {
      break;
    }
  }
  t0_ns_ = now_ns;
  if (best_stretch > 1.0) {
    ++limits_.stretched;
  }
  bool limits = false;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    limits = limits || (cfg_.accel_limit[j] > 0.0 && cfg_.vel_limit[j] > 0.0);
  }
  if (best_excess <= 1.0 + 1e-9 || !limits) {
    seg_ = best;
    phase_ = SegmentPhase::kCubic;
    return;
  }
  start_catch_up(now_ns, q0, qd0, qdd0, qf, qdf, tf0);
}

namespace {
// The target line moves at most at this share of the velocity limit, so that a joint
// behind it always has speed left to catch up.
constexpr double kLineSpeedShare = 0.9;
constexpr double kNoEnd = 1e30;  // s: a line that does not stop
}  // namespace

void ArmInterpolator::start_catch_up(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0,
                                     const JointVec& qdd0, const JointVec& qf, const JointVec& qdf,
                                     double tf) noexcept {
  ++limits_.catch_ups;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    // To rest: the "line" stands still at q_f, so the plan brakes in time for the latest
    // target whatever the hand does next (ADR 0107).
    const double v_cap = cfg_.catch_up_to_rest ? 0.0 : kLineSpeedShare * cfg_.vel_limit[j];
    cu_line_v_[j] = std::clamp(qdf[j], -v_cap, v_cap);
    cu_line_q_[j] = qf[j] - cu_line_v_[j] * tf;  // the line passes q_f at t_f
  }
  // The line moves on for one more segment past t_f, then stops: nothing is extrapolated
  // without bound.
  cu_line_end_s_ = 2.0 * tf;
  t0_ns_ = now_ns;
  plan_onto_line(q0, qd0, qdd0);
  phase_ = SegmentPhase::kCatchUp;
}

void ArmInterpolator::plan_onto_line(const JointVec& q0, const JointVec& qd0,
                                     const JointVec& qdd0) noexcept {
  std::array<jerk::Scan, kin::kJointsPerArm> scans{};
  std::array<double, kin::kJointsPerArm> t_min{};
  double t_all = 0.0;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double v = cfg_.vel_limit[j];
    const double a = cfg_.accel_limit[j];
    const jerk::Limits lim{-v - cu_line_v_[j], v - cu_line_v_[j], a, a / cfg_.catch_up_jerk_time_s};
    scans[j] = jerk::Scan(jerk::State{q0[j] - cu_line_q_[j], qd0[j] - cu_line_v_[j], qdd0[j]}, lim);
    cu_plan_[j] = scans[j].min_time();
    t_min[j] = cu_plan_[j].duration;
    t_all = std::max(t_all, t_min[j]);
  }
  // Every joint arrives with the slowest one; a joint the family cannot slow down that
  // much arrives early and follows its line.
  constexpr double kSame = 1e-9;  // s
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if (t_min[j] > kSame && t_all - t_min[j] > kSame && !scans[j].in_time(t_all, cu_plan_[j])) {
      ++limits_.unsynchronised;
    }
  }
  cu_arrive_s_ = t_all;
}

// The absolute state of the catch-up plan at t (s since t0_ns_).
void ArmInterpolator::catch_up_state(double t, JointVec& q, JointVec& qd,
                                     JointVec* qdd) const noexcept {
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const jerk::State r = jerk::eval(cu_plan_[j], t);
    q[j] = cu_line_q_[j] + cu_line_v_[j] * t + r.p;
    qd[j] = cu_line_v_[j] + r.v;
    if (qdd != nullptr) {
      (*qdd)[j] = r.a;
    }
  }
}

void ArmInterpolator::step_catch_up(std::int64_t now_ns, JointVec& q, JointVec& qd) noexcept {
  double t = static_cast<double>(now_ns - t0_ns_) * 1e-9;
  if (t >= cu_line_end_s_) {
    if (phase_ == SegmentPhase::kOnLine) {
      // On the line when it stops: the same bounded ramp as after a cubic.
      JointVec q_line{};
      for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
        q_line[j] = cu_line_q_[j] + cu_line_v_[j] * cu_line_end_s_;
      }
      start_ramp(t0_ns_ + static_cast<std::int64_t>(std::llround(cu_line_end_s_ * 1e9)), q_line,
                 cu_line_v_);
      sample(now_ns, q, qd);
      return;
    }
    // Still on the way when the line stops: re-plan onto the point where it stopped.
    JointVec q0{};
    JointVec qd0{};
    JointVec qdd0{};
    catch_up_state(t, q0, qd0, &qdd0);
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      cu_line_q_[j] += cu_line_v_[j] * cu_line_end_s_;
    }
    cu_line_v_.fill(0.0);
    cu_line_end_s_ = kNoEnd;
    t0_ns_ = now_ns;
    t = 0.0;
    plan_onto_line(q0, qd0, qdd0);
  }
  catch_up_state(t, q, qd, nullptr);
  if (t >= cu_arrive_s_) {
    if (cu_line_end_s_ >= kNoEnd) {
      hold_q_ = q;
      phase_ = SegmentPhase::kHold;
      qd.fill(0.0);
    } else {
      phase_ = SegmentPhase::kOnLine;
    }
  }
}

void ArmInterpolator::start_ramp(std::int64_t now_ns, const JointVec& q0,
                                 const JointVec& qd0) noexcept {
  // Per joint a quadratic (cubic with a3 = 0): velocity from qd0 to 0 in T at constant
  // deceleration; T >= min_segment_s so a tiny velocity does not make an abrupt step.
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double t_stop = std::max(std::fabs(qd0[j]) / cfg_.hold_decel[j], cfg_.min_segment_s);
    Cubic c;
    c.tf = t_stop;
    c.a0 = q0[j];
    c.a1 = qd0[j];
    c.a2 = -qd0[j] / (2.0 * t_stop);
    c.a3 = 0.0;
    seg_[j] = c;
  }
  t0_ns_ = now_ns;
  phase_ = SegmentPhase::kRamp;
}

void ArmInterpolator::sample(std::int64_t now_ns, JointVec& q, JointVec& qd) noexcept {
  if (phase_ == SegmentPhase::kHold) {
    q = hold_q_;
    qd.fill(0.0);
    return;
  }
  if (phase_ == SegmentPhase::kCatchUp || phase_ == SegmentPhase::kOnLine) {
    step_catch_up(now_ns, q, qd);
    return;
  }
  const double t = static_cast<double>(now_ns - t0_ns_) * 1e-9;
  bool all_done = true;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const CubicSample s = eval(seg_[j], t);
    q[j] = s.q;
    qd[j] = s.qd;
    all_done = all_done && t >= seg_[j].tf;
  }
  if (phase_ == SegmentPhase::kCubic && t >= seg_[0].tf) {
    // The segment ended and no new target came: ramp down from its end state (bounded).
    JointVec q_end{};
    JointVec qd_end{};
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const CubicSample s = eval(seg_[j], seg_[j].tf);
      q_end[j] = s.q;
      qd_end[j] = s.qd;
    }
    start_ramp(t0_ns_ + static_cast<std::int64_t>(std::llround(seg_[0].tf * 1e9)), q_end, qd_end);
    sample(now_ns, q, qd);
    return;
  }
  if (phase_ == SegmentPhase::kRamp && all_done) {
    hold_q_ = q;
    phase_ = SegmentPhase::kHold;
    qd.fill(0.0);
  }
}

}  // namespace c3::rt
