// State machine: every transition of next_state(), table-driven; and the stop profile.
#include "c3/rt/state_machine.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "c3/rt/stop_profile.hpp"

namespace c3::rt {
namespace {

using S = State;
using F = FaultReason;

enum In : std::uint32_t {
  kOnReq = 1 << 0,
  kOffReq = 1 << 1,
  kResetReq = 1 << 2,
  kEstop = 1 << 3,
  kPowered = 1 << 4,
  kBusFault = 1 << 5,
  kSlips = 1 << 6,
  kSupFault = 1 << 7,
  kFbErr = 1 << 8,
  kStopReq = 1 << 9,
  kEngaged = 1 << 10,
  kStale = 1 << 11,
  kAtRest = 1 << 12,
  kIoEstop = 1 << 13,  // the safety inputs: e-stop button (io_fault = kEstopInput)
  kGuard = 1 << 14,    // enabling switch released or door open
};

StateInputs make(std::uint32_t m) {
  StateInputs in;
  in.servo_on_requested = m & kOnReq;
  in.servo_off_requested = m & kOffReq;
  in.reset_requested = m & kResetReq;
  in.estop = m & kEstop;
  in.powered = m & kPowered;
  in.bus_fault = m & kBusFault;
  in.slip_budget_exceeded = m & kSlips;
  in.supervisor_fault = (m & kSupFault) ? F::kBrakeInsufficient : F::kNone;
  in.feedback_error = m & kFbErr;
  in.stop_request = m & kStopReq;
  in.engaged = m & kEngaged;
  in.stale = m & kStale;
  in.at_rest = m & kAtRest;
  in.io_fault = (m & kIoEstop) ? F::kEstopInput : F::kNone;
  in.guard_stop = m & kGuard;
  return in;
}

struct Row {
  S from;
  std::uint32_t inputs;
  S to;
  F why;
};

const Row kTable[] = {
    // ServoOff
    {S::kServoOff, 0, S::kServoOff, F::kNone},
    {S::kServoOff, kOnReq, S::kServoOff, F::kNone},  // waiting for the drives
    {S::kServoOff, kOnReq | kPowered, S::kStandby, F::kNone},
    {S::kServoOff, kPowered, S::kServoOff, F::kNone},  // powered without a request: no
    {S::kServoOff, kEngaged | kPowered, S::kServoOff, F::kNone},
    {S::kServoOff, kEstop, S::kFault, F::kEstop},
    {S::kServoOff, kBusFault, S::kFault, F::kDriveFault},
    {S::kServoOff, kFbErr, S::kServoOff, F::kNone},  // feedback watchdog only while powered
    {S::kServoOff, kIoEstop, S::kFault, F::kEstopInput},
    {S::kServoOff, kOnReq | kPowered | kGuard, S::kStandby, F::kNone},  // power is allowed
    // Standby
    {S::kStandby, 0, S::kStandby, F::kNone},
    {S::kStandby, kEngaged, S::kTeleop, F::kNone},
    {S::kStandby, kEngaged | kStopReq, S::kStandby, F::kNone},  // no teleop into a limit
    {S::kStandby, kOffReq | kAtRest, S::kServoOff, F::kNone},
    {S::kStandby, kOffReq | kEngaged | kAtRest, S::kServoOff, F::kNone},
    // A move-home still moving: it stops first, and does not engage meanwhile.
    {S::kStandby, kOffReq, S::kStandby, F::kNone},
    {S::kStandby, kOffReq | kEngaged, S::kStandby, F::kNone},
    {S::kStandby, kEstop | kEngaged, S::kFault, F::kEstop},
    {S::kStandby, kSlips, S::kFault, F::kSlipBudget},
    {S::kStandby, kFbErr, S::kFault, F::kFeedbackError},
    {S::kStandby, kSupFault, S::kFault, F::kBrakeInsufficient},
    {S::kStandby, kEngaged | kGuard, S::kStandby, F::kNone},  // no teleop without enabling
    {S::kStandby, kIoEstop | kEngaged, S::kFault, F::kEstopInput},
    {S::kStandby, kOffReq | kAtRest | kGuard, S::kServoOff, F::kNone},
    // Teleop
    {S::kTeleop, kEngaged, S::kTeleop, F::kNone},
    {S::kTeleop, 0, S::kStopping, F::kNone},                  // hand(s) lost
    {S::kTeleop, kEngaged | kStale, S::kStopping, F::kNone},  // input stale
    {S::kTeleop, kEngaged | kStopReq, S::kStopping, F::kNone},
    {S::kTeleop, kEngaged | kOffReq, S::kStopping, F::kNone},  // servo off stops first
    {S::kTeleop, kEngaged | kEstop, S::kFault, F::kEstop},
    {S::kTeleop, kEngaged | kBusFault, S::kFault, F::kDriveFault},
    {S::kTeleop, kEngaged | kSlips, S::kFault, F::kSlipBudget},
    {S::kTeleop, kEngaged | kSupFault, S::kFault, F::kBrakeInsufficient},
    {S::kTeleop, kEngaged | kFbErr, S::kFault, F::kFeedbackError},
    {S::kTeleop, kEngaged | kEstop | kBusFault, S::kFault, F::kEstop},  // e-stop named first
    {S::kTeleop, kEngaged | kGuard, S::kStopping, F::kNone},            // category 2: power kept
    {S::kTeleop, kEngaged | kIoEstop, S::kFault, F::kEstopInput},
    {S::kTeleop, kEngaged | kIoEstop | kBusFault, S::kFault, F::kEstopInput},
    // Stopping
    {S::kStopping, 0, S::kStopping, F::kNone},
    {S::kStopping, kEngaged, S::kStopping, F::kNone},  // no re-engage mid-stop
    {S::kStopping, kAtRest, S::kStandby, F::kNone},
    {S::kStopping, kAtRest | kOffReq, S::kServoOff, F::kNone},
    {S::kStopping, kEstop, S::kFault, F::kEstop},
    {S::kStopping, kBusFault | kAtRest, S::kFault, F::kDriveFault},
    {S::kStopping, kAtRest | kGuard, S::kStandby, F::kNone},
    {S::kStopping, kIoEstop, S::kFault, F::kEstopInput},
    // Fault
    {S::kFault, 0, S::kFault, F::kNone},
    {S::kFault, kOnReq | kPowered | kEngaged | kAtRest, S::kFault, F::kNone},  // only reset
    {S::kFault, kResetReq, S::kServoOff, F::kNone},
    {S::kFault, kResetReq | kEstop, S::kFault, F::kNone},     // e-stop still active
    {S::kFault, kResetReq | kBusFault, S::kFault, F::kNone},  // drive still in fault
    {S::kFault, kEstop | kSlips | kBusFault, S::kFault, F::kNone},
    {S::kFault, kResetReq | kIoEstop, S::kFault, F::kNone},   // the button still down
    {S::kFault, kResetReq | kGuard, S::kServoOff, F::kNone},  // a released switch is no fault
};

TEST(StateMachine, TransitionTable) {
  for (const Row& r : kTable) {
    const Transition t = next_state(r.from, make(r.inputs));
    EXPECT_EQ(t.next, r.to) << to_string(r.from) << " inputs 0x" << std::hex << r.inputs;
    EXPECT_EQ(t.fault, r.why) << to_string(r.from) << " inputs 0x" << std::hex << r.inputs;
  }
}

TEST(StateMachine, EveryStateReachesFaultOnEstopWhateverElse) {
  for (S s : {S::kServoOff, S::kStandby, S::kTeleop, S::kStopping}) {
    for (std::uint32_t m = 0; m < (1U << 15); m += 7) {
      const Transition t = next_state(s, make(m | kEstop));
      ASSERT_EQ(t.next, S::kFault);
      ASSERT_EQ(t.fault, F::kEstop);
    }
  }
}

TEST(StopProfile, AccelerationAndJerkLimitedToRest) {
  const double dt = 1e-4, a_stop = 40.0, jerk = 2000.0;
  StopJoint s{0.0, 3.0, 0.0};
  double prev_a = 0.0;
  int ticks = 0;
  while (s.v != 0.0 && ticks < 100000) {
    const StopJoint n = stop_step(s, a_stop, jerk, dt);
    ASSERT_LE(std::fabs(n.a), a_stop + 1e-9);
    if (n.v != 0.0) {
      ASSERT_LE(std::fabs(n.a - prev_a), jerk * dt + 1e-9) << ticks;
    }
    ASSERT_GE(n.v, 0.0);  // never reverses
    prev_a = n.a;
    s = n;
    ++ticks;
  }
  EXPECT_EQ(s.v, 0.0);
  // Distance within the documented bound v^2/(2a) + v a/j.
  EXPECT_LE(s.q, 9.0 / 80.0 + 3.0 * a_stop / jerk + 1e-6);
  EXPECT_GT(s.q, 9.0 / 80.0 * 0.9);
  // At rest it stays at rest.
  const StopJoint r = stop_step(s, a_stop, jerk, dt);
  EXPECT_EQ(r.q, s.q);
  EXPECT_EQ(r.v, 0.0);
}

}  // namespace
}  // namespace c3::rt
