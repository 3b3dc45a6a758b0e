// The grippers in the whole controller (issue 10 item 3, ADR 0101): the hand closes and
// opens them in Teleop, c3-ctl's grip command in Standby and Teleop and its refusals, the
// valve bits on the I/O node's outputs, a gripper holding through an e-stop, and the
// simulated jaws on the SimBus at the deployed exchange. Bounds are in ticks of the 100 us
// period; every tick and every IK step runs under the allocation guard (rig.hpp).
#include <cstdint>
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

constexpr unsigned kEnable = 1U << 2;
constexpr unsigned kDoor = 1U << 4;
constexpr unsigned kLeftValve = 1U << 3;
constexpr unsigned kRightValve = 1U << 4;
constexpr int kFrameTicks = 100;  // the rig's 10 ms frames

ControllerConfig gripper_config() {
  ControllerConfig c = default_controller_config();
  c.io.enabled = true;  // the valves are the I/O node's outputs
  c.gripper.enabled = true;
  return c;
}

int dwell_ticks(const ControllerConfig& c) {
  return static_cast<int>(c.gripper.dwell_s * 1e9 / static_cast<double>(c.period_ns));
}

// A MockBus rig with a healthy I/O node and grippers.
struct GripRig : Rig {
  explicit GripRig(ControllerConfig c = gripper_config()) : Rig(false, c) { set(healthy()); }
  [[nodiscard]] unsigned healthy() const { return healthy_inputs(cfg.io); }
  void set(unsigned bits) { mock->set_io(true, true, static_cast<std::uint8_t>(bits)); }
  [[nodiscard]] unsigned valves() const {
    return ctl->last_setpoints().io_outputs & (kLeftValve | kRightValve);
  }
  // Ticks with hand frames until the left valve reads `closed` (-1 if not within max).
  int ticks_until_left_valve(bool closed, const Hands& h, int max_ticks) {
    for (int i = 0; i < max_ticks; ++i) {
      if (((valves() & kLeftValve) != 0U) == closed) {
        return i;
      }
      run_ms(0.1, &h);
    }
    return -1;
  }
};

TEST(GripperTeleop, AFistClosesTheGripperWithinTheDwellAndAFrameAndAnOpenHandOpensIt) {
  GripRig r;
  r.to_teleop();
  Hands h;              // mirror mode (default): the right hand drives the left arm
  r.run_ms(200.0, &h);  // the open hand's level settles: the baseline
  ASSERT_EQ(r.ctl->state(), State::kTeleop);
  ASSERT_EQ(r.valves(), 0U);
  (void)events(r, EventKind::kGrip);
  h.right_grab = 1.0F;
  const int bound = dwell_ticks(r.cfg) + kFrameTicks + 1;
  const int closed = r.ticks_until_left_valve(true, h, 3 * bound);
  EXPECT_GE(closed, dwell_ticks(r.cfg)) << "no faster than the dwell";
  EXPECT_LE(closed, bound);
  EXPECT_EQ(r.valves(), kLeftValve) << "the right arm's gripper stays open";
  EXPECT_TRUE(r.ctl->last_setpoints().grip_close[0]);
  r.tick();  // the status of this tick
  const ControllerStatus st = r.ctl->status();
  EXPECT_TRUE(st.grippers_enabled);
  EXPECT_TRUE(st.grippers[0].closed);
  EXPECT_EQ(st.grippers[0].source, GripSource::kHand);
  const std::vector<Event> ev = events(r, EventKind::kGrip);
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_EQ(ev[0].arm, 0U);
  EXPECT_EQ(ev[0].value, 1.0);
  EXPECT_EQ(ev[0].limit, static_cast<double>(GripSource::kHand));
  h.right_grab = 0.0F;
  const int opened = r.ticks_until_left_valve(false, h, 3 * bound);
  EXPECT_GE(opened, dwell_ticks(r.cfg));
  EXPECT_LE(opened, bound);
  EXPECT_EQ(r.ctl->state(), State::kTeleop) << "gripping moves no arm out of Teleop";
}

// A hand that flickers between fist and open faster than the dwell never moves the valve.
TEST(GripperTeleop, AFlickeringHandDoesNotChatterTheValve) {
  GripRig r;
  r.to_teleop();
  Hands h;
  r.run_ms(200.0, &h);  // the baseline: open
  (void)events(r, EventKind::kGrip);
  for (int i = 0; i < 40; ++i) {
    h.right_grab = (i % 2 == 0) ? 1.0F : 0.0F;
    r.run_ms(50.0, &h);  // half the dwell each
    EXPECT_EQ(r.valves(), 0U) << i;
  }
  EXPECT_TRUE(events(r, EventKind::kGrip).empty());
}

// Engaging (or re-clutching) never moves the jaws: a fist held at the clutch is the
// baseline, and a hand re-acquired open after the gripper closed leaves it closed. A
// command stands until the hand's level next changes.
TEST(GripperTeleop, AClutchNeverMovesTheJawsAndACommandStandsUntilTheHandChanges) {
  GripRig r;
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  Hands h;
  h.right_grab = 1.0F;  // a fist from the first frame
  ASSERT_GE(r.ticks_until(State::kTeleop, 2000, &h), 0);
  r.run_ms(static_cast<double>(r.cfg.gripper.dwell_s) * 1e3 + 50.0, &h);
  EXPECT_EQ(r.valves(), 0U) << "the fist at the clutch is where the hand starts";
  h.right_grab = 0.0F;
  r.run_ms(200.0, &h);
  h.right_grab = 1.0F;
  r.run_ms(200.0, &h);
  ASSERT_EQ(r.valves(), kLeftValve) << "open, then a fist: closed";
  // The hand leaves and comes back open (a new track): the gripper keeps the part.
  r.run_ms(50.0, nullptr);
  h.right_grab = 0.0F;
  h.right_id = 12;
  ASSERT_GE(r.ticks_until(State::kTeleop, 20000, &h), 0) << to_string(r.ctl->state());
  r.run_ms(500.0, &h);
  EXPECT_TRUE(r.ctl->status().arm_following[0]);
  EXPECT_EQ(r.valves(), kLeftValve) << "an open hand at the re-clutch drops nothing";
  // The operator opens it from c3-ctl while a fist is held: it stays open.
  h.right_grab = 1.0F;
  r.run_ms(200.0, &h);
  EXPECT_TRUE(decided(r, CommandKind::kGripOpen, kArmLeftBit).accepted());
  EXPECT_EQ(r.valves(), 0U);
  r.run_ms(500.0, &h);
  EXPECT_EQ(r.valves(), 0U) << "a command stands until the hand's level changes";
  EXPECT_EQ(r.ctl->status().grippers[0].source, GripSource::kCommand);
  // The hand opens, then closes again: the hand has the gripper back.
  h.right_grab = 0.0F;
  r.run_ms(200.0, &h);
  h.right_grab = 1.0F;
  r.run_ms(200.0, &h);
  EXPECT_EQ(r.valves(), kLeftValve);
  EXPECT_EQ(r.ctl->status().grippers[0].closes, 2U);
}

TEST(GripperCommand, AcceptedInStandbyAndTeleopRefusedElsewhereWithTheReason) {
  GripRig r;
  r.tick();
  EXPECT_EQ(decided(r, CommandKind::kGripClose).reason, CommandReason::kNotPowered);
  EXPECT_EQ(r.valves(), 0U) << "a refused grip moves nothing";
  ASSERT_EQ(r.ctl->submit(CommandKind::kServoOn, kArmRightBit).status, CommandStatus::kOk)
      << "the right arm alone";
  ASSERT_GE(r.ticks_until(State::kStandby, 1000), 0);
  EXPECT_EQ(decided(r, CommandKind::kGripClose, kArmLeftBit).reason, CommandReason::kNoArm)
      << "the left arm is off";
  EXPECT_TRUE(decided(r, CommandKind::kGripClose, kArmsBoth).accepted());
  EXPECT_EQ(r.valves(), kRightValve) << "only the powered arm's gripper";
  // The guards hold the jaws as they hold the arms.
  r.set(r.healthy() & ~kEnable);
  r.tick();
  EXPECT_EQ(decided(r, CommandKind::kGripOpen).reason, CommandReason::kNotEnabled);
  r.set(r.healthy() & ~kDoor);
  r.tick();
  EXPECT_EQ(decided(r, CommandKind::kGripOpen).reason, CommandReason::kDoorOpen);
  EXPECT_EQ(r.valves(), kRightValve);
  r.set(r.healthy());
  r.tick();
  EXPECT_TRUE(decided(r, CommandKind::kGripOpen, kArmRightBit).accepted());
  EXPECT_EQ(r.valves(), 0U);
  // No grippers in the cell: refused whatever the state.
  ControllerConfig none = default_controller_config();
  Rig plain(false, none);
  plain.tick();
  EXPECT_EQ(decided(plain, CommandKind::kGripClose).reason, CommandReason::kNoGripper);
}

// An e-stop must not drop what a gripper holds: the valve stays energised through the
// Fault, a grip is refused there, and the reset changes nothing of it.
TEST(GripperCommand, AGripperKeepsItsCommandThroughAnEstopAndTheReset) {
  GripRig r;
  r.to_teleop();
  ASSERT_TRUE(decided(r, CommandKind::kGripClose).accepted());
  ASSERT_EQ(r.valves(), kLeftValve | kRightValve);
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  for (int i = 0; i < 200; ++i) {
    r.tick();
    ASSERT_EQ(r.valves(), kLeftValve | kRightValve) << "tick " << i;
  }
  EXPECT_EQ(decided(r, CommandKind::kGripOpen).reason, CommandReason::kInFault);
  EXPECT_EQ(r.valves(), kLeftValve | kRightValve);
  EXPECT_TRUE(decided(r, CommandKind::kReset).accepted());
  r.tick();
  EXPECT_EQ(r.ctl->state(), State::kServoOff);
  EXPECT_EQ(r.valves(), kLeftValve | kRightValve);
}

// Releasing the enabling switch stops teleoperation (category 2): from then on the hand no
// longer drives the gripper, which keeps its command.
TEST(GripperTeleop, OutsideTeleopTheHandNoLongerDrivesTheGripper) {
  GripRig r;
  r.to_teleop();
  Hands h;
  r.run_ms(200.0, &h);  // the baseline: open
  r.set(r.healthy() & ~kEnable);
  ASSERT_GE(r.ticks_until(State::kStandby, 5000, &h), 0);
  h.right_grab = 1.0F;
  r.run_ms(300.0, &h);
  EXPECT_EQ(r.valves(), 0U);
  EXPECT_EQ(r.ctl->state(), State::kStandby);
}

// The SimBus's simulated grippers at the deployed exchange (a SYNC every 25 ticks), without
// an I/O node (no valves: an electric gripper's command only): the jaws reach closed within
// the stroke and two SYNCs, and the status and telemetry carry what the bus measured.
TEST(GripperSim, TheJawsCloseWithinTheStrokeAndTwoSyncs) {
  hal::SimBusConfig sc;
  sc.initial_q = test_rig::home_all();
  sc.enable_delay_s = 0.002;
  sc.exchange_period_ticks = 25;
  sc.grippers = true;
  sc.gripper_stroke_s = 0.15;
  ControllerConfig c = default_controller_config();
  c.gripper.enabled = true;
  c.gripper.left_valve_bit = -1;
  c.gripper.right_valve_bit = -1;
  Rig r(sc, c);
  ASSERT_EQ(r.opened, hal::BusStatus::kOk);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 2000), 0);
  ASSERT_TRUE(decided(r, CommandKind::kGripClose, kArmLeftBit).accepted());
  const int stroke_ticks = static_cast<int>(sc.gripper_stroke_s / 1e-4);
  int ticks = 0;
  while (r.ctl->status().grippers[0].measured.closed_fraction < 1.0 && ticks < 10 * stroke_ticks) {
    r.tick();
    ++ticks;
  }
  EXPECT_GE(ticks, stroke_ticks - 2 * 25) << "the jaws take their stroke";
  EXPECT_LE(ticks, stroke_ticks + 2 * 25 + c.status_every_ticks);
  const ControllerStatus st = r.ctl->status();
  EXPECT_TRUE(st.grippers[0].measured.present);
  EXPECT_DOUBLE_EQ(st.grippers[1].measured.closed_fraction, 0.0) << "the right one stays open";
  RtTelemetry t;
  RtTelemetry newest;
  while (r.ctl->rt_telemetry().try_pop(t)) {
    newest = t;
  }
  EXPECT_TRUE(newest.grip_closed[0]);
  EXPECT_FLOAT_EQ(newest.grip_measured[0], 1.0F);
  EXPECT_FALSE(newest.grip_closed[1]);
}

// ADR 0103: with gripper.kind = "electric" the SimBus moves the jaws at the drive's profile
// speed between the widths (not sim.gripper_stroke_ms), and no valve bit is written: the
// default valve bits are ignored and the I/O node is not needed.
TEST(GripperSim, AnElectricGripperMovesAtItsProfileSpeedAndHasNoValve) {
  hal::SimBusConfig sc;
  sc.initial_q = test_rig::home_all();
  sc.enable_delay_s = 0.002;
  sc.exchange_period_ticks = 25;
  sc.grippers = true;
  sc.gripper_stroke_s = 0.05;  // the pneumatic stroke: not this one
  sc.gripper_electric = true;
  sc.electric.open_width_m = 0.080;
  sc.electric.closed_width_m = 0.010;
  sc.electric.speed_m_s = 0.35;  // 70 mm in 0.2 s
  ControllerConfig c = default_controller_config();
  c.gripper.enabled = true;
  c.gripper.kind = GripKind::kElectric;
  c.gripper.electric = sc.electric;
  ASSERT_TRUE(c.validate().ok()) << c.validate().message() << ": electric needs no I/O node";
  Rig r(sc, c);
  ASSERT_EQ(r.opened, hal::BusStatus::kOk);
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 2000), 0);
  ASSERT_TRUE(decided(r, CommandKind::kGripClose, kArmLeftBit).accepted());
  const int stroke_ticks = 2000;
  int ticks = 0;
  while (r.ctl->status().grippers[0].measured.closed_fraction < 1.0 && ticks < 10 * stroke_ticks) {
    r.tick();
    ++ticks;
  }
  EXPECT_GE(ticks, stroke_ticks - 2 * 25) << "at the profile speed";
  EXPECT_LE(ticks, stroke_ticks + 2 * 25 + c.status_every_ticks);
  EXPECT_EQ(r.ctl->last_setpoints().io_outputs & (kLeftValve | kRightValve), 0U)
      << "an electric gripper has no valve (the default valve bits are not written)";
  EXPECT_TRUE(r.ctl->last_setpoints().grip_close[0]);
  // A bad width is refused with its key.
  c.gripper.electric.closed_width_m = 0.090;
  EXPECT_EQ(c.validate().key, "gripper.closed_width_mm");
}

}  // namespace
}  // namespace c3::rt
