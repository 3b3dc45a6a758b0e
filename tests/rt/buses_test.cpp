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

// The deployed exchange (ADR 0086): 25 ticks per SYNC, no transport delay, so that what is
// seen is the exchange alone.
struct SimExchange : SimFixture {
  void SetUp() override {
    cfg.exchange_period_ticks = 25;
    cfg.transport_delay_s.fill(0.0);
    SimFixture::SetUp();
  }
  static constexpr std::int64_t kSync = 25 * kTick;
};

TEST_F(SimExchange, ASetpointIsSampledAtASyncAndReachesTheDriveOneSyncLater) {
  power_on();
  while (now % kSync != kTick)  // one tick after a SYNC: the next SYNC samples it
    step();
  const std::int64_t next_sync = now - kTick + kSync;
  sp.active = {true, true};
  sp.q_rad[0] = 0.1;
  std::int64_t moved_at = -1;
  for (int i = 0; i < 200 && moved_at < 0; ++i) {
    const std::int64_t t = now;
    step();
    if (bus->true_q()[0] > 1e-12)
      moved_at = t;
  }
  // Sampled at next_sync, it is the target of the segment that starts one SYNC later: the
  // plant stands until that tick, where the segment's velocity (feed-forward) moves it.
  EXPECT_EQ(moved_at, next_sync + kSync);
  for (int i = 0; i < 3000; ++i)
    step();
  EXPECT_NEAR(bus->true_q()[0], 0.1, 1e-6);  // and it gets there
}

TEST_F(SimExchange, FeedbackIsSampledAtEachSync) {
  power_on();
  std::uint64_t samples = 0;
  std::uint64_t seq = fb.sample_seq;
  for (int i = 0; i < 250; ++i) {
    step();
    if (fb.sample_seq != seq) {
      ++samples;
      seq = fb.sample_seq;
      EXPECT_EQ(fb.timestamp_ns % kSync, 0) << fb.timestamp_ns;
    }
  }
  EXPECT_EQ(samples, 10U);
}

// A sine through the exchange, with a servo fast enough that the plant shows the demand:
// the linear drive follows the chords between SYNC samples (error about A w^2 T^2 / 8),
// the cubic one the curve (Hermite with the setpoint velocities, error of order T^4).
double sine_error(DriveInterpolation interp) {
  SimBusConfig c;
  c.exchange_period_ticks = 25;
  c.transport_delay_s.fill(0.0);
  c.natural_freq_hz = 1000.0;
  c.max_velocity.fill(100.0);
  c.max_accel.fill(1e6);
  c.enable_delay_s = 0.001;
  c.interpolation = interp;
  SimBus bus(c);
  EXPECT_EQ(bus.open(), BusStatus::kOk);
  EXPECT_EQ(bus.request_power(kin::Arm::kLeft, true), BusStatus::kOk);
  Feedback fb;
  Setpoints sp;
  std::int64_t now = 0;
  for (int i = 0; i < 20; ++i, now += kTick) {
    (void)bus.read_feedback(now, fb);
    (void)bus.write_setpoints(now, sp);
  }
  sp.active = {true, false};
  const double a = 0.5;
  const double w = 20.0;
  // Sampled at a SYNC, the end of the segment after it: two SYNCs; true_q() after a step is
  // the state one tick later.
  const double lag_s = 2 * 25 * 1e-4 - 1e-4;
  const std::int64_t t_on = now;
  double worst = 0.0;
  for (int i = 0; i < 20000; ++i, now += kTick) {
    const double t = static_cast<double>(now - t_on) * 1e-9;
    sp.q_rad[0] = a * std::sin(w * t);
    sp.qd_rad_s[0] = a * w * std::cos(w * t);
    (void)bus.read_feedback(now, fb);
    (void)bus.write_setpoints(now, sp);
    if (t > 0.5)  // settled
      worst = std::max(worst, std::abs(bus.true_q()[0] - a * std::sin(w * (t - lag_s))));
  }
  return worst;
}

TEST(SimExchangeInterpolation, CubicFollowsTheCurveLinearTheChords) {
  const double linear = sine_error(DriveInterpolation::kLinear);
  const double cubic = sine_error(DriveInterpolation::kCubic);
  const double chord = 0.5 * 20.0 * 20.0 * 0.0025 * 0.0025 / 8.0;  // 1.6e-4 rad
  EXPECT_GT(linear, 0.8 * chord) << linear;
  EXPECT_LT(linear, 1.5 * chord) << linear;
  EXPECT_LT(cubic, 0.25 * chord) << cubic;
}

TEST(SimExchangeInterpolation, NamesParse) {
  DriveInterpolation d = DriveInterpolation::kLinear;
  EXPECT_TRUE(parse_drive_interpolation("cubic", d));
  EXPECT_EQ(d, DriveInterpolation::kCubic);
  EXPECT_STREQ(to_string(d), "cubic");
  EXPECT_TRUE(parse_drive_interpolation("linear", d));
  EXPECT_EQ(d, DriveInterpolation::kLinear);
  EXPECT_FALSE(parse_drive_interpolation("spline", d));
  EXPECT_EQ(d, DriveInterpolation::kLinear);  // unchanged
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
