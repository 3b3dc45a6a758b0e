// The safety-input stage (rt/safety_io.hpp, issue 10 item 2): SafetyIoMonitor's view of
// one input byte per tick (two-channel e-stop with its discrepancy check, enabling switch,
// door, reset edge, a lost node), the lamp byte, and the config's checks.
#include "c3/rt/safety_io.hpp"

#include <string>

#include <gtest/gtest.h>

namespace c3::rt {
namespace {

constexpr std::int64_t kMs = 1'000'000;

hal::SafetyIoSample sample(unsigned bits, bool valid = true) {
  hal::SafetyIoSample s;
  s.present = true;
  s.valid = valid;
  s.inputs = static_cast<std::uint8_t>(bits);
  return s;
}

SafetyIoConfig enabled_config() {
  SafetyIoConfig c;
  c.enabled = true;
  return c;
}

// Default wiring: A = bit 0, B = bit 1, enable = bit 2, reset = bit 3, door = bit 4.
constexpr std::uint8_t kA = 1U << 0;
constexpr std::uint8_t kB = 1U << 1;
constexpr std::uint8_t kEnable = 1U << 2;
constexpr std::uint8_t kReset = 1U << 3;
constexpr std::uint8_t kDoor = 1U << 4;
constexpr std::uint8_t kHealthy = kA | kB | kEnable | kDoor;

TEST(SafetyIo, DisabledItReadsHealthyWhateverTheBusSays) {
  SafetyIoMonitor m(SafetyIoConfig{});
  const SafetyIoView v = m.update(sample(0, false), 0);
  EXPECT_FALSE(v.monitored);
  EXPECT_TRUE(v.permits_motion());
  EXPECT_TRUE(v.healthy());
}

TEST(SafetyIo, HealthyInputsAreWhatASimulatedNodeStartsWith) {
  EXPECT_EQ(healthy_inputs(enabled_config()), kHealthy);
  SafetyIoMonitor m(enabled_config());
  const SafetyIoView v = m.update(sample(kHealthy), 0);
  EXPECT_TRUE(v.monitored);
  EXPECT_TRUE(v.permits_motion());
  EXPECT_FALSE(v.reset_edge);
  EXPECT_EQ(v.inputs, kHealthy);
}

TEST(SafetyIo, EitherChannelOpenIsAnEstopAtOnce) {
  for (const std::uint8_t open : {kA, kB, static_cast<std::uint8_t>(kA | kB)}) {
    SafetyIoMonitor m(enabled_config());
    ASSERT_FALSE(m.update(sample(kHealthy), 0).estop);
    const SafetyIoView v = m.update(sample(kHealthy & ~open), 100'000);
    EXPECT_TRUE(v.estop) << int{open};
    EXPECT_FALSE(v.healthy());
    EXPECT_FALSE(v.permits_motion());
    EXPECT_FALSE(v.discrepancy);  // not yet: the other channel may still follow
  }
}

TEST(SafetyIo, ChannelsThatDisagreeTooLongLatchADiscrepancyUntilBothAreCycled) {
  SafetyIoMonitor m(enabled_config());  // 50 ms
  (void)m.update(sample(kHealthy), 0);
  // B follows A within 40 ms: a normal press, no discrepancy; released together.
  (void)m.update(sample(kHealthy & ~kA), 10 * kMs);
  EXPECT_FALSE(m.update(sample(kHealthy & ~kA), 50 * kMs).discrepancy);
  EXPECT_FALSE(m.update(sample(kHealthy & ~(kA | kB)), 50 * kMs).discrepancy);
  EXPECT_TRUE(m.update(sample(kHealthy), 60 * kMs).healthy());
  // A opens and B does not (a welded contact): after 50 ms, a discrepancy.
  (void)m.update(sample(kHealthy & ~kA), 100 * kMs);
  EXPECT_FALSE(m.update(sample(kHealthy & ~kA), 150 * kMs).discrepancy);
  EXPECT_TRUE(m.update(sample(kHealthy & ~kA), 151 * kMs).discrepancy);
  // A closes again: both closed, and still not trusted.
  SafetyIoView v = m.update(sample(kHealthy), 200 * kMs);
  EXPECT_FALSE(v.estop);
  EXPECT_TRUE(v.discrepancy);
  EXPECT_FALSE(v.healthy());
  // Only B cycled: still latched. Both open together, then closed: cleared.
  (void)m.update(sample(kHealthy & ~kB), 210 * kMs);
  EXPECT_TRUE(m.update(sample(kHealthy), 220 * kMs).discrepancy);
  (void)m.update(sample(kHealthy & ~(kA | kB)), 230 * kMs);
  v = m.update(sample(kHealthy), 240 * kMs);
  EXPECT_FALSE(v.discrepancy);
  EXPECT_TRUE(v.healthy());
}

TEST(SafetyIo, ALostNodeIsTrustedWithNothing) {
  SafetyIoMonitor m(enabled_config());
  (void)m.update(sample(kHealthy), 0);
  for (const hal::SafetyIoSample s : {sample(kHealthy, false), hal::SafetyIoSample{}}) {
    const SafetyIoView v = m.update(s, kMs);
    EXPECT_TRUE(v.lost);
    EXPECT_FALSE(v.healthy());
    EXPECT_FALSE(v.permits_motion());
  }
  // Back: a reset button held through the loss is not a press.
  EXPECT_FALSE(m.update(sample(kHealthy | kReset), 2 * kMs).reset_edge);
  EXPECT_TRUE(m.update(sample(kHealthy | kReset), 3 * kMs).healthy());
}

TEST(SafetyIo, TheEnablingSwitchAndTheDoorGateMotionOnly) {
  SafetyIoMonitor m(enabled_config());
  SafetyIoView v = m.update(sample(kHealthy & ~kEnable), 0);
  EXPECT_FALSE(v.enabled);
  EXPECT_TRUE(v.healthy());  // a released switch is no fault: a reset may be accepted
  EXPECT_FALSE(v.permits_motion());
  v = m.update(sample(kHealthy & ~kDoor), kMs);
  EXPECT_TRUE(v.enabled);
  EXPECT_FALSE(v.door_closed);
  EXPECT_FALSE(v.permits_motion());
  EXPECT_FALSE(v.healthy());  // an open door is not a cell to reset into
  // Not wired: never a stop.
  SafetyIoConfig c = enabled_config();
  c.enable_bit = -1;
  c.door_bit = -1;
  SafetyIoMonitor unwired(c);
  v = unwired.update(sample(kA | kB), 0);
  EXPECT_TRUE(v.permits_motion());
}

TEST(SafetyIo, TheResetButtonCountsOnItsRisingEdgeOnly) {
  SafetyIoMonitor m(enabled_config());
  // Held at start-up: not a press.
  EXPECT_FALSE(m.update(sample(kHealthy | kReset), 0).reset_edge);
  EXPECT_FALSE(m.update(sample(kHealthy), kMs).reset_edge);
  EXPECT_TRUE(m.update(sample(kHealthy | kReset), 2 * kMs).reset_edge);
  EXPECT_FALSE(m.update(sample(kHealthy | kReset), 3 * kMs).reset_edge);  // held
  EXPECT_FALSE(m.update(sample(kHealthy), 4 * kMs).reset_edge);
  EXPECT_TRUE(m.update(sample(kHealthy | kReset), 5 * kMs).reset_edge);
  // Not wired: never.
  SafetyIoConfig c = enabled_config();
  c.reset_bit = -1;
  SafetyIoMonitor none(c);
  (void)none.update(sample(kHealthy), 0);
  EXPECT_FALSE(none.update(sample(kHealthy | kReset), kMs).reset_edge);
}

TEST(SafetyIo, LampsLightTheirOwnBits) {
  const SafetyIoMonitor m(enabled_config());
  EXPECT_EQ(m.lamps(false, false, false), 0U);
  EXPECT_EQ(m.lamps(true, false, false), 1U << 0);
  EXPECT_EQ(m.lamps(true, true, false), (1U << 0) | (1U << 1));
  EXPECT_EQ(m.lamps(false, false, true), 1U << 2);
  SafetyIoConfig c = enabled_config();
  c.fault_lamp_bit = 7;
  c.teleop_lamp_bit = -1;
  const SafetyIoMonitor other(c);
  EXPECT_EQ(other.lamps(true, true, true), (1U << 0) | (1U << 7));
}

TEST(SafetyIo, BadWiringIsRefusedByKey) {
  EXPECT_TRUE(SafetyIoConfig{}.validate().ok());
  SafetyIoConfig c;
  c.door_bit = 1;  // e-stop B's
  ConfigError e = c.validate();
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.message().find("safety_io.door_bit"), std::string::npos) << e.message();
  EXPECT_NE(e.message().find("safety_io.estop_b_bit"), std::string::npos) << e.message();
  c = SafetyIoConfig{};
  c.estop_a_bit = -1;  // the e-stop must be wired
  e = c.validate();
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.message().find("safety_io.estop_a_bit"), std::string::npos) << e.message();
  c = SafetyIoConfig{};
  c.fault_lamp_bit = 0;  // the servo lamp's
  e = c.validate();
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.message().find("safety_io.fault_lamp_bit"), std::string::npos) << e.message();
  c = SafetyIoConfig{};
  c.discrepancy_s = 0.0;
  EXPECT_FALSE(c.validate().ok());
}

}  // namespace
}  // namespace c3::rt
