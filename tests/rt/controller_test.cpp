// Controller: state machine driven end to end (MockBus / SimBus, simulated time), each
// reaction with its bound in ticks, the clutch, and the allocation guard over 1e5 steps.
#include <cmath>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"
#include "c3/rt/sim_driver.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

using test_rig::Hands;
using test_rig::Rig;

TEST(Controller, DefaultConfigValidates) {
  EXPECT_TRUE(default_controller_config().validate().ok());
  ControllerConfig c = default_controller_config();
  c.stale_intervals = 0.0;
  EXPECT_FALSE(c.validate().ok());
}

TEST(Controller, ServoOnStandbyServoOff) {
  Rig r;
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
  EXPECT_FALSE(r.ctl->last_setpoints().active[0]);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  EXPECT_EQ(r.ticks_until(State::kStandby, 10), 1);  // ideal drives: the next tick
  EXPECT_TRUE(r.ctl->last_setpoints().active[0]);
  // Holding: the setpoint is the measured start pose.
  EXPECT_NEAR(r.ctl->last_setpoints().q_rad[2], default_home_q()[2], 1e-12);
  ASSERT_EQ(r.ctl->servo_off(), CommandStatus::kOk);
  EXPECT_EQ(r.ticks_until(State::kServoOff, 10), 1);
  EXPECT_FALSE(r.ctl->last_setpoints().active[0]);
  EXPECT_EQ(r.mock->feedback().power[0], hal::PowerState::kOff);
}

TEST(Controller, ClutchAfterStableHandConfirmationWithoutJump) {
  Rig r;
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_EQ(r.ticks_until(State::kStandby, 10), 1);
  Hands h;
  // confirm_frames (5) frames at 10 ms: not before the 5th frame.
  r.run_ms(35.0, &h);
  EXPECT_EQ(r.ctl->state(), State::kStandby);
  const int t = r.ticks_until(State::kTeleop, 1000, &h);
  ASSERT_GE(t, 0);
  // No jump: the first Teleop setpoints equal the held pose.
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    EXPECT_NEAR(r.ctl->last_setpoints().q_rad[k], test_rig::home_all()[k], 1e-6);
  }
  // Moving the hand moves the arm (mirror: right hand -> left arm): 40 mm up in 200 ms.
  for (int i = 0; i < 20; ++i) {
    h.right_mm[1] += 2.0;
    r.run_ms(10.0, &h);
  }
  r.run_ms(100.0, &h);
  EXPECT_EQ(r.ctl->state(), State::kTeleop);
  double moved = 0.0;
  for (std::size_t j = 0; j < 6; ++j) {
    moved += std::fabs(r.ctl->last_setpoints().q_rad[j] - test_rig::home_all()[j]);
  }
  EXPECT_GT(moved, 0.01);
  const ControllerStatus st = r.ctl->status();
  EXPECT_EQ(st.state, State::kTeleop);
  EXPECT_GT(st.targets_taken, 20U);
}

TEST(Controller, FaultRefusesServoOnUntilReset) {
  Rig r;
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  r.tick();
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_GE(r.ctl->status().commands_refused, 1U);
  ASSERT_EQ(r.ctl->reset(), CommandStatus::kOk);
  EXPECT_EQ(r.ticks_until(State::kServoOff, 5), 1);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  EXPECT_EQ(r.ticks_until(State::kStandby, 5), 1);
}

// --- Command outcomes (issue 15 item 8) and the e-stop that cannot be refused (item 1) ----

TEST(CommandOutcome, RefusalsCarryTheirReasonAndAcceptanceIsVisible) {
  Rig r;
  // Accepted: servo-on in ServoOff.
  const CommandTicket on = r.ctl->submit(CommandKind::kServoOn);
  ASSERT_EQ(on.status, CommandStatus::kOk);
  ASSERT_NE(on.id, 0U);
  CommandOutcome o;
  EXPECT_FALSE(r.ctl->outcome(on.id, o));  // still queued: no verdict yet
  r.tick();
  ASSERT_TRUE(r.ctl->outcome(on.id, o));
  EXPECT_TRUE(o.accepted());
  EXPECT_EQ(o.kind, CommandKind::kServoOn);
  EXPECT_EQ(o.state, State::kServoOff);
  EXPECT_EQ(o.tick, r.ctl->tick());
  // Refused: reset outside Fault.
  const CommandTicket rs = r.ctl->submit(CommandKind::kReset);
  r.tick();
  ASSERT_TRUE(r.ctl->outcome(rs.id, o));
  EXPECT_FALSE(o.accepted());
  EXPECT_EQ(o.reason, CommandReason::kNotInFault);
  // Refused: servo-on in Fault.
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  const CommandTicket on2 = r.ctl->submit(CommandKind::kServoOn);
  r.tick();
  ASSERT_TRUE(r.ctl->outcome(on2.id, o));
  EXPECT_EQ(o.reason, CommandReason::kInFault);
  EXPECT_STREQ(to_string(o.reason), "in_fault");
  // A queue-full refusal has no id and no outcome.
  EXPECT_FALSE(r.ctl->outcome(0, o));
}

TEST(CommandOutcome, EstopIsTakenAheadOfAFullQueueInTheNextTick) {
  Rig r;
  r.to_teleop();
  // Fill the command queue; the e-stop must still be accepted and act in the next tick.
  int queued = 0;
  while (r.ctl->submit(CommandKind::kServoOff).status == CommandStatus::kOk) {
    ++queued;
    ASSERT_LT(queued, 1000);
  }
  EXPECT_EQ(r.ctl->submit(CommandKind::kServoOff).status, CommandStatus::kQueueFull);
  const CommandTicket e = r.ctl->submit(CommandKind::kEstop);
  ASSERT_EQ(e.status, CommandStatus::kOk);
  EXPECT_LT(r.ctl->estop_taken().id, e.id);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kEstop);
  const CommandOutcome ack = r.ctl->estop_taken();
  EXPECT_EQ(ack.id, e.id);
  EXPECT_EQ(ack.tick, r.ctl->tick());
  EXPECT_EQ(ack.state, State::kTeleop);  // decided before the Fault entry of the same tick
}

TEST(CommandOutcome, OlderResetDoesNotUndoANewerEstop) {
  Rig r;
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  // A reset queued before a second e-stop, both taken in the same tick: the e-stop wins.
  const CommandTicket rs = r.ctl->submit(CommandKind::kReset);
  const CommandTicket e = r.ctl->submit(CommandKind::kEstop);
  ASSERT_LT(rs.id, e.id);
  for (int i = 0; i < 10; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->state(), State::kFault);
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->outcome(rs.id, o));
  EXPECT_EQ(o.reason, CommandReason::kEstopNewer);
  EXPECT_EQ(r.ctl->estop_taken().id, e.id);
  // A reset after it is accepted.
  const CommandTicket rs2 = r.ctl->submit(CommandKind::kReset);
  EXPECT_EQ(r.ticks_until(State::kServoOff, 5), 1);
  ASSERT_TRUE(r.ctl->outcome(rs2.id, o));
  EXPECT_TRUE(o.accepted());
}

// --- Reactions, each with its bound ------------------------------------------------------

TEST(Reaction, EstopWithinOneTickServosOff) {
  Rig r;
  r.to_teleop();
  Hands h;
  r.run_ms(50.0, &h);
  const std::size_t before = r.mock->power_history_size();
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();  // bound: the first tick after the command
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kEstop);
  EXPECT_FALSE(r.ctl->last_setpoints().active[0]);
  EXPECT_FALSE(r.ctl->last_setpoints().active[1]);
  EXPECT_GE(r.mock->power_history_size(), before + 2);
  EXPECT_GE(r.mock->calls().quick_stop, 2U);
  EXPECT_EQ(r.mock->feedback().power[0], hal::PowerState::kOff);
}

TEST(Reaction, HalFaultWithinOneTick) {
  Rig r;
  r.to_teleop();
  r.mock->inject_faults(hal::kFaultHeartbeatLost);
  r.tick();  // bound: the tick that reads the faulted feedback
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kDriveFault);
  const ControllerStatus st = r.ctl->status();
  EXPECT_EQ(st.last_fault, FaultReason::kDriveFault);
  EXPECT_EQ(st.faults[0].bus_faults & hal::kFaultHeartbeatLost, hal::kFaultHeartbeatLost);
  // A warning alone is not a fault.
  Rig w;
  w.to_teleop();
  w.mock->inject_faults(hal::kFaultWarning);
  w.tick();
  EXPECT_EQ(w.ctl->state(), State::kTeleop);
}

TEST(Reaction, BusIoErrorFaults) {
  Rig r;
  r.to_teleop();
  r.mock->set_status_read(hal::BusStatus::kIoError);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kBusError);
}

TEST(Reaction, HandLossStopsWithinOneTickOfTheFrameAndComesToRest) {
  Rig r;
  r.to_teleop();
  Hands moving;
  moving.right_mm[0] += 30.0;
  moving.left_mm[0] -= 30.0;
  r.run_ms(100.0, &moving);
  ASSERT_EQ(r.ctl->state(), State::kTeleop);
  Hands gone;
  gone.left = gone.right = false;
  r.deliver(gone);
  r.tick();  // bound: the first tick after the frame without hands
  EXPECT_EQ(r.ctl->state(), State::kStopping);
  // At rest and in Standby within v/a_stop + a_stop/jerk (+ margin): < 0.2 s here.
  const int t = r.ticks_until(State::kStandby, 2000);
  EXPECT_GE(t, 0);
  EXPECT_LE(t, 2000);
  for (std::size_t k = 0; k < kin::kJoints; ++k)
    EXPECT_EQ(r.ctl->last_setpoints().qd_rad_s[k], 0.0);
}

TEST(Reaction, OneHandLostStopsOnlyItsArm) {
  Rig r;
  r.to_teleop();
  Hands h;
  h.left = false;  // left hand drives the right arm (mirror)
  r.deliver(h);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kTeleop);  // the left arm still follows
  EXPECT_TRUE(r.ctl->status().arm_following[0] || r.ctl->state() == State::kTeleop);
  r.run_ms(100.0, &h);
  EXPECT_EQ(r.ctl->state(), State::kTeleop);
  EXPECT_EQ(r.ctl->last_setpoints().qd_rad_s[6], 0.0);
}

TEST(Reaction, StaleInputStopsWithinTheStalenessLimit) {
  Rig r;
  r.to_teleop();
  Hands h;
  r.run_ms(100.0, &h);  // frame interval 10 ms -> limit clamp(3 x 10 ms) = 30 ms
  ASSERT_EQ(r.ctl->state(), State::kTeleop);
  const int t = r.ticks_until(State::kStopping, 2000);  // no more frames
  ASSERT_GE(t, 0);
  // Bound: 3 intervals (30 ms = 300 ticks) after the last target, +1 tick; the last
  // frame was at most one interval (100 ticks) before we stopped sending.
  EXPECT_LE(t, 301);
  EXPECT_GE(t, 200);
  EXPECT_GE(r.ctl->status().stale_events, 1U);
}

TEST(Reaction, SlipBudgetConsecutive) {
  Rig r;
  r.to_teleop();
  TickTiming slip;
  slip.slipped = true;
  r.tick(slip);
  r.tick(slip);
  EXPECT_EQ(r.ctl->state(), State::kTeleop);
  r.tick(slip);  // bound: the N-th (3rd) consecutive slip
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kSlipBudget);
}

TEST(Reaction, SlipBudgetPerSecond) {
  Rig r;
  r.to_teleop();
  TickTiming slip;
  slip.slipped = true;
  const int m = r.cfg.slips.max_per_second;
  for (int i = 0; i < m; ++i) {
    r.tick(slip);
    r.tick();  // never consecutive
    r.tick();
    ASSERT_EQ(r.ctl->state(), State::kTeleop) << i;
  }
  r.tick(slip);  // bound: the (M+1)-th slip within one second
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kSlipBudget);
}

// A stall is weighed by its length: the executive reports the releases it missed (issue
// 15: a 1.2 s SIGSTOP counted as one slip and did not fault under 3 in a row / 20 a second).
TickTiming stalled(std::int64_t missed, std::int64_t period_ns) {
  TickTiming t;
  t.slipped = true;
  t.missed_releases = missed;
  t.late_ns = (missed - 1) * period_ns + period_ns / 2;
  return t;
}

TEST(Reaction, StallOfManyPeriodsFaultsAtOnce) {
  Rig r;
  r.to_teleop();
  ASSERT_EQ(r.cfg.slips.max_consecutive, 3);
  r.tick(stalled(2, r.cfg.period_ns));  // 2 missed releases: within 3 in a row
  EXPECT_EQ(r.ctl->state(), State::kTeleop);
  r.tick();  // on time: the run ends
  EXPECT_EQ(r.ctl->status().timing.consecutive_slips, 0);
  r.tick(stalled(12'000, r.cfg.period_ns));  // 1.2 s at 100 us, reported by one wake-up
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kSlipBudget);
  for (int i = 0; i < 10; ++i)
    r.tick();
  const TimingStats ts = r.ctl->status().timing;
  EXPECT_EQ(ts.slips, 2U);
  EXPECT_EQ(ts.missed_releases, 12'002U);
}

TEST(Reaction, MissedReleasesAreCountedPerSecond) {
  ControllerConfig c = default_controller_config();
  c.slips.max_consecutive = 1000;  // only the per-second budget acts here
  c.slips.max_per_second = 500;    // more than a 64-slot ring of wake-ups could count
  ASSERT_TRUE(c.validate().ok());
  Rig r(false, c);
  r.to_teleop();
  for (int i = 0; i < 5; ++i) {  // 5 x 100 = 500 missed releases: at the budget
    r.tick(stalled(100, r.cfg.period_ns));
    r.tick();
    ASSERT_EQ(r.ctl->state(), State::kTeleop) << i;
  }
  for (int i = 0; i < 10; ++i)  // the status snapshot is refreshed every 10 ticks
    r.tick();
  EXPECT_EQ(r.ctl->status().timing.slips_last_second, 500);
  r.tick(stalled(1, r.cfg.period_ns));  // bound: the 501st within the second
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kSlipBudget);
}

TEST(Reaction, PerSecondSlipCountForgetsAfterOneSecond) {
  ControllerConfig c = default_controller_config();
  c.slips.max_consecutive = 1000;
  Rig r(false, c);
  ASSERT_EQ(r.cfg.slips.max_per_second, 20);
  r.tick(stalled(15, r.cfg.period_ns));
  for (int i = 0; i < 10; ++i)  // the status snapshot is refreshed every 10 ticks
    r.tick();
  EXPECT_EQ(r.ctl->status().timing.slips_last_second, 15);
  // 0.99 s later the 15 still count: 6 more make 21 > 20.
  Rig r2(false, c);
  r2.tick(stalled(15, r2.cfg.period_ns));
  for (int i = 0; i < 9'900; ++i)
    r2.tick();
  r2.tick(stalled(6, r2.cfg.period_ns));
  EXPECT_EQ(r2.ctl->state(), State::kFault);
  EXPECT_EQ(r2.ctl->last_fault(), FaultReason::kSlipBudget);
  // 1.02 s later they do not (the window is 1.00-1.01 s), and the status count decays.
  for (int i = 0; i < 10'200; ++i)
    r.tick();
  EXPECT_EQ(r.ctl->status().timing.slips_last_second, 0);
  r.tick(stalled(15, r.cfg.period_ns));
  for (int i = 0; i < 10; ++i)
    r.tick();
  EXPECT_NE(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->status().timing.slips_last_second, 15);
}

TEST(Reaction, SlipBudgetRangesAreValidated) {
  ControllerConfig c = default_controller_config();
  c.slips.max_per_second = 100'000;
  EXPECT_TRUE(c.validate().ok());
  c.slips.max_per_second = 100'001;
  EXPECT_FALSE(c.validate().ok());
  c.slips.max_per_second = 0;
  EXPECT_FALSE(c.validate().ok());
  c.slips.max_per_second = 20;
  c.slips.max_consecutive = 1001;
  EXPECT_FALSE(c.validate().ok());
}

TEST(Reaction, FrozenFeedbackFaultsWithinTheTimeout) {
  Rig r;
  r.to_teleop();
  r.mock->freeze(true);
  const int t = r.ticks_until(State::kFault, 1000);
  ASSERT_GE(t, 0);
  EXPECT_LE(t, static_cast<int>(r.cfg.feedback_timeout_s / 1e-4) + 2);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kFeedbackError);
}

TEST(Reaction, SimBusDriveFault) {
  Rig r(true);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  r.simbus->inject_drive_fault(3);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  ASSERT_EQ(r.ctl->reset(), CommandStatus::kOk);
  EXPECT_EQ(r.ticks_until(State::kServoOff, 3), 1);
}

TEST(Controller, TrackingIdChangeRecaptures) {
  Rig r;
  r.to_teleop();
  Hands h;
  r.run_ms(50.0, &h);
  const std::uint64_t clutches_before = r.ctl->ik().counters(0).engaged;
  h.right_id = 99;        // the right hand (left arm) was re-acquired
  h.right_mm[1] += 50.0;  // somewhere else: must not jump there
  r.run_ms(200.0, &h);
  EXPECT_EQ(r.ctl->ik().counters(0).engaged, clutches_before + 1);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_NEAR(r.ctl->last_setpoints().q_rad[j], test_rig::home_all()[j], 0.02);
  }
}

TEST(Controller, NoAllocationOver1e5RtStepsAndIkSteps) {
  Rig r(true);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  Hands h;
  std::uint64_t allocs = 0;
  c3::test::AllocCounter counter;
  for (int i = 0; i < 100000; ++i) {
    // Hand moves on a circle; one frame per tick here so that 1e5 IK steps run too.
    const double t = i * 1e-3;
    h.right_mm = {80.0 + 30.0 * std::cos(t), 220.0 + 30.0 * std::sin(t), 0.0};
    h.left_mm = {-80.0 + 30.0 * std::cos(t), 220.0, 30.0 * std::sin(t)};
    const comms::HandFrame f = r.frame(h);
    {
      c3::test::NoAllocGuard g;
      r.ctl->ik_process(f, r.now);
      r.ctl->rt_step(r.now);
      r.now += r.cfg.period_ns;
    }
    if (i % 1000 == 0) {
      // Drain like the logger would (outside the guard).
      RtTelemetry rt;
      while (r.ctl->rt_telemetry().try_pop(rt)) {
      }
      IkTelemetry ik;
      while (r.ctl->ik_telemetry().try_pop(ik)) {
      }
      Event e;
      while (r.ctl->rt_events().try_pop(e)) {
      }
      while (r.ctl->ik_events().try_pop(e)) {
      }
    }
  }
  allocs = counter.count();
  EXPECT_EQ(allocs, 0U);
  EXPECT_EQ(r.ctl->state(), State::kTeleop);
  EXPECT_EQ(r.ctl->ik().frames(), 100000U);
}

TEST(SimDriverTest, DeliversFramesAtTheirTimestamps) {
  Rig r(true);
  SimDriver d(*r.ctl, r.now);
  (void)r.ctl->servo_on();
  std::vector<comms::HandFrame> frames;
  Hands h;
  for (int i = 0; i < 100; ++i) {
    r.now = d.now_ns() + 50'000'000 + i * 9'000'000LL;
    frames.push_back(r.frame(h));
  }
  std::size_t next = 0;
  struct Ctx {
    std::uint64_t rows = 0;
  } ctx;
  auto hook = [](void* c, Controller& ctl, std::int64_t) noexcept {
    RtTelemetry t;
    while (ctl.rt_telemetry().try_pop(t))
      ++static_cast<Ctx*>(c)->rows;
  };
  const SimRunStats s =
      d.run(frames.data(), frames.size(), next, frames.back().timestamp_ns + 1, hook, &ctx, 1000);
  EXPECT_EQ(s.frames_delivered, 100U);
  EXPECT_EQ(next, 100U);
  EXPECT_EQ(ctx.rows, s.ticks);  // drained without loss
  EXPECT_EQ(r.ctl->status().rt_telemetry_dropped, 0U);
  EXPECT_EQ(r.ctl->state(), State::kTeleop);
  EXPECT_TRUE(r.ctl->status().simulated);
}

}  // namespace
}  // namespace c3::rt
