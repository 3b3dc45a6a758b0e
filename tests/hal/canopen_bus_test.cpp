// The CANopen master with 12 fake CiA 402 drives on two virtual buses: boot, servo on, CSP
// tracking, servo off, quick stop, and every fault path with its reaction and its bound
// (docs/canopen.md, "Faults"). Time is simulated: bounds are in RT ticks (100 us).
#include "c3/hal/canopen/canopen_bus.hpp"

#include <linux/can/error.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "c3/hal/can/can_frame.hpp"
#include "c3/hal/canopen/bus_load.hpp"
#include "c3/hal/canopen/stack.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

namespace c3::hal {
namespace {

using co::Cia402State;

constexpr std::int64_t kTick = cfg::kRtPeriodNs;
constexpr int kN = hal::kBusExchangeTicks;  // ticks per SYNC cycle

struct Rig {
  CanOpenConfig cfg;
  std::unique_ptr<CanOpenStack> stack;
  std::int64_t t = 0;
  Feedback fb{};
  Setpoints sp{};
  BusStatus last_write = BusStatus::kOk;

  explicit Rig(CanOpenConfig c = make_default_canopen_config(), VirtualRigConfig rig = {})
      : cfg(std::move(c)) {
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      rig.initial_q_rad[j] = rig.initial_q_rad[j] != 0.0 ? rig.initial_q_rad[j] : 0.1 * double(j);
    }
    stack = CanOpenStack::create(cfg, CanTransportKind::kVirtual, rig);
  }

  void open() {
    ASSERT_EQ(stack->open(), BusStatus::kOk) << stack->master().boot_report().message;
    t = stack->world()->now();
  }

  void tick() {
    t += kTick;
    ASSERT_EQ(stack->read_feedback(t, fb), BusStatus::kOk);
    last_write = stack->write_setpoints(t, sp);
  }

  // Ticks until pred holds (checked after each tick), or -1 after max ticks.
  int until(const std::function<bool()>& pred, int max) {
    for (int i = 1; i <= max; ++i) {
      tick();
      if (pred()) {
        return i;
      }
    }
    return -1;
  }
  void run(int ticks) {
    for (int i = 0; i < ticks; ++i) {
      tick();
    }
  }

  FakeDrive& drive(std::size_t j) { return *stack->drive(j); }
  VirtualCanBus& bus(std::size_t b) { return stack->world()->bus(b); }
  CanOpenDiagnostics diag() const {
    CanOpenDiagnostics d;
    stack->master().diagnostics(d);
    return d;
  }

  void hold_here() {
    sp.q_rad = fb.q_rad;
    sp.active = {true, true};
  }

  // Both arms on, setpoints = feedback.
  void power_on() {
    run(1);
    hold_here();
    ASSERT_EQ(stack->request_power(kin::Arm::kLeft, true), BusStatus::kOk);
    ASSERT_EQ(stack->request_power(kin::Arm::kRight, true), BusStatus::kOk);
    const int n = until(
        [&] { return fb.power[0] == PowerState::kOn && fb.power[1] == PowerState::kOn; }, 40 * kN);
    ASSERT_GT(n, 0) << "servo on did not complete";
    hold_here();
  }
};

TEST(CanOpenBus, BootsTwelveDrivesIntoCsp) {
  Rig r;
  r.open();
  const BootReport& rep = r.stack->master().boot_report();
  EXPECT_EQ(rep.status, BusStatus::kOk);
  EXPECT_GT(rep.sdo_transfers, 12U * 25U);
  EXPECT_EQ(r.stack->exchange_period_ticks(), kN);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    FakeDrive& d = r.drive(j);
    EXPECT_EQ(d.nmt_state(), co::NmtState::kOperational) << j;
    EXPECT_EQ(d.mode_display(), co::kModeCsp) << j;
    EXPECT_EQ(d.interpolation_period_ns(), 2'500'000) << j;
    EXPECT_EQ(d.heartbeat_period_ms(), 20) << j;
    EXPECT_EQ(d.state(), Cia402State::kSwitchOnDisabled) << j;
  }
  r.run(2 * kN);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_NEAR(r.fb.q_rad[j], 0.1 * double(j), 1e-5) << j;
  }
  EXPECT_EQ(r.fb.faults, 0U);
  EXPECT_EQ(r.fb.power[0], PowerState::kOff);
  EXPECT_GT(r.fb.sample_seq, 0U);
}

TEST(CanOpenBus, ServoOnTracksCspAndServoOff) {
  Rig r;
  r.open();
  r.run(1);
  r.hold_here();
  ASSERT_EQ(r.stack->request_power(kin::Arm::kLeft, true), BusStatus::kOk);
  ASSERT_EQ(r.stack->request_power(kin::Arm::kRight, true), BusStatus::kOk);
  EXPECT_EQ(r.fb.power[0], PowerState::kOff);
  r.tick();
  EXPECT_EQ(r.fb.power[0], PowerState::kEnabling);
  // 3 transitions, each one SYNC to reach the drive and one to be reported: <= 8 cycles.
  const int on = r.until(
      [&] { return r.fb.power[0] == PowerState::kOn && r.fb.power[1] == PowerState::kOn; }, 8 * kN);
  ASSERT_GT(on, 0);
  const std::array<double, kin::kJoints> q0 = r.fb.q_rad;
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_NEAR(q0[j], 0.1 * double(j), 1e-5) << "servo on must not move joint " << j;
    EXPECT_EQ(r.drive(j).state(), Cia402State::kOperationEnabled);
  }
  // A 1 Hz sine of 0.2 rad on every joint for 2 s.
  double worst = 0.0;
  const double f = 1.0;
  for (int k = 0; k < 20000; ++k) {
    const double tt = k * 1e-4;
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      r.sp.q_rad[j] = q0[j] + 0.2 * std::sin(2 * std::numbers::pi * f * tt);
    }
    r.tick();
    ASSERT_EQ(r.last_write, BusStatus::kOk);
    if (k > 2000) {  // after the start-up transient
      for (std::size_t j = 0; j < kin::kJoints; ++j) {
        const double cmd = q0[j] + 0.2 * std::sin(2 * std::numbers::pi * f * tt);
        worst = std::max(worst, std::abs(cmd - r.fb.q_rad[j]));
      }
    }
  }
  // Latency from setpoint to feedback: <= 2.5 ms to the exchange, 2.5 ms to the SYNC that
  // applies it, 2.5 ms of interpolation, the drive's 4 ms lag (a ramp's steady error is
  // v * tau), <= 2.6 ms until the sample is read: <= 14.1 ms at up to 1.26 rad/s.
  EXPECT_LT(worst, 1.26 * 0.0141) << "tracking error " << worst << " rad";
  EXPECT_GT(worst, 0.001) << "a real lag must show";
  EXPECT_EQ(r.fb.faults, 0U);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_NE(r.fb.qd_rad_s[j], 0.0) << "velocity estimate";
  }
  const CanOpenDiagnostics d = r.diag();
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_EQ(d.nodes[j].tpdo_missed, 0U) << j;
    EXPECT_EQ(d.nodes[j].tpdo_late, 0U) << j;
  }
  // Servo off: disable operation, then shutdown; each step within its timeout.
  ASSERT_EQ(r.stack->request_power(kin::Arm::kLeft, false), BusStatus::kOk);
  r.tick();
  EXPECT_EQ(r.fb.power[0], PowerState::kDisabling);
  const int off = r.until([&] { return r.fb.power[0] == PowerState::kOff; }, 4 * kN);
  ASSERT_GT(off, 0);
  EXPECT_EQ(r.fb.power[1], PowerState::kOn) << "the other arm is unaffected";
  r.run(4 * kN);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(r.drive(j).state(), Cia402State::kReadyToSwitchOn) << j;
  }
}

TEST(CanOpenBus, InactiveArmHoldsItsTarget) {
  Rig r;
  r.open();
  r.power_on();
  const std::int32_t held = r.drive(2).target_counts();
  r.sp.active = {false, true};
  r.sp.q_rad[2] += 0.5;
  r.run(10 * kN);
  EXPECT_EQ(r.drive(2).target_counts(), held);
  r.sp.active = {true, true};
  r.run(2 * kN + 2);  // next exchange sends it, the SYNC after applies it
  EXPECT_NE(r.drive(2).target_counts(), held);
}

TEST(CanOpenBus, RefusesNonFiniteAndUnrepresentableSetpoints) {
  Rig r;
  r.open();
  r.power_on();
  const std::int32_t held = r.drive(0).target_counts();
  Setpoints bad = r.sp;
  bad.q_rad[0] = std::nan("");
  r.t += kTick;
  ASSERT_EQ(r.stack->read_feedback(r.t, r.fb), BusStatus::kOk);
  EXPECT_EQ(r.stack->write_setpoints(r.t, bad), BusStatus::kInvalidArgument);
  bad.q_rad[0] = 1e9;
  EXPECT_EQ(r.stack->write_setpoints(r.t, bad), BusStatus::kInvalidArgument);
  r.run(3 * kN);
  EXPECT_EQ(r.drive(0).target_counts(), held);
  // An inactive arm's setpoints are not looked at.
  bad.active = {false, true};
  EXPECT_EQ(r.stack->write_setpoints(r.t, bad), BusStatus::kOk);
}

// Every fault: inject, count ticks to the BusFault bit, and check the reaction.
struct FaultCase {
  const char* name;
  std::uint32_t bit;
  int bound_ticks;
  std::function<void(Rig&)> inject;
};

class FaultPaths : public ::testing::TestWithParam<int> {};

std::vector<FaultCase> fault_cases() {
  const CanOpenConfig c = make_default_canopen_config();
  const int hb_ticks = c.timing.heartbeat_timeout_ms * 10;
  // A statusword bit reaches the master with the TPDO of the next SYNC: at most one cycle
  // to that SYNC, plus the TPDO deadline (0.8 cycle), plus the tick that reads it.
  const int sw_ticks = kN + static_cast<int>(c.timing.tpdo_deadline_fraction * kN) + 1;
  return {
      {"drive fault", kFaultDrive, sw_ticks,
       [](Rig& r) { r.drive(3).inject_fault(co::kEmcyOverCurrent); }},
      // EMCY: sent at once; a frame in flight (<= 135 us) + the EMCY (135 us) + one tick.
      {"emcy", kFaultEmergency, 4, [](Rig& r) { r.drive(3).emit_emcy(0x4310); }},
      {"heartbeat loss", kFaultHeartbeatLost, hb_ticks + 2,
       [](Rig& r) { r.drive(3).set_heartbeat_muted(true); }},
      // TPDO loss: miss_limit (2) cycles without an on-time TPDO, + 1 cycle of phase.
      {"tpdo loss", kFaultFeedbackMissing, (c.timing.tpdo_miss_limit + 1) * kN,
       [](Rig& r) { r.drive(3).set_tpdo_muted(true); }},
      {"late tpdo", kFaultFeedbackMissing, (c.timing.tpdo_miss_limit + 1) * kN,
       [](Rig& r) {
         FaultRule late;
         late.id = 0x184;
         late.action = FaultAction::kDelay;
         // Node 4's TPDO normally arrives ~0.7 ms after its SYNC; 1.5 ms later puts it past
         // the 2 ms deadline (0.8 x 2.5 ms) but still inside the cycle.
         late.delay_ns = 1'500'000;
         ASSERT_TRUE(r.bus(0).add_rule(late));
       }},
      {"bus off", kFaultBusOff, 1, [](Rig& r) { r.bus(0).set_bus_off(true); }},
      {"following error", kFaultFollowingError, sw_ticks,
       [](Rig& r) { r.drive(3).force_following_error(true); }},
      {"frozen feedback", kFaultFeedbackFrozen, (c.monitor.frozen_cycles + 2) * kN,
       [](Rig& r) { r.drive(3).set_position_frozen(true); }},
      {"tx overrun", kFaultTxOverrun, kN,
       [](Rig& r) {
         // The master's cyclic port is the last one attached on bus 0.
         VirtualCanBus& b = r.bus(0);
         b.port(b.port_count() - 1)->set_tx_full(true);
       }},
      {"controller rx overflow", kFaultRxOverflow, 1,
       [](Rig& r) { r.bus(0).inject_error_frame(0, CAN_ERR_CRTL_RX_OVERFLOW); }},
  };
}

TEST_P(FaultPaths, DetectedWithinBoundAndTheArmStops) {
  const FaultCase fc = fault_cases()[static_cast<std::size_t>(GetParam())];
  SCOPED_TRACE(fc.name);
  Rig r;
  r.open();
  r.power_on();
  // Move both arms so that frozen feedback and following are meaningful.
  const std::array<double, kin::kJoints> q0 = r.sp.q_rad;
  int k = 0;
  const auto moving_tick = [&] {
    ++k;
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      r.sp.q_rad[j] = q0[j] + 0.1 * std::sin(2 * std::numbers::pi * 0.5 * k * 1e-4);
    }
    r.tick();
  };
  for (int i = 0; i < 3 * kN + 7; ++i) {  // inject at an arbitrary phase of the cycle
    moving_tick();
  }
  ASSERT_EQ(r.fb.faults, 0U);
  fc.inject(r);
  int ticks = -1;
  for (int i = 1; i <= fc.bound_ticks + 20 * kN; ++i) {
    moving_tick();
    if ((r.fb.faults & fc.bit) != 0) {
      ticks = i;
      break;
    }
  }
  ASSERT_GT(ticks, 0) << "not detected";
  std::printf("[ fault    ] %-22s detected after %3d ticks (bound %d)\n", fc.name, ticks,
              fc.bound_ticks);
  EXPECT_LE(ticks, fc.bound_ticks) << "detected after " << ticks << " ticks";
  EXPECT_NE(r.fb.joint_faults[3] & fc.bit, 0U) << "reported on the joint";
  EXPECT_EQ(r.fb.joint_faults[9] & fc.bit, 0U) << "not on the other arm's joint";
  // Reaction: the left arm reports Fault at once and its drives leave operation; the right
  // arm keeps following.
  EXPECT_EQ(r.fb.power[0], PowerState::kFault);
  if (std::string(fc.name) == "late tpdo") {
    EXPECT_GT(r.diag().nodes[3].tpdo_late, 0U);
  }
  for (int i = 0; i < 30 * kN; ++i) {
    moving_tick();
  }
  EXPECT_EQ(r.fb.power[1], PowerState::kOn);
  if (fc.bit != kFaultBusOff && fc.bit != kFaultTxOverrun) {  // those cannot reach the drives
    for (std::size_t j = 0; j < 6; ++j) {
      if (j == 3) {
        continue;
      }
      EXPECT_NE(r.drive(j).state(), Cia402State::kOperationEnabled) << "joint " << j;
    }
  }
  EXPECT_EQ(r.stack->request_power(kin::Arm::kLeft, true), BusStatus::kFault)
      << "no servo on while a stop fault is latched";
}

INSTANTIATE_TEST_SUITE_P(All, FaultPaths, ::testing::Range(0, 10),
                         [](const ::testing::TestParamInfo<int>& i) {
                           std::string n = fault_cases()[static_cast<std::size_t>(i.param)].name;
                           for (char& c : n) {
                             c = c == ' ' ? '_' : c;
                           }
                           return n;
                         });

TEST(CanOpenBus, FaultResetRecoversADriveFault) {
  Rig r;
  r.open();
  r.power_on();
  r.drive(4).inject_fault(co::kEmcyOverTemperature);
  ASSERT_GT(r.until([&] { return r.fb.power[0] == PowerState::kFault; }, 2 * kN), 0);
  EXPECT_NE(r.fb.faults & kFaultEmergency, 0U);
  r.run(4 * kN);
  EXPECT_EQ(r.diag().nodes[4].last_emcy_code, co::kEmcyOverTemperature);
  ASSERT_EQ(r.stack->fault_reset(), BusStatus::kOk);
  const int n =
      r.until([&] { return r.fb.faults == 0 && r.fb.power[0] == PowerState::kOff; }, 8 * kN);
  ASSERT_GT(n, 0) << "fault reset did not complete";
  EXPECT_LE(n, 5 * kN);
  EXPECT_EQ(r.drive(4).state(), Cia402State::kSwitchOnDisabled);
  r.hold_here();
  ASSERT_EQ(r.stack->request_power(kin::Arm::kLeft, true), BusStatus::kOk);
  ASSERT_GT(r.until([&] { return r.fb.power[0] == PowerState::kOn; }, 10 * kN), 0);
}

TEST(CanOpenBus, FaultResetKeepsWhatIsStillBroken) {
  Rig r;
  r.open();
  r.power_on();
  r.drive(1).set_heartbeat_muted(true);
  r.drive(1).set_tpdo_muted(true);
  ASSERT_GT(r.until([&] { return (r.fb.faults & kFaultHeartbeatLost) != 0; }, 1000), 0);
  ASSERT_EQ(r.stack->fault_reset(), BusStatus::kOk);
  r.run(6 * kN);
  EXPECT_NE(r.fb.joint_faults[1] & kFaultHeartbeatLost, 0U);
  EXPECT_NE(r.fb.joint_faults[1] & kFaultFeedbackMissing, 0U);
  EXPECT_EQ(r.fb.power[0], PowerState::kFault);
  EXPECT_EQ(r.fb.power[1], PowerState::kOn);
}

TEST(CanOpenBus, BusOffRecoveryNeedsRestartAndReset) {
  Rig r;
  r.open();
  r.power_on();
  r.bus(1).set_bus_off(true);
  r.run(3);
  EXPECT_NE(r.fb.faults & kFaultBusOff, 0U);
  EXPECT_EQ(r.fb.power[1], PowerState::kFault);
  EXPECT_EQ(r.fb.power[0], PowerState::kOn);
  ASSERT_EQ(r.stack->fault_reset(), BusStatus::kOk);
  r.run(2 * kN);
  EXPECT_NE(r.fb.faults & kFaultBusOff, 0U) << "still off: the bit stays";
  r.bus(1).set_bus_off(false);  // the controller restarts (restart-ms)
  r.run(2 * kN);
  ASSERT_EQ(r.stack->fault_reset(), BusStatus::kOk);
  // The arm was quick-stopped as soon as frames could reach it again; the reset clears
  // the bus-level bits now that the controller is back.
  const int n = r.until([&] { return r.fb.faults == 0; }, 12 * kN);
  EXPECT_GT(n, 0) << std::hex << r.fb.faults;
}

TEST(CanOpenBus, QuickStopRampsTheArmDown) {
  Rig r;
  r.open();
  r.power_on();
  const std::array<double, kin::kJoints> q0 = r.sp.q_rad;
  for (int k = 0; k < 200; ++k) {
    for (std::size_t j = 0; j < 6; ++j) {
      r.sp.q_rad[j] = q0[j] + 1.0 * k * 1e-4;  // 1 rad/s
    }
    r.tick();
  }
  ASSERT_EQ(r.stack->quick_stop(kin::Arm::kLeft), BusStatus::kOk);
  r.tick();
  EXPECT_EQ(r.fb.power[0], PowerState::kDisabling);
  const int n = r.until([&] { return r.fb.power[0] == PowerState::kOff; }, 2000);
  ASSERT_GT(n, 0);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(r.drive(j).state(), Cia402State::kSwitchOnDisabled) << j;
  }
  EXPECT_EQ(r.fb.faults, 0U);
}

TEST(CanOpenBus, PowerTimeoutWhenADriveDoesNotFollow) {
  Rig r;
  r.open();
  r.run(1);
  r.hold_here();
  r.drive(8).set_ignore_controlword(true);
  ASSERT_EQ(r.stack->request_power(kin::Arm::kRight, true), BusStatus::kOk);
  const int n = r.until([&] { return (r.fb.faults & kFaultPowerTimeout) != 0; }, 400 * kN);
  ASSERT_GT(n, 0);
  const int bound = static_cast<int>(r.cfg.power.step_timeout_ns / kTick) + 2 * kN;
  EXPECT_LE(n, bound);
  EXPECT_NE(r.fb.joint_faults[8] & kFaultPowerTimeout, 0U);
  EXPECT_EQ(r.fb.power[1], PowerState::kFault);
}

TEST(CanOpenBus, WarningIsReportedButDoesNotStop) {
  Rig r;
  r.open();
  r.power_on();
  r.drive(7).set_warning(true);
  ASSERT_GT(r.until([&] { return (r.fb.faults & kFaultWarning) != 0; }, 2 * kN), 0);
  r.run(4 * kN);
  EXPECT_EQ(r.fb.power[1], PowerState::kOn);
}

TEST(CanOpenBus, MalformedFramesAreCountedAndDropped) {
  Rig r;
  r.open();
  r.power_on();
  FaultRule bent;
  bent.id = 0x182;
  bent.action = FaultAction::kCorrupt;
  bent.corrupt_len = 5;
  bent.count = 1;
  ASSERT_TRUE(r.bus(0).add_rule(bent));
  const double before = r.fb.q_rad[1];
  r.run(3 * kN);
  EXPECT_NE(r.fb.joint_faults[1] & kFaultProtocol, 0U);
  EXPECT_EQ(r.diag().nodes[1].malformed, 1U);
  EXPECT_NEAR(r.fb.q_rad[1], before, 1e-4);
  EXPECT_EQ(r.fb.power[0], PowerState::kOn) << "one bad frame is not a stop";
}

TEST(CanOpenBus, RxQueueOverflowWhenTheRtTaskStalls) {
  VirtualRigConfig rig;
  rig.bus.port_rx_capacity = 32;
  Rig r(make_default_canopen_config(), rig);
  r.open();
  r.power_on();
  // The drives keep sending heartbeats; the master does not read for 1 s.
  r.stack->world()->advance_to(r.t + 1'000'000'000);
  r.t += 1'000'000'000;
  r.tick();
  EXPECT_NE(r.fb.faults & kFaultRxOverflow, 0U);
  EXPECT_GT(r.diag().buses[0].rx_dropped, 0U);
}

// Issue 15 item 9: a slow start (seconds between open() and the first cyclic call, as in a
// loaded qemu guest) must not fault the running system: the backlog of heartbeats (more
// than one tick reads, some dropped) is history, and old heartbeats read late are no
// evidence of a lost node.
TEST(CanOpenBus, SlowStartIsNoFault) {
  VirtualRigConfig rig;
  rig.bus.port_rx_capacity = 300;  // more than one tick reads (4 x 32 frames)
  Rig r(make_default_canopen_config(), rig);
  r.open();
  r.stack->world()->advance_to(r.t + 2'000'000'000);  // 6 drives x 50 heartbeats/s x 2 s
  r.t += 2'000'000'000;
  r.run(40 * kN);
  EXPECT_EQ(r.fb.faults, 0U) << std::hex << r.fb.faults;
  EXPECT_GT(r.diag().buses[0].rx_dropped, 0U) << "the backlog overflowed before the start";
  r.power_on();
  EXPECT_EQ(r.fb.faults, 0U) << std::hex << r.fb.faults;
}

TEST(CanOpenBus, BootFailsClearlyWhenANodeIsMissing) {
  Rig r;
  r.drive(10).set_silent(true);
  EXPECT_EQ(r.stack->open(), BusStatus::kTimeout);
  const BootReport& rep = r.stack->master().boot_report();
  EXPECT_STREQ(rep.step, "boot-up");
  EXPECT_NE(rep.message.find("5@can1"), std::string::npos) << rep.message;
  Feedback fb;
  EXPECT_EQ(r.stack->read_feedback(0, fb), BusStatus::kNotOpen);
}

TEST(CanOpenBus, BootRefusesANonCia402Device) {
  VirtualRigConfig rig;
  rig.drive.device_type = 0x00000191;  // CiA 401 I/O module
  Rig r(make_default_canopen_config(), rig);
  EXPECT_EQ(r.stack->open(), BusStatus::kFault);
  EXPECT_STREQ(r.stack->master().boot_report().step, "device type");
}

TEST(CanOpenBus, BootRefusesTooMuchBusLoadAndBadConfig) {
  CanOpenConfig c = make_default_canopen_config();
  c.timing.sync_period_ticks = 10;  // 1 kHz on two buses: 160 % per bus
  Rig r(c);
  EXPECT_EQ(r.stack->open(), BusStatus::kInvalidArgument);
  EXPECT_STREQ(r.stack->master().boot_report().step, "bus load");
  EXPECT_NE(r.stack->master().boot_report().message.find("bus_load_limit"), std::string::npos);
  CanOpenConfig bad = make_default_canopen_config();
  bad.joints[5].node_id = 200;
  Rig r2(bad);
  EXPECT_EQ(r2.stack->open(), BusStatus::kInvalidArgument);
  EXPECT_EQ(r2.stack->master().boot_report().message,
            "invalid CANopen configuration: joints[5].node_id: must be 1..127");
}

TEST(CanOpenBus, TorqueLessMappingCanFdAndSyncCounter) {
  CanOpenConfig c = make_default_canopen_config();
  c.torque_feedback = false;
  c.timing.sync_counter = true;
  for (CanBusConfig& b : c.buses) {
    b.fd = true;
  }
  Rig r(c);
  r.open();
  r.power_on();
  r.sp.q_rad[0] += 0.05;
  r.run(40 * kN);
  EXPECT_NEAR(r.fb.q_rad[0], r.sp.q_rad[0], 1e-3);
  EXPECT_EQ(r.fb.faults, 0U);
}

// --- the CiA 401 safety I/O node (issue 10, ADR 0100) ------------------------------------

CanOpenConfig with_io_node() {
  CanOpenConfig c = make_default_canopen_config();
  c.io.enabled = true;
  c.io.bus = 0;
  c.io.node_id = 20;
  return c;
}

TEST(CanOpenIoNode, BootsAndItsInputsAndOutputsTravelEverySync) {
  VirtualRigConfig rig;
  rig.io.initial_inputs = 0x17;
  Rig r(with_io_node(), rig);
  r.open();
  FakeIoNode& io = *r.stack->io_node();
  EXPECT_EQ(io.nmt_state(), co::NmtState::kOperational);
  EXPECT_EQ(io.tpdo_type(), 1) << "the master asks for the inputs on every SYNC";
  r.run(2 * kN);
  EXPECT_TRUE(r.fb.io.present);
  EXPECT_TRUE(r.fb.io.valid);
  EXPECT_EQ(r.fb.io.inputs, 0x17);
  // A change reaches the feedback within two SYNC cycles (sampled at one, read after it).
  io.set_inputs(0x15);
  const int n = r.until([&] { return r.fb.io.inputs == 0x15; }, 4 * kN);
  EXPECT_GE(n, 1);
  EXPECT_LE(n, 2 * kN);
  // The outputs go out at the next exchange and are applied on receipt: within one SYNC
  // period plus the wire and the node's step.
  r.sp.io_outputs = 0x05;
  const int m = r.until([&] { return io.outputs() == 0x05; }, 4 * kN);
  EXPECT_GE(m, 1);
  EXPECT_LE(m, 2 * kN);
  // The drives are unaffected.
  EXPECT_EQ(r.fb.faults, 0U) << std::hex << r.fb.faults;
  // The master's view of the node, as for a drive.
  const CanOpenIoNodeDiag d = r.diag().io;
  EXPECT_TRUE(d.enabled);
  EXPECT_EQ(d.node_id, 20);
  EXPECT_EQ(d.nmt, co::NmtState::kOperational);
  EXPECT_EQ(d.inputs, 0x15);
  EXPECT_EQ(d.outputs, 0x05);
  EXPECT_GT(d.tpdo_received, 2U);
  EXPECT_EQ(d.malformed, 0U);
}

TEST(CanOpenIoNode, ASilentNodeIsInvalidWithinTheHeartbeatTimeoutAndTheArmsAreNotStopped) {
  Rig r(with_io_node());
  r.open();
  r.run(2 * kN);
  ASSERT_TRUE(r.fb.io.valid);
  r.stack->io_node()->set_silent(true);
  const int n = r.until([&] { return !r.fb.io.valid; }, 2000);
  ASSERT_GE(n, 1);
  // Its TPDO1 misses (tpdo_miss_limit SYNC cycles) or its heartbeat (50 ms), whichever first.
  EXPECT_LE(n, (r.cfg.timing.tpdo_miss_limit + 1) * kN);
  // The HAL only reports it: the controller decides (Fault safety_io_lost).
  EXPECT_EQ(r.fb.faults, 0U) << std::hex << r.fb.faults;
  r.stack->io_node()->set_silent(false);
  EXPECT_GE(r.until([&] { return r.fb.io.valid; }, 2000), 1);
}

TEST(CanOpenIoNode, TheNodeSwitchesItsOutputsOffWhenTheMasterGoesAway) {
  Rig r(with_io_node());
  r.open();
  r.sp.io_outputs = 0x07;
  r.run(4 * kN);
  FakeIoNode& io = *r.stack->io_node();
  ASSERT_EQ(io.outputs(), 0x07);
  // The master stops (no more SYNC, RPDO or heartbeat): the world runs on without it.
  r.stack->world()->advance_to(r.t + 500'000'000);  // 0.5 s
  EXPECT_EQ(io.outputs(), 0x00) << "0x6206/0x6207 as the master configured them";
  EXPECT_GE(io.counters().emcy, 1U);
}

TEST(CanOpenIoNode, BootNamesAMissingOrWrongIoNode) {
  {
    Rig r(with_io_node());
    r.stack->io_node()->set_silent(true);
    EXPECT_EQ(r.stack->open(), BusStatus::kTimeout);
    const BootReport& rep = r.stack->master().boot_report();
    EXPECT_NE(rep.message.find("20@can0 (the safety I/O node)"), std::string::npos) << rep.message;
  }
  {
    // A drive at the I/O node's id: refused by the config check, naming the key.
    CanOpenConfig c = with_io_node();
    c.io.node_id = 3;
    EXPECT_NE(c.validate().message().find("canopen.io_node_id"), std::string::npos);
    c = with_io_node();
    c.io.bus = 2;
    EXPECT_NE(c.validate().message().find("canopen.io_bus"), std::string::npos);
  }
}

TEST(CanOpenIoNode, TheCyclicPathDoesNotAllocate) {
  Rig r(with_io_node());
  r.open();
  c3::test::NoAllocGuard guard;
  for (int k = 0; k < 2000; ++k) {
    r.sp.io_outputs = static_cast<std::uint8_t>(k / kN);
    r.t += kTick;
    (void)r.stack->read_feedback(r.t, r.fb);
    (void)r.stack->write_setpoints(r.t, r.sp);
  }
  EXPECT_TRUE(r.fb.io.valid);
}

// --- electric grippers (ADR 0103) -------------------------------------------------------

CanOpenConfig with_grippers() {
  CanOpenConfig c = make_default_canopen_config();
  c.grippers.enabled = true;
  c.grippers.left_node_id = 7;   // on can0 beside the left arm's drives 1..6
  c.grippers.right_node_id = 7;  // on can1
  c.grippers.drive.open_width_m = 0.080;
  c.grippers.drive.closed_width_m = 0.010;
  c.grippers.drive.counts_per_m = 1.0e6;
  c.grippers.drive.speed_m_s = 0.35;  // 70 mm stroke in 0.2 s
  c.grippers.drive.accel_m_s2 = 5.0;
  c.grippers.drive.force_fraction = 0.3;
  return c;
}

TEST(CanOpenGripper, BootsInProfilePositionWithItsProfileAndForceAndEnablesAtOnce) {
  Rig r(with_grippers());
  r.open();
  const ElectricGripperConfig& d = r.cfg.grippers.drive;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    FakeDrive& g = *r.stack->gripper(a);
    EXPECT_EQ(g.nmt_state(), co::NmtState::kOperational);
    EXPECT_EQ(g.mode_display(), co::kModeProfilePosition);
    EXPECT_EQ(g.profile_velocity(), 350'000U);
    EXPECT_EQ(g.profile_acceleration(), d.accel_counts_s2());
    EXPECT_EQ(g.profile_deceleration(), d.accel_counts_s2());
    EXPECT_EQ(g.max_torque_permille(), 300U) << "30 % of rated torque is 300 per mille";
    EXPECT_EQ(g.heartbeat_period_ms(), r.cfg.timing.drive_heartbeat_ms);
  }
  // Enabled within a few SYNCs, the arms still off: the gripper's power is its own. Three
  // CiA 402 steps, each seen in a TPDO1 that comes every kGripperPdoEverySyncs SYNCs.
  const int n = r.until(
      [&] {
        return r.stack->gripper(0)->state() == Cia402State::kOperationEnabled &&
               r.stack->gripper(1)->state() == Cia402State::kOperationEnabled && r.fb.grip[0].valid;
      },
      40 * kN);
  ASSERT_GT(n, 0);
  EXPECT_LE(n, (4 * kGripperPdoEverySyncs + 2) * kN);
  EXPECT_EQ(r.fb.power[0], PowerState::kOff);
  EXPECT_TRUE(r.fb.grip[0].present);
  EXPECT_NEAR(r.fb.grip[0].closed_fraction, 0.0, 1e-9) << "it starts at the open width";
  EXPECT_EQ(r.fb.grip[0].faults, 0U);
  EXPECT_EQ(r.fb.faults, 0U) << std::hex << r.fb.faults;
  // Enabled where they stand: no set-point until a command changes.
  r.run(10 * kN);
  EXPECT_EQ(r.stack->gripper(0)->counters().set_points, 0U);
  const CanOpenGripperDiag gd = r.diag().grippers[1];
  EXPECT_TRUE(gd.enabled);
  EXPECT_EQ(gd.node_id, 7);
  EXPECT_EQ(gd.bus, 1);
  EXPECT_EQ(gd.state, Cia402State::kOperationEnabled);
  EXPECT_GT(gd.tpdo_received, 4U);  // every kGripperPdoEverySyncs SYNCs
}

// Both grippers enabled and reporting (the arms need not be on).
void grippers_ready(Rig& r) {
  ASSERT_GT(r.until([&] { return r.fb.grip[0].valid && r.fb.grip[1].valid; }, 40 * kN), 0);
}

// Ticks until arm a's fake gripper has acknowledged `count` set-points.
int until_set_point(Rig& r, std::size_t a, std::uint64_t count) {
  return r.until([&] { return r.stack->gripper(a)->counters().set_points >= count; }, 20 * kN);
}

TEST(CanOpenGripper, AGripCommandIsANewSetPointWithinThreeSyncsAndTheJawsGetThere) {
  Rig r(with_grippers());
  r.open();
  grippers_ready(r);
  FakeDrive& g = *r.stack->gripper(0);
  r.sp.grip_close = {true, false};
  const int n = until_set_point(r, 0, 1);
  ASSERT_GT(n, 0);
  // Sent at the next exchange, taken at the SYNC after it, acknowledged in the TPDO of the
  // one after: within three SYNC cycles.
  EXPECT_LE(n, 3 * kN);
  EXPECT_EQ(g.target_counts(), 10'000) << "the closed width, 10 mm";
  EXPECT_NE(g.controlword() & co::kCwPpChangeImmediately, 0);
  // The master lowers bit 4 once it sees the acknowledge (its TPDO1 every
  // kGripperPdoEverySyncs SYNCs); the drive then drops bit 12.
  const int lowered = r.until([&] { return (g.controlword() & co::kCwPpNewSetPoint) == 0; },
                              (2 * kGripperPdoEverySyncs + 2) * kN);
  EXPECT_GT(lowered, 0);
  EXPECT_GT(r.until([&] { return !g.set_point_acknowledged(); }, 4 * kN), 0);
  // 70 mm at 350 mm/s: 0.2 s = 2000 ticks, plus the ramps and a SYNC of reporting.
  const int m = r.until([&] { return r.fb.grip[0].closed_fraction >= 1.0; }, 4000);
  ASSERT_GT(m, 0);
  EXPECT_GT(m + n, 1800) << "at the profile speed, not at once";
  EXPECT_NE(g.statusword() & co::kSwTargetReached, 0);
  EXPECT_EQ(r.stack->gripper(1)->counters().set_points, 0U) << "the right gripper was not asked";
  // Open again: a second set-point, to the open width.
  r.sp.grip_close = {false, false};
  ASSERT_GT(until_set_point(r, 0, 2), 0);
  EXPECT_EQ(g.target_counts(), 80'000);
  EXPECT_GT(r.until([&] { return r.fb.grip[0].closed_fraction <= 0.0; }, 4000), 0);
  EXPECT_EQ(r.diag().grippers[0].set_points, 2U);
  EXPECT_EQ(r.fb.grip[0].faults, 0U);
}

TEST(CanOpenGripper, APartStopsTheJawsForceLimited) {
  Rig r(with_grippers());
  r.open();
  grippers_ready(r);
  FakeDrive& g = *r.stack->gripper(1);
  g.set_part(true, 45'000);  // a 45 mm part: half way between 80 and 10 mm
  r.sp.grip_close = {false, true};
  ASSERT_GT(until_set_point(r, 1, 1), 0);
  r.run(4000);
  EXPECT_TRUE(g.part_blocks());
  EXPECT_NEAR(r.fb.grip[1].closed_fraction, 0.5, 1e-3);
  EXPECT_TRUE(r.fb.grip[1].valid);
  EXPECT_EQ(g.statusword() & co::kSwTargetReached, 0) << "the closed width is not reached";
  EXPECT_EQ(r.fb.faults, 0U);
}

TEST(CanOpenGripper, KeepsItsGripThroughTheArmsQuickStopAndCategoryZeroStop) {
  Rig r(with_grippers());
  r.open();
  r.power_on();
  grippers_ready(r);
  r.sp.grip_close = {true, true};
  ASSERT_GT(until_set_point(r, 0, 1), 0);
  r.run(3000);
  ASSERT_GE(r.fb.grip[0].closed_fraction, 1.0);
  ASSERT_EQ(r.stack->quick_stop(kin::Arm::kLeft), BusStatus::kOk);
  ASSERT_EQ(r.stack->disable_now(kin::Arm::kRight), BusStatus::kOk);
  r.sp.active = {false, false};
  EXPECT_GT(
      r.until(
          [&] { return r.fb.power[0] == PowerState::kOff && r.fb.power[1] == PowerState::kOff; },
          400 * kN),
      0);
  r.run(20 * kN);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    EXPECT_EQ(r.stack->gripper(a)->state(), Cia402State::kOperationEnabled) << a;
    EXPECT_EQ(r.stack->gripper(a)->target_counts(), 10'000) << a;
    EXPECT_GE(r.fb.grip[a].closed_fraction, 1.0) << a;
    EXPECT_EQ(r.stack->gripper(a)->counters().set_points, 1U) << "nothing re-commanded it";
  }
}

TEST(CanOpenGripper, ASilentGripperIsReportedAndTheArmsAreNotStopped) {
  Rig r(with_grippers());
  r.open();
  r.power_on();
  grippers_ready(r);
  r.stack->gripper(0)->set_silent(true);
  const int n = r.until([&] { return (r.fb.grip[0].faults & kFaultHeartbeatLost) != 0; }, 2000);
  ASSERT_GT(n, 0);
  EXPECT_LE(n, (r.cfg.timing.heartbeat_timeout_ms + 5) * 10) << "within the heartbeat timeout";
  EXPECT_FALSE(r.fb.grip[0].valid);
  EXPECT_NE(r.fb.grip[0].faults & kFaultFeedbackMissing, 0U);
  EXPECT_TRUE(r.fb.grip[1].valid);
  EXPECT_EQ(r.fb.faults, 0U) << "the gripper's faults are its own";
  EXPECT_EQ(r.fb.power[0], PowerState::kOn);
  EXPECT_EQ(r.fb.power[1], PowerState::kOn);
  EXPECT_NE(r.diag().grippers[0].faults & kFaultHeartbeatLost, 0U);
  // Back, and a fault reset clears what no longer holds.
  r.stack->gripper(0)->set_silent(false);
  r.run(10 * kN);
  ASSERT_EQ(r.stack->fault_reset(), BusStatus::kOk);
  EXPECT_GT(r.until([&] { return r.fb.grip[0].faults == 0 && r.fb.grip[0].valid; }, 20 * kN), 0);
}

TEST(CanOpenGripper, ConfigRefusalsNameTheKey) {
  const auto refusal = [](const CanOpenConfig& c) { return c.validate().message(); };
  CanOpenConfig c = with_grippers();
  EXPECT_TRUE(c.validate().ok()) << refusal(c);
  c.grippers.drive.closed_width_m = 0.080;
  EXPECT_NE(refusal(c).find("gripper.closed_width_mm"), std::string::npos) << refusal(c);
  c = with_grippers();
  c.grippers.drive.speed_m_s = 0.0;
  EXPECT_NE(refusal(c).find("gripper.speed_mm_s"), std::string::npos) << refusal(c);
  c = with_grippers();
  c.grippers.drive.force_fraction = 1.5;
  EXPECT_NE(refusal(c).find("gripper.force_percent"), std::string::npos) << refusal(c);
  c = with_grippers();
  c.grippers.left_node_id = 3;  // the left arm's third drive
  EXPECT_NE(refusal(c).find("canopen.gripper_left_node_id"), std::string::npos) << refusal(c);
  EXPECT_NE(refusal(c).find("a drive's node id"), std::string::npos) << refusal(c);
  c = with_grippers();
  c.io.enabled = true;
  c.io.bus = 1;
  c.io.node_id = 7;
  EXPECT_NE(refusal(c).find("canopen.gripper_right_node_id"), std::string::npos) << refusal(c);
  c = with_grippers();
  c.grippers.right_node_id = 127;
  EXPECT_NE(refusal(c).find("master"), std::string::npos) << refusal(c);
  // Both arms on one bus: the two grippers need two ids.
  c = with_grippers();
  c.buses.resize(1);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    c.joints[j].bus = 0;
    c.joints[j].node_id = static_cast<std::uint8_t>(j + 1);
  }
  c.grippers.left_node_id = 20;
  c.grippers.right_node_id = 20;
  c.bus_load_limit = 1.0;
  EXPECT_NE(refusal(c).find("left gripper"), std::string::npos) << refusal(c);
}

TEST(CanOpenGripper, ItsPdosAreInTheBusLoad) {
  const BusLoadReport without = compute_bus_load(make_default_canopen_config());
  const BusLoadReport with = compute_bus_load(with_grippers());
  ASSERT_EQ(with.buses.size(), 2U);
  EXPECT_EQ(with.buses[0].grip.frames_per_cycle, 2.0 / kGripperPdoEverySyncs);
  EXPECT_EQ(with.buses[0].grip.payload_bytes, 6U);
  EXPECT_GT(with.buses[0].load_worst, without.buses[0].load_worst);
  EXPECT_TRUE(with.within_limit) << format_bus_load(with, with_grippers());
  EXPECT_NE(format_bus_load(with, with_grippers()).find("grip PDOs"), std::string::npos);
}

TEST(CanOpenGripper, TheCyclicPathDoesNotAllocate) {
  Rig r(with_grippers());
  r.open();
  c3::test::NoAllocGuard guard;
  for (int k = 0; k < 4000; ++k) {
    r.sp.grip_close = {k / 1000 % 2 == 1, k / 1500 % 2 == 1};
    r.t += kTick;
    (void)r.stack->read_feedback(r.t, r.fb);
    (void)r.stack->write_setpoints(r.t, r.sp);
  }
  EXPECT_GE(r.stack->gripper(0)->counters().set_points, 2U);
}

TEST(CanOpenStack, RefusesAnInvalidRig) {
  VirtualRigConfig rig;
  rig.drive.max_velocity_counts_s = -1.0;
  std::string why;
  EXPECT_EQ(
      CanOpenStack::create(make_default_canopen_config(), CanTransportKind::kVirtual, rig, &why),
      nullptr);
  EXPECT_EQ(why, "rig.drive.max_velocity_counts_s: must be finite and > 0");
  CanTransportKind k{};
  EXPECT_TRUE(parse_transport_kind("virtual", k));
  EXPECT_EQ(k, CanTransportKind::kVirtual);
  EXPECT_TRUE(parse_transport_kind("socketcan", k));
  EXPECT_EQ(k, CanTransportKind::kSocketCan);
  EXPECT_FALSE(parse_transport_kind("usb", k));
}

TEST(CanOpenBus, CloseTurnsServosOffAndResetsCommunication) {
  Rig r;
  r.open();
  r.power_on();
  r.stack->close();
  EXPECT_FALSE(r.stack->master().is_open());
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_NE(r.drive(j).state(), Cia402State::kOperationEnabled) << j;
  }
  r.stack->world()->advance_to(r.stack->world()->now() + 50'000'000);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_EQ(r.drive(j).nmt_state(), co::NmtState::kPreOperational) << j;
    EXPECT_EQ(r.drive(j).heartbeat_period_ms(), 0) << j;
  }
  // And it opens again.
  ASSERT_EQ(r.stack->open(), BusStatus::kOk) << r.stack->master().boot_report().message;
}

TEST(CanOpenBus, CyclicPathDoesNotAllocate) {
  CanOpenConfig c = make_default_canopen_config();
  c.log.path = ::testing::TempDir() + "c3_canopen_noalloc.log";
  Rig r(c);
  r.open();
  r.power_on();
  const std::array<double, kin::kJoints> q0 = r.sp.q_rad;
  {
    c3::test::NoAllocGuard guard;
    for (int k = 0; k < 20000; ++k) {  // 2 s, 800 SYNC cycles, logging every frame
      for (std::size_t j = 0; j < kin::kJoints; ++j) {
        r.sp.q_rad[j] = q0[j] + 0.1 * std::sin(k * 1e-3);
      }
      r.t += kTick;
      (void)r.stack->read_feedback(r.t, r.fb);
      (void)r.stack->write_setpoints(r.t, r.sp);
      if (k == 10000) {
        r.drive(2).inject_fault(co::kEmcyOverCurrent);  // the fault paths too
      }
      if (k == 15000) {
        (void)r.stack->fault_reset();
      }
    }
  }
  EXPECT_EQ(r.diag().nodes[2].emcy_received, 2U) << "the fault and its reset";
  EXPECT_EQ(r.fb.faults, 0U);
  EXPECT_EQ(r.diag().log_dropped, 0U);
}

TEST(CanOpenBus, IsDeterministic) {
  const auto run = [] {
    Rig r;
    r.open();
    r.power_on();
    std::uint64_t h = 1469598103934665603ULL;
    for (int k = 0; k < 5000; ++k) {
      r.sp.q_rad[0] = 0.3 * std::sin(k * 1e-3);
      r.tick();
      for (const double q : r.fb.q_rad) {
        h = (h ^ static_cast<std::uint64_t>(std::llround(q * 1e9))) * 1099511628211ULL;
      }
    }
    return h;
  };
  EXPECT_EQ(run(), run());
}

TEST(CanOpenBus, CandumpLogOfTheRun) {
  CanOpenConfig c = make_default_canopen_config();
  c.log.path = ::testing::TempDir() + "c3_canopen_run.log";
  {
    Rig r(c);
    r.open();
    r.power_on();
    r.run(10 * kN);
    r.stack->close();
    EXPECT_EQ(r.diag().log_dropped, 0U);
  }
  std::ifstream in(c.log.path);
  std::string line;
  int lines = 0;
  int syncs = 0;
  int sdo = 0;
  bool saw_can1 = false;
  while (std::getline(in, line)) {
    CandumpRecord rec;
    ASSERT_EQ(parse_candump(line.c_str(), line.size(), rec), CandumpStatus::kOk) << line;
    ++lines;
    syncs += rec.frame.id == 0x080 && !rec.frame.is_error() ? 1 : 0;
    sdo += (rec.frame.id & ~0x7FU) == 0x600 ? 1 : 0;
    saw_can1 = saw_can1 || std::string(rec.iface.data()) == "can1";
  }
  EXPECT_GT(lines, 1000);
  EXPECT_GT(syncs, 20);
  EXPECT_GT(sdo, 12 * 25) << "the boot's SDO traffic is in the log too";
  EXPECT_TRUE(saw_can1);
}

// What the candump log says each drive was told and reported around its last enable: the
// controlword changes after the last 0x000F, and the drive's statuswords in between.
struct DriveStopTrace {
  std::vector<std::uint16_t> cw_after_enable;  // distinct successive controlwords
  bool reported_quick_stop = false;     // a TPDO with quick stop active before the first 0x0000
  bool stopped_before_disable = false;  // at the first 0x0000: standstill or switch on disabled
  bool saw_enable = false;
};

// Per (interface, node): reads RPDO1 (0x200 + id: controlword, target) and TPDO1 (0x180 +
// id: statusword, position) from a candump -L log. Standstill = the last two positions
// before the first 0x0000 differ by at most max_step counts.
std::map<std::string, DriveStopTrace> stop_traces(const std::string& path, std::int32_t max_step) {
  struct Acc {
    DriveStopTrace t;
    bool after_enable = false;
    bool disabled = false;
    std::uint16_t last_cw = 0xFFFF;
    std::uint16_t sw = 0;
    std::int32_t pos = 0;
    std::int32_t prev_pos = 0;
    int samples = 0;
  };
  std::map<std::string, Acc> acc;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    CandumpRecord rec;
    if (parse_candump(line.c_str(), line.size(), rec) != CandumpStatus::kOk) {
      ADD_FAILURE() << line;
      continue;
    }
    const CanFrame& f = rec.frame;
    const std::uint32_t id = f.id & 0x7FU;
    const std::uint32_t fn = f.id & ~0x7FU;
    if (f.is_error() || id == 0 || (fn != 0x200 && fn != 0x180) || f.len < 6) {
      continue;
    }
    Acc& a = acc[std::string(rec.iface.data()) + "/" + std::to_string(id)];
    const auto u16 = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    const auto i32 = static_cast<std::int32_t>(static_cast<std::uint32_t>(f.data[2]) |
                                               (static_cast<std::uint32_t>(f.data[3]) << 8) |
                                               (static_cast<std::uint32_t>(f.data[4]) << 16) |
                                               (static_cast<std::uint32_t>(f.data[5]) << 24));
    if (fn == 0x180) {
      a.sw = u16;
      a.prev_pos = a.pos;
      a.pos = i32;
      ++a.samples;
      if (a.after_enable && !a.disabled &&
          co::decode_statusword(u16) == Cia402State::kQuickStopActive) {
        a.t.reported_quick_stop = true;
      }
      continue;
    }
    if (u16 == co::kCwEnableOperation) {
      a.t = DriveStopTrace{};
      a.t.saw_enable = true;
      a.after_enable = true;
      a.disabled = false;
    } else if (a.after_enable && u16 != a.last_cw) {
      a.t.cw_after_enable.push_back(u16);
      if (u16 == co::kCwDisableVoltage && !a.disabled) {
        a.disabled = true;
        const Cia402State st = co::decode_statusword(a.sw);
        a.t.stopped_before_disable =
            st == Cia402State::kSwitchOnDisabled ||
            (st == Cia402State::kQuickStopActive && a.samples >= 2 &&
             std::abs(static_cast<std::int64_t>(a.pos) - a.prev_pos) <= max_step);
      }
    }
    a.last_cw = u16;
  }
  std::map<std::string, DriveStopTrace> out;
  for (auto& [k, a] : acc) {
    out[k] = a.t;
  }
  return out;
}

// Issue 15 item 2: what the controller's Fault entry asks of the bus (quick stop, and on
// the old code a servo off right after it) must put 0x000F -> 0x0002 -> 0x0000 on the wire
// for every drive, never 0x0007/0x0006 on the way, and 0x0000 only after the drive reported
// quick stop active and stood still (or disabled itself: 0x605A).
void check_estop_on_the_wire(std::int16_t option_code) {
  CanOpenConfig c = make_default_canopen_config();
  c.log.path = ::testing::TempDir() + "c3_canopen_estop_" + std::to_string(option_code) + ".log";
  VirtualRigConfig rig;
  rig.drive.quick_stop_option_code = option_code;
  rig.drive.quick_stop_decel_counts_s2 = 5.0e7;  // a ramp of ~40 ms from 1 rad/s
  {
    Rig r(c, rig);
    r.open();
    r.power_on();
    const std::array<double, kin::kJoints> q0 = r.sp.q_rad;
    for (int k = 0; k < 400; ++k) {
      for (std::size_t j = 0; j < kin::kJoints; ++j) {
        r.sp.q_rad[j] = q0[j] + 1.0 * k * 1e-4;  // 1 rad/s on every joint
      }
      r.tick();
    }
    ASSERT_GT(std::abs(r.fb.qd_rad_s[0]), 0.5) << "the arms move when the e-stop comes";
    for (const kin::Arm a : {kin::Arm::kLeft, kin::Arm::kRight}) {
      ASSERT_EQ(r.stack->quick_stop(a), BusStatus::kOk);
      ASSERT_EQ(r.stack->request_power(a, false), BusStatus::kOk) << "accepted, changes nothing";
      EXPECT_EQ(r.stack->request_power(a, true), BusStatus::kFault) << "waits for the stop";
    }
    r.tick();
    EXPECT_EQ(r.fb.power[0], PowerState::kDisabling);
    const int bound = static_cast<int>(c.power.quick_stop_timeout_ns / kTick);
    const int n = r.until(
        [&] { return r.fb.power[0] == PowerState::kOff && r.fb.power[1] == PowerState::kOff; },
        bound);
    ASSERT_GT(n, 0) << "the quick stop did not complete";
    EXPECT_EQ(r.fb.faults, 0U) << std::hex << r.fb.faults;
    r.run(2 * kN);  // the 0x0000 that follows a self-disable reaches the drive
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      EXPECT_EQ(r.drive(j).state(), Cia402State::kSwitchOnDisabled) << j;
      EXPECT_EQ(r.drive(j).controlword(), co::kCwDisableVoltage) << j;
    }
    r.stack->close();
  }
  // 0.01 rad/s over one SYNC period, in counts (the master's standstill threshold).
  const auto max_step = static_cast<std::int32_t>(
      c.power.standstill_velocity_rad_s * c.joints[0].scaling.counts_per_rad() * 2.5e-3 + 1.0);
  const auto traces = stop_traces(c.log.path, max_step);
  ASSERT_EQ(traces.size(), kin::kJoints);
  for (const auto& [drive, t] : traces) {
    SCOPED_TRACE(drive);
    ASSERT_TRUE(t.saw_enable);
    ASSERT_GE(t.cw_after_enable.size(), 2U);
    EXPECT_EQ(t.cw_after_enable[0], co::kCwQuickStop) << "first after 0x000F";
    EXPECT_EQ(t.cw_after_enable[1], co::kCwDisableVoltage) << "then 0x0000";
    for (const std::uint16_t cw : t.cw_after_enable) {
      EXPECT_NE(cw, co::kCwDisableOperation) << "0x0007: a normal disable";
      EXPECT_NE(cw, co::kCwShutdown) << "0x0006: a normal disable";
    }
    EXPECT_TRUE(t.reported_quick_stop) << "quick stop active in a TPDO before 0x0000";
    EXPECT_TRUE(t.stopped_before_disable) << "0x0000 only at standstill";
  }
}

TEST(CanOpenBus, EstopCandumpShowsQuickStopThenDisable) {
  check_estop_on_the_wire(2);  // the drives disable themselves after the ramp
}

TEST(CanOpenBus, EstopCandumpWithDrivesThatStayInQuickStop) {
  check_estop_on_the_wire(6);  // the master must disable them at standstill
}

// A drive that does not stop within power.quick_stop_timeout_ns: kFaultPowerTimeout, and
// 0x0000 anyway.
TEST(CanOpenBus, QuickStopTimesOutThenDisablesAnyway) {
  CanOpenConfig c = make_default_canopen_config();
  c.power.quick_stop_timeout_ns = 100'000'000;
  Rig r(c);
  r.open();
  r.power_on();
  r.drive(3).set_ignore_controlword(true);  // stays operation enabled
  ASSERT_EQ(r.stack->quick_stop(kin::Arm::kLeft), BusStatus::kOk);
  const int n = r.until([&] { return (r.fb.joint_faults[3] & kFaultPowerTimeout) != 0; }, 4000);
  ASSERT_GT(n, 0);
  EXPECT_LE(n, static_cast<int>(c.power.quick_stop_timeout_ns / kTick) + 2 * kN);
  EXPECT_GE(n, static_cast<int>(c.power.quick_stop_timeout_ns / kTick));
  r.run(2 * kN);
  EXPECT_EQ(r.drive(3).controlword(), co::kCwDisableVoltage) << "disabled anyway";
  EXPECT_EQ(r.fb.power[0], PowerState::kFault);
  EXPECT_EQ(r.fb.joint_faults[4] & kFaultPowerTimeout, 0U) << "only the drive that hung";
  EXPECT_EQ(r.fb.power[1], PowerState::kOn) << "the other arm is not touched";
}

TEST(SocketCanTransport, FailsClearlyWithoutTheInterface) {
  CanOpenConfig c = make_default_canopen_config();
  c.buses[0].interface = "c3nosuchcan0";
  c.buses[1].interface = "c3nosuchcan1";
  auto s = CanOpenStack::create(c, CanTransportKind::kSocketCan);
  const BusStatus st = s->open();
  EXPECT_NE(st, BusStatus::kOk);
  const BootReport& rep = s->master().boot_report();
  EXPECT_STREQ(rep.step, "channels");
  EXPECT_NE(rep.message.find("c3nosuchcan0"), std::string::npos) << rep.message;
  // On a kernel without AF_CAN (this build machine) the reason is named; with AF_CAN the
  // interface does not exist.
  const bool no_af_can = rep.message.find("Address family not supported") != std::string::npos;
  const bool no_dev = rep.message.find("No such device") != std::string::npos;
  EXPECT_TRUE(no_af_can || no_dev) << rep.message;
  EXPECT_EQ(st, no_af_can ? BusStatus::kUnsupported : BusStatus::kIoError);
}

}  // namespace
}  // namespace c3::hal
