// Jog (issue 10 item 1, ADR 0099): JogStep's motion and the Controller's hold-to-run on the
// MockBus, in simulated time. Bounds are in ticks of the 100 us period.
#include "c3/rt/jog.hpp"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "c3/kin/fk.hpp"
#include "c3/kin/jacobian.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

using test_rig::events;
using test_rig::Rig;

constexpr int kRequestEveryTicks = 150;  // 15 ms, as c3-ctl --hold
constexpr int kStopWithinTicks = 1000;   // 100 ms: hold-to-run

JogStep make_step(const ControllerConfig& c = default_controller_config()) {
  SafetyConfig s = c.safety;
  s.period_s = 1e-4;
  return JogStep(c.safety.model, c.ik.dls,
                 jog_limits(c.jog, derive_caps(s), c.safety.model.limits));
}

// The speed is the cap's or a joint's jog speed, whichever binds first.
bool at_a_limit(const JogStep& step, const JointVec& q, const JointVec& qd) {
  bool joint = false;
  for (std::size_t j = 0; j < 6; ++j) {
    joint = joint || std::abs(std::abs(qd[j]) - step.limits().v[j]) < 1e-9;
  }
  return joint ||
         std::abs(step.tcp_speed(q, qd) - step.limits().tcp_speed * kJogTcpCapMargin) < 1e-9;
}

kin::Vec6 twist(const ControllerConfig& c, const JointVec& q, const JointVec& qd) {
  kin::Vec6 v;
  for (std::size_t j = 0; j < 6; ++j) {
    v[static_cast<Eigen::Index>(j)] = qd[j];
  }
  return kin::jacobian(c.safety.model, q) * v;
}

JogRequest request(std::uint8_t arm, JogFrame f, std::size_t axis, double value) {
  JogRequest r;
  r.arm = arm;
  r.frame = f;
  r.axis[axis] = value;
  return r;
}

TEST(JogStep, AJointJogMovesThatJointOnlyAndTheTcpCapHolds) {
  const ControllerConfig c = default_controller_config();
  const JogStep step = make_step(c);
  const JointVec home = default_home_q();
  // J3 at half speed: exactly that joint, at half its jog speed (the TCP stays slow).
  JointVec qd = step.desired(request(0, JogFrame::kJoint, 2, 0.5), home);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_NEAR(qd[j], j == 2 ? 0.5 * step.limits().v[2] : 0.0, 1e-12) << j;
  }
  // J1 at full speed swings the TCP (0.35 m from the axis) faster than 250 mm/s: scaled.
  qd = step.desired(request(0, JogFrame::kJoint, 0, 1.0), home);
  EXPECT_LT(qd[0], step.limits().v[0]);
  EXPECT_NEAR(step.tcp_speed(home, qd), kReducedSpeedMS * kJogTcpCapMargin, 1e-9);
  EXPECT_NEAR(qd[1], 0.0, 1e-12);
}

TEST(JogStep, CartesianJogsFollowTheirFrame) {
  const ControllerConfig c = default_controller_config();
  const JogStep step = make_step(c);
  const JointVec q = default_home_q();
  // Base +x at full speed: the TCP twist is along +x only, as fast as the TCP cap and the
  // joints' jog speeds allow (here a joint's binds first: 0.196 m/s).
  JointVec qd = step.desired(request(0, JogFrame::kBase, 0, 1.0), q);
  kin::Vec6 t = twist(c, q, qd);
  EXPECT_GT(t[0], 0.1);
  EXPECT_LE(t[0], kReducedSpeedMS);
  EXPECT_NEAR(t.tail<5>().norm(), 0.0, 1e-6 * t[0]);
  EXPECT_TRUE(at_a_limit(step, q, qd));
  // Tool +z at 0.4: along the TCP's own z axis, in the base frame, at 0.4 x 250 mm/s.
  qd = step.desired(request(0, JogFrame::kTool, 2, 0.4), q);
  t = twist(c, q, qd);
  const kin::Vec3 z = kin::fk_tcp(c.safety.model, q).R.col(2);
  EXPECT_NEAR((t.head<3>() - 0.4 * 0.25 * z).norm(), 0.0, 1e-6);
  EXPECT_NEAR(t.tail<3>().norm(), 0.0, 1e-6);
  // Rotation about base z, the TCP point still.
  qd = step.desired(request(0, JogFrame::kBase, 5, -1.0), q);
  t = twist(c, q, qd);
  EXPECT_LT(t[5], -0.1);
  EXPECT_GE(t[5], -c.jog.angular_speed - 1e-9);
  EXPECT_NEAR(t.head<5>().norm(), 0.0, 1e-6);
  // Every axis at once: the TCP cap scales the whole twist, the direction holds.
  JogRequest all;
  all.frame = JogFrame::kBase;
  all.axis = {1.0, 1.0, 1.0, 0.0, 0.0, 0.0};
  qd = step.desired(all, q);
  t = twist(c, q, qd);
  EXPECT_LE(t.head<3>().norm(), kReducedSpeedMS + 1e-9);
  EXPECT_NEAR(t[0], t[1], 1e-6);
  EXPECT_NEAR(t[0], t[2], 1e-6);
}

TEST(JogStep, BadRequestsAskForNothing) {
  const JogStep step = make_step();
  const JointVec q = default_home_q();
  for (const double bad : {1.5, -1.01, std::nan(""), static_cast<double>(INFINITY)}) {
    const JointVec qd = step.desired(request(0, JogFrame::kJoint, 1, bad), q);
    EXPECT_EQ(qd, JointVec{}) << bad;
  }
  JogRequest r = request(2, JogFrame::kJoint, 0, 0.5);  // no arm 2
  EXPECT_FALSE(valid(r));
  r = request(0, static_cast<JogFrame>(7), 0, 0.5);
  EXPECT_FALSE(valid(r));
}

TEST(JogStep, TheRampKeepsTheAccelerationAndTheDirection) {
  const JogStep step = make_step();
  const JointVec q = default_home_q();
  const JointVec want = step.desired(request(0, JogFrame::kBase, 0, 1.0), q);
  JointVec qd{};
  JointVec pos = q;
  for (int i = 0; i < 2000; ++i) {
    JointVec q2{};
    JointVec qd2{};
    step.advance(pos, qd, want, 1e-4, q2, qd2);
    double ratio = -1.0;
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_LE(std::abs(qd2[j] - qd[j]), step.limits().a[j] * 1e-4 * (1 + 1e-9));
      if (std::abs(want[j]) > 1e-6) {
        const double r = qd2[j] / want[j];
        if (ratio >= 0.0) {
          EXPECT_NEAR(r, ratio, 1e-9);  // one factor for all joints
        }
        ratio = r;
      }
    }
    pos = q2;
    qd = qd2;
  }
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_NEAR(qd[j], want[j], 1e-12);
  }
}

TEST(JogConfigCheck, TheStopBoundIsHeldAtLoad) {
  ControllerConfig c = default_controller_config();
  EXPECT_TRUE(c.validate().ok()) << c.validate().message();
  SafetyConfig s = c.safety;
  s.period_s = 1e-4;
  const JointCaps caps = derive_caps(s);
  const JogLimits l = jog_limits(c.jog, caps, c.safety.model.limits);
  EXPECT_LE(jog_stop_bound_s(c.jog, l, 1e-4), kJogStopWithinS);
  // The bound: timeout, three ticks, and the slowest joint's ramp from its jog speed.
  double ramp = 0.0;
  for (std::size_t j = 0; j < 6; ++j) {
    ramp = std::max(ramp, l.v[j] / l.a[j]);
  }
  EXPECT_NEAR(jog_stop_bound_s(c.jog, l, 1e-4), c.jog.timeout_s + 3e-4 + ramp, 1e-12);
  c.jog.timeout_s = 0.08;
  EXPECT_NE(c.validate().message().find("jog.timeout_ms"), std::string::npos);
  c = default_controller_config();
  c.jog.accel_fraction = 0.05;  // a slow ramp cannot stop in time either
  EXPECT_NE(c.validate().message().find("jog.timeout_ms"), std::string::npos);
}

// --- the Controller -------------------------------------------------------------------

void to_standby(Rig& r) {
  r.tick();
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
}

CommandOutcome jog_verdict_of(Rig& r, const JogRequest& req) {
  const std::uint64_t seq = r.ctl->jog(req);
  EXPECT_NE(seq, 0U);
  r.tick();
  CommandOutcome o;
  EXPECT_TRUE(r.ctl->jog_outcome(req.arm, seq, o));
  EXPECT_EQ(o.id, seq);
  return o;
}

// Holds `req` for `ticks` ticks (a request every 15 ms), checking every tick that only the
// jogged arm moves and that its TCP stays within the reduced speed. Returns the TCP path.
std::vector<kin::Vec3> hold(Rig& r, const JogRequest& req, int ticks) {
  const kin::ArmModel& m = r.cfg.safety.model;
  const std::size_t other = req.arm == 0 ? 1 : 0;
  const JointVec other_q = r.ctl->published().q_cmd[other];
  std::vector<kin::Vec3> path{kin::fk_tcp(m, r.ctl->published().q_cmd[req.arm]).t};
  for (int i = 0; i < ticks; ++i) {
    if (i % kRequestEveryTicks == 0) {
      EXPECT_NE(r.ctl->jog(req), 0U);
    }
    r.tick();
    EXPECT_EQ(r.ctl->state(), State::kStandby);
    EXPECT_EQ(r.ctl->published().q_cmd[other], other_q);
    path.push_back(kin::fk_tcp(m, r.ctl->published().q_cmd[req.arm]).t);
    const double v = (path.back() - path[path.size() - 2]).norm() / 1e-4;
    EXPECT_LE(v, kReducedSpeedMS * (1 + 1e-6)) << "tick " << i;
  }
  return path;
}

// Ticks after the last request until the arm's commanded joints stop changing.
int ticks_to_rest(Rig& r, std::size_t arm) {
  JointVec prev = r.ctl->published().q_cmd[arm];
  int still = 0;
  for (int i = 1; i <= 3 * kStopWithinTicks; ++i) {
    r.tick();
    const JointVec q = r.ctl->published().q_cmd[arm];
    still = q == prev ? still + 1 : 0;
    prev = q;
    if (still == 10 && r.ctl->status().arm_activity[arm] == ArmActivity::kHolding) {
      return i - 10;
    }
  }
  return -1;
}

TEST(Jog, AJointJogMovesOneJointAndStopsWithin100msOfTheLastRequest) {
  Rig r;
  to_standby(r);
  const JointVec q0 = r.ctl->published().q_cmd[0];
  const JogRequest req = request(0, JogFrame::kJoint, 2, 0.8);  // left J3
  ASSERT_TRUE(jog_verdict_of(r, req).accepted());
  EXPECT_EQ(r.ctl->status().arm_activity[0], ArmActivity::kJogging);
  EXPECT_TRUE(r.ctl->published().arm_moving[0]);  // the clutch must not capture it
  (void)hold(r, req, 5000);                       // 0.5 s
  const int last_request_tick = 5000 - (5000 - 1) % kRequestEveryTicks - 1;
  const int n = ticks_to_rest(r, 0);
  ASSERT_GE(n, 0);
  // From the last request: the ticks held after it, then the stop.
  EXPECT_LE(5000 - last_request_tick + n, kStopWithinTicks) << n;
  const JointVec q1 = r.ctl->published().q_cmd[0];
  for (std::size_t j = 0; j < 6; ++j) {
    if (j == 2) {
      EXPECT_GT(q1[j] - q0[j], 0.1);  // about 0.8 x 0.1 x Table 4.1 x 0.5 s
    } else {
      EXPECT_EQ(q1[j], q0[j]) << j;
    }
  }
  EXPECT_EQ(r.ctl->status().jogs, 1U);
  const std::vector<Event> stopped = events(r, EventKind::kJogStopped);
  ASSERT_EQ(stopped.size(), 1U);
  EXPECT_EQ(stopped[0].value, static_cast<double>(JogEnd::kReleased));
  EXPECT_FALSE(r.ctl->published().arm_moving[0]);
}

TEST(Jog, BaseAndToolJogsMoveTheTcpStraight) {
  Rig r;
  to_standby(r);
  const kin::ArmModel& m = r.cfg.safety.model;
  // Right arm, base -y at full speed for 0.3 s: a straight line along -y_B.
  std::vector<kin::Vec3> p = hold(r, request(1, JogFrame::kBase, 1, -1.0), 3000);
  ASSERT_GE(ticks_to_rest(r, 1), 0);
  kin::Vec3 d = kin::fk_tcp(m, r.ctl->published().q_cmd[1]).t - p.front();
  EXPECT_LT(d.y(), -0.04);
  EXPECT_LT(std::hypot(d.x(), d.z()), 0.01 * std::abs(d.y()));
  // Left arm, tool +z (the tool's approach axis) at half speed: along the TCP's z.
  const JointVec q0 = r.ctl->published().q_cmd[0];
  const kin::Pose t0 = kin::fk_tcp(m, q0);
  p = hold(r, request(0, JogFrame::kTool, 2, 0.5), 3000);
  ASSERT_GE(ticks_to_rest(r, 0), 0);
  const kin::Pose t1 = kin::fk_tcp(m, r.ctl->published().q_cmd[0]);
  d = t0.R.transpose() * (t1.t - t0.t);  // in the starting tool frame
  EXPECT_GT(d.z(), 0.02);
  EXPECT_LT(std::hypot(d.x(), d.y()), 0.01 * d.z());
  // The orientation held (a translation jog).
  EXPECT_LT(kin::rotation_log(t0.R.transpose() * t1.R).norm(), 1e-3);
}

TEST(Jog, RefusedOutsideStandbyAndForBusyOrUnpoweredArmsMovingNothing) {
  Rig r;
  r.tick();
  const JogRequest req = request(0, JogFrame::kJoint, 0, 0.5);
  // ServoOff.
  CommandOutcome o = jog_verdict_of(r, req);
  EXPECT_EQ(o.reason, CommandReason::kNotStandby);
  to_standby(r);
  const JointVec q0 = r.ctl->published().q_cmd[0];
  // A bad request is not queued at all.
  EXPECT_EQ(r.ctl->jog(request(0, JogFrame::kJoint, 0, 2.0)), 0U);
  // The right arm off (a partial servo-off): its jogs are refused, the left arm's are not.
  const CommandTicket off = r.ctl->submit(CommandKind::kServoOff, kArmRightBit);
  ASSERT_EQ(off.status, CommandStatus::kOk);
  for (int i = 0; i < 3000 && r.ctl->status().arm_activity[1] != ArmActivity::kOff; ++i) {
    r.tick();
  }
  ASSERT_EQ(r.ctl->status().arm_activity[1], ArmActivity::kOff);
  o = jog_verdict_of(r, request(1, JogFrame::kJoint, 0, 0.5));
  EXPECT_EQ(o.reason, CommandReason::kNoArm);
  // Fault: refused, nothing moves.
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  o = jog_verdict_of(r, req);
  EXPECT_EQ(o.reason, CommandReason::kInFault);
  for (int i = 0; i < 100; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->published().q_cmd[0], q0);
  EXPECT_EQ(r.ctl->status().jogs, 0U);
}

TEST(Jog, AMoveHomeOrAJogMakesTheOtherBusy) {
  Rig r;
  to_standby(r);
  const JogRequest req = request(0, JogFrame::kJoint, 3, 1.0);
  ASSERT_TRUE(jog_verdict_of(r, req).accepted());
  // While it jogs, a move-home of that arm is refused (busy), the jog goes on.
  const MoveRequest mh = r.ctl->move_home(kArmLeftBit);
  if (mh.reason == CommandReason::kNone) {
    CommandOutcome o;
    for (int i = 0; i < 3 && !r.ctl->outcome(mh.ticket.id, o); ++i) {
      r.tick();
    }
    EXPECT_EQ(o.reason, CommandReason::kBusy);
  } else {
    EXPECT_NE(mh.reason, CommandReason::kNone);
  }
  ASSERT_GE(ticks_to_rest(r, 0), 0);
  // Home from there, then a jog during the move-home is refused.
  const MoveRequest back = r.ctl->move_home(kArmLeftBit);
  ASSERT_EQ(back.reason, CommandReason::kNone) << to_string(back.reason);
  r.tick();
  r.tick();
  ASSERT_TRUE(r.ctl->published().arm_moving[0]);
  EXPECT_EQ(jog_verdict_of(r, req).reason, CommandReason::kBusy);
}

TEST(Jog, AServoOffDuringAJogStopsTheArmFirst) {
  Rig r;
  to_standby(r);
  const JogRequest req = request(0, JogFrame::kJoint, 0, 0.5);
  (void)hold(r, req, 1000);
  ASSERT_EQ(r.ctl->servo_off(), CommandStatus::kOk);
  int n = 0;
  while (r.ctl->state() != State::kServoOff && n < 3 * kStopWithinTicks) {
    if (n % kRequestEveryTicks == 0) {
      (void)r.ctl->jog(req);  // the operator still holds the button: refused now
    }
    r.tick();
    ++n;
  }
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
  EXPECT_LE(n, kStopWithinTicks + 200);  // the stop, then the drives off
  const std::vector<Event> stopped = events(r, EventKind::kJogStopped);
  ASSERT_GE(stopped.size(), 1U);
  EXPECT_EQ(stopped[0].value, static_cast<double>(JogEnd::kServoOff));
}

TEST(Jog, AServoOffDuringTheReleaseRampTakesTheStoppingProfile) {
  Rig r;
  to_standby(r);
  (void)hold(r, request(0, JogFrame::kJoint, 1, 1.0), 1000);
  // The requests stopped: the release ramp begins once jog.timeout_ms have passed.
  std::vector<Event> stopped;
  for (int i = 0; i < 1000 && stopped.empty(); ++i) {
    r.tick();
    stopped = events(r, EventKind::kJogStopped);
  }
  ASSERT_EQ(stopped.size(), 1U);
  EXPECT_EQ(stopped[0].value, static_cast<double>(JogEnd::kReleased));
  ASSERT_EQ(r.ctl->status().arm_activity[0], ArmActivity::kJogging);  // ramping down
  ASSERT_EQ(r.ctl->servo_off(), CommandStatus::kOk);
  r.tick();
  stopped = events(r, EventKind::kJogStopped);
  ASSERT_EQ(stopped.size(), 1U);
  EXPECT_EQ(stopped[0].value, static_cast<double>(JogEnd::kServoOff));
  EXPECT_GE(r.ticks_until(State::kServoOff, 3 * kStopWithinTicks), 0);  // stopped, then off
}

}  // namespace
}  // namespace c3::rt
