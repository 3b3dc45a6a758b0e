// Move-home (issue 10 item 1, ADR 0096): Controller::move_home on the MockBus and the
// SimBus, in simulated time. Bounds are in ticks of the 100 us period.
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "c3/rt/supervisor.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

using test_rig::Hands;
using test_rig::Rig;

constexpr double kDeg = std::numbers::pi / 180.0;

// Both arms far from home, turned the same way (J1 +30 deg turns the left arm toward the
// right one and the right arm away from it), clear of every limit and margin (asserted),
// the TCPs 0.21 m from home: the clutch cannot engage.
std::array<JointVec, kin::kArms> far_pose() {
  const JointVec q{30 * kDeg, 15 * kDeg, -20 * kDeg, 40 * kDeg, 50 * kDeg, -30 * kDeg};
  return {q, q};
}

std::array<double, kin::kJoints> all(const std::array<JointVec, kin::kArms>& q) {
  std::array<double, kin::kJoints> o{};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      o[kin::joint_index(static_cast<kin::Arm>(a), j)] = q[a][j];
    }
  }
  return o;
}

// A Rig on the MockBus standing at `start`, powered (Standby).
void to_standby_at(Rig& r, const std::array<JointVec, kin::kArms>& start) {
  r.mock->set_positions(all(start));
  r.tick();
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
}

CommandOutcome verdict(Rig& r, std::uint64_t id) {
  CommandOutcome o;
  for (int i = 0; i < 3 && !r.ctl->outcome(id, o); ++i) {
    r.tick();
  }
  return o;
}

int count_events(Rig& r, EventKind k, std::vector<Event>* out = nullptr) {
  int n = 0;
  Event e;
  while (r.ctl->rt_events().try_pop(e)) {
    if (e.kind == k) {
      ++n;
      if (out != nullptr) {
        out->push_back(e);
      }
    }
  }
  return n;
}

TEST(MoveHome, FarPoseIsSafeButCannotEngage) {
  const Supervisor sup(default_controller_config().safety);
  const std::array<JointVec, kin::kArms> rest{};
  const PoseCheck pc = sup.pose_check(far_pose(), rest, true);
  EXPECT_TRUE(pc.ok()) << to_string(pc.issue) << " arm " << int{pc.arm};
  Rig r;
  to_standby_at(r, far_pose());
  Hands h;
  EXPECT_EQ(r.ticks_until(State::kTeleop, 3000, &h), -1);  // the clutch cannot capture
}

TEST(MoveHome, BothArmsArriveTogetherAtReducedSpeedThenEngage) {
  Rig r;
  to_standby_at(r, far_pose());
  const MoveRequest req = r.ctl->move_home(kArmsBoth);
  ASSERT_EQ(req.reason, CommandReason::kNone) << to_string(req.reason);
  ASSERT_EQ(req.ticket.status, CommandStatus::kOk);
  ASSERT_GT(req.duration_s, 0.1);
  const CommandOutcome o = verdict(r, req.ticket.id);
  ASSERT_TRUE(o.accepted()) << to_string(o.reason);
  EXPECT_TRUE(r.ctl->published().arm_moving[0]);
  EXPECT_EQ(r.ctl->status().arm_activity[0], ArmActivity::kHoming);
  EXPECT_EQ(r.ctl->status().arm_activity[1], ArmActivity::kHoming);
  const HomeConfig& hc = r.cfg.home;
  const kin::ArmModel& m = r.cfg.safety.model;
  const auto ticks = static_cast<int>(std::ceil(req.duration_s / 1e-4));
  std::array<JointVec, kin::kArms> prev{r.ctl->status().q_cmd};
  std::array<JointVec, kin::kArms> last_far{};  // tick each joint was last > 1e-6 from home
  double v_max_seen = 0.0;
  int n = 0;
  while (r.ctl->published().arm_moving[0] || r.ctl->published().arm_moving[1]) {
    ASSERT_LT(n, ticks + 5) << "the move outlasts its plan";
    r.tick();
    ++n;
    ASSERT_EQ(r.ctl->state(), State::kStandby);
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      const JointVec q = r.ctl->published().q_cmd[a];
      for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
        const double v = std::fabs(q[j] - prev[a][j]) / 1e-4;
        EXPECT_LE(v, hc.speed_fraction * m.limits.qd_max[j] * (1 + 1e-6) + 1e-9);
        v_max_seen = std::max(v_max_seen, v / m.limits.qd_max[j]);
        if (std::fabs(q[j] - hc.q[a][j]) > 1e-6) {
          last_far[a][j] = n;
        }
      }
      prev[a] = q;
    }
  }
  EXPECT_GE(n, ticks - 1);
  EXPECT_GT(v_max_seen, 0.5 * hc.speed_fraction);  // it does use the reduced speed
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      EXPECT_EQ(r.ctl->status().q_cmd[a][j], hc.q[a][j]);
      // Every joint moved, and all arrive within 2 % of the move of each other.
      EXPECT_NEAR(last_far[a][j], n, 0.02 * n + 2) << "arm " << a << " joint " << j;
    }
  }
  // The supervisor had nothing to correct.
  for (const auto& arm : r.ctl->status().interventions) {
    for (std::uint64_t c : arm) {
      EXPECT_EQ(c, 0U);
    }
  }
  EXPECT_EQ(r.ctl->status().homes_done, 2U);
  EXPECT_EQ(r.ctl->status().arm_activity[0], ArmActivity::kHolding);
  EXPECT_EQ(count_events(r, EventKind::kHomeDone), 2);
  Hands h;
  EXPECT_GE(r.ticks_until(State::kTeleop, 3000, &h), 0);
}

TEST(MoveHome, OneArmMovesAndTheOtherStays) {
  Rig r;
  to_standby_at(r, far_pose());
  const MoveRequest req = r.ctl->move_home(kArmRightBit);
  ASSERT_EQ(req.reason, CommandReason::kNone);
  ASSERT_TRUE(verdict(r, req.ticket.id).accepted());
  const int ticks = static_cast<int>(std::ceil(req.duration_s / 1e-4)) + 5;
  for (int i = 0; i < ticks; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->status().q_cmd[0], far_pose()[0]);
  EXPECT_EQ(r.ctl->status().q_cmd[1], r.cfg.home.q[1]);
  EXPECT_FALSE(r.ctl->published().arm_moving[1]);
}

TEST(MoveHome, RefusedOutsideStandbyWhileMovingAndForNoArmMovingNothing) {
  Rig r;
  r.mock->set_positions(all(far_pose()));
  r.tick();
  // ServoOff.
  EXPECT_EQ(r.ctl->move_home(kArmsBoth).reason, CommandReason::kNotStandby);
  // No arm, or an unknown bit.
  EXPECT_EQ(r.ctl->move_home(0).reason, CommandReason::kNoArm);
  EXPECT_EQ(r.ctl->move_home(0x4).reason, CommandReason::kNoArm);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  // Busy: a second move while the first runs.
  const MoveRequest first = r.ctl->move_home(kArmLeftBit);
  ASSERT_TRUE(verdict(r, first.ticket.id).accepted());
  r.tick();
  EXPECT_EQ(r.ctl->move_home(kArmLeftBit).reason, CommandReason::kBusy);
  // Fault: e-stop in the move; it stops there and a move-home is refused.
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  EXPECT_FALSE(r.ctl->published().arm_moving[0]);
  EXPECT_EQ(r.ctl->move_home(kArmsBoth).reason, CommandReason::kInFault);
  // A queued kMoveHome without a plan (pushed by hand) is refused by the RT task too.
  ASSERT_EQ(r.ctl->reset(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kServoOff, 100), 0);
  const CommandTicket bare = r.ctl->submit(CommandKind::kMoveHome);
  EXPECT_EQ(verdict(r, bare.id).reason, CommandReason::kNotStandby);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  const JointVec q0 = r.ctl->status().q_cmd[1];
  const CommandTicket bare2 = r.ctl->submit(CommandKind::kMoveHome);
  EXPECT_EQ(verdict(r, bare2.id).reason, CommandReason::kInvalid);
  for (int i = 0; i < 100; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->status().q_cmd[1], q0);
  // Teleop.
  Rig t;
  t.to_teleop();
  EXPECT_EQ(t.ctl->move_home(kArmsBoth).reason, CommandReason::kNotStandby);
}

TEST(MoveHome, ADisabledArmIsRefused) {
  ControllerConfig c = default_controller_config();
  c.arm_enabled = {true, false};
  Rig r(false, c);
  to_standby_at(r, far_pose());
  EXPECT_EQ(r.ctl->move_home(kArmRightBit).reason, CommandReason::kNoArm);
  EXPECT_EQ(r.ctl->move_home(kArmsBoth).reason, CommandReason::kNoArm);
  EXPECT_EQ(r.ctl->move_home(kArmLeftBit).reason, CommandReason::kNone);
}

TEST(MoveHome, APathThroughAZoneIsRefusedBeforeItStarts) {
  // A small zone in (q1, q2) on the left arm's straight joint-space path, halfway home.
  ControllerConfig c = default_controller_config();
  const JointVec from = far_pose()[0];
  const JointVec to = c.home.q[0];
  const double q1 = 0.5 * (from[0] + to[0]);
  const double q2 = 0.5 * (from[1] + to[1]);
  Zone z;
  z.plane = ZonePlane::kQ1Q2;
  const double h = 2 * kDeg;
  (void)z.vertices.push_back({q1 - h, q2 - h});
  (void)z.vertices.push_back({q1 + h, q2 - h});
  (void)z.vertices.push_back({q1 + h, q2 + h});
  (void)z.vertices.push_back({q1 - h, q2 + h});
  ASSERT_TRUE(c.safety.zones[0].push_back(z));
  ASSERT_TRUE(c.validate().ok());
  Rig r(false, c);
  to_standby_at(r, far_pose());
  const MoveRequest req = r.ctl->move_home(kArmsBoth);
  EXPECT_EQ(req.reason, CommandReason::kPathBlocked);
  EXPECT_EQ(req.blocked.issue, PoseIssue::kZone);
  EXPECT_EQ(req.blocked.arm, 0);
  EXPECT_GT(req.blocked_at, 0.0);
  EXPECT_LT(req.blocked_at, 0.5);
  EXPECT_EQ(req.ticket.id, 0U);  // nothing queued
  for (int i = 0; i < 200; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->status().q_cmd[0], far_pose()[0]);
  EXPECT_EQ(r.ctl->status().q_cmd[1], far_pose()[1]);
  // The right arm alone has a clear path.
  EXPECT_EQ(r.ctl->move_home(kArmRightBit).reason, CommandReason::kNone);
}

TEST(MoveHome, ServoOffInTheMoveStopsItThenPowersOff) {
  Rig r;
  to_standby_at(r, far_pose());
  const MoveRequest req = r.ctl->move_home(kArmsBoth);
  ASSERT_TRUE(verdict(r, req.ticket.id).accepted());
  for (int i = 0; i < 2000; ++i) {  // 0.2 s into the move: moving
    r.tick();
  }
  ASSERT_TRUE(r.ctl->published().arm_moving[0]);
  ASSERT_EQ(r.ctl->servo_off(), CommandStatus::kOk);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kStandby);  // stopping first, powered
  // The controlled stop (Stopping profile) takes well under 0.5 s from reduced speed.
  const int t = r.ticks_until(State::kServoOff, 5000);
  ASSERT_GE(t, 1);
  EXPECT_EQ(r.ctl->status().homes_aborted, 2U);
  std::vector<Event> ab;
  EXPECT_EQ(count_events(r, EventKind::kHomeAborted, &ab), 2);
  for (const Event& e : ab) {
    EXPECT_EQ(e.value, static_cast<double>(HomeAbort::kServoOff));
  }
}

TEST(MoveHome, FollowsThePlantOnTheSimBus) {
  // The SimBus plant, standing far from home: no following error, no feedback fault.
  hal::SimBusConfig sc;
  sc.initial_q = all(far_pose());
  sc.enable_delay_s = 0.002;
  hal::SimBus bus(sc);
  ASSERT_EQ(bus.open(), hal::BusStatus::kOk);
  const ControllerConfig c = default_controller_config();
  auto owned = std::make_unique<Controller>(c, bus);  // too large for the stack
  Controller& ctl = *owned;
  std::int64_t now = 1'000'000'000;
  auto tick = [&] {
    {
      c3::test::NoAllocGuard g;
      ctl.rt_step(now);
    }
    now += c.period_ns;
  };
  tick();
  ASSERT_EQ(ctl.servo_on(), CommandStatus::kOk);
  for (int i = 0; i < 1000 && ctl.state() != State::kStandby; ++i) {
    tick();
  }
  ASSERT_EQ(ctl.state(), State::kStandby);
  const MoveRequest req = ctl.move_home(kArmsBoth);
  ASSERT_EQ(req.reason, CommandReason::kNone);
  const auto ticks = static_cast<int>(std::ceil(req.duration_s / 1e-4)) + 2000;
  for (int i = 0; i < ticks; ++i) {
    tick();
  }
  ASSERT_EQ(ctl.state(), State::kStandby) << to_string(ctl.last_fault());
  EXPECT_EQ(ctl.status().homes_done, 2U);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      EXPECT_NEAR(ctl.status().q_act[a][j], c.home.q[a][j], 1e-3);
    }
  }
}

TEST(HomeConfig, AnUnsafeOrUnreachableHomeIsRefusedByKey) {
  ControllerConfig c = default_controller_config();
  ASSERT_TRUE(c.validate().ok()) << c.validate().message();
  c.home.q[0][2] = c.safety.model.limits.q_max[2];  // on its range end: inside the margin
  ConfigError e = c.validate();
  EXPECT_EQ(e.key, "home.left_deg");
  c = default_controller_config();
  c.home.q[1] = far_pose()[1];  // safe, but the TCP is far from the safe box
  e = c.validate();
  EXPECT_EQ(e.key, "home.right_deg");
  EXPECT_NE(e.reason.find("safe box"), std::string::npos);
  c.arm_enabled = {true, false};  // a disabled arm's home is not checked against its box
  EXPECT_TRUE(c.validate().ok());
  c = default_controller_config();
  c.home.speed_fraction = 0.3;  // above ISO 10218-1's reduced speed
  EXPECT_EQ(c.validate().key, "home.speed_fraction");
}

}  // namespace
}  // namespace c3::rt
