#include "c3/rt/interpolator.hpp"

#include <algorithm>
#include <cmath>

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
  // qdd(0) = c0 - 2 vf / tf,  qdd(tf) = cT + 4 vf / tf.
  const double d = thetaf - theta0;
  const double c0 = 6.0 * d / (tf * tf) - 4.0 * thetadot0 / tf;
  const double cT = -6.0 * d / (tf * tf) + 2.0 * thetadot0 / tf;
  const double lo = std::max((c0 - accel_limit) * tf / 2.0, (-accel_limit - cT) * tf / 4.0);
  const double hi = std::min((c0 + accel_limit) * tf / 2.0, (accel_limit - cT) * tf / 4.0);
  if (lo <= hi) {
    return std::clamp(thetadotf, lo, hi);
  }
  // Infeasible: the end velocity with the smallest peak acceleration.
  const double v1 = -(c0 + cT) * tf / 2.0;
  const double v2 = (c0 - cT) * tf / 6.0;
  auto peak = [&](double vf) {
    return std::max(std::fabs(c0 - 2.0 * vf / tf), std::fabs(cT + 4.0 * vf / tf));
  };
  return peak(v1) <= peak(v2) ? v1 : v2;
}

const char* InterpolatorConfig::validate() const noexcept {
  if (!(min_segment_s > 0.0) || !std::isfinite(min_segment_s)) {
    return "interpolator.min_segment_s: must be > 0";
  }
  if (!(max_segment_s >= min_segment_s) || !std::isfinite(max_segment_s)) {
    return "interpolator.max_segment_s: must be >= min_segment_s";
  }
  for (double a : hold_decel) {
    if (!(a > 0.0) || !std::isfinite(a)) {
      return "interpolator.hold_decel: every joint must be > 0";
    }
  }
  for (double a : accel_limit) {
    if (!(a >= 0.0) || !std::isfinite(a)) {
      return "interpolator.accel_limit: every joint must be >= 0 (0 = from the supervisor)";
    }
  }
  if (!(accel_limit_fraction > 0.0 && accel_limit_fraction <= 1.0)) {
    return "interpolator.accel_limit_fraction: must be in (0, 1]";
  }
  return nullptr;
}

ArmInterpolator::ArmInterpolator(const InterpolatorConfig& cfg) noexcept : cfg_(cfg) {}

void ArmInterpolator::reset(const JointVec& q) noexcept {
  phase_ = SegmentPhase::kHold;
  hold_q_ = q;
}

void ArmInterpolator::start_segment(std::int64_t now_ns, const JointVec& q0, const JointVec& qd0,
                                    const JointVec& qf, const JointVec& qdf,
                                    double duration_s) noexcept {
  const double tf = std::clamp(duration_s, cfg_.min_segment_s, cfg_.max_segment_s);
  for (std::size_t j = 0; j < cfg::kJointsPerArm; ++j) {
    const double vf = shape_end_velocity(q0[j], qd0[j], qf[j], qdf[j], tf, cfg_.accel_limit[j]);
    seg_[j] = make_cubic(q0[j], qd0[j], qf[j], vf, tf);
  }
  t0_ns_ = now_ns;
  phase_ = SegmentPhase::kCubic;
}

void ArmInterpolator::start_ramp(std::int64_t now_ns, const JointVec& q0,
                                 const JointVec& qd0) noexcept {
  // Per joint a quadratic (cubic with a3 = 0): velocity from qd0 to 0 in T at constant
  // deceleration; T >= min_segment_s so a tiny velocity does not make an abrupt step.
  for (std::size_t j = 0; j < cfg::kJointsPerArm; ++j) {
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
  const double t = static_cast<double>(now_ns - t0_ns_) * 1e-9;
  bool all_done = true;
  for (std::size_t j = 0; j < cfg::kJointsPerArm; ++j) {
    const CubicSample s = eval(seg_[j], t);
    q[j] = s.q;
    qd[j] = s.qd;
    all_done = all_done && t >= seg_[j].tf;
  }
  if (phase_ == SegmentPhase::kCubic && t >= seg_[0].tf) {
    // The segment ended and no new target came: ramp down from its end state (bounded).
    JointVec q_end{};
    JointVec qd_end{};
    for (std::size_t j = 0; j < cfg::kJointsPerArm; ++j) {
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
