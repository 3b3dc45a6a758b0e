// Per-arm servo-on / servo-off (issue 10 item 1): one arm teleoperates while the other is
// off, an arm joins or leaves a running session. MockBus, simulated time; bounds in ticks.
#include <gtest/gtest.h>

#include "rig.hpp"

namespace c3::rt {
namespace {

using test_rig::Hands;
using test_rig::Rig;

CommandOutcome decide(Rig& r, CommandKind k, std::uint8_t arms) {
  return test_rig::decided(r, k, arms);
}

TEST(PerArmServo, TheLeftArmAloneIsPoweredAndTeleoperates) {
  Rig r;
  ASSERT_TRUE(decide(r, CommandKind::kServoOn, kArmLeftBit).accepted());
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  ControllerStatus s = r.ctl->status();
  EXPECT_EQ(s.power[0], hal::PowerState::kOn);
  EXPECT_EQ(s.power[1], hal::PowerState::kOff);
  EXPECT_TRUE(s.arm_servo[0]);
  EXPECT_FALSE(s.arm_servo[1]);
  EXPECT_EQ(s.arm_activity[0], ArmActivity::kHolding);
  EXPECT_EQ(s.arm_activity[1], ArmActivity::kOff);
  EXPECT_TRUE(r.ctl->published().arm_active[0]);
  EXPECT_FALSE(r.ctl->published().arm_active[1]);
  Hands h;
  ASSERT_GE(r.ticks_until(State::kTeleop, 2000, &h), 0);
  r.run_ms(200, &h);
  EXPECT_EQ(r.ctl->state(), State::kTeleop);
  s = r.ctl->status();
  EXPECT_TRUE(s.arm_following[0]);
  EXPECT_FALSE(s.arm_following[1]);
  EXPECT_EQ(s.arm_activity[0], ArmActivity::kFollowing);
  EXPECT_STREQ(to_string(s.arm_activity[1]), "off");
  EXPECT_FALSE(r.ctl->last_setpoints().active[1]);
  EXPECT_EQ(s.power[1], hal::PowerState::kOff);
}

TEST(PerArmServo, TheRightArmJoinsWhileTheLeftTeleoperates) {
  Rig r;
  ASSERT_TRUE(decide(r, CommandKind::kServoOn, kArmLeftBit).accepted());
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  Hands h;
  ASSERT_GE(r.ticks_until(State::kTeleop, 2000, &h), 0);
  r.run_ms(100, &h);
  ASSERT_TRUE(r.ctl->status().arm_following[0]);
  const CommandTicket t = r.ctl->submit(CommandKind::kServoOn, kArmRightBit);
  // The MockBus powers a drive at once: active within a few ticks, the left arm following
  // all along, the state Teleop all along.
  int joined = -1;
  for (int i = 0; i < 3000; ++i) {
    if (r.now >= r.next_frame_ns) {
      r.deliver(h);
      r.next_frame_ns = r.now + 10'000'000;
    }
    r.tick();
    ASSERT_EQ(r.ctl->state(), State::kTeleop) << "tick " << i;
    ASSERT_TRUE(r.ctl->published().arm_following[0]) << "tick " << i;
    if (joined < 0 && r.ctl->published().arm_active[1]) {
      joined = i;
    }
    if (r.ctl->published().arm_following[1]) {
      break;
    }
  }
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->outcome(t.id, o));
  EXPECT_TRUE(o.accepted());
  EXPECT_GE(joined, 0);
  EXPECT_LE(joined, 5);
  EXPECT_TRUE(r.ctl->published().arm_following[1]);  // its own clutch captured
  EXPECT_EQ(r.ctl->status().power[1], hal::PowerState::kOn);
}

TEST(PerArmServo, TheLeftArmLeavesAndTheRightGoesOn) {
  Rig r;
  r.to_teleop();
  Hands h;
  r.run_ms(100, &h);
  ASSERT_TRUE(decide(r, CommandKind::kServoOff, kArmLeftBit).accepted());
  EXPECT_EQ(r.ctl->status().arm_activity[0], ArmActivity::kLeaving);
  EXPECT_EQ(r.ctl->status().arm_activity[1], ArmActivity::kFollowing);
  int off = -1;
  for (int i = 0; i < 5000 && off < 0; ++i) {
    if (r.now >= r.next_frame_ns) {
      r.deliver(h);
      r.next_frame_ns = r.now + 10'000'000;
    }
    r.tick();
    ASSERT_EQ(r.ctl->state(), State::kTeleop);
    ASSERT_TRUE(r.ctl->published().arm_following[1]);
    if (r.ctl->status().power[0] == hal::PowerState::kOff) {
      off = i;
    }
  }
  // A controlled stop from a still hand: well inside 0.5 s.
  ASSERT_GE(off, 0);
  r.run_ms(3, &h);  // the status is refreshed every 10 ticks
  EXPECT_FALSE(r.ctl->status().arm_servo[0]);
  EXPECT_EQ(r.ctl->status().arm_activity[0], ArmActivity::kOff);
  EXPECT_FALSE(r.ctl->published().arm_active[0]);
  EXPECT_FALSE(r.ctl->last_setpoints().active[0]);
  // The last arm off: the whole session stops and powers off.
  ASSERT_TRUE(decide(r, CommandKind::kServoOff, kArmRightBit).accepted());
  EXPECT_GE(r.ticks_until(State::kServoOff, 5000, &h), 0);
  r.run_ms(3, nullptr);  // the status is refreshed every 10 ticks
  EXPECT_EQ(r.ctl->status().power[1], hal::PowerState::kOff);
}

TEST(PerArmServo, RefusalsSayWhyAndChangeNothing) {
  Rig r;
  EXPECT_EQ(decide(r, CommandKind::kServoOff, kArmLeftBit).reason, CommandReason::kAlreadyOff);
  ASSERT_TRUE(decide(r, CommandKind::kServoOn, kArmLeftBit).accepted());
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  EXPECT_EQ(decide(r, CommandKind::kServoOn, kArmLeftBit).reason, CommandReason::kAlreadyOn);
  EXPECT_EQ(decide(r, CommandKind::kServoOff, kArmRightBit).reason, CommandReason::kAlreadyOff);
  EXPECT_EQ(r.ctl->status().power[1], hal::PowerState::kOff);
  // Move-home of an arm that is off.
  EXPECT_EQ(r.ctl->move_home(kArmRightBit).reason, CommandReason::kNoArm);

  ControllerConfig c = default_controller_config();
  c.arm_enabled = {true, false};
  Rig one(false, c);
  EXPECT_EQ(decide(one, CommandKind::kServoOn, kArmRightBit).reason, CommandReason::kNoArm);
  ASSERT_TRUE(decide(one, CommandKind::kServoOn, kArmsBoth).accepted());  // the enabled one
  ASSERT_GE(one.ticks_until(State::kStandby, 1000), 0);
  EXPECT_EQ(one.ctl->status().power[1], hal::PowerState::kOff);
}

TEST(PerArmServo, EstopTakesEveryArmWhateverTheServoSet) {
  Rig r;
  ASSERT_TRUE(decide(r, CommandKind::kServoOn, kArmLeftBit).accepted());
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  const CommandTicket t = r.ctl->submit(CommandKind::kServoOn, kArmRightBit);
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->outcome(t.id, o));  // taken in the same tick, before the Fault entry
  r.run_ms(3, nullptr);                  // the status is refreshed every 10 ticks
  const ControllerStatus st = r.ctl->status();
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    EXPECT_FALSE(st.arm_servo[a]);
    EXPECT_NE(st.power[a], hal::PowerState::kOn) << "arm " << a;
    EXPECT_FALSE(r.ctl->published().arm_active[a]);
  }
}

}  // namespace
}  // namespace c3::rt
