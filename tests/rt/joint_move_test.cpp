// JointMove: the synchronised jerk-limited move of move-home (rt/joint_move.hpp).
#include "c3/rt/joint_move.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace c3::rt {
namespace {

JointMoveLimits limits() {
  JointMoveLimits l;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    l.v_max[j] = 0.5 + 0.1 * static_cast<double>(j);
    l.a_max[j] = 2.0 + 0.5 * static_cast<double>(j);
    l.j_max[j] = l.a_max[j] / 0.05;
  }
  return l;
}

TEST(JointMove, AllJointsStartAndFinishTogetherWithinTheirLimits) {
  const JointVec from{0.8, -0.4, 0.3, 1.2, 0.6, -1.0};
  const JointVec to{0.0, 0.1, -0.2, 0.0, 1.57, 0.5};
  const JointMoveLimits lim = limits();
  JointMove m;
  ASSERT_EQ(m.plan(from, to, lim), MovePlanError::kNone);
  ASSERT_GT(m.duration(), 0.0);
  const double dt = 1e-4;
  JointVec q_prev = from;
  JointVec v_prev{};
  JointVec arrive{};  // last time each joint was farther than 1e-6 rad from its goal
  JointVec depart{};  // first time each joint was 1e-9 rad away from its start
  depart.fill(-1.0);
  for (double t = dt; t <= m.duration() + 10 * dt; t += dt) {
    JointVec q{};
    JointVec qd{};
    m.sample(t, q, qd);
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const double v = (q[j] - q_prev[j]) / dt;
      EXPECT_LE(std::fabs(qd[j]), lim.v_max[j] * (1 + 1e-6)) << "joint " << j << " t " << t;
      EXPECT_LE(std::fabs(v - v_prev[j]) / dt, lim.a_max[j] * 1.01 + 1e-6) << "joint " << j;
      if (std::fabs(q[j] - to[j]) > 1e-6) {
        arrive[j] = t;
      }
      if (depart[j] < 0.0 && std::fabs(q[j] - from[j]) > 1e-9) {
        depart[j] = t;
      }
      v_prev[j] = v;
    }
    q_prev = q;
  }
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    EXPECT_NEAR(arrive[j], m.duration(), 0.02 * m.duration()) << "joint " << j;
    EXPECT_LE(depart[j], 0.02 * m.duration()) << "joint " << j;
  }
  JointVec q{};
  JointVec qd{};
  m.sample(m.duration(), q, qd);
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    EXPECT_EQ(q[j], to[j]);
    EXPECT_EQ(qd[j], 0.0);
  }
  m.sample(-1.0, q, qd);
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    EXPECT_NEAR(q[j], from[j], 1e-12);
  }
}

TEST(JointMove, TheSlowestJointSetsTheDurationAndAJointAtItsGoalStays) {
  JointVec from{};
  JointVec to{};
  from[2] = 1.0;  // only J3 moves, 1 rad
  const JointMoveLimits lim = limits();
  JointMove m;
  ASSERT_EQ(m.plan(from, to, lim), MovePlanError::kNone);
  // A rest-to-rest jerk-limited 1 rad move of J3 alone: no faster than at full speed.
  EXPECT_GE(m.duration(), 1.0 / lim.v_max[2]);
  for (double t = 0.0; t < m.duration(); t += 0.01) {
    JointVec q{};
    JointVec qd{};
    m.sample(t, q, qd);
    EXPECT_EQ(q[0], 0.0);
    EXPECT_EQ(q[5], 0.0);
  }
  JointMove same;
  ASSERT_EQ(same.plan(to, to, lim), MovePlanError::kNone);
  EXPECT_EQ(same.duration(), 0.0);
}

TEST(JointMove, RefusesNonFiniteInputAndBadLimits) {
  JointVec from{};
  JointVec to{};
  JointMove m;
  to[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(m.plan(from, to, limits()), MovePlanError::kNonFinite);
  to[1] = 0.0;
  JointMoveLimits l = limits();
  l.a_max[4] = 0.0;
  EXPECT_EQ(m.plan(from, to, l), MovePlanError::kBadLimits);
  l = limits();
  l.v_max[0] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(m.plan(from, to, l), MovePlanError::kBadLimits);
  EXPECT_STREQ(to_string(MovePlanError::kNonFinite), "non_finite");
}

}  // namespace
}  // namespace c3::rt
