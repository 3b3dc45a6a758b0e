// The supervisor's layers (Supervisor::Tick stages), each driven on its own: joint-space
// caps, non-finite input, inactive arms, the TCP cap's bisection, the hard distance layer
// and the soft distance prediction (fires on approach, not at rest, ADR 0092).
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::rt {
namespace {

SafetyConfig safety() {
  return default_controller_config().safety;
}

TEST(SupervisorLayers, JointLayerClampsAStepToTheAccelerationCap) {
  Supervisor sup(safety());
  const JointVec home = default_home_q();
  ASSERT_EQ(sup.reset_arm(0, home, true), FaultReason::kNone);
  Supervisor::Tick t = sup.begin_tick();
  JointVec want = home;
  want[0] += 0.1;  // 1000 rad/s in one tick
  ASSERT_TRUE(sup.joint_layer(0, want, t));
  const double dt = sup.config().period_s;
  EXPECT_NE(t.fl[0] & kSupVel, 0U);
  EXPECT_NE(t.fl[0] & kSupAcc, 0U);
  EXPECT_EQ(t.jm[0], 1U);  // joint 1 only
  EXPECT_DOUBLE_EQ(t.v[0][0], sup.caps().a_max[0] * dt);
  EXPECT_DOUBLE_EQ(t.qn[0][0], home[0] + t.v[0][0] * dt);
  EXPECT_EQ(t.res.fault, FaultReason::kNone);
}

TEST(SupervisorLayers, JointLayerInactiveArmStaysAndNonFiniteFaults) {
  Supervisor sup(safety());
  const JointVec home = default_home_q();
  ASSERT_EQ(sup.reset_arm(0, home, true), FaultReason::kNone);
  sup.deactivate_arm(1, home);
  Supervisor::Tick t = sup.begin_tick();
  JointVec moved = home;
  moved[1] += 0.01;
  EXPECT_FALSE(sup.joint_layer(1, moved, t));  // inactive: want ignored
  EXPECT_EQ(t.qn[1], home);
  EXPECT_EQ(t.fl[1], 0U);
  JointVec bad = home;
  bad[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(sup.joint_layer(0, bad, t));
  EXPECT_NE(t.fl[0] & kSupNonFinite, 0U);
  EXPECT_EQ(t.res.fault, FaultReason::kNonFiniteTarget);
  EXPECT_TRUE(t.res.stop_request);
  EXPECT_EQ(t.qn[0], home);  // the brake step from rest is rest
}

TEST(SupervisorLayers, TcpLayerBisectsTowardTheBrakeStep) {
  SafetyConfig sc = safety();
  sc.tcp_speed_max = 1e-4;  // m/s: any step from rest at the acceleration cap exceeds it
  Supervisor sup(sc);
  const JointVec home = default_home_q();
  ASSERT_EQ(sup.reset_arm(0, home, true), FaultReason::kNone);
  Supervisor::Tick t = sup.begin_tick();
  JointVec want = home;
  want[0] += 0.1;
  ASSERT_TRUE(sup.joint_layer(0, want, t));
  ASSERT_GT(t.res.tcp_speed[0], sc.tcp_speed_max);
  sup.tcp_layer(0, t);
  EXPECT_NE(t.fl[0] & kSupTcp, 0U);
  EXPECT_LE(t.res.tcp_speed[0], sc.tcp_speed_max);
  // Within the cap, the layer leaves the step alone.
  Supervisor sup2(safety());
  ASSERT_EQ(sup2.reset_arm(0, home, true), FaultReason::kNone);
  Supervisor::Tick t2 = sup2.begin_tick();
  ASSERT_TRUE(sup2.joint_layer(0, want, t2));
  const JointVec v = t2.v[0];
  sup2.tcp_layer(0, t2);
  EXPECT_EQ(t2.fl[0] & kSupTcp, 0U);
  EXPECT_EQ(t2.v[0], v);
}

TEST(SupervisorLayers, DistanceLayerBrakesEveryActiveArm) {
  SafetyConfig sc = safety();
  sc.min_distance = 10.0;  // m: any pose is too close
  Supervisor sup(sc);
  const JointVec home = default_home_q();
  (void)sup.reset_arm(0, home, true);  // unsafe by construction; the state is set anyway
  sup.deactivate_arm(1, home);
  Supervisor::Tick t = sup.begin_tick();
  ASSERT_TRUE(sup.joint_layer(0, home, t));
  EXPECT_FALSE(sup.joint_layer(1, home, t));
  sup.distance_layer(t);
  EXPECT_NE(t.fl[0] & kSupBrakeDistance, 0U);
  EXPECT_EQ(t.fl[1] & kSupBrakeDistance, 0U);  // inactive arms are not braked
  EXPECT_EQ(t.res.fault, FaultReason::kBrakeInsufficient);
  EXPECT_DOUBLE_EQ(t.res.min_distance, sup.arm_distance(t.pn[0], t.pn[1]));
}

TEST(SupervisorLayers, DistancePredictionFiresOnApproachNotAtRest) {
  // At home the closest pair is the two base columns, which do not move. Turn the left
  // arm's J1 toward the right arm: the J1 offset of the smallest distance, and a start
  // half-way there, where the moving links are the closest pair and J1 still closes in.
  const JointVec home = default_home_q();
  Supervisor probe(safety());
  probe.deactivate_arm(1, home);
  auto distance_at = [&](double offset) {
    JointVec q = home;
    q[0] += offset;
    probe.deactivate_arm(0, q);
    return probe.arm_distance(probe.points(0), probe.points(1));
  };
  const double d_home = distance_at(0.0);
  double best = 0.0;
  for (double o = -1.0; o <= 1.0; o += 0.02) {
    if (distance_at(o) < distance_at(best))
      best = o;
  }
  JointVec start = home;
  start[0] += 0.5 * best;
  const double d0 = distance_at(0.5 * best);
  ASSERT_LT(d0, d_home - 0.02) << "no J1 turn brings the moving links closest";
  const double sign = best > 0.0 ? 1.0 : -1.0;
  SafetyConfig sc = safety();
  sc.min_distance = d0 - 0.01;  // outside the hard limit, inside the soft band
  sc.distance_soft_margin = 0.05;
  Supervisor sup(sc);
  ASSERT_EQ(sup.reset_arm(0, start, true), FaultReason::kNone);
  ASSERT_EQ(sup.reset_arm(1, home, true), FaultReason::kNone);
  // Ticks 0-2 at rest in the band: no approach, no stop (ADR 0092: not even on the first
  // tick, before a previous distance exists). Then the left arm turns toward the right.
  JointVec want = start;
  bool fired = false;
  for (int tick = 0; tick < 40 && !fired; ++tick) {
    if (tick >= 3)
      want[0] += sign * 1e-5;
    Supervisor::Tick t = sup.begin_tick();
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      ASSERT_TRUE(sup.joint_layer(a, a == 0 ? want : home, t));
    }
    sup.distance_layer(t);
    ASSERT_EQ(t.fl[0] & kSupBrakeDistance, 0U) << "tick " << tick;
    sup.predict_layer(t);
    fired = t.res.stop_request;
    EXPECT_EQ((t.fl[0] & kSupPredictDistance) != 0U, fired) << "tick " << tick;
    EXPECT_TRUE(!fired || tick >= 3) << "stop at rest, tick " << tick;
    (void)sup.commit(tick, 0, t, nullptr);
  }
  EXPECT_TRUE(fired) << "the approach was not seen";
}

}  // namespace
}  // namespace c3::rt
