// The catch-up planner (rt/jerk_profile): every plan ends on the line, keeps its caps, is
// the fastest of its family, and a plan of a given (longer) duration takes exactly that.
#include "c3/rt/jerk_profile.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace c3::rt::jerk {
namespace {

struct Peaks {
  double v_lo = 0.0;
  double v_hi = 0.0;
  double a = 0.0;
};

// Samples the plan every 0.1 ms (and at its end).
Peaks sampled_peaks(const Profile& p) {
  Peaks k{p.start.v, p.start.v, std::fabs(p.start.a)};
  for (double t = 0.0; t <= p.duration + 1e-4; t += 1e-4) {
    const State s = eval(p, t);
    k.v_lo = std::min(k.v_lo, s.v);
    k.v_hi = std::max(k.v_hi, s.v);
    k.a = std::max(k.a, std::fabs(s.a));
  }
  return k;
}

// The sampled speed and acceleration within the caps (1e-9 for round-off).
::testing::AssertionResult within_caps(const Peaks& k, const Limits& lim) {
  if (k.a > lim.a_max * (1.0 + 1e-9) || k.v_hi > lim.v_hi + 1e-9 || k.v_lo < lim.v_lo - 1e-9) {
    return ::testing::AssertionFailure()
           << "peaks a " << k.a << " v " << k.v_lo << ".." << k.v_hi << " beyond a_max "
           << lim.a_max << " v " << lim.v_lo << ".." << lim.v_hi;
  }
  return ::testing::AssertionSuccess();
}

State end_of(const Profile& p) {
  State s = p.start;
  for (std::size_t i = 0; i < p.n; ++i) {
    s = advance(s, p.pieces[i].j, p.pieces[i].t);
  }
  return s;
}

struct Case {
  State s;
  Limits lim;
};

Case random_case(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> pos(0.2, 1.0);
  Case c;
  c.lim.v_hi = 1.0 + 2.0 * pos(rng);
  c.lim.v_lo = -(1.0 + 2.0 * pos(rng));
  c.lim.a_max = 5.0 + 20.0 * pos(rng);
  c.lim.j_max = c.lim.a_max / (0.005 + 0.05 * pos(rng));
  c.s.p = 0.8 * u(rng);
  // Start inside the caps, and where ramping the acceleration out keeps the speed inside
  // them too (a state that can keep its caps under the jerk limit).
  c.s.v = u(rng) > 0.0 ? c.lim.v_hi * pos(rng) : c.lim.v_lo * pos(rng);
  c.s.a = c.lim.a_max * u(rng);
  const double settle = c.s.v + c.s.a * std::fabs(c.s.a) / (2.0 * c.lim.j_max);
  if (settle > c.lim.v_hi || settle < c.lim.v_lo) {
    c.s.a = -c.s.a;
  }
  return c;
}

TEST(JerkProfile, RestToRestMatchesTheSevenSegmentFormula) {
  // From rest at distance D, long enough to cruise: T = D / v + v / a + a / j.
  const Limits lim{-2.0, 2.0, 10.0, 500.0};
  const double d = 1.5;
  const Profile p = Scan(State{-d, 0.0, 0.0}, lim).min_time();
  EXPECT_NEAR(p.duration, d / 2.0 + 2.0 / 10.0 + 10.0 / 500.0, 1e-9);
  EXPECT_NEAR(p.vc, 2.0, 1e-12);
  // Short: no cruise, no constant acceleration: T = 4 (D / (2 j))^(1/3).
  const Profile q = Scan(State{-1e-4, 0.0, 0.0}, lim).min_time();
  EXPECT_NEAR(q.duration, 4.0 * std::cbrt(1e-4 / (2.0 * 500.0)), 1e-9);
}

TEST(JerkProfile, EveryPlanEndsOnTheLineWithinItsCaps) {
  std::mt19937_64 rng(7);
  for (int i = 0; i < 3000; ++i) {
    const Case c = random_case(rng);
    const Profile p = Scan(c.s, c.lim).min_time();
    const State e = end_of(p);
    ASSERT_NEAR(e.p, 0.0, 1e-9) << i;
    ASSERT_NEAR(e.v, 0.0, 1e-9) << i;
    ASSERT_NEAR(e.a, 0.0, 1e-9) << i;
    ASSERT_TRUE(within_caps(sampled_peaks(p), c.lim)) << i;
    for (std::size_t j = 0; j < p.n; ++j) {
      ASSERT_LE(std::fabs(p.pieces[j].j), c.lim.j_max * (1.0 + 1e-12));
    }
  }
}

TEST(JerkProfile, MinTimeIsTheFastestOfItsFamily) {
  // A brute-force sweep of 20001 cruise velocities finds nothing faster.
  std::mt19937_64 rng(11);
  for (int i = 0; i < 200; ++i) {
    const Case c = random_case(rng);
    const Scan scan(c.s, c.lim);
    const double best = scan.min_time().duration;
    int feasible = 0;
    for (int k = 0; k <= 20000; ++k) {
      const double vc = c.lim.v_lo + (c.lim.v_hi - c.lim.v_lo) * k / 20000.0;
      Profile p;
      if (scan.with_cruise(vc, p)) {
        ++feasible;
        ASSERT_GE(p.duration, best - 1e-9) << "case " << i << " vc " << vc;
      }
    }
    ASSERT_GT(feasible, 0);
  }
}

TEST(JerkProfile, InTimeTakesExactlyTheGivenDuration) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> extra(0.0, 0.5);
  int solved = 0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    const Case c = random_case(rng);
    const Scan scan(c.s, c.lim);
    const double t = scan.min_time().duration + extra(rng);
    Profile p;
    if (!scan.in_time(t, p)) {
      continue;
    }
    ++solved;
    ASSERT_NEAR(p.duration, t, 1e-7) << i;
    const State e = end_of(p);
    ASSERT_NEAR(e.p, 0.0, 1e-8) << i;
    ASSERT_NEAR(e.v, 0.0, 1e-9) << i;
    ASSERT_TRUE(within_caps(sampled_peaks(p), c.lim)) << i;
  }
  // Most states admit a slower plan of the family; the others wait on the line.
  EXPECT_GT(solved, n * 9 / 10);
}

TEST(JerkProfile, AStateOnTheLineStaysThere) {
  const Limits lim{-1.0, 1.0, 10.0, 1000.0};
  const Scan scan(State{}, lim);
  EXPECT_NEAR(scan.min_time().duration, 0.0, 1e-6);
  Profile p;
  EXPECT_FALSE(scan.in_time(0.1, p));  // no slower way back to where it already is
}

}  // namespace
}  // namespace c3::rt::jerk
