#include "c3/app/metrics.hpp"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace {

using namespace c3::app::metrics;

TEST(Metrics, SummarizeMeanP95Max) {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) {
    v.push_back(i);
  }
  const Stats s = summarize(v);
  EXPECT_DOUBLE_EQ(s.mean, 50.5);
  EXPECT_DOUBLE_EQ(s.p95, 95.0);
  EXPECT_DOUBLE_EQ(s.max, 100.0);
  EXPECT_EQ(summarize({}).n, 0U);
}

TEST(Metrics, LatencyOfAPureDelayIsTheDelay) {
  // Commanded x(t) = desired x(t - 12 ms), desired is a ramp at 0.5 m/s.
  const double delay = 0.012;
  Uniform<Vec3> cmd;
  cmd.t0 = 0.0;
  cmd.dt = 1e-4;
  for (int i = 0; i < 20000; ++i) {
    const double t = i * cmd.dt;
    cmd.v.push_back({0.5 * std::max(0.0, t - delay), 0.0, 0.0});
  }
  std::vector<double> ft;
  std::vector<Vec3> des;
  for (int k = 1; k < 150; ++k) {
    const double t = k * 0.009;
    ft.push_back(t);
    des.push_back({0.5 * t, 0.0, 0.0});
  }
  LatencyOptions opt;
  opt.tolerance_m = 1e-5;
  const auto lat = latency_s(ft, des, cmd, opt);
  ASSERT_EQ(lat.size(), ft.size());
  for (double l : lat) {
    EXPECT_NEAR(l, delay, 2e-4);
  }
}

TEST(Metrics, LatencyUsesClosestApproachWhenNeverReached) {
  Uniform<Vec3> cmd;
  cmd.dt = 1e-3;
  for (int i = 0; i < 1000; ++i) {  // passes 5 mm beside the target at t = 0.2 s
    const double t = i * cmd.dt;
    cmd.v.push_back({t - 0.2, 0.005, 0.0});
  }
  const auto lat = latency_s({0.1}, {Vec3{0.0, 0.0, 0.0}}, cmd, {});
  ASSERT_EQ(lat.size(), 1U);
  EXPECT_NEAR(lat[0], 0.1, 1.5e-3);
}

TEST(Metrics, SineFitRecoversAmplitudeAndPhase) {
  std::vector<double> t;
  std::vector<double> y;
  const double w = 2.0 * std::numbers::pi * 3.0;
  for (int i = 0; i < 5000; ++i) {
    t.push_back(i * 1e-4);
    y.push_back(0.2 + 0.03 * std::sin(w * t.back() - 0.4));
  }
  const SineFit f = fit_sine(t, y, w);
  EXPECT_NEAR(f.amplitude, 0.03, 1e-12);
  EXPECT_NEAR(f.phase_rad, -0.4, 1e-10);
  EXPECT_NEAR(f.offset, 0.2, 1e-12);
}

TEST(Metrics, BandwidthOfAFirstOrderLag) {
  // |G(jw)| = 1/sqrt(1 + (w/wc)^2): -3 dB exactly at wc.
  const double wc = 37.0;
  std::vector<double> w;
  std::vector<double> g;
  for (double x = 1.0; x < 400.0; x *= 1.15) {
    w.push_back(x);
    g.push_back(1.0 / std::sqrt(1.0 + (x / wc) * (x / wc)));
  }
  const Bandwidth b = bandwidth_3db(w, g);
  EXPECT_TRUE(b.found);
  EXPECT_NEAR(b.omega_rad_s, wc, 0.02 * wc);
  const Bandwidth none = bandwidth_3db({1.0, 2.0}, {1.0, 0.99});
  EXPECT_FALSE(none.found);
}

TEST(Metrics, WrapPi) {
  EXPECT_NEAR(wrap_pi(3.0 * std::numbers::pi), std::numbers::pi, 1e-12);
  EXPECT_NEAR(wrap_pi(-0.5), -0.5, 1e-15);
  EXPECT_NEAR(wrap_pi(2.0 * std::numbers::pi + 0.25), 0.25, 1e-12);
}

}  // namespace

namespace {
TEST(Metrics, LatencyIgnoresALaterRevisit) {
  // The commanded x passes 3 mm beside the target at t = 0.05 s, moves away, and comes back
  // exactly onto it at t = 0.25 s: the latency is the first pass, not the revisit.
  using namespace c3::app::metrics;
  Uniform<Vec3> cmd;
  cmd.dt = 1e-3;
  for (int i = 0; i < 400; ++i) {
    const double t = i * cmd.dt;
    const double x = 0.1 * std::sin(2.0 * std::numbers::pi * t / 0.2);  // period 0.2 s
    cmd.v.push_back({x, 0.003 * (t < 0.15 ? 1.0 : 0.0), 0.0});
  }
  const auto lat = latency_s({0.0}, {Vec3{0.0, 0.0, 0.0}}, cmd, {});
  ASSERT_EQ(lat.size(), 1U);
  EXPECT_LT(lat[0], 0.01);
}
}  // namespace
