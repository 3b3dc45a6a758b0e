// Interpolator: eq. 3.16-3.19 boundary conditions (they catch the seed's eq. 3.23
// erratum), continuity across segments, and the bounded behaviour without new targets.
#include "c3/rt/interpolator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace c3::rt {
namespace {

// The cubic as the seed prints it (eq. 3.23 without the velocity term).
Cubic seed_cubic(double q0, double v0, double qf, double vf, double tf) {
  Cubic c;
  c.tf = tf;
  c.a0 = q0;
  c.a1 = v0;
  c.a2 = 3.0 * (qf - q0) / (tf * tf);
  c.a3 = -2.0 * (qf - q0) / (tf * tf * tf) + (vf + v0) / (tf * tf);
  return c;
}

TEST(Cubic, BoundaryConditions316To319) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> q(-3.0, 3.0);
  std::uniform_real_distribution<double> v(-5.0, 5.0);
  std::uniform_real_distribution<double> t(0.002, 0.05);
  for (int i = 0; i < 10000; ++i) {
    const double q0 = q(rng), qf = q(rng), v0 = v(rng), vf = v(rng), tf = t(rng);
    const Cubic c = make_cubic(q0, v0, qf, vf, tf);
    const CubicSample s0 = eval(c, 0.0);
    const CubicSample s1 = eval(c, tf);
    ASSERT_NEAR(s0.q, q0, 1e-12);   // 3.16
    ASSERT_NEAR(s1.q, qf, 1e-9);    // 3.17
    ASSERT_NEAR(s0.qd, v0, 1e-12);  // 3.18
    ASSERT_NEAR(s1.qd, vf, 1e-8);   // 3.19
  }
}

TEST(Cubic, SeedEquation323MissesTheEndPointByTheVelocityTerm) {
  // The check above must be able to fail: with the printed a2 the end point is off by
  // exactly (2 v0 + vf) tf, as C3.md states.
  const double q0 = 0.1, v0 = 1.0, qf = 0.3, vf = 0.5, tf = 0.01;
  const Cubic bad = seed_cubic(q0, v0, qf, vf, tf);
  EXPECT_NEAR(eval(bad, tf).q - qf, (2.0 * v0 + vf) * tf, 1e-12);
  EXPECT_GT(std::fabs(eval(bad, tf).q - qf), 1e-3);
  const Cubic good = make_cubic(q0, v0, qf, vf, tf);
  EXPECT_NEAR(eval(good, tf).q, qf, 1e-12);
  // Zero velocities: both agree (why the erratum hides in rest-to-rest tests).
  EXPECT_NEAR(eval(seed_cubic(q0, 0, qf, 0, tf), tf / 3).q,
              eval(make_cubic(q0, 0, qf, 0, tf), tf / 3).q, 1e-12);
}

TEST(Cubic, EvaluationClampsTime) {
  const Cubic c = make_cubic(0.0, 0.0, 1.0, 0.0, 0.01);
  EXPECT_DOUBLE_EQ(eval(c, -1.0).q, 0.0);
  EXPECT_NEAR(eval(c, 1.0).q, 1.0, 1e-12);
}

constexpr std::int64_t kTick = 100'000;

TEST(ArmInterpolator, ContinuousAcrossSegments) {
  ArmInterpolator ip;
  JointVec q{};
  ip.reset(q);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> dq(-0.02, 0.02);
  std::uniform_real_distribution<double> v(-1.0, 1.0);
  std::int64_t now = 0;
  JointVec prev_q = q;
  JointVec prev_qd{};
  for (int seg = 0; seg < 200; ++seg) {
    JointVec qf{}, vf{};
    for (std::size_t j = 0; j < 6; ++j) {
      qf[j] = prev_q[j] + dq(rng);
      vf[j] = v(rng);
    }
    // Start each new segment from the current state, mid-way through the previous one
    // (targets arrive at irregular times).
    ip.start_segment(now, prev_q, prev_qd, JointVec{}, qf, vf, 0.009);
    const int ticks = 60 + seg % 50;
    for (int k = 0; k < ticks; ++k) {
      JointVec qn{}, qdn{};
      ip.sample(now, qn, qdn);
      for (std::size_t j = 0; j < 6; ++j) {
        // Position and velocity continuity, also on the tick a new segment starts: the
        // change per tick is what a bounded acceleration allows (these segments need up
        // to ~2500 rad/s^2), never a jump (a jump here would be ~0.01 rad).
        constexpr double kAcc = 5000.0, dt = 1e-4;
        ASSERT_LE(std::fabs(qn[j] - prev_q[j]),
                  std::fabs(prev_qd[j]) * dt + 0.5 * kAcc * dt * dt + 1e-12)
            << "seg " << seg << " tick " << k;
        ASSERT_LE(std::fabs(qdn[j] - prev_qd[j]), kAcc * dt) << "seg " << seg << " tick " << k;
      }
      prev_q = qn;
      prev_qd = qdn;
      now += kTick;
    }
  }
}

TEST(ArmInterpolator, NoTargetMeansBoundedRampThenHold) {
  InterpolatorConfig cfg;
  ArmInterpolator ip(cfg);
  JointVec q0{}, v0{}, qf{}, vf{};
  for (std::size_t j = 0; j < 6; ++j) {
    qf[j] = 0.01;
    vf[j] = 2.0;  // ends fast: without a new target it must not run away
  }
  ip.start_segment(0, q0, v0, JointVec{}, qf, vf, 0.01);
  JointVec q{}, qd{};
  std::int64_t now = 0;
  double max_q = 0.0;
  for (int k = 0; k < 20000; ++k) {  // 2 s
    ip.sample(now, q, qd);
    max_q = std::max(max_q, q[0]);
    now += kTick;
  }
  EXPECT_EQ(ip.phase(), SegmentPhase::kHold);
  EXPECT_EQ(qd[0], 0.0);
  // Extra travel after the segment end is v^2 / (2 a): 4 / 50 = 0.08 rad.
  const double bound = 0.01 + 2.0 * 2.0 / (2.0 * ip.config().hold_decel[0]) + 1e-6;
  EXPECT_LE(max_q, bound);
  EXPECT_NEAR(q[0], bound, 1e-3);
}

TEST(ArmInterpolator, DurationIsClamped) {
  InterpolatorConfig cfg;
  ArmInterpolator ip(cfg);
  JointVec z{}, one{};
  one.fill(1.0);
  ip.start_segment(0, z, z, z, one, z, 10.0);  // a 10 s gap is spread over max_segment_s
  JointVec q{}, qd{};
  ip.sample(static_cast<std::int64_t>(cfg.max_segment_s * 1e9), q, qd);
  EXPECT_NEAR(q[0], 1.0, 1e-9);
  EXPECT_TRUE(InterpolatorConfig{}.validate().ok());
  InterpolatorConfig bad;
  bad.max_segment_s = 0.001;
  EXPECT_FALSE(bad.validate().ok());
}

// Catch-up (ADR 0091): caps as the Controller derives them for J1 and J4.
InterpolatorConfig catch_up_config() {
  InterpolatorConfig cfg;
  for (std::size_t j = 0; j < 6; ++j) {
    cfg.vel_limit[j] = j < 3 ? 5.0 : 7.0;
    cfg.accel_limit[j] = j < 3 ? 45.0 : 120.0;
  }
  return cfg;
}

struct Trace {
  std::vector<JointVec> q;
  std::vector<JointVec> qd;
  std::vector<SegmentPhase> phase;
};

Trace run_ticks(ArmInterpolator& ip, std::int64_t from_ns, int ticks) {
  Trace tr;
  for (int k = 0; k < ticks; ++k) {
    JointVec q{}, qd{};
    ip.sample(from_ns + k * kTick, q, qd);
    tr.q.push_back(q);
    tr.qd.push_back(qd);
    tr.phase.push_back(ip.phase());
  }
  return tr;
}

// Speed, acceleration and jerk of the samples within the caps (finite differences; the
// acceleration and jerk bounds allow the discretisation of one tick).
void expect_within_caps(const Trace& tr, const InterpolatorConfig& cfg) {
  const double dt = 1e-4;
  for (std::size_t k = 2; k < tr.qd.size(); ++k) {
    for (std::size_t j = 0; j < 6; ++j) {
      const double a = cfg.accel_limit[j];
      const double jerk = a / cfg.catch_up_jerk_time_s;
      // 0.1 %: a plan starts from the finite-difference acceleration of the last tick.
      ASSERT_LE(std::fabs(tr.qd[k][j]), cfg.vel_limit[j] * 1.001) << k << " " << j;
      const double acc = (tr.qd[k][j] - tr.qd[k - 1][j]) / dt;
      ASSERT_LE(std::fabs(acc), a + jerk * dt) << k << " " << j;
      // Jerk is capped in catch-up plans only (a cubic's jerk steps at its ends).
      const bool planned = [&] {
        for (std::size_t i = k - 2; i <= k; ++i) {
          if (tr.phase[i] != SegmentPhase::kCatchUp && tr.phase[i] != SegmentPhase::kOnLine) {
            return false;
          }
        }
        return true;
      }();
      const double acc_prev = (tr.qd[k - 1][j] - tr.qd[k - 2][j]) / dt;
      if (planned) {
        ASSERT_LE(std::fabs(acc - acc_prev) / dt, jerk * 1.001 + 1e-6) << k << " " << j;
      }
    }
  }
}

TEST(ArmInterpolator, CatchUpArrivesTogetherInMinimumTimeWithoutOvershoot) {
  const InterpolatorConfig cfg = catch_up_config();
  ArmInterpolator ip(cfg);
  JointVec z{}, qf{};
  ip.reset(z);
  qf = {0.8, -0.3, 0.05, 1.2, -0.6, 0.02};  // far beyond one 10 ms segment
  ip.start_segment(0, z, z, z, qf, z, 0.01);
  ASSERT_EQ(ip.phase(), SegmentPhase::kCatchUp);
  EXPECT_EQ(ip.plan_limits().catch_ups, 1U);
  const Trace tr = run_ticks(ip, 0, 10000);
  expect_within_caps(tr, cfg);
  // The slowest joint alone decides the time, as a one-joint minimum-time plan says.
  double t_min = 0.0;
  for (std::size_t j = 0; j < 6; ++j) {
    const double a = cfg.accel_limit[j];
    const jerk::Scan scan(
        jerk::State{-qf[j], 0.0, 0.0},
        jerk::Limits{-cfg.vel_limit[j], cfg.vel_limit[j], a, a / cfg.catch_up_jerk_time_s});
    t_min = std::max(t_min, scan.min_time().duration);
  }
  // Every joint arrives at that time, none earlier, and none passes its target.
  const auto k_arrive = static_cast<std::size_t>(std::ceil(t_min / 1e-4));
  for (std::size_t j = 0; j < 6; ++j) {
    for (std::size_t k = 0; k < tr.q.size(); ++k) {
      ASSERT_LE(tr.q[k][j] * std::copysign(1.0, qf[j]), std::fabs(qf[j]) + 1e-9) << j;
    }
    EXPECT_NEAR(tr.q[k_arrive][j], qf[j], 1e-9) << j;
    EXPECT_GT(std::fabs(tr.q[k_arrive - 20][j] - qf[j]), 1e-7) << j << ": arrived early";
  }
  EXPECT_EQ(tr.phase.back(), SegmentPhase::kHold);
  EXPECT_EQ(ip.plan_limits().unsynchronised, 0U);
}

TEST(ArmInterpolator, CatchUpReplannedEveryFrameStaysSmoothOntoAMovingTarget) {
  // A hand faster than the arm: every 10 ms frame moves the target on along a fast line;
  // each frame re-plans from the commanded state. The samples keep speed, acceleration and
  // jerk caps across every re-plan, and the arm ends on the line once it slows.
  const InterpolatorConfig cfg = catch_up_config();
  ArmInterpolator ip(cfg);
  JointVec q{}, qd{}, qdd{};
  ip.reset(q);
  Trace all;
  std::int64_t now = 0;
  for (int f = 0; f < 60; ++f) {
    const double t = f * 0.01;
    JointVec qf{}, vf{};
    for (std::size_t j = 0; j < 6; ++j) {
      // Above the caps for 0.3 s, then still.
      const double speed = (j % 2 == 0 ? 1.0 : -1.0) * (j < 3 ? 8.0 : 12.0);
      qf[j] = speed * std::min(t, 0.29);
      vf[j] = f < 30 ? speed : 0.0;
    }
    // Anchored at the tick of the state it starts from, as the Controller does.
    ip.start_segment(f == 0 ? now : now - kTick, q, qd, qdd, qf, vf, 0.01);
    const Trace tr = run_ticks(ip, now, 100);
    for (std::size_t k = 0; k < tr.q.size(); ++k) {
      all.q.push_back(tr.q[k]);
      all.qd.push_back(tr.qd[k]);
      all.phase.push_back(tr.phase[k]);
    }
    q = tr.q.back();
    qd = tr.qd.back();
    const JointVec& qd_prev = tr.qd[tr.qd.size() - 2];
    for (std::size_t j = 0; j < 6; ++j) {
      qdd[j] = (qd[j] - qd_prev[j]) / 1e-4;
    }
    now += 100 * kTick;
  }
  expect_within_caps(all, cfg);
  EXPECT_GT(ip.plan_limits().catch_ups, 20U);
  // The arm was far behind and at full speed when the target stopped: it brakes onto the
  // target and passes it by no more than about the end-velocity allowance (the last cubic
  // segments add their own curvature: 0.61 mrad here; without the allowance, 160 mrad).
  for (std::size_t j = 0; j < 6; ++j) {
    const double target = (j % 2 == 0 ? 1.0 : -1.0) * (j < 3 ? 8.0 : 12.0) * 0.29;
    double passed = 0.0;
    for (const JointVec& qk : all.q) {
      passed = std::max(passed, (qk[j] - target) * std::copysign(1.0, target));
    }
    EXPECT_LE(passed, 2.0 * cfg.end_overshoot_rad) << j;
    EXPECT_NEAR(q[j], target, cfg.end_overshoot_rad) << j;
  }
}

// Frames every 10 ms of one target moving at `speed` (all joints) from 0 until `t_stop`,
// then still; each frame re-plans from the commanded state, as the Controller does.
Trace run_frames(const InterpolatorConfig& cfg, double speed, double t_stop, int frames) {
  ArmInterpolator ip(cfg);
  JointVec q{}, qd{}, qdd{};
  ip.reset(q);
  Trace all;
  std::int64_t now = 0;
  for (int f = 0; f < frames; ++f) {
    const double t = f * 0.01;
    JointVec qf{}, vf{};
    qf.fill(speed * std::min(t, t_stop));
    vf.fill(t < t_stop ? speed : 0.0);
    ip.start_segment(f == 0 ? now : now - kTick, q, qd, qdd, qf, vf, 0.01);
    const Trace tr = run_ticks(ip, now, 100);
    all.q.insert(all.q.end(), tr.q.begin(), tr.q.end());
    all.qd.insert(all.qd.end(), tr.qd.begin(), tr.qd.end());
    all.phase.insert(all.phase.end(), tr.phase.begin(), tr.phase.end());
    q = tr.q.back();
    qd = tr.qd.back();
    for (std::size_t j = 0; j < 6; ++j) {
      qdd[j] = (qd[j] - tr.qd[tr.qd.size() - 2][j]) / 1e-4;
    }
    now += 100 * kTick;
  }
  return all;
}

InterpolatorConfig same_caps() {
  InterpolatorConfig cfg;
  cfg.vel_limit.fill(5.0);
  cfg.accel_limit.fill(45.0);
  return cfg;
}

std::size_t first_tick_out_of_catch_up(const Trace& tr) {
  std::size_t k = 0;
  while (k < tr.phase.size() && tr.phase[k] != SegmentPhase::kCatchUp) {
    ++k;
  }
  while (k < tr.phase.size() && tr.phase[k] == SegmentPhase::kCatchUp) {
    ++k;
  }
  return k;
}

TEST(ArmInterpolator, CatchUpEndsAtTheFirstFrameWhoseOwnCubicFits) {
  // A far target: catch-up. Mid-plan, while the joints cruise, a frame asks for the next
  // 10 ms of that same cruise: its cubic fits unstretched, so it ends catch-up and ends on
  // its target (ADR 0107). A frame asking to stop dead from the cruise does not fit: the
  // arm stays in catch-up.
  const InterpolatorConfig cfg = same_caps();
  for (const bool fits : {true, false}) {
    ArmInterpolator ip(cfg);
    JointVec z{}, qf{};
    ip.reset(z);
    qf.fill(1.0);  // cruise at 5 rad/s from about 0.11 s to 0.20 s
    ip.start_segment(0, z, z, z, qf, z, 0.01);
    ASSERT_EQ(ip.phase(), SegmentPhase::kCatchUp);
    const std::int64_t now = 1500 * kTick;  // 0.15 s
    JointVec q{}, qd{};
    ip.sample(now, q, qd);
    ASSERT_EQ(ip.phase(), SegmentPhase::kCatchUp);
    ASSERT_NEAR(qd[0], cfg.vel_limit[0], 1e-9) << "cruising";
    JointVec next{}, v_next{};
    for (std::size_t j = 0; j < 6; ++j) {
      next[j] = q[j] + qd[j] * 0.01;
      v_next[j] = fits ? qd[j] : 0.0;
    }
    ip.start_segment(now, q, qd, z, next, v_next, 0.01);
    if (!fits) {
      EXPECT_EQ(ip.phase(), SegmentPhase::kCatchUp);
      continue;
    }
    EXPECT_EQ(ip.phase(), SegmentPhase::kCubic);
    JointVec q_end{}, qd_end{};
    ip.sample(now + 100 * kTick, q_end, qd_end);
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_NEAR(q_end[j], next[j], 1e-9) << j;
      EXPECT_NEAR(qd_end[j], qd[j], 1e-9) << j;
    }
  }
}

TEST(ArmInterpolator, CatchUpToRestNeverPassesAHandThatStopsTheLineIsOnItSooner) {
  // A hand faster than the arm's acceleration allows (4 rad/s from rest in one frame).
  // The two aims of catch-up (ADR 0107), side by side on the same frames:
  //  - the hand stops dead at 0.32 rad while the arm still catches up: aiming onto the
  //    moving line, the arm is too fast to stop and passes the stop; aiming at the target
  //    at rest, it never passes it;
  //  - the hand keeps moving: onto the line, the arm is back on the desired trajectory
  //    sooner than when it aims at rest (it then trails by its braking distance).
  InterpolatorConfig line = same_caps();
  InterpolatorConfig rest = same_caps();
  rest.catch_up_to_rest = true;
  const double speed = 4.0;
  const double stop = 0.15;  // the arm is not yet on the line: it moves faster than the hand
  double passed_line = 0.0;
  double passed_rest = 0.0;
  const Trace tl = run_frames(line, speed, stop, 60);
  const Trace tr = run_frames(rest, speed, stop, 60);
  expect_within_caps(tl, line);
  expect_within_caps(tr, rest);
  for (std::size_t k = 0; k < tl.q.size(); ++k) {
    passed_line = std::max(passed_line, tl.q[k][0] - speed * stop);
    passed_rest = std::max(passed_rest, tr.q[k][0] - speed * stop);
  }
  EXPECT_GT(passed_line, 0.01) << "too fast to stop in time";
  // At rest: only what the last cubics' curvature adds (12 urad here, 0.006 mm at 0.5 m).
  EXPECT_LE(passed_rest, 1e-4);
  std::printf("passed the stop: onto the line %.4f rad, to rest %.6f rad\n", passed_line,
              passed_rest);
  EXPECT_NEAR(tl.q.back()[0], speed * stop, 1e-6);
  EXPECT_NEAR(tr.q.back()[0], speed * stop, 1e-6);

  const Trace ml = run_frames(line, speed, 1.0, 60);
  const Trace mr = run_frames(rest, speed, 1.0, 60);
  expect_within_caps(ml, line);
  expect_within_caps(mr, rest);
  const std::size_t k_line = first_tick_out_of_catch_up(ml);
  const std::size_t k_rest = first_tick_out_of_catch_up(mr);
  ASSERT_LT(k_line, ml.q.size()) << "the line policy caught up";
  EXPECT_LT(k_line, k_rest);
  // Once out of catch-up on the line, the arm follows the hand to within a frame's travel.
  const double t_end = 0.59;
  EXPECT_NEAR(ml.q.back()[0], speed * t_end, 1e-3);
}

}  // namespace
}  // namespace c3::rt
