// The gripper's pure stages (issue 10 item 3, ADR 0101): the decider's hysteresis and dwell,
// the hands that drive each arm, the RT side's command rules and valve bits, the grip
// verdict, and the config checks.
#include <cstdint>
#include <random>

#include <gtest/gtest.h>

#include "c3/rt/controller.hpp"
#include "c3/rt/controller_stages.hpp"
#include "c3/rt/gripper.hpp"

namespace c3::rt {
namespace {

constexpr std::int64_t kMs = 1'000'000;

GripperConfig on() {
  GripperConfig c;
  c.enabled = true;
  return c;  // close >= 0.8, open <= 0.3, dwell 100 ms, valves on bits 3 and 4
}

TEST(GripDecider, ALevelCountsOnlyAfterItHeldForTheDwell) {
  GripDecider d(on());
  EXPECT_EQ(d.update(0.9, 0), GripLevel::kUnknown);
  EXPECT_EQ(d.update(0.9, 99 * kMs), GripLevel::kUnknown);
  EXPECT_EQ(d.update(0.9, 100 * kMs), GripLevel::kClosed);
  // Opening: the same dwell, from the first open sample.
  EXPECT_EQ(d.update(0.1, 200 * kMs), GripLevel::kClosed);
  EXPECT_EQ(d.update(0.1, 299 * kMs), GripLevel::kClosed);
  EXPECT_EQ(d.update(0.1, 300 * kMs), GripLevel::kOpen);
}

TEST(GripDecider, TheBandBetweenTheThresholdsHoldsAndBreaksTheDwell) {
  GripDecider d(on());
  (void)d.update(0.0, 0);
  ASSERT_EQ(d.update(0.0, 100 * kMs), GripLevel::kOpen);
  // A hand hovering mid-band never changes it.
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(d.update(0.55, (200 + i * 10) * kMs), GripLevel::kOpen);
  }
  // A fist shorter than the dwell, interrupted by the band, restarts: no change.
  EXPECT_EQ(d.update(0.95, 2000 * kMs), GripLevel::kOpen);
  EXPECT_EQ(d.update(0.95, 2090 * kMs), GripLevel::kOpen);
  EXPECT_EQ(d.update(0.7, 2095 * kMs), GripLevel::kOpen);
  EXPECT_EQ(d.update(0.95, 2100 * kMs), GripLevel::kOpen);  // 5 ms into a new dwell
  EXPECT_EQ(d.update(0.95, 2199 * kMs), GripLevel::kOpen);
  EXPECT_EQ(d.update(0.95, 2200 * kMs), GripLevel::kClosed);
}

// Tracker noise cannot chatter the valve: a strength wandering across a threshold with
// noise changes the level at most once per dwell, and noise inside the band never.
TEST(GripDecider, NoiseAcrossAThresholdChangesItAtMostOncePerDwell) {
  std::mt19937 rng(7);
  for (const double centre : {0.8, 0.3, 0.55}) {
    SCOPED_TRACE(centre);
    GripDecider d(on());
    std::normal_distribution<double> noise(centre, centre == 0.55 ? 0.08 : 0.2);
    GripLevel last = GripLevel::kUnknown;
    int changes = 0;
    const int frames = 10'000;  // 8.3 ms frames: 83 s
    for (int i = 0; i < frames; ++i) {
      const GripLevel g = d.update(noise(rng), static_cast<std::int64_t>(i) * 8'333'333);
      changes += g != last && last != GripLevel::kUnknown ? 1 : 0;
      last = g;
    }
    const double span_s = frames * 8.333e-3;
    EXPECT_LE(changes, static_cast<int>(span_s / on().dwell_s));
    if (centre == 0.55) {
      EXPECT_EQ(changes, 0) << "inside the band (4 sigma from each threshold)";
    }
  }
}

TEST(GripDecider, ANonFiniteStrengthChangesNothingAndAResetForgets) {
  GripDecider d(on());
  (void)d.update(1.0, 0);
  ASSERT_EQ(d.update(1.0, 100 * kMs), GripLevel::kClosed);
  EXPECT_EQ(d.update(std::numeric_limits<double>::quiet_NaN(), 200 * kMs), GripLevel::kClosed);
  d.reset();
  EXPECT_EQ(d.level(), GripLevel::kUnknown);
  GripperConfig z = on();
  z.dwell_s = 0.0;  // no dwell: the first sample past a threshold counts
  GripDecider now(z);
  EXPECT_EQ(now.update(0.85, 0), GripLevel::kClosed);
}

comms::HandFrame frame(std::int64_t t, float left_grab, float right_grab) {
  comms::HandFrame f;
  f.timestamp_ns = t;
  for (std::size_t h = 0; h < kin::kHands; ++h) {
    f.hands[h].present = true;
    f.hands[h].tracking_id = static_cast<std::int32_t>(h) + 1;
    f.hands[h].confidence = 1.0F;
    f.hands[h].acquisition = 1;
  }
  f.hands[0].grab_strength = left_grab;
  f.hands[1].grab_strength = right_grab;
  return f;
}

TEST(GripHands, EachArmFollowsTheHandThatDrivesItInMirrorAndDirectMode) {
  GripHands mirror(on(), kin::MapMode::kMirror, 0.0F);
  GripHands direct(on(), kin::MapMode::kDirect, 0.0F);
  for (std::int64_t t = 0; t <= 100 * kMs; t += 10 * kMs) {
    const comms::HandFrame f = frame(t, /*left hand*/ 1.0F, /*right hand*/ 0.0F);
    const auto m = mirror.update(f);
    const auto d = direct.update(f);
    if (t == 100 * kMs) {
      // Mirror: the right hand drives the left arm.
      EXPECT_EQ(m[0], GripLevel::kOpen);
      EXPECT_EQ(m[1], GripLevel::kClosed);
      EXPECT_EQ(d[0], GripLevel::kClosed);
      EXPECT_EQ(d[1], GripLevel::kOpen);
    }
  }
}

TEST(GripHands, ALostHandOrANewTrackForgetsAndPinchCanDriveIt) {
  GripHands g(on(), kin::MapMode::kDirect, 0.5F);
  for (std::int64_t t = 0; t <= 100 * kMs; t += 10 * kMs) {
    (void)g.update(frame(t, 1.0F, 1.0F));
  }
  comms::HandFrame f = frame(110 * kMs, 1.0F, 1.0F);
  ASSERT_EQ(g.update(f)[0], GripLevel::kClosed);
  f.hands[0].confidence = 0.2F;  // below min_confidence: as good as absent
  f.hands[1].tracking_id = 9;    // a new track on the right
  const auto lv = g.update(f);
  EXPECT_EQ(lv[0], GripLevel::kUnknown);
  EXPECT_EQ(lv[1], GripLevel::kUnknown) << "a new track starts its own dwell";
  // Off: no opinion, whatever the hands do.
  GripHands off(GripperConfig{}, kin::MapMode::kDirect, 0.0F);
  EXPECT_EQ(off.update(frame(0, 1.0F, 1.0F))[0], GripLevel::kUnknown);
  // Pinch drives it when configured; grab is then ignored.
  GripperConfig pc = on();
  pc.input = GripInput::kPinch;
  pc.dwell_s = 0.0;
  GripHands pinch(pc, kin::MapMode::kDirect, 0.0F);
  comms::HandFrame p = frame(0, 1.0F, 0.0F);
  p.hands[1].pinch_strength = 0.9F;
  const auto pl = pinch.update(p);
  EXPECT_EQ(pl[0], GripLevel::kOpen);  // a fist, but no pinch
  EXPECT_EQ(pl[1], GripLevel::kClosed);
}

TEST(Grippers, TheHandAppliesOnItsChangesAndACommandStandsUntilTheNext) {
  Grippers g(on());
  EXPECT_FALSE(g.follow_hand(0, GripLevel::kClosed)) << "the first level is the baseline";
  EXPECT_FALSE(g.view(0).closed);
  EXPECT_FALSE(g.follow_hand(0, GripLevel::kOpen));  // opened: already open
  EXPECT_TRUE(g.follow_hand(0, GripLevel::kClosed));
  EXPECT_TRUE(g.view(0).closed);
  EXPECT_EQ(g.view(0).source, GripSource::kHand);
  EXPECT_EQ(g.valves(), 1U << 3);
  EXPECT_EQ(g.close_commands()[0], true);
  // The operator opens it from c3-ctl while the fist is still held: it stays open.
  EXPECT_TRUE(g.command(0, false));
  EXPECT_FALSE(g.follow_hand(0, GripLevel::kClosed));
  EXPECT_FALSE(g.view(0).closed);
  EXPECT_EQ(g.view(0).source, GripSource::kCommand);
  // The hand opens and closes again: the hand has it back.
  EXPECT_FALSE(g.follow_hand(0, GripLevel::kOpen));  // already open: no change
  EXPECT_TRUE(g.follow_hand(0, GripLevel::kClosed));
  EXPECT_EQ(g.view(0).closes, 2U);
  EXPECT_EQ(g.view(0).opens, 1U);
  // Unknown levels never act; an arm that stops following re-applies its hand's level.
  EXPECT_FALSE(g.follow_hand(1, GripLevel::kUnknown));
  // A re-clutch: the hand's level there is a new baseline, whatever it is.
  g.not_following(0);
  EXPECT_FALSE(g.follow_hand(0, GripLevel::kOpen)) << "an open hand at the clutch drops nothing";
  EXPECT_TRUE(g.view(0).closed);
  EXPECT_EQ(g.valves(), 1U << 3);
  EXPECT_TRUE(g.command(1, true));
  EXPECT_EQ(g.valves(), (1U << 3) | (1U << 4));
}

TEST(Grippers, DisabledTheyNeverActAndAnUnwiredValveWritesNoBit) {
  Grippers off(GripperConfig{});
  EXPECT_FALSE(off.follow_hand(0, GripLevel::kClosed));
  EXPECT_FALSE(off.command(1, true));
  EXPECT_EQ(off.valves(), 0U);
  EXPECT_EQ(off.close_commands()[1], false);
  GripperConfig c = on();
  c.left_valve_bit = -1;  // an electric gripper: no valve
  Grippers g(c);
  EXPECT_TRUE(g.command(0, true));
  EXPECT_EQ(g.valves(), 0U);
  EXPECT_TRUE(g.close_commands()[0]);
  hal::Feedback fb;
  fb.grip[0] = {true, 0.4};
  g.sense(fb);
  EXPECT_TRUE(g.view(0).measured.present);
  EXPECT_DOUBLE_EQ(g.view(0).measured.closed_fraction, 0.4);
}

TEST(GripVerdict, StatesArmsGuardsAndTheCellsGrippers) {
  CommandContext ctx;
  ctx.gripper = true;
  ctx.servo = kArmsBoth;
  ctx.state = State::kStandby;
  EXPECT_EQ(grip_verdict(kArmsBoth, ctx), CommandReason::kNone);
  ctx.state = State::kTeleop;
  EXPECT_EQ(grip_verdict(kArmLeftBit, ctx), CommandReason::kNone);
  ctx.state = State::kStopping;  // a hand lost: the operator may still release the part
  EXPECT_EQ(grip_verdict(kArmsBoth, ctx), CommandReason::kNone);
  ctx.state = State::kServoOff;
  EXPECT_EQ(grip_verdict(kArmsBoth, ctx), CommandReason::kNotPowered);
  ctx.state = State::kFault;
  EXPECT_EQ(grip_verdict(kArmsBoth, ctx), CommandReason::kInFault);
  ctx.state = State::kStandby;
  ctx.servo = kArmRightBit;  // the left arm is off
  EXPECT_EQ(grip_verdict(kArmLeftBit, ctx), CommandReason::kNoArm);
  ctx.enabled = kArmLeftBit;  // and the right arm is not in rt.arms
  EXPECT_EQ(grip_verdict(kArmRightBit, ctx), CommandReason::kNoArm);
  ctx.enabled = kArmsBoth;
  ctx.servo = kArmsBoth;
  ctx.grip_unavailable = kArmLeftBit;  // the left gripper's drive is not heard
  EXPECT_EQ(grip_verdict(kArmLeftBit, ctx), CommandReason::kGripperUnavailable);
  EXPECT_EQ(grip_verdict(kArmsBoth, ctx), CommandReason::kGripperUnavailable);
  EXPECT_EQ(grip_verdict(kArmRightBit, ctx), CommandReason::kNone);
  ctx.grip_unavailable = 0;
  ctx.motion_block = CommandReason::kDoorOpen;
  EXPECT_EQ(grip_verdict(kArmRightBit, ctx), CommandReason::kDoorOpen);
  ctx.gripper = false;
  EXPECT_EQ(grip_verdict(kArmRightBit, ctx), CommandReason::kNoGripper);
  Command c;
  c.kind = CommandKind::kGripClose;
  EXPECT_EQ(command_verdict(c, ctx), CommandReason::kNoGripper) << "command_verdict asks it";
}

TEST(GripperConfig, RefusesNoHysteresisSharedBitsAndValvesWithoutTheNode) {
  GripperConfig c = on();
  EXPECT_TRUE(c.validate().ok());
  c.open_below = 0.8;
  EXPECT_EQ(c.validate().key, "gripper.open_below");
  c = on();
  c.right_valve_bit = 3;
  EXPECT_EQ(c.validate().key, "gripper.right_valve_bit");
  c = on();
  c.dwell_s = -0.001;
  EXPECT_FALSE(c.validate().ok());

  ControllerConfig k = default_controller_config();
  k.gripper = on();
  EXPECT_EQ(k.validate().key, "gripper.left_valve_bit") << "a valve needs the I/O node";
  k.io.enabled = true;
  EXPECT_TRUE(k.validate().ok()) << k.validate().message();
  k.gripper.right_valve_bit = k.io.fault_lamp_bit;
  const ConfigError e = k.validate();
  EXPECT_EQ(e.key, "gripper.right_valve_bit");
  EXPECT_NE(e.reason.find("safety_io.fault_lamp_bit"), std::string::npos) << e.reason;
  // No valves (electric grippers, or a simulation): no node needed.
  k = default_controller_config();
  k.gripper = on();
  k.gripper.left_valve_bit = -1;
  k.gripper.right_valve_bit = -1;
  EXPECT_TRUE(k.validate().ok());
}

}  // namespace
}  // namespace c3::rt
