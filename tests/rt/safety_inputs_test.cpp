// The Controller's reactions to the safety inputs (issue 10 item 2, ADR 0100), on the
// MockBus (a new input sample every tick) and on the SimBus with the deployed exchange (a
// sample every SYNC, 25 ticks). Bounds are in ticks of the 100 us period; every tick runs
// under the allocation guard (rig.hpp).
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "c3/rt/safety_io.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

using test_rig::decided;
using test_rig::events;
using test_rig::Hands;
using test_rig::Rig;

constexpr unsigned kA = 1U << 0;
constexpr unsigned kB = 1U << 1;
constexpr unsigned kEnable = 1U << 2;
constexpr unsigned kReset = 1U << 3;
constexpr unsigned kDoor = 1U << 4;
constexpr unsigned kHealthy = kA | kB | kEnable | kDoor;

ControllerConfig io_config() {
  ControllerConfig c = default_controller_config();
  c.io.enabled = true;
  return c;
}

// A MockBus rig with a healthy I/O node.
struct IoRig : Rig {
  IoRig() : Rig(false, io_config()) { set(kHealthy); }
  void set(unsigned bits, bool valid = true) {
    mock->set_io(true, valid, static_cast<std::uint8_t>(bits));
  }
};

TEST(SafetyInputs, TheEstopInputFaultsTheNextTickWithAQuickStopFromTeleop) {
  IoRig r;
  r.to_teleop();
  const std::uint64_t qs_left = r.mock->quick_stops(kin::Arm::kLeft);
  r.set(kHealthy & ~kB);  // channel B opens
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kEstopInput);
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kLeft), qs_left + 1);  // stop category 1
  EXPECT_GE(r.mock->quick_stops(kin::Arm::kRight), 1U);
  // A reset while it is pressed is refused, and says why.
  EXPECT_EQ(decided(r, CommandKind::kReset).reason, CommandReason::kInputsUnhealthy);
  EXPECT_EQ(r.ctl->state(), State::kFault);
  // Released with the door open: still refused. Closed: accepted, ServoOff.
  r.set(kHealthy & ~kDoor);
  r.tick();
  EXPECT_EQ(decided(r, CommandKind::kReset).reason, CommandReason::kInputsUnhealthy);
  r.set(kHealthy);
  r.tick();
  EXPECT_TRUE(decided(r, CommandKind::kReset).accepted());
  EXPECT_EQ(r.ctl->state(), State::kServoOff);  // in the tick that took it
}

TEST(SafetyInputs, TheEstopInputFaultsFromEveryStateIncludingServoOff) {
  IoRig r;
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kServoOff);
  r.set(kHealthy & ~kA);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kEstopInput);
  // Servo-on is refused in Fault: no arm can be powered while the button is down.
  EXPECT_EQ(decided(r, CommandKind::kServoOn).reason, CommandReason::kInFault);
  const std::vector<Event> ev = events(r, EventKind::kSafetyInput);
  ASSERT_FALSE(ev.empty());
  EXPECT_EQ(ev.front().value, static_cast<double>(SafetyInputChange::kEstopPressed));
}

TEST(SafetyInputs, ADiscrepancyKeepsTheCellInFaultUntilBothChannelsAreCycled) {
  IoRig r;
  r.tick();
  r.set(kHealthy & ~kA);  // A opens, B never follows (a welded contact)
  const int over = static_cast<int>(r.cfg.io.discrepancy_s / 1e-4) + 2;
  for (int i = 0; i < over; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_TRUE(r.ctl->status().io.discrepancy);
  r.set(kHealthy);  // A closes: both closed, still not trusted
  r.tick();
  EXPECT_EQ(decided(r, CommandKind::kReset).reason, CommandReason::kInputsUnhealthy);
  r.set(kHealthy & ~(kA | kB));  // pressed on both channels, then released
  r.tick();
  r.set(kHealthy);
  r.tick();
  EXPECT_FALSE(r.ctl->status().io.discrepancy);
  EXPECT_TRUE(decided(r, CommandKind::kReset).accepted());
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
}

TEST(SafetyInputs, ALostNodeFaultsAndBlocksTheReset) {
  IoRig r;
  r.to_teleop();
  r.set(kHealthy, /*valid=*/false);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kSafetyIoLost);
  EXPECT_EQ(decided(r, CommandKind::kReset).reason, CommandReason::kInputsUnhealthy);
  r.set(kHealthy);
  r.tick();
  EXPECT_TRUE(decided(r, CommandKind::kReset).accepted());
  // A bus with no node at all, while the controller is told to act on one: Fault.
  Rig none(false, io_config());
  none.tick();
  EXPECT_EQ(none.ctl->state(), State::kFault);
  EXPECT_EQ(none.ctl->last_fault(), FaultReason::kSafetyIoLost);
}

TEST(SafetyInputs, ReleasingTheEnablingSwitchIsAControlledStopWithPowerKept) {
  IoRig r;
  r.to_teleop();
  const std::uint64_t qs = r.mock->quick_stops(kin::Arm::kLeft);
  Hands h;
  r.set(kHealthy & ~kEnable);
  r.run_ms(0.1, &h);
  EXPECT_EQ(r.ctl->state(), State::kStopping);  // category 2: the Stopping profile
  ASSERT_GE(r.ticks_until(State::kStandby, 5000, &h), 0);
  // Power kept, no quick stop; and with hands in view it does not engage again while the
  // switch is released.
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kLeft), qs);
  EXPECT_EQ(r.ctl->status().power[0], hal::PowerState::kOn);
  r.run_ms(200.0, &h);
  EXPECT_EQ(r.ctl->state(), State::kStandby);
  // Held again: teleoperation resumes from a new reference.
  r.set(kHealthy);
  EXPECT_GE(r.ticks_until(State::kTeleop, 3000, &h), 0);
}

TEST(SafetyInputs, AnOpenDoorStopsAJogAndRefusesNewMotionWithTheReason) {
  IoRig r;
  r.tick();
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  JogRequest j;
  j.arm = 0;
  j.frame = JogFrame::kJoint;
  j.axis[0] = 0.5;
  std::uint64_t seq = r.ctl->jog(j);
  r.tick();
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->jog_outcome(0, seq, o));
  ASSERT_TRUE(o.accepted());
  for (int i = 0; i < 100; ++i) {
    r.tick();
  }
  (void)events(r, EventKind::kNone);
  r.set(kHealthy & ~kDoor);
  (void)r.ctl->jog(j);  // still held: the door wins
  r.tick();
  Event e;
  bool stopped = false;
  while (r.ctl->rt_events().try_pop(e)) {
    stopped = stopped ||
              (e.kind == EventKind::kJogStopped && e.value == static_cast<double>(JogEnd::kGuard));
  }
  EXPECT_TRUE(stopped);
  // New jogs and a move-home: refused with the door's reason; nothing moves once at rest.
  seq = r.ctl->jog(j);
  r.tick();
  ASSERT_TRUE(r.ctl->jog_outcome(0, seq, o));
  EXPECT_EQ(o.reason, CommandReason::kDoorOpen);
  for (int i = 0; i < 2000; ++i) {
    r.tick();
  }
  const JointVec q = r.ctl->published().q_cmd[0];
  const MoveRequest mh = r.ctl->move_home(kArmLeftBit);
  if (mh.reason == CommandReason::kNone) {  // planned (the arm is off home): the RT task refuses
    r.tick();
    ASSERT_TRUE(r.ctl->outcome(mh.ticket.id, o));
    EXPECT_EQ(o.reason, CommandReason::kDoorOpen);
  }
  for (int i = 0; i < 100; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.ctl->published().q_cmd[0], q);
  // The enabling switch released instead: its own reason.
  r.set(kHealthy & ~kEnable);
  r.tick();
  seq = r.ctl->jog(j);
  r.tick();
  ASSERT_TRUE(r.ctl->jog_outcome(0, seq, o));
  EXPECT_EQ(o.reason, CommandReason::kNotEnabled);
}

TEST(SafetyInputs, TheResetButtonResetsOnItsPressOnlyWhenTheInputsAreHealthy) {
  IoRig r;
  r.tick();
  r.set(kHealthy & ~kA);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  // Pressed while the e-stop is down: refused (the event says why).
  r.set((kHealthy & ~kA) | kReset);
  r.tick();
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  std::vector<Event> ev = events(r, EventKind::kSafetyInput);
  bool refused = false;
  for (const Event& e : ev) {
    refused = refused || (e.value == static_cast<double>(SafetyInputChange::kResetPressed) &&
                          e.limit == static_cast<double>(CommandReason::kInputsUnhealthy));
  }
  EXPECT_TRUE(refused);
  // E-stop released with the button still held: no new press, no reset.
  r.set(kHealthy | kReset);
  r.tick();
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  // Up, then pressed: reset, ServoOff within two ticks.
  r.set(kHealthy);
  r.tick();
  r.set(kHealthy | kReset);
  r.tick();
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
}

TEST(SafetyInputs, TheLampsShowServoTeleopAndFault) {
  IoRig r;
  r.tick();
  EXPECT_EQ(r.ctl->last_setpoints().io_outputs, 0U);
  r.to_teleop();
  r.tick();
  EXPECT_EQ(r.ctl->last_setpoints().io_outputs, (1U << 0) | (1U << 1));
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_NE(r.ctl->last_setpoints().io_outputs & (1U << 2), 0U);
  EXPECT_EQ(r.ctl->last_setpoints().io_outputs & (1U << 1), 0U);
}

// On the deployed exchange (a SYNC every 25 ticks, inputs sampled at SYNC): the e-stop
// input reaches Fault within one exchange period plus a tick, and the plant stops on the
// quick stop ramp.
TEST(SafetyInputs, OnTheSimBusTheEstopTakesAtMostOneSyncAndATick) {
  hal::SimBusConfig sc;
  sc.initial_q = test_rig::home_all();
  sc.enable_delay_s = 0.002;
  sc.exchange_period_ticks = 25;
  sc.io_node = true;
  const ControllerConfig cfg = io_config();
  sc.io_initial_inputs = healthy_inputs(cfg.io);
  auto bus_owner = std::make_unique<hal::SimBus>(sc);  // both too big for the stack
  hal::SimBus& bus = *bus_owner;
  ASSERT_EQ(bus.open(), hal::BusStatus::kOk);
  auto ctl_owner = std::make_unique<Controller>(cfg, bus);
  Controller& ctl = *ctl_owner;
  std::int64_t now = 1'000'000'000;
  auto tick = [&] {
    {
      c3::test::NoAllocGuard g;
      ctl.rt_step(now);
    }
    now += cfg.period_ns;
  };
  tick();
  ASSERT_EQ(ctl.servo_on(), CommandStatus::kOk);
  for (int i = 0; i < 1000 && ctl.state() != State::kStandby; ++i) {
    tick();
  }
  ASSERT_EQ(ctl.state(), State::kStandby);
  EXPECT_EQ(bus.io_outputs(), 1U << 0);             // the servo lamp, through the bus
  for (int offset = 0; offset < 25; offset += 7) {  // wherever in the SYNC period it happens
    for (int i = 0; i < offset; ++i) {
      tick();
    }
    bus.set_io_inputs(static_cast<std::uint8_t>(kHealthy & ~kA));
    int ticks = 0;
    while (ctl.state() != State::kFault && ticks < 100) {
      tick();
      ++ticks;
    }
    EXPECT_EQ(ctl.state(), State::kFault);
    EXPECT_LE(ticks, 26) << "offset " << offset;
    EXPECT_EQ(ctl.last_fault(), FaultReason::kEstopInput);
    // Released, reset, powered again for the next offset.
    bus.set_io_inputs(static_cast<std::uint8_t>(kHealthy));
    for (int i = 0; i < 2000 && ctl.status().power[0] != hal::PowerState::kOff; ++i) {
      tick();
    }
    for (int i = 0; i < 30; ++i) {
      tick();
    }
    ASSERT_EQ(ctl.reset(), CommandStatus::kOk);
    for (int i = 0; i < 100 && ctl.state() != State::kServoOff; ++i) {
      tick();
    }
    ASSERT_EQ(ctl.state(), State::kServoOff);
    ASSERT_EQ(ctl.servo_on(), CommandStatus::kOk);
    for (int i = 0; i < 1000 && ctl.state() != State::kStandby; ++i) {
      tick();
    }
    ASSERT_EQ(ctl.state(), State::kStandby);
  }
}

}  // namespace
}  // namespace c3::rt
