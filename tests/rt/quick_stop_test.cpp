// Issue 15 item 2: the controller's Fault entry (e-stop and every other fault) must make
// every bus quick-stop its arms, stop-then-power-off (servo_bus.hpp), and no later servo
// off may turn that into a normal disable. Checked on the three buses: MockBus (what the
// controller asks), SimBus (the plant ramps down, then goes off) and the CANopen master
// with 12 fake CiA 402 drives on the virtual bus (what the drives are told).
#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "c3/hal/canopen/stack.hpp"
#include "c3/kin/robot.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

using test_rig::Hands;
using test_rig::Rig;

constexpr std::array<kin::Arm, 2> kArmsList{kin::Arm::kLeft, kin::Arm::kRight};

TEST(QuickStopOnFault, MockBusGetsQuickStopAndNoServoOffAfterIt) {
  Rig r;
  r.to_teleop();
  Hands h;
  r.run_ms(50.0, &h);
  r.mock->auto_power = false;  // the ramp takes time, as on a real bus
  const std::size_t before = r.mock->power_history_size();
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  for (const kin::Arm a : kArmsList) {
    EXPECT_EQ(r.mock->quick_stops(a), 1U) << kin::index(a);
    EXPECT_TRUE(r.mock->quick_stopping(a)) << "a normal servo off replaced the quick stop";
    EXPECT_EQ(r.mock->feedback().power[kin::index(a)], hal::PowerState::kDisabling);
  }
  const std::size_t n = r.mock->power_history_size();
  ASSERT_GE(n, before + 2);
  for (std::size_t i = before; i < n; ++i) {
    const hal::PowerRequest& p = r.mock->power_history()[i % hal::MockBus::kPowerHistory];
    EXPECT_TRUE(p.quick_stop) << "entry " << i << ": the Fault entry asked for a servo off";
  }
  // Later ticks in Fault, and a reset to ServoOff, keep the quick stop running.
  r.run_ms(5.0, nullptr);
  ASSERT_EQ(r.ctl->reset(), CommandStatus::kOk);
  r.run_ms(5.0, nullptr);
  for (const kin::Arm a : kArmsList) {
    EXPECT_TRUE(r.mock->quick_stopping(a)) << kin::index(a);
  }
}

TEST(QuickStopOnFault, SimBusRampsTheMovingArmDownThenOff) {
  Rig r(true);
  r.to_teleop();
  Hands h;
  // Move the hands sideways at 0.2 m/s so that the arms move when the fault comes.
  for (int k = 0; k < 40; ++k) {
    h.left_mm[0] += 2.0;
    h.right_mm[0] += 2.0;
    r.run_ms(10.0, &h, 10'000'000);
  }
  ASSERT_EQ(r.ctl->state(), State::kTeleop);
  std::size_t jm = 0;
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    if (std::fabs(r.simbus->true_qd()[j]) > std::fabs(r.simbus->true_qd()[jm])) {
      jm = j;
    }
  }
  const double v0 = r.simbus->true_qd()[jm];
  const hal::SimBusConfig sc;
  double ramp_s = 0.0;  // the slowest joint's ramp, v / a
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    ramp_s = std::max(ramp_s, std::fabs(r.simbus->true_qd()[j]) / sc.quick_stop_decel[j]);
  }
  ASSERT_GT(std::fabs(v0), 0.05) << "the arm must move for this test";
  ASSERT_EQ(r.ctl->inject_fault(), CommandStatus::kOk);  // any Fault, not only the e-stop
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  const double a = sc.quick_stop_decel[jm];
  // On the ramp, not stopped dead: one tick took at most a x dt off the speed.
  EXPECT_NE(r.simbus->true_qd()[jm], 0.0);
  EXPECT_NEAR(std::fabs(r.simbus->true_qd()[jm]), std::fabs(v0) - a * 1e-4, 2.0 * a * 1e-4);
  EXPECT_EQ(r.ctl->status().state, State::kFault);
  int ticks = 0;
  hal::Feedback fb;
  for (; ticks < 1000; ++ticks) {
    (void)r.bus->read_feedback(r.now, fb);
    if (fb.power[0] == hal::PowerState::kOff && fb.power[1] == hal::PowerState::kOff) {
      break;
    }
    r.tick();
  }
  EXPECT_LT(ticks, 1000) << "the quick stop did not end in power off";
  // The ramp's time in ticks (+2 for where the stop fell within a tick).
  EXPECT_LE(ticks, static_cast<int>(ramp_s / 1e-4) + 2);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_EQ(r.simbus->true_qd()[j], 0.0) << j;
  }
}

// A controller on the CANopen master with 12 fake CiA 402 drives on the virtual bus, both
// arms at home. tick() also records every distinct controlword each drive was given.
struct CanOpenRig {
  // With c.io.enabled, a fake CiA 401 safety I/O node (node 20 on can0) joins the drives,
  // its inputs healthy.
  explicit CanOpenRig(const ControllerConfig& c,
                      std::array<bool, kin::kArms> grippers_closed = {}) {
    hal::VirtualRigConfig rig;
    rig.gripper_start_closed = grippers_closed;
    rig.initial_q_rad = test_rig::home_all();
    cc.io.enabled = c.io.enabled;
    rig.io.initial_inputs = healthy_inputs(c.io);
    // Electric grippers (ADR 0103): a fake CiA 402 drive per arm, node 7 on each arm's bus.
    cc.grippers.enabled = c.gripper.enabled && c.gripper.kind == GripKind::kElectric;
    cc.grippers.drive = c.gripper.electric;
    stack = hal::CanOpenStack::create(cc, hal::CanTransportKind::kVirtual, rig);
    if (stack != nullptr && stack->open() == hal::BusStatus::kOk) {
      ctl = std::make_unique<Controller>(c, *stack);  // too large for the stack
    }
  }
  ~CanOpenRig() {
    if (stack != nullptr) {
      stack->close();
    }
  }
  CanOpenRig(const CanOpenRig&) = delete;
  CanOpenRig& operator=(const CanOpenRig&) = delete;

  void tick() {
    {
      c3::test::NoAllocGuard g;  // the RT step, the bus's cyclic path included
      ctl->rt_step(now, TickTiming{});
    }
    now += cfg::kRtPeriodNs;
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      const std::uint16_t cw = stack->drive(j)->controlword();
      if (cws[j].empty() || cws[j].back() != cw) {
        cws[j].push_back(cw);
      }
    }
  }
  // Ticks until the state is s (at most 2 s); whether it got there.
  bool until(State s) {
    for (int i = 0; i < 20000 && ctl->state() != s; ++i) {
      tick();
    }
    return ctl->state() == s;
  }

  hal::CanOpenConfig cc = hal::make_default_canopen_config();
  std::unique_ptr<hal::CanOpenStack> stack;
  std::unique_ptr<Controller> ctl;  // null when the bus did not open
  std::int64_t now = 1'000'000'000;
  std::array<std::vector<std::uint16_t>, kin::kJoints> cws;
};

TEST(QuickStopOnFault, CanOpenDrivesGetQuickStopThenDisableVoltage) {
  CanOpenRig r(default_controller_config());
  ASSERT_NE(r.ctl, nullptr) << "the CANopen bus did not open";
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_TRUE(r.until(State::kStandby)) << "servo on over CANopen";
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  for (int i = 0; i < 2000; ++i) {  // 200 ms
    r.tick();
  }
  const Controller& ctl = *r.ctl;
  const auto& cws = r.cws;
  const auto& stack = r.stack;
  EXPECT_EQ(ctl.state(), State::kFault);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    SCOPED_TRACE(j);
    const std::vector<std::uint16_t>& v = cws[j];
    ASSERT_GE(v.size(), 3U);
    EXPECT_EQ(v[v.size() - 3], hal::co::kCwEnableOperation);
    EXPECT_EQ(v[v.size() - 2], hal::co::kCwQuickStop) << "0x0007 here: a normal disable";
    EXPECT_EQ(v[v.size() - 1], hal::co::kCwDisableVoltage);
    EXPECT_EQ(stack->drive(j)->state(), hal::co::Cia402State::kSwitchOnDisabled);
  }
}

// Stop category 0 (rt.estop_category = 0): an e-stop removes power at once, no ramp; any
// other Fault is still the quick stop.
ControllerConfig cat0_config() {
  ControllerConfig c = default_controller_config();
  c.estop_category = 0;
  return c;
}

TEST(EstopCategory0, MockBusGetsDisableNowForTheEstopAndQuickStopForOtherFaults) {
  Rig r(false, cat0_config());
  r.to_teleop();
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.mock->calls().disable_now, 2U);
  EXPECT_EQ(r.mock->calls().quick_stop, 0U);
  for (const kin::Arm a : kArmsList) {
    EXPECT_EQ(r.mock->feedback().power[kin::index(a)], hal::PowerState::kOff);
  }
  // Reset, on again: a commanded fault is category 1 whatever the e-stop's category.
  ASSERT_EQ(r.ctl->reset(), CommandStatus::kOk);
  r.tick();
  r.to_teleop();
  ASSERT_EQ(r.ctl->inject_fault(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.mock->calls().disable_now, 2U);
  EXPECT_EQ(r.mock->calls().quick_stop, 2U);
}

TEST(EstopCategory0, TheSimBusArmStopsDeadAndIsOffAtOnce) {
  Rig r(true, cat0_config());
  r.to_teleop();
  Hands h;
  for (int k = 0; k < 40; ++k) {  // sideways at 0.2 m/s: the arms move
    h.left_mm[0] += 2.0;
    h.right_mm[0] += 2.0;
    r.run_ms(10.0, &h, 10'000'000);
  }
  ASSERT_EQ(r.ctl->state(), State::kTeleop);
  double vmax = 0.0;
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    vmax = std::max(vmax, std::fabs(r.simbus->true_qd()[j]));
  }
  ASSERT_GT(vmax, 0.05) << "the arm must move for this test";
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  r.tick();
  ASSERT_EQ(r.ctl->state(), State::kFault);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_EQ(r.simbus->true_qd()[j], 0.0) << j;  // the brakes, not the ramp
  }
  hal::Feedback fb;
  (void)r.bus->read_feedback(r.now, fb);
  EXPECT_EQ(fb.power[0], hal::PowerState::kOff);
  EXPECT_EQ(fb.power[1], hal::PowerState::kOff);
}

TEST(EstopCategory0, CanOpenDrivesGetDisableVoltageWithoutTheQuickStop) {
  CanOpenRig r(cat0_config());
  ASSERT_NE(r.ctl, nullptr) << "the CANopen bus did not open";
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_TRUE(r.until(State::kStandby)) << "servo on over CANopen";
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  // The drives are off within two SYNC periods (the RPDO of the next SYNC, acted on at the
  // one after), plus a tick.
  int ticks = 0;
  for (; ticks < 2000; ++ticks) {
    r.tick();
    bool all_off = true;
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      all_off = all_off && r.stack->drive(j)->state() == hal::co::Cia402State::kSwitchOnDisabled;
    }
    if (all_off) {
      break;
    }
  }
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_LE(ticks, 2 * r.cc.timing.sync_period_ticks + 1);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    SCOPED_TRACE(j);
    const std::vector<std::uint16_t>& v = r.cws[j];
    ASSERT_GE(v.size(), 2U);
    EXPECT_EQ(v[v.size() - 2], hal::co::kCwEnableOperation);
    EXPECT_EQ(v[v.size() - 1], hal::co::kCwDisableVoltage) << "a ramp came first";
  }
  // A quick stop asked now changes nothing: the category 0 stop stands.
  EXPECT_EQ(r.stack->quick_stop(kin::Arm::kLeft), hal::BusStatus::kOk);
  for (int i = 0; i < 100; ++i) {
    r.tick();
  }
  EXPECT_EQ(r.cws[0].back(), hal::co::kCwDisableVoltage);
  // Off: power may come back after a reset (once the drives' fault reset has run, over a
  // few SYNCs: servo-on waits for it).
  ASSERT_EQ(r.ctl->reset(), CommandStatus::kOk);
  ASSERT_TRUE(r.until(State::kServoOff));
  for (int i = 0; i < 4 * r.cc.timing.sync_period_ticks; ++i) {
    r.tick();
  }
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  EXPECT_TRUE(r.until(State::kStandby))
      << "servo on after a category 0 stop: " << to_string(r.ctl->state()) << ", "
      << r.ctl->status().bus_refusals.power_on << " servo-on refusals";
}

// A rig whose bus opened with the fake CiA 401 node, powered up to Standby.
::testing::AssertionResult powered_with_io_node(CanOpenRig& r) {
  if (r.ctl == nullptr) {
    return ::testing::AssertionFailure()
           << "the CANopen bus did not open: " << r.stack->master().boot_report().message;
  }
  if (r.stack->io_node() == nullptr) {
    return ::testing::AssertionFailure() << "no fake I/O node on the rig";
  }
  if (r.ctl->servo_on() != CommandStatus::kOk || !r.until(State::kStandby)) {
    return ::testing::AssertionFailure() << "servo on: " << to_string(r.ctl->last_fault());
  }
  return ::testing::AssertionSuccess();
}

// The safety inputs over CANopen (issue 10 item 2): the e-stop button on the fake CiA 401
// node puts the controller in Fault within two SYNC cycles and a tick (sampled at one SYNC,
// its TPDO read after it), and the lamps the controller lights reach the node's outputs.
TEST(SafetyInputsOverCanOpen, TheEstopButtonFaultsWithinTwoSyncsAndTheLampsReachTheNode) {
  ControllerConfig c = default_controller_config();
  c.io.enabled = true;
  CanOpenRig r(c);
  ASSERT_TRUE(powered_with_io_node(r));
  hal::FakeIoNode& io = *r.stack->io_node();
  for (int i = 0; i < 3 * r.cc.timing.sync_period_ticks; ++i) {
    r.tick();
  }
  EXPECT_EQ(io.outputs(), 1U << 0) << "the servo lamp";
  EXPECT_TRUE(r.ctl->status().io.monitored);
  io.set_inputs(static_cast<std::uint8_t>(healthy_inputs(c.io) & ~1U));  // channel A opens
  int ticks = 0;
  while (r.ctl->state() != State::kFault && ticks < 1000) {
    r.tick();
    ++ticks;
  }
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kEstopInput);
  EXPECT_LE(ticks, 2 * r.cc.timing.sync_period_ticks + 1);
  for (int i = 0; i < 3 * r.cc.timing.sync_period_ticks; ++i) {
    r.tick();
  }
  EXPECT_EQ(io.outputs(), 1U << 2) << "the fault lamp alone";
  // Released and the reset button pressed on the node: ServoOff.
  io.set_inputs(healthy_inputs(c.io));
  for (int i = 0; i < 3 * r.cc.timing.sync_period_ticks; ++i) {
    r.tick();
  }
  io.set_inputs(static_cast<std::uint8_t>(healthy_inputs(c.io) | (1U << 3)));
  EXPECT_TRUE(r.until(State::kServoOff));
  // The node goes silent: Fault safety_io_lost.
  io.set_silent(true);
  EXPECT_TRUE(r.until(State::kFault));
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kSafetyIoLost);
}

// The grippers' valves over CANopen (issue 10 item 3): a grip command's valve bit reaches
// the fake CiA 401 node's outputs (0x6200:01, RPDO1) within two SYNCs and a tick, beside
// the lamps, and stays there through an e-stop.
TEST(GrippersOverCanOpen, TheValveBitReachesTheNodeWithinTwoSyncsAndHoldsThroughAnEstop) {
  ControllerConfig c = default_controller_config();
  c.io.enabled = true;
  c.gripper.enabled = true;
  CanOpenRig r(c);
  ASSERT_TRUE(powered_with_io_node(r));
  hal::FakeIoNode& io = *r.stack->io_node();
  const CommandTicket t = r.ctl->submit(CommandKind::kGripClose, kArmRightBit);
  ASSERT_EQ(t.status, CommandStatus::kOk);
  const unsigned valve = 1U << c.gripper.right_valve_bit;
  int ticks = 0;
  while ((io.outputs() & valve) == 0U && ticks < 1000) {
    r.tick();
    ++ticks;
  }
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->outcome(t.id, o));
  EXPECT_TRUE(o.accepted()) << to_string(o.reason);
  EXPECT_LE(ticks, 2 * r.cc.timing.sync_period_ticks + 1);
  EXPECT_EQ(io.outputs(), (1U << 0) | valve) << "the servo lamp and the right valve";
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  ASSERT_TRUE(r.until(State::kFault));
  for (int i = 0; i < 3 * r.cc.timing.sync_period_ticks; ++i) {
    r.tick();
  }
  EXPECT_EQ(io.outputs(), (1U << 2) | valve) << "the fault lamp, and the gripper still holds";
}

ControllerConfig with_electric_grippers() {
  ControllerConfig c = default_controller_config();
  c.gripper.enabled = true;
  c.gripper.kind = GripKind::kElectric;
  c.gripper.electric.open_width_m = 0.080;
  c.gripper.electric.closed_width_m = 0.010;
  c.gripper.electric.speed_m_s = 0.35;  // 70 mm in 0.2 s
  c.gripper.electric.accel_m_s2 = 5.0;
  return c;
}

::testing::AssertionResult powered_with_electric_grippers(CanOpenRig& r) {
  if (r.ctl == nullptr) {
    return ::testing::AssertionFailure()
           << "the CANopen bus did not open: " << r.stack->master().boot_report().message;
  }
  if (r.stack->gripper(0) == nullptr || r.stack->gripper(1) == nullptr) {
    return ::testing::AssertionFailure() << "no fake grippers on the rig";
  }
  if (r.ctl->servo_on() != CommandStatus::kOk || !r.until(State::kStandby)) {
    return ::testing::AssertionFailure() << "servo on: " << to_string(r.ctl->last_fault());
  }
  for (int i = 0; i < 20000 && !(r.ctl->status().grippers[0].measured.valid &&
                                 r.ctl->status().grippers[1].measured.valid);
       ++i) {
    r.tick();
  }
  if (!r.ctl->status().grippers[0].measured.valid || !r.ctl->status().grippers[1].measured.valid) {
    return ::testing::AssertionFailure() << "the grippers did not come up";
  }
  return ::testing::AssertionSuccess();
}

// ADR 0103: an electric gripper over CANopen. A grip command becomes a profile position
// set-point on the right arm's gripper drive within three SYNCs and a tick, the jaws close
// at the profile speed (the left one stops on a part), and an e-stop changes nothing of
// either: the drives keep their set-points and stay enabled while the arms go off.
TEST(GrippersOverCanOpen, AnElectricGripperTakesASetPointAndHoldsThroughAnEstop) {
  const ControllerConfig c = with_electric_grippers();
  CanOpenRig r(c);
  ASSERT_TRUE(powered_with_electric_grippers(r));
  hal::FakeDrive& right = *r.stack->gripper(1);
  hal::FakeDrive& left = *r.stack->gripper(0);
  left.set_part(true, 45'000);  // a 45 mm part in the left jaws
  const CommandTicket t = r.ctl->submit(CommandKind::kGripClose, kArmRightBit | kArmLeftBit);
  ASSERT_EQ(t.status, CommandStatus::kOk);
  int ticks = 0;
  while (right.counters().set_points == 0U && ticks < 1000) {
    r.tick();
    ++ticks;
  }
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->outcome(t.id, o));
  EXPECT_TRUE(o.accepted()) << to_string(o.reason);
  EXPECT_LE(ticks, 3 * r.cc.timing.sync_period_ticks + 1);
  EXPECT_EQ(right.target_counts(), 10'000) << "the closed width";
  while (r.ctl->status().grippers[1].measured.closed_fraction < 1.0 && ticks < 20000) {
    r.tick();
    ++ticks;
  }
  EXPECT_GE(ticks, 1800) << "the jaws move at the profile speed";
  EXPECT_LE(ticks, 3000);
  for (int i = 0; i < 500; ++i) {
    r.tick();
  }
  EXPECT_NEAR(r.ctl->status().grippers[0].measured.closed_fraction, 0.5, 1e-3) << "on the part";
  ASSERT_EQ(r.ctl->estop(), CommandStatus::kOk);
  ASSERT_TRUE(r.until(State::kFault));
  for (int i = 0; i < 4000; ++i) {  // 0.4 s: the arms' quick stop and disable are over
    r.tick();
  }
  EXPECT_EQ(r.ctl->status().power[0], hal::PowerState::kOff);
  for (hal::FakeDrive* g : {&left, &right}) {
    EXPECT_EQ(g->state(), hal::co::Cia402State::kOperationEnabled) << "the gripper keeps its power";
    EXPECT_EQ(g->target_counts(), 10'000);
    EXPECT_EQ(g->counters().set_points, 1U) << "nothing commanded it again";
  }
  EXPECT_GE(r.ctl->status().grippers[1].measured.closed_fraction, 1.0);
  EXPECT_TRUE(left.part_blocks()) << "still pressing on the part";
}

// A gripper drive that holds a part when the controller starts (its jaws closed): the
// controller takes that as the gripper's command without moving it, so that `grip open`
// opens it (a first version believed every gripper open at start, and `grip open` then
// changed nothing).
TEST(GrippersOverCanOpen, AnElectricGripperClosedAtStartIsKnownClosedAndOpensOnCommand) {
  CanOpenRig r(with_electric_grippers(), {true, false});
  ASSERT_TRUE(powered_with_electric_grippers(r));
  hal::FakeDrive& left = *r.stack->gripper(0);
  EXPECT_TRUE(r.ctl->status().grippers[0].closed) << "the jaws' state, taken as the command";
  EXPECT_FALSE(r.ctl->status().grippers[1].closed);
  EXPECT_EQ(r.ctl->status().grippers[0].closes, 0U) << "nobody closed it";
  EXPECT_NEAR(r.ctl->status().grippers[0].measured.closed_fraction, 1.0, 1e-9);
  const std::uint64_t before = left.counters().set_points;
  const CommandTicket t = r.ctl->submit(CommandKind::kGripOpen, kArmLeftBit);
  ASSERT_EQ(t.status, CommandStatus::kOk);
  int ticks = 0;
  while (left.counters().set_points == before && ticks < 1000) {
    r.tick();
    ++ticks;
  }
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->outcome(t.id, o));
  EXPECT_TRUE(o.accepted()) << to_string(o.reason);
  EXPECT_LE(ticks, 5 * r.cc.timing.sync_period_ticks + 1)
      << "a set-point within the gripper's PDO period";
  EXPECT_EQ(left.target_counts(), 80'000) << "the open width";
  while (r.ctl->status().grippers[0].measured.closed_fraction > 0.0 && ticks < 20000) {
    r.tick();
    ++ticks;
  }
  EXPECT_NEAR(r.ctl->status().grippers[0].measured.closed_fraction, 0.0, 1e-9) << "opened";
  EXPECT_FALSE(r.ctl->status().grippers[0].closed);
  EXPECT_EQ(r.ctl->status().grippers[0].opens, 1U);
}

// A lost gripper node is the gripper's fault: reported in its sample (status, telemetry),
// and the controller neither faults nor stops an arm for it (ADR 0103).
TEST(GrippersOverCanOpen, ASilentElectricGripperIsReportedAndNoArmStops) {
  CanOpenRig r(with_electric_grippers());
  ASSERT_TRUE(powered_with_electric_grippers(r));
  for (Event e; r.ctl->rt_events().try_pop(e);) {
  }  // the ring empty: the event below has room
  r.stack->gripper(0)->set_silent(true);
  int ticks = 0;
  while ((r.ctl->status().grippers[0].measured.faults & hal::kFaultHeartbeatLost) == 0U &&
         ticks < 5000) {
    r.tick();
    ++ticks;
  }
  EXPECT_LE(ticks, 10 * r.cc.timing.heartbeat_timeout_ms + 2 * r.cc.timing.sync_period_ticks);
  EXPECT_FALSE(r.ctl->status().grippers[0].measured.valid);
  EXPECT_EQ(r.ctl->state(), State::kStandby);
  // A grip command for it is refused with the reason, and moves nothing; the other
  // gripper still takes one.
  const CommandTicket t = r.ctl->submit(CommandKind::kGripClose, kArmLeftBit);
  ASSERT_EQ(t.status, CommandStatus::kOk);
  r.tick();
  CommandOutcome o;
  ASSERT_TRUE(r.ctl->outcome(t.id, o));
  EXPECT_EQ(o.reason, CommandReason::kGripperUnavailable) << to_string(o.reason);
  EXPECT_FALSE(r.ctl->status().grippers[0].closed);
  const CommandTicket t2 = r.ctl->submit(CommandKind::kGripClose, kArmRightBit);
  r.tick();
  ASSERT_TRUE(r.ctl->outcome(t2.id, o));
  EXPECT_TRUE(o.accepted()) << to_string(o.reason);
  // The event says when it went (drained like the logger does).
  bool event = false;
  Event e;
  while (r.ctl->rt_events().try_pop(e)) {
    event = event || (e.kind == EventKind::kGripperState && e.arm == 0 && e.value == 1.0);
  }
  EXPECT_TRUE(event) << "a gripper_state event for the left gripper";
  EXPECT_EQ(r.ctl->status().power[0], hal::PowerState::kOn);
  EXPECT_EQ(r.ctl->status().power[1], hal::PowerState::kOn);
}

}  // namespace
}  // namespace c3::rt
