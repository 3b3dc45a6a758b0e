// The report's tracking measures (firmware/c3-teleop/tracking_report.hpp) on made-up series
// whose answers are known: the overshoot past a stopped path, the frame split, and a
// catch-up episode against its non-causal bound.
#include "tracking_report.hpp"

#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "c3/rt/jerk_profile.hpp"

namespace c3::teleop {
namespace {

TEST(Overshoot, PastTheEndOfAMotionButNotACutCorner) {
  // Desired moves 10 mm along x over 100 ms and stops; commanded lags, passes the end by
  // 3 mm and comes back.
  std::vector<double> t;
  std::vector<c3::Vec3> des;
  std::vector<c3::Vec3> cmd;
  for (int k = 0; k <= 40; ++k) {
    const double tk = k * 0.01;
    t.push_back(tk);
    des.push_back({std::min(tk, 0.1) * 0.1, 0.0, 0.0});
    const double x =
        k < 15 ? std::max(0.0, std::min(tk, 0.1) * 0.1 - 0.002) : (k < 20 ? 0.013 : 0.010);
    cmd.push_back({x, 0.0, 0.0});
  }
  const std::vector<double> o = overshoot_m(t, des, cmd, 0.3);
  double worst = 0.0;
  for (std::size_t k = 0; k < o.size(); ++k) {
    worst = std::max(worst, o[k]);
    if (k < 15) {
      EXPECT_EQ(o[k], 0.0) << k;  // behind is not overshoot
    }
  }
  EXPECT_NEAR(worst, 0.003, 1e-12);
  EXPECT_NEAR(o.back(), 0.0, 1e-12);
  // A fast out-and-back the arm follows only half way: it turns inside the desired span.
  std::vector<c3::Vec3> out_back;
  std::vector<c3::Vec3> half;
  for (int k = 0; k <= 40; ++k) {
    const double x = 0.02 * std::sin(std::numbers::pi * std::min(k, 20) / 20.0);
    out_back.push_back({x, 0.0, 0.0});
    half.push_back({0.5 * x, 0.0, 0.0});
  }
  for (double v : overshoot_m(t, out_back, half, 0.3)) {
    EXPECT_NEAR(v, 0.0, 1e-15);
  }
}

// An RT row in Teleop with the arm's phase and commanded state.
rt::RtTelemetry row(std::int64_t tick, rt::SegmentPhase ph, double q, double qd,
                    std::uint64_t seq) {
  rt::RtTelemetry r;
  r.tick = tick;
  r.t_ns = tick * 100'000;
  r.state = rt::State::kTeleop;
  r.interp_phase[0] = static_cast<std::uint8_t>(ph);
  r.q_cmd[0].fill(q);
  r.qd_cmd[0].fill(qd);
  r.target_seq = seq;
  return r;
}

TEST(CatchUpEpisodes, FromRestOntoAStillTargetTheBoundIsTheMinimumTime) {
  rt::InterpolatorConfig cfg;
  cfg.vel_limit.fill(2.0);
  cfg.accel_limit.fill(20.0);
  // Frame 1 (target 0.5 rad, still) is taken at tick 10; the arm catches up for 0.5 s.
  std::vector<rt::IkTelemetry> ik(1);
  ik[0].target_seq = 1;
  ik[0].valid[0] = true;
  ik[0].q_target[0].fill(0.5);
  ik[0].segment_s = 0.01;
  std::vector<rt::RtTelemetry> rt;
  for (std::int64_t i = 0; i < 10; ++i) {
    rt.push_back(row(i, rt::SegmentPhase::kHold, 0.0, 0.0, 0));
  }
  for (std::int64_t i = 10; i < 10 + 5000; ++i) {
    rt.push_back(row(i, rt::SegmentPhase::kCatchUp, 0.1, 1.0, 1));
  }
  rt.push_back(row(5010, rt::SegmentPhase::kHold, 0.5, 0.0, 1));
  const std::vector<bool> fits = frames_within_caps(rt, ik, 0);
  ASSERT_EQ(fits.size(), 1U);
  EXPECT_FALSE(fits[0]);
  const auto eps = catch_up_episodes(rt, ik, 0, cfg, 1e-4);
  ASSERT_EQ(eps.size(), 1U);
  EXPECT_NEAR(eps[0].t_start, 9 * 1e-4, 1e-12);
  EXPECT_NEAR(eps[0].duration, 5001 * 1e-4, 1e-9);
  const double a = cfg.accel_limit[0];
  const rt::jerk::Scan scan(rt::jerk::State{-0.5, 0.0, 0.0},
                            rt::jerk::Limits{-2.0, 2.0, a, a / cfg.catch_up_jerk_time_s});
  EXPECT_NEAR(eps[0].bound, scan.min_time().duration, 1e-9);
  EXPECT_GT(eps[0].duration / eps[0].bound, 1.0);
}

TEST(CatchUpEpisodes, ACubicThatTakesOverEndsTheEpisodeWhereItEndsOnItsTarget) {
  rt::InterpolatorConfig cfg;
  cfg.vel_limit.fill(2.0);
  cfg.accel_limit.fill(20.0);
  // Frame 1 is caught up from tick 10; frame 2, taken at tick 510, fits as a cubic of
  // 10 ms: the arm is on the desired trajectory at tick 609 (the cubic's end, ADR 0107),
  // not at tick 510 where the cubic starts.
  std::vector<rt::IkTelemetry> ik(2);
  for (std::size_t k = 0; k < 2; ++k) {
    ik[k].target_seq = k + 1;
    ik[k].valid[0] = true;
    ik[k].q_target[0].fill(0.5);
    ik[k].segment_s = 0.01;
  }
  std::vector<rt::RtTelemetry> rt;
  for (std::int64_t i = 0; i < 10; ++i) {
    rt.push_back(row(i, rt::SegmentPhase::kHold, 0.0, 0.0, 0));
  }
  for (std::int64_t i = 10; i < 510; ++i) {
    rt.push_back(row(i, rt::SegmentPhase::kCatchUp, 0.1, 1.0, 1));
  }
  for (std::int64_t i = 510; i < 700; ++i) {
    rt.push_back(row(i, rt::SegmentPhase::kCubic, 0.45, 0.5, 2));
  }
  const auto eps = catch_up_episodes(rt, ik, 0, cfg, 1e-4);
  ASSERT_EQ(eps.size(), 1U);
  EXPECT_NEAR(eps[0].t_start, 9 * 1e-4, 1e-12);
  EXPECT_NEAR(eps[0].duration, (509 + 100 - 9) * 1e-4, 1e-9);
}

}  // namespace
}  // namespace c3::teleop
