// The pure stages of Controller::rt_step (controller_stages.hpp), one by one: the command
// verdicts per state, the slip budget, the feedback watchdog and following error, the
// power summary, the staleness limit and the fault reason of a transition.
#include "c3/rt/controller_stages.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"

namespace c3::rt {
namespace {

Command cmd(CommandKind k, std::uint64_t id = 10) {
  Command c;
  c.kind = k;
  c.id = id;
  return c;
}

Command arms(CommandKind k, std::uint8_t a) {
  Command c = cmd(k);
  c.arms = a;
  return c;
}

TEST(CommandStage, ServoOnFromServoOffOnceOrForArmsNotYetOn) {
  EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOn), {State::kServoOff, false, 0}),
            CommandReason::kNone);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOn), {State::kServoOff, true, 0}),
            CommandReason::kAlreadyRequested);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOn), {State::kFault, false, 0}),
            CommandReason::kInFault);
  for (State s : {State::kStandby, State::kTeleop}) {
    // Every arm on already.
    EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOn), {s, false, 0}),
              CommandReason::kAlreadyOn);
    // The right arm joins a session of the left one; the left one is on already.
    EXPECT_EQ(command_verdict(arms(CommandKind::kServoOn, kArmRightBit),
                              {s, false, 0, kArmsBoth, kArmLeftBit}),
              CommandReason::kNone);
    EXPECT_EQ(command_verdict(arms(CommandKind::kServoOn, kArmLeftBit),
                              {s, false, 0, kArmsBoth, kArmLeftBit}),
              CommandReason::kAlreadyOn);
  }
  EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOn), {State::kStopping, false, 0}),
            CommandReason::kNotServoOff);
  // An arm outside rt.arms.
  EXPECT_EQ(command_verdict(arms(CommandKind::kServoOn, kArmRightBit),
                            {State::kServoOff, false, 0, kArmLeftBit, 0}),
            CommandReason::kNoArm);
  EXPECT_EQ(command_verdict(arms(CommandKind::kServoOn, 0), {State::kServoOff, false, 0}),
            CommandReason::kNoArm);
}

TEST(CommandStage, ServoOffOfArmsInTheServoSet) {
  EXPECT_EQ(command_verdict(arms(CommandKind::kServoOff, kArmRightBit),
                            {State::kTeleop, false, 0, kArmsBoth, kArmLeftBit}),
            CommandReason::kAlreadyOff);
  EXPECT_EQ(command_verdict(arms(CommandKind::kServoOff, kArmLeftBit),
                            {State::kTeleop, false, 0, kArmsBoth, kArmLeftBit}),
            CommandReason::kNone);
  EXPECT_EQ(command_verdict(arms(CommandKind::kServoOff, kArmRightBit),
                            {State::kStandby, false, 0, kArmLeftBit, kArmLeftBit}),
            CommandReason::kNoArm);
}

TEST(CommandStage, ServoOffWhilePoweredOrPoweringUp) {
  for (State s : {State::kStandby, State::kTeleop, State::kStopping}) {
    EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOff), {s, false, 0}), CommandReason::kNone);
  }
  EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOff), {State::kServoOff, true, 0}),
            CommandReason::kNone);  // cancels the servo-on
  EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOff), {State::kServoOff, false, 0}),
            CommandReason::kAlreadyOff);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kServoOff), {State::kFault, false, 0}),
            CommandReason::kInFault);
}

TEST(CommandStage, ResetOnlyInFaultAndNeverOverANewerEstop) {
  EXPECT_EQ(command_verdict(cmd(CommandKind::kReset, 10), {State::kFault, false, 9}),
            CommandReason::kNone);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kReset, 10), {State::kFault, false, 10}),
            CommandReason::kNone);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kReset, 10), {State::kFault, false, 11}),
            CommandReason::kEstopNewer);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kReset), {State::kStandby, false, 0}),
            CommandReason::kNotInFault);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kNone), {State::kServoOff, false, 0}),
            CommandReason::kInvalid);
  EXPECT_EQ(command_verdict(cmd(CommandKind::kEstop), {State::kFault, false, 0}),
            CommandReason::kNone);
}

TEST(TimingStage, SlipBudgetConsecutiveAndPerSecond) {
  SlipBudget b;
  b.max_consecutive = 3;
  b.max_per_second = 20;
  TimingStats t;
  t.consecutive_slips = 2;
  t.slips_last_second = 20;
  EXPECT_FALSE(slip_budget_exceeded(t, b));
  t.consecutive_slips = 3;
  EXPECT_TRUE(slip_budget_exceeded(t, b));
  t.consecutive_slips = 0;
  t.slips_last_second = 21;
  EXPECT_TRUE(slip_budget_exceeded(t, b));
}

TEST(FeedbackStage, WatchdogTripsOnlyWhenPoweredAndFrozen) {
  FeedbackWatchdog w;
  const std::int64_t timeout = 20'000'000;
  // Unpowered: frozen feedback for a long time is fine, and the clock restarts.
  EXPECT_FALSE(w.update(1, 0, false, timeout));
  EXPECT_FALSE(w.update(1, 100'000'000, false, timeout));
  // Powered, same sample: trips only after the timeout from the last change.
  EXPECT_FALSE(w.update(1, 100'000'000 + timeout, true, timeout));
  EXPECT_TRUE(w.update(1, 100'000'001 + timeout, true, timeout));
  // A new sample restarts it.
  EXPECT_FALSE(w.update(2, 200'000'000, true, timeout));
  EXPECT_FALSE(w.update(2, 200'000'000 + timeout, true, timeout));
}

TEST(FeedbackStage, FollowingErrorOnActiveArmsAndNaN) {
  ControllerConfig c = default_controller_config();
  SafetyConfig sc = c.safety;
  Supervisor sup(sc);
  const JointVec home = default_home_q();
  ASSERT_EQ(sup.reset_arm(0, home, true), FaultReason::kNone);
  sup.deactivate_arm(1, home);
  hal::Feedback fb;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    fb.q_rad[j] = home[j];
    fb.q_rad[kin::kJointsPerArm + j] = home[j] + 1.0;  // inactive arm: ignored
  }
  EXPECT_FALSE(following_error(fb, sup, 0.25));
  fb.q_rad[2] = home[2] + 0.25;
  EXPECT_FALSE(following_error(fb, sup, 0.25));  // the limit itself is allowed
  fb.q_rad[2] = home[2] + 0.2501;
  EXPECT_TRUE(following_error(fb, sup, 0.25));
  fb.q_rad[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(following_error(fb, sup, 0.25));
}

TEST(FeedbackStage, PowerSummaryIgnoresDisabledArmsForPowered) {
  using P = hal::PowerState;
  EXPECT_TRUE(power_summary({P::kOn, P::kOn}, {true, true}).powered);
  EXPECT_FALSE(power_summary({P::kOn, P::kEnabling}, {true, true}).powered);
  EXPECT_TRUE(power_summary({P::kOn, P::kOff}, {true, false}).powered);
  EXPECT_FALSE(power_summary({P::kOn, P::kOff}, {true, false}).unpowered);
  EXPECT_TRUE(power_summary({P::kOff, P::kOff}, {true, true}).unpowered);
  EXPECT_FALSE(power_summary({P::kOff, P::kDisabling}, {true, false}).unpowered);
}

TEST(InputStage, StaleLimitIsClampedIntervalMultiple) {
  ControllerConfig c = default_controller_config();
  c.stale_intervals = 3.0;
  c.stale_min_s = 0.020;
  c.stale_max_s = 0.100;
  EXPECT_DOUBLE_EQ(stale_limit_s(c, 0.010), 0.030);
  EXPECT_DOUBLE_EQ(stale_limit_s(c, 0.001), 0.020);
  EXPECT_DOUBLE_EQ(stale_limit_s(c, 0.100), 0.100);
}

TEST(StateStage, BusErrorWithoutDriveFaultIsKBusError) {
  StateInputs in;
  in.bus_fault = true;
  const Transition tr = next_state(State::kStandby, in);
  ASSERT_EQ(tr.next, State::kFault);
  EXPECT_EQ(fault_reason(tr, in, /*bus_error=*/true, /*bus_fatal=*/false), FaultReason::kBusError);
  EXPECT_EQ(fault_reason(tr, in, true, true), FaultReason::kDriveFault);
  EXPECT_EQ(fault_reason(tr, in, false, true), FaultReason::kDriveFault);
  // Not a Fault transition: the reason is the transition's own.
  StateInputs calm;
  const Transition stay = next_state(State::kStandby, calm);
  EXPECT_EQ(fault_reason(stay, calm, true, false), FaultReason::kNone);
}

TEST(StateStage, AssertFaultEntersFaultFromEveryStateButFault) {
  StateInputs in;
  in.supervisor_fault = FaultReason::kAssert;
  for (State s : {State::kServoOff, State::kStandby, State::kTeleop, State::kStopping}) {
    const Transition tr = next_state(s, in);
    EXPECT_EQ(tr.next, State::kFault);
    EXPECT_EQ(tr.fault, FaultReason::kAssert);
  }
  EXPECT_EQ(next_state(State::kFault, in).next, State::kFault);
}

}  // namespace
}  // namespace c3::rt

namespace c3::rt {
namespace {

// Jog (ADR 0099): refused outside Standby (Fault first), for an unpowered arm, and for an
// arm busy with something else; accepted otherwise (a running jog takes new requests).
TEST(CommandStage, JogOnlyInStandbyForAPoweredFreeArm) {
  EXPECT_EQ(jog_verdict(State::kStandby, true, false), CommandReason::kNone);
  EXPECT_EQ(jog_verdict(State::kFault, true, false), CommandReason::kInFault);
  for (const State s : {State::kServoOff, State::kTeleop, State::kStopping}) {
    EXPECT_EQ(jog_verdict(s, true, false), CommandReason::kNotStandby) << to_string(s);
  }
  EXPECT_EQ(jog_verdict(State::kStandby, false, false), CommandReason::kNoArm);
  EXPECT_EQ(jog_verdict(State::kStandby, true, true), CommandReason::kBusy);
  EXPECT_EQ(jog_verdict(State::kFault, false, true), CommandReason::kInFault);
}

}  // namespace
}  // namespace c3::rt
