// The controller's reaction when the bus refuses a call (docs/safety.md, "When the bus
// refuses a call"): a failing write, power request, quick stop and fault reset, each on
// MockBus with an injected status.
#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

using test_rig::decided;
using test_rig::Rig;

void to_standby(Rig& r) {
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 10), 0);
}

bool has_event(Rig& r, EventKind k, BusOp op) {
  Event e;
  bool seen = false;
  while (r.ctl->rt_events().try_pop(e)) {
    seen = seen || (e.kind == k && e.value == static_cast<double>(op));
  }
  return seen;
}

TEST(BusRefusal, OccasionalWriteRefusalsAreCountedOnly) {
  Rig r;
  to_standby(r);
  for (int i = 0; i < 50; ++i) {
    r.mock->set_status_write(i % 2 == 0 ? hal::BusStatus::kTxOverrun : hal::BusStatus::kOk);
    r.tick();
  }
  EXPECT_EQ(r.ctl->state(), State::kStandby);
  r.mock->set_status_write(hal::BusStatus::kOk);
  for (int i = 0; i < 20; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->status().bus_refusals.write, 25U);
  EXPECT_TRUE(has_event(r, EventKind::kBusRefused, BusOp::kWrite));
}

TEST(BusRefusal, ThreeRefusedWritesInARowAreABusFault) {
  Rig r;
  to_standby(r);
  r.mock->set_status_write(hal::BusStatus::kInvalidArgument);
  r.tick();
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kStandby);
  r.tick();  // the third refusal: Fault at the next tick's state machine
  EXPECT_EQ(r.ctl->state(), State::kStandby);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kBusError);
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kLeft), 1U);
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kRight), 1U);
  // Reset leaves Fault once the bus takes setpoints again.
  r.mock->set_status_write(hal::BusStatus::kOk);
  EXPECT_TRUE(decided(r, CommandKind::kReset).accepted());
  EXPECT_GE(r.ticks_until(State::kServoOff, 100), 0);
}

TEST(BusRefusal, RefusedPowerOnRefusesTheServoOnAtOnce) {
  Rig r;
  r.tick();
  r.mock->set_status_power(hal::BusStatus::kIoError);
  const CommandOutcome o = decided(r, CommandKind::kServoOn);
  EXPECT_EQ(o.reason, CommandReason::kBusRefused);
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
  const ControllerStatus st = r.ctl->status();
  EXPECT_EQ(st.bus_refusals.power_on, 2U);
  // Switching off again was refused too, so each arm got the quick stop instead.
  EXPECT_EQ(st.bus_refusals.power_off, 2U);
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kLeft), 1U);
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kRight), 1U);
  for (int i = 0; i < 10; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->state(), State::kServoOff);  // the quick stop was taken: no bus fault
  // Once the bus takes power requests again, servo-on works.
  r.mock->set_status_power(hal::BusStatus::kOk);
  EXPECT_TRUE(decided(r, CommandKind::kServoOn).accepted());
  EXPECT_GE(r.ticks_until(State::kStandby, 10), 0);
}

TEST(BusRefusal, RefusedServoOffFallsBackToQuickStop) {
  Rig r;
  to_standby(r);
  r.mock->set_status_power(hal::BusStatus::kIoError);
  EXPECT_TRUE(decided(r, CommandKind::kServoOff).accepted());
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
  EXPECT_EQ(r.ctl->status().bus_refusals.power_off, 2U);
  EXPECT_EQ(r.mock->feedback().power[0], hal::PowerState::kOff);  // by the quick stop
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kLeft), 1U);
  for (int i = 0; i < 10; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
}

TEST(BusRefusal, RefusedServoOffAndQuickStopIsABusFault) {
  Rig r;
  to_standby(r);
  r.mock->set_status_power(hal::BusStatus::kIoError);
  r.mock->set_status_quick_stop(hal::BusStatus::kIoError);
  EXPECT_TRUE(decided(r, CommandKind::kServoOff).accepted());
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kBusError);
  EXPECT_TRUE(has_event(r, EventKind::kBusRefused, BusOp::kQuickStop));
}

TEST(BusRefusal, RefusedQuickStopOnFaultFallsBackToPowerOff) {
  Rig r;
  to_standby(r);
  r.mock->set_status_quick_stop(hal::BusStatus::kIoError);
  const std::size_t hist_before = r.mock->power_history_size();
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  // Per arm: the refused quick stop, then a normal disable.
  ASSERT_EQ(r.mock->power_history_size(), hist_before + 4);
  for (std::size_t i = hist_before; i < hist_before + 4; i += 2) {
    const hal::PowerRequest& qs = r.mock->power_history()[i % hal::MockBus::kPowerHistory];
    const hal::PowerRequest& off = r.mock->power_history()[(i + 1) % hal::MockBus::kPowerHistory];
    EXPECT_TRUE(qs.quick_stop);
    EXPECT_FALSE(off.quick_stop);
    EXPECT_FALSE(off.on);
    EXPECT_EQ(qs.arm, off.arm);
  }
  EXPECT_EQ(r.mock->feedback().power[0], hal::PowerState::kOff);
  EXPECT_EQ(r.mock->feedback().power[1], hal::PowerState::kOff);
  const ControllerStatus st = r.ctl->status();
  EXPECT_EQ(st.bus_refusals.quick_stop, 2U);
  EXPECT_EQ(st.bus_refusals.power_off, 0U);
}

TEST(BusRefusal, RefusedQuickStopAndPowerOffOnFaultAreCountedAndFaultStands) {
  Rig r;
  to_standby(r);
  r.mock->set_status_quick_stop(hal::BusStatus::kIoError);
  r.mock->set_status_power(hal::BusStatus::kIoError);
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kEstop);
  EXPECT_FALSE(r.ctl->last_setpoints().active[0]);  // nothing is commanded any more
  const ControllerStatus st = r.ctl->status();
  EXPECT_EQ(st.bus_refusals.quick_stop, 2U);
  EXPECT_EQ(st.bus_refusals.power_off, 2U);
}

TEST(BusRefusal, RefusedFaultResetRefusesTheReset) {
  Rig r;
  to_standby(r);
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  r.mock->set_status_fault_reset(hal::BusStatus::kIoError);
  EXPECT_EQ(decided(r, CommandKind::kReset).reason, CommandReason::kBusRefused);
  for (int i = 0; i < 10; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->status().bus_refusals.fault_reset, 1U);
  r.mock->set_status_fault_reset(hal::BusStatus::kOk);
  EXPECT_TRUE(decided(r, CommandKind::kReset).accepted());
  EXPECT_GE(r.ticks_until(State::kServoOff, 100), 0);
}

}  // namespace
}  // namespace c3::rt
