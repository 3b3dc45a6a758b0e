#include "c3/rt/interpolator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "c3/kin/robot.hpp"

namespace c3::rt {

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

void ArmInterpolator::start_segment(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0,
                                    const JointVec& qf, const JointVec& qdf,
                                    double duration_s) noexcept {
  const double tf0 = std::clamp(duration_s, cfg_.min_segment_s, cfg_.max_segment_s);
  // The smallest stretch (geometric steps of 10 %) for which every joint's cubic keeps
  // within its limits; if none up to max_stretch does, the least infeasible one (the
  // supervisor then clips what remains). A limit of 0 is not checked.
  constexpr double kStep = 1.1;
  std::array<Cubic, kin::kJointsPerArm> best{};
  double best_excess = std::numeric_limits<double>::infinity();
  double best_stretch = 1.0;
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter): a geometric sweep, not a count
  for (double k = 1.0; k <= cfg_.max_stretch * (1.0 + 1e-9); k *= kStep) {
    const double tf = tf0 * k;
    std::array<Cubic, kin::kJointsPerArm> cand{};
    double excess = 0.0;  // worst ratio peak / limit above 1
    std::size_t worst_joint = 0;
    bool worst_is_accel = true;
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      // Time scaling by k scales the target's velocity by 1/k as well: arriving k times
      // later at the same point at the full end velocity would overshoot it.
      const double vf =
          shape_end_velocity(q0[j], qd0[j], qf[j], qdf[j] / k, tf, cfg_.accel_limit[j]);
      cand[j] = make_cubic(q0[j], qd0[j], qf[j], vf, tf);
      const CubicPeaks p = peaks(cand[j]);
      if (cfg_.accel_limit[j] > 0.0 && p.a / cfg_.accel_limit[j] > excess) {
        excess = p.a / cfg_.accel_limit[j];
        worst_joint = j;
        worst_is_accel = true;
      }
      if (cfg_.vel_limit[j] > 0.0) {
        // The start velocity is where the arm is now; only what the plan adds counts.
        const double v_lim = std::max(cfg_.vel_limit[j], std::fabs(qd0[j]));
        if (p.v / v_lim > excess) {
          excess = p.v / v_lim;
          worst_joint = j;
          worst_is_accel = false;
        }
      }
    }
    if (k == 1.0) {
      ++limits_.segments;
      if (excess > 1.0 + 1e-9) {
        // The frame asked for more than the caps give: which joint and which cap.
        ++(worst_is_accel ? limits_.accel_limited : limits_.vel_limited)[worst_joint];
      }
    }
    if (excess < best_excess) {
      best_excess = excess;
      best = cand;
      best_stretch = k;
    }
    if (excess <= 1.0 + 1e-9 || cfg_.max_stretch <= 1.0) {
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
  // Catch-up: track the target line from the current state.
  ++limits_.catch_ups;
  cu_qf_ = qf;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    cu_vf_[j] = std::clamp(qdf[j], -cfg_.vel_limit[j], cfg_.vel_limit[j]);
  }
  cu_q_ = q0;
  cu_v_ = qd0;
  cu_last_ns_ = now_ns;
  cu_tf_ = tf0;
  phase_ = SegmentPhase::kCatchUp;
}

void ArmInterpolator::step_catch_up(std::int64_t now_ns, JointVec& q, JointVec& qd) noexcept {
  const double dt = static_cast<double>(now_ns - cu_last_ns_) * 1e-9;
  if (dt <= 0.0) {
    q = cu_q_;
    qd = cu_v_;
    return;
  }
  cu_last_ns_ = now_ns;
  // The target line passes q_f at t_f (the planned segment end) and moves on at qd_f for
  // one more segment, then stops: nothing is extrapolated without bound.
  const double t = static_cast<double>(now_ns - t0_ns_) * 1e-9;
  const double t_line = std::min(t, 2.0 * cu_tf_);
  bool settled = true;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double a_max = cfg_.accel_limit[j];
    const double v_max = cfg_.vel_limit[j];
    const double moving = t < 2.0 * cu_tf_ ? cu_vf_[j] : 0.0;
    const double ref = cu_qf_[j] + cu_vf_[j] * (t_line - cu_tf_);
    const double e = ref - cu_q_[j];
    // Braking-aware approach speed: the speed from which a_brake stops within |e| (a
    // margin below a_max leaves room for the reference's own velocity and the tick).
    const double a_brake = 0.8 * a_max;
    const double approach = std::sqrt(2.0 * a_brake * std::fabs(e));
    double v_want = moving + std::copysign(std::min(approach, v_max), e);
    v_want = std::clamp(v_want, -v_max, v_max);
    const double dv = std::clamp(v_want - cu_v_[j], -a_max * dt, a_max * dt);
    cu_v_[j] += dv;
    cu_q_[j] += cu_v_[j] * dt;
    settled = settled && std::fabs(e) < 1e-6 && std::fabs(cu_v_[j] - moving) < 1e-6;
  }
  q = cu_q_;
  qd = cu_v_;
  if (settled && t >= 2.0 * cu_tf_) {
    hold_q_ = cu_q_;
    phase_ = SegmentPhase::kHold;
    qd.fill(0.0);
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
  if (phase_ == SegmentPhase::kCatchUp) {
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
