#include "tracking_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "c3/rt/jerk_profile.hpp"

namespace c3::teleop {
namespace {

constexpr double kHorizon = 2.0;  // s: a bound is searched at most this far after the start
// As the interpolator: the line moves at most at this share of the velocity limit
// (interpolator.cpp kLineSpeedShare).
constexpr double kLineSpeedShare = 0.9;

bool catching_up(const rt::RtTelemetry& r, std::size_t arm) {
  return r.state == rt::State::kTeleop &&
         r.interp_phase[arm] == static_cast<std::uint8_t>(rt::SegmentPhase::kCatchUp);
}

// The first RT row that holds the IK row's target (or rt.size()).
std::size_t take_row(const std::vector<rt::RtTelemetry>& rt, std::uint64_t seq, std::size_t from) {
  std::size_t i = from;
  while (i < rt.size() && rt[i].target_seq < seq) {
    ++i;
  }
  return i;
}

// A frame's target line as the interpolator receives it.
struct Line {
  std::uint64_t seq = 0;  // the IK row's target_seq
  double t_take = 0.0;    // s, the anchor of the segments planned toward it
  double t_pass = 0.0;    // s, when the line passes q
  rt::JointVec q{};
  rt::JointVec v{};
};

std::vector<Line> target_lines(const std::vector<rt::RtTelemetry>& rt,
                               const std::vector<rt::IkTelemetry>& ik, std::size_t arm,
                               const rt::InterpolatorConfig& cfg, double dt) {
  std::vector<Line> lines;
  std::size_t i = 0;
  for (const rt::IkTelemetry& k : ik) {
    if (!k.valid[arm]) {
      continue;
    }
    i = take_row(rt, k.target_seq, i);
    if (i >= rt.size()) {
      break;
    }
    Line l;
    l.seq = k.target_seq;
    l.t_take = static_cast<double>(rt[i].t_ns) * 1e-9 - dt;
    l.t_pass = l.t_take + std::clamp(k.segment_s, cfg.min_segment_s, cfg.max_segment_s);
    l.q = k.q_target[arm];
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const double cap = kLineSpeedShare * cfg.vel_limit[j];
      l.v[j] = std::clamp(k.qd_target[arm][j], -cap, cap);
    }
    lines.push_back(l);
  }
  return lines;
}

// The slowest joint's minimum time from state (q, qd, qdd) at t onto the line.
double time_onto(const Line& l, double t, const rt::JointVec& q, const rt::JointVec& qd,
                 const rt::JointVec& qdd, const rt::InterpolatorConfig& cfg) {
  double worst = 0.0;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double v = cfg.vel_limit[j];
    const double a = cfg.accel_limit[j];
    const rt::jerk::Limits lim{-v - l.v[j], v - l.v[j], a, a / cfg.catch_up_jerk_time_s};
    const double line_q = l.q[j] + l.v[j] * (t - l.t_pass);
    const rt::jerk::Scan scan(rt::jerk::State{q[j] - line_q, qd[j] - l.v[j], qdd[j]}, lim);
    worst = std::max(worst, scan.min_time().duration);
  }
  return worst;
}

// The non-causal bound of an episode starting at t_s from (q, qd, qdd).
double episode_bound(const std::vector<Line>& lines, double t_s, const rt::JointVec& q,
                     const rt::JointVec& qd, const rt::JointVec& qdd,
                     const rt::InterpolatorConfig& cfg) {
  // The line current at t_s, then every later one while it is current.
  std::size_t k = 0;
  while (k + 1 < lines.size() && lines[k + 1].t_take <= t_s) {
    ++k;
  }
  for (; k < lines.size() && lines[k].t_take < t_s + kHorizon; ++k) {
    const double reach = t_s + time_onto(lines[k], t_s, q, qd, qdd, cfg);
    const double until = k + 1 < lines.size() ? lines[k + 1].t_take : t_s + kHorizon;
    if (reach < until) {
      return std::max(reach, lines[k].t_take) - t_s;
    }
  }
  return -1.0;
}

}  // namespace

std::vector<bool> frames_within_caps(const std::vector<rt::RtTelemetry>& rt,
                                     const std::vector<rt::IkTelemetry>& ik, std::size_t arm) {
  std::vector<bool> fits(ik.size(), false);
  std::size_t i = 0;
  for (std::size_t k = 0; k < ik.size(); ++k) {
    i = take_row(rt, ik[k].target_seq, i);
    if (i < rt.size() && ik[k].valid[arm] && rt[i].target_seq == ik[k].target_seq) {
      fits[k] = !catching_up(rt[i], arm);
    }
  }
  return fits;
}

std::vector<CatchUpEpisode> catch_up_episodes(const std::vector<rt::RtTelemetry>& rt,
                                              const std::vector<rt::IkTelemetry>& ik,
                                              std::size_t arm, const rt::InterpolatorConfig& cfg,
                                              double dt) {
  const std::vector<Line> lines = target_lines(rt, ik, arm, cfg, dt);
  std::vector<CatchUpEpisode> out;
  for (std::size_t i = 2; i < rt.size(); ++i) {
    if (!catching_up(rt[i], arm)) {
      continue;
    }
    // The interpolator stays in catch-up, re-planning at every frame, until a plan puts the
    // arm on its target line or a frame's cubic fits: the episode ends on the first tick
    // in another phase.
    std::size_t e = i;
    while (e < rt.size() && catching_up(rt[e], arm)) {
      ++e;
    }
    if (e >= rt.size() || rt[e].state != rt::State::kTeleop) {
      break;  // the run or the session ended mid-episode: no duration to give
    }
    // The plan starts from the state of the tick before (the Controller's anchor).
    const rt::RtTelemetry& s = rt[i - 1];
    rt::JointVec qdd{};
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      qdd[j] = (s.qd_cmd[arm][j] - rt[i - 2].qd_cmd[arm][j]) / dt;
    }
    CatchUpEpisode ep;
    ep.t_start = static_cast<double>(s.t_ns) * 1e-9;
    ep.duration = static_cast<double>(rt[e].t_ns - s.t_ns) * 1e-9;
    if (rt[e].interp_phase[arm] == static_cast<std::uint8_t>(rt::SegmentPhase::kCubic)) {
      // A frame's cubic took over: the arm is on the desired trajectory when that cubic
      // ends on its target, not when it starts (ADR 0107).
      const auto l = std::find_if(lines.begin(), lines.end(),
                                  [&](const Line& x) { return x.seq == rt[e].target_seq; });
      if (l != lines.end()) {
        ep.duration = std::max(ep.duration, l->t_pass - ep.t_start);
      }
    }
    ep.bound = episode_bound(lines, ep.t_start, s.q_cmd[arm], s.qd_cmd[arm], qdd, cfg);
    out.push_back(ep);
    i = e;
  }
  return out;
}

std::vector<double> overshoot_m(const std::vector<double>& frame_t,
                                const std::vector<c3::Vec3>& desired,
                                const std::vector<c3::Vec3>& commanded, double window_s) {
  std::vector<double> out(frame_t.size(), 0.0);
  std::size_t back = 0;
  for (std::size_t k = 0; k < frame_t.size(); ++k) {
    while (back < k && frame_t[back] < frame_t[k] - window_s) {
      ++back;
    }
    double sq = 0.0;
    for (std::size_t d = 0; d < 3; ++d) {
      double lo = desired[k][d];
      double hi = lo;
      for (std::size_t b = back; b < k; ++b) {
        lo = std::min(lo, desired[b][d]);
        hi = std::max(hi, desired[b][d]);
      }
      const double out_of = std::max({0.0, commanded[k][d] - hi, lo - commanded[k][d]});
      sq += out_of * out_of;
    }
    out[k] = std::sqrt(sq);
  }
  return out;
}

}  // namespace c3::teleop
