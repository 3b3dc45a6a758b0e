// CanOpenConfig defaults, validation messages, encoder scaling, and the bus-load figures.
#include "c3/hal/canopen/config.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "c3/hal/can/virtual_can.hpp"
#include "c3/hal/canopen/bus_load.hpp"
#include "c3/hal/canopen/protocol.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {
namespace {

TEST(CanOpenConfig, DefaultTopologyIsOneBusPerArm) {
  const CanOpenConfig c = make_default_canopen_config();
  ASSERT_TRUE(c.validate().ok()) << c.validate().message();
  ASSERT_EQ(c.buses.size(), 2U);
  EXPECT_EQ(c.buses[0].interface, "can0");
  EXPECT_EQ(c.buses[1].interface, "can1");
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    EXPECT_EQ(c.joints[j].bus, j / 6);
    EXPECT_EQ(c.joints[j].node_id, j % 6 + 1);
  }
  EXPECT_EQ(c.timing.sync_period_ticks, hal::kBusExchangeTicks);
  EXPECT_EQ(c.timing.sync_period_ns(), 2'500'000);
}

TEST(CanOpenConfig, RefusalsNameTheKey) {
  const auto refused = [](auto mutate) {
    CanOpenConfig c = make_default_canopen_config();
    mutate(c);
    return c.validate().message();
  };
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.joints[3].node_id = 0; }),
            "joints[3].node_id: must be 1..127");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.joints[4].node_id = 1; }),
            "joints[4].node_id: used twice on the same bus");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.joints[7].bus = 2; }),
            "joints[7].bus: names a bus that is not configured");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.joints[2].scaling.gear_ratio = 0.0; }),
            "joints[2].scaling.gear_ratio: must be finite and in (0, 1e5]");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.joints[2].scaling.direction = 0; }),
            "joints[2].scaling.direction: must be +1 or -1");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.buses[1].interface = "can0"; }),
            "buses[1].interface: used by two buses");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.buses[0].bitrate = 2'000'000; }),
            "buses[0].bitrate: must be 10000..1000000 bit/s");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.buses.clear(); }),
            "buses: must list 1..4 buses (hal::kMaxCanBuses)");
  EXPECT_NE(refused([](CanOpenConfig& c) {
              c.timing.sync_period_ticks = 0;
            }).find("bus.exchange_period_ticks"),
            std::string::npos);
  // 100 us x 33 = 3.3 ms has no exact 0x60C2 representation with value <= 255? It has:
  // 33 x 10^-4. A 1/3 ms period (rt 111111 ns) does not.
  EXPECT_NE(refused([](CanOpenConfig& c) {
              c.timing.rt_period_ns = 111'111;
              c.timing.sync_period_ticks = 3;
            }).find("0x60C2"),
            std::string::npos);
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.timing.heartbeat_timeout_ms = 20; }),
            "canopen.heartbeat_timeout_ms: must exceed timing.drive_heartbeat_ms");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.timing.tpdo_deadline_fraction = 1.5; }),
            "canopen.tpdo_deadline_fraction: value 1.5 outside [0.05, 1]");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.joints[0].node_id = 127; }),
            "joints[0].node_id: equals timing.master_node_id");
  EXPECT_EQ(refused([](CanOpenConfig& c) { c.bus_load_limit = 0.0; }),
            "canopen.bus_load_limit: value 0 outside [0.05, 1]");
  EXPECT_EQ(refused([](CanOpenConfig& c) {
              c.timing.master_heartbeat_ms = 0;
              c.timing.drive_master_timeout_ms = 100;
            }),
            "canopen.drive_master_timeout_ms: needs timing.master_heartbeat_ms > 0 and must exceed "
            "it (or 0: off)");
}

TEST(JointScaling, RoundTripWithOffsetAndDirection) {
  JointScaling s;
  s.counts_per_rev = 131072.0;
  s.gear_ratio = 80.0;
  s.zero_offset_counts = 1'000'000;
  s.direction = -1;
  ASSERT_TRUE(s.validate().ok());
  std::int32_t c = 0;
  ASSERT_TRUE(joint_to_counts(s, 0.0, c));
  EXPECT_EQ(c, 1'000'000);
  ASSERT_TRUE(joint_to_counts(s, std::numbers::pi, c));  // half a joint turn, reversed
  EXPECT_EQ(c, 1'000'000 - 131072 * 40);
  EXPECT_NEAR(counts_to_joint(s, c), std::numbers::pi, 1e-9);
  for (double q = -3.0; q <= 3.0; q += 0.37) {
    ASSERT_TRUE(joint_to_counts(s, q, c));
    EXPECT_NEAR(counts_to_joint(s, c), q, 0.5 / s.counts_per_rad());
  }
}

TEST(JointScaling, RefusesWhatTheDriveCannotRepresent) {
  JointScaling s;
  std::int32_t c = 42;
  EXPECT_FALSE(joint_to_counts(s, std::nan(""), c));
  EXPECT_FALSE(joint_to_counts(s, INFINITY, c));
  EXPECT_FALSE(joint_to_counts(s, 1e6, c));  // beyond int32
  EXPECT_EQ(c, 42);
  s.gear_ratio = 1e5;
  s.counts_per_rev = 1e6;
  EXPECT_EQ(s.validate().message(),
            "scaling.counts_per_rev: one joint revolution (x gear_ratio) exceeds int32");
}

TEST(BusLoad, DefaultTopologyWithinSeventyPercent) {
  const CanOpenConfig c = make_default_canopen_config();
  const BusLoadReport r = compute_bus_load(c);
  ASSERT_EQ(r.buses.size(), 2U);
  EXPECT_TRUE(r.within_limit);
  for (const BusLoad& l : r.buses) {
    EXPECT_EQ(l.nodes, 6U);
    EXPECT_DOUBLE_EQ(l.cycle_us, 2500.0);
    EXPECT_EQ(l.sync.bits_worst, 55U);
    EXPECT_EQ(l.rpdo.bits_worst, 115U);
    EXPECT_EQ(l.tpdo.bits_worst, 135U);
    EXPECT_EQ(l.heartbeat.bits_worst, 65U);
    // Cyclic part: 55 + 6 x (115 + 135) = 1555 us (CANOPEN.md); heartbeats of 6 drives and
    // the master every 20 ms add 7 x 65 x 2.5 / 20 = 56.875 us per cycle.
    EXPECT_NEAR(l.busy_us_worst, 1555.0 + 56.875, 1e-9);
    EXPECT_NEAR(l.load_worst, (1555.0 + 56.875) / 2500.0, 1e-12);
    EXPECT_NEAR(l.peak_cycle_us_worst, 1555.0 + 7 * 65.0, 1e-9);
    EXPECT_LT(l.load_worst, 0.70);
    EXPECT_NEAR(l.load_nominal, (47.0 + 6 * (95.0 + 111.0) + 7 * 55.0 * 2.5 / 20.0) / 2500.0,
                1e-12);
  }
  EXPECT_NEAR(r.max_load_worst, 0.64475, 1e-9);
}

TEST(BusLoad, RefusesTheTopologiesTheDesignRulesOut) {
  // 12 axes on one bus at 1 kHz: 306 % worst case.
  CanOpenConfig one = make_default_canopen_config();
  one.buses.resize(1);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    one.joints[j].bus = 0;
    one.joints[j].node_id = static_cast<std::uint8_t>(j + 1);
  }
  one.timing.sync_period_ticks = 10;
  ASSERT_TRUE(one.validate().ok()) << one.validate().message();
  const BusLoadReport r1 = compute_bus_load(one);
  EXPECT_FALSE(r1.within_limit);
  EXPECT_NEAR(r1.buses[0].busy_us_worst - r1.buses[0].heartbeat.frames_per_cycle * 65.0, 3055.0,
              1e-9);
  // Four buses of three axes at 1 kHz: 805 us cyclic, above 70 %.
  CanOpenConfig four = make_default_canopen_config();
  four.buses.resize(4);
  for (std::size_t b = 0; b < 4; ++b) {
    four.buses[b].interface = "can" + std::to_string(b);
  }
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    four.joints[j].bus = static_cast<std::uint8_t>(j / 3);
    four.joints[j].node_id = static_cast<std::uint8_t>(j % 3 + 1);
  }
  four.timing.sync_period_ticks = 10;
  ASSERT_TRUE(four.validate().ok()) << four.validate().message();
  const BusLoadReport r4 = compute_bus_load(four);
  EXPECT_FALSE(r4.within_limit);
  EXPECT_NEAR(r4.buses[0].busy_us_worst - r4.buses[0].heartbeat.frames_per_cycle * 65.0, 805.0,
              1e-9);
  // The same with CAN FD (5 Mbit/s data phase) fits.
  for (CanBusConfig& b : four.buses) {
    b.fd = true;
  }
  const BusLoadReport rfd = compute_bus_load(four);
  EXPECT_TRUE(rfd.within_limit) << format_bus_load(rfd, four);
  // A stricter limit refuses the default.
  CanOpenConfig strict = make_default_canopen_config();
  strict.bus_load_limit = 0.6;
  EXPECT_FALSE(compute_bus_load(strict).within_limit);
}

TEST(BusLoad, ReportIsPrintable) {
  const CanOpenConfig c = make_default_canopen_config();
  const std::string s = format_bus_load(compute_bus_load(c), c);
  EXPECT_NE(s.find("bus 0 (can0): classic CAN 1000 kbit/s, 6 nodes"), std::string::npos) << s;
  EXPECT_NE(s.find("bus 1 (can1)"), std::string::npos) << s;
  EXPECT_NE(s.find("64.5 % worst case"), std::string::npos) << s;
  EXPECT_NE(s.find("verdict: OK"), std::string::npos) << s;
}

// The calculator and the virtual bus's wire model agree: a cycle's frames, sent together,
// occupy the wire exactly the computed worst-case time.
TEST(BusLoad, AgreesWithTheVirtualWire) {
  VirtualBusConfig vc;
  vc.stuffing = Stuffing::kWorstCase;
  VirtualCanWorld world(1, vc, 100'000);
  auto master = world.bus(0).attach({});
  auto listener = world.bus(0).attach({});
  CanFrame frames[13];
  frames[0] = co::make_sync(false, 0);
  for (std::uint8_t n = 1; n <= 6; ++n) {
    frames[n] = co::make_rpdo_csp(0x200U + n, 0x0F, 0, false);
    frames[6 + n] = co::make_tpdo_csp(0x180U + n, co::CspFeedback{0x1237, 0, 0, true}, false);
  }
  ASSERT_EQ(master->send(frames, 13).count, 13U);
  world.advance_to(2'500'000);
  const CanOpenConfig c = make_default_canopen_config();
  const BusLoad l = compute_bus_load(c).buses[0];
  const double cyclic_us = l.sync.time_worst_us + 6 * (l.rpdo.time_worst_us + l.tpdo.time_worst_us);
  EXPECT_DOUBLE_EQ(static_cast<double>(world.bus(0).stats().busy_ns) / 1000.0, cyclic_us);
  EXPECT_EQ(listener->rx_pending(), 13U);
}

}  // namespace
}  // namespace c3::hal
