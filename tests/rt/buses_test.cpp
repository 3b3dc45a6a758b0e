// SimBus (plant model) and MockBus (recorder).
#include <cmath>

#include <gtest/gtest.h>

#include "c3/hal/mock_bus.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

namespace c3::hal {
namespace {

constexpr std::int64_t kTick = 100'000;

struct SimFixture : ::testing::Test {
  void SetUp() override {
    cfg.enable_delay_s = 0.001;
    bus = std::make_unique<SimBus>(cfg);
    ASSERT_EQ(bus->open(), BusStatus::kOk);
  }
  void power_on() {
    ASSERT_EQ(bus->request_power(kin::Arm::kLeft, true), BusStatus::kOk);
    ASSERT_EQ(bus->request_power(kin::Arm::kRight, true), BusStatus::kOk);
    for (int i = 0; i < 20; ++i)
      step();
    ASSERT_EQ(fb.power[0], PowerState::kOn);
  }
  void step() {
    test::NoAllocGuard g;
    (void)bus->read_feedback(now, fb);
    (void)bus->write_setpoints(now, sp);
    now += kTick;
  }
  SimBusConfig cfg;
  std::unique_ptr<SimBus> bus;
  Feedback fb;
  Setpoints sp;
  std::int64_t now = 0;
};

TEST_F(SimFixture, ConfigValidates) {
  EXPECT_TRUE(SimBusConfig{}.validate().ok());
  SimBusConfig c;
  c.transport_delay_s[3] = 1.0;
  EXPECT_FALSE(c.validate().ok());
}

TEST_F(SimFixture, TransportDelayThenSecondOrderResponse) {
  power_on();
  sp.active = {true, true};
  sp.q_rad[0] = 0.1;  // step on joint 0
  const std::int64_t t0 = now;
  std::int64_t moved_at = -1;
  for (int i = 0; i < 3000; ++i) {
    step();
    if (moved_at < 0 && bus->true_q()[0] > 1e-9)
      moved_at = now - t0;
  }
  // 0.5 ms delay = 5 ticks before anything moves.
  EXPECT_GE(moved_at, 5 * kTick);
  EXPECT_LE(moved_at, 7 * kTick);
  EXPECT_NEAR(bus->true_q()[0], 0.1, 1e-4);                  // settled
  EXPECT_NEAR(fb.q_rad[0], 0.1, 2.0 * 3.14159 / (1 << 17));  // quantised feedback
}

TEST_F(SimFixture, SaturatesVelocity) {
  power_on();
  sp.active = {true, true};
  sp.q_rad[1] = 3.0;
  double vmax = 0.0;
  for (int i = 0; i < 5000; ++i) {
    step();
    vmax = std::max(vmax, std::fabs(bus->true_qd()[1]));
  }
  EXPECT_LE(vmax, cfg.max_velocity[1] + 1e-9);
  EXPECT_GT(vmax, 0.9 * cfg.max_velocity[1]);
}

TEST_F(SimFixture, QuantisesFeedback) {
  std::array<double, kin::kJoints> q{};
  q[0] = 0.123456789;
  bus->set_state(q);
  step();
  const double res = 2.0 * 3.14159265358979 / (1 << 17);
  EXPECT_NEAR(std::fmod(fb.q_rad[0] / res, 1.0), 0.0, 1e-6);
  EXPECT_NEAR(fb.q_rad[0], q[0], res);
}

TEST_F(SimFixture, InjectedFaultsAndFrozenFeedback) {
  power_on();
  bus->inject_drive_fault(7);
  step();
  EXPECT_EQ(fb.power[1], PowerState::kFault);
  EXPECT_TRUE(fb.faults & kFaultDrive);
  EXPECT_TRUE(fb.joint_faults[7] & kFaultDrive);
  EXPECT_EQ(bus->request_power(kin::Arm::kRight, true), BusStatus::kFault);
  EXPECT_EQ(bus->fault_reset(), BusStatus::kOk);
  step();
  EXPECT_EQ(fb.faults, kFaultNone);
  EXPECT_EQ(fb.power[1], PowerState::kOff);

  const std::uint64_t seq = fb.sample_seq;
  bus->set_feedback_frozen(true);
  step();
  step();
  EXPECT_EQ(fb.sample_seq, seq);
  bus->set_feedback_frozen(false);
  step();
  EXPECT_GT(fb.sample_seq, seq);
}

TEST_F(SimFixture, DelaySpike) {
  power_on();
  sp.active = {true, true};
  bus->inject_delay_spike(now, 0.005, 1.0);
  sp.q_rad[0] = 0.1;
  const std::int64_t t0 = now;
  std::int64_t moved_at = -1;
  for (int i = 0; i < 200; ++i) {
    step();
    if (moved_at < 0 && bus->true_q()[0] > 1e-9)
      moved_at = now - t0;
  }
  EXPECT_GE(moved_at, 55 * kTick);  // 0.5 + 5 ms
}

TEST_F(SimFixture, UnpoweredArmDoesNotMove) {
  sp.active = {true, true};
  sp.q_rad[0] = 0.5;
  for (int i = 0; i < 100; ++i)
    step();
  EXPECT_EQ(bus->true_q()[0], 0.0);
}

TEST(MockBus, RecordsAndInjects) {
  MockBus m;
  Feedback fb;
  Setpoints sp;
  sp.active = {true, false};
  sp.q_rad[0] = 0.3;
  EXPECT_EQ(m.request_power(kin::Arm::kLeft, true), BusStatus::kOk);
  EXPECT_EQ(m.read_feedback(10, fb), BusStatus::kOk);
  EXPECT_EQ(fb.power[0], PowerState::kOn);
  EXPECT_EQ(m.write_setpoints(20, sp), BusStatus::kOk);
  EXPECT_EQ(m.feedback().q_rad[0], 0.3);  // ideal drive follows
  EXPECT_EQ(m.calls().write_setpoints, 1U);
  EXPECT_EQ(m.calls().request_power, 1U);
  EXPECT_EQ(m.power_history()[0].on, true);
  EXPECT_EQ(m.last_write_ns(), 20);
  m.inject_faults(kFaultBusOff);
  m.set_status_read(BusStatus::kIoError);
  EXPECT_EQ(m.read_feedback(30, fb), BusStatus::kIoError);
  EXPECT_TRUE(fb.faults & kFaultBusOff);
  EXPECT_EQ(m.fault_reset(), BusStatus::kOk);
  EXPECT_EQ(m.feedback().faults, kFaultNone);
  m.freeze(true);
  const std::uint64_t seq = fb.sample_seq;
  (void)m.read_feedback(40, fb);
  EXPECT_EQ(fb.sample_seq, seq);
}

}  // namespace
}  // namespace c3::hal
