// The in-process virtual CAN bus: delivery, filters, arbitration, wire time, queue limits
// and fault injection, all in simulated time.
#include "c3/hal/can/virtual_can.hpp"

#include <linux/can/error.h>

#include <vector>

#include <gtest/gtest.h>

namespace c3::hal {
namespace {

CanFrame frame(std::uint32_t id, std::uint8_t len = 0) {
  CanFrame f;
  f.id = id;
  f.len = len;
  for (std::uint8_t i = 0; i < len; ++i) {
    f.data[i] = static_cast<std::uint8_t>(i + 1);
  }
  return f;
}

std::vector<CanRxFrame> drain(CanChannel& ch) {
  std::vector<CanRxFrame> out(600);
  const CanIoResult r = ch.receive(out.data(), out.size());
  EXPECT_EQ(r.status, CanStatus::kOk);
  out.resize(r.count);
  return out;
}

TEST(VirtualCan, DeliversToEveryOtherPortAtTheEndOfTheFrame) {
  VirtualCanWorld w(1);
  auto a = w.bus(0).attach({});
  auto b = w.bus(0).attach({});
  auto c = w.bus(0).attach({});
  const CanFrame f = frame(0x123, 8);
  ASSERT_EQ(a->send(&f, 1).count, 1U);
  w.advance_to(100'000);
  EXPECT_EQ(b->rx_pending(), 0U) << "8 bytes take 135 us at 1 Mbit/s, worst case";
  w.advance_to(200'000);
  const auto rb = drain(*b);
  ASSERT_EQ(rb.size(), 1U);
  EXPECT_EQ(rb[0].frame.id, 0x123U);
  EXPECT_EQ(rb[0].timestamp_ns, 135'000);
  EXPECT_EQ(drain(*c).size(), 1U);
  EXPECT_EQ(drain(*a).size(), 0U);  // a sender does not hear itself
}

TEST(VirtualCan, WireTimeAndArbitrationById) {
  VirtualCanWorld w(1);
  auto a = w.bus(0).attach({});
  auto b = w.bus(0).attach({});
  auto rx = w.bus(0).attach({});
  w.advance_to(1'000'000);
  // Both queue at the same time: the lower id wins, the other follows back to back.
  const CanFrame hi = frame(0x700, 1);  // 65 us worst case
  const CanFrame lo = frame(0x080, 0);  // 55 us worst case
  ASSERT_EQ(a->send(&hi, 1).count, 1U);
  ASSERT_EQ(b->send(&lo, 1).count, 1U);
  w.advance_to(1'200'000);
  const auto r = drain(*rx);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_EQ(r[0].frame.id, 0x080U);
  EXPECT_EQ(r[0].timestamp_ns, 1'000'000 + 55'000);
  EXPECT_EQ(r[1].frame.id, 0x700U);
  EXPECT_EQ(r[1].timestamp_ns, 1'000'000 + 55'000 + 65'000);
  EXPECT_EQ(w.bus(0).stats().busy_ns, 120'000);
}

TEST(VirtualCan, ExactIdFiltersAndErrorFrames) {
  VirtualCanWorld w(1);
  auto tx = w.bus(0).attach({});
  ChannelOptions o;
  (void)o.ids.push_back(0x181);
  o.receive_errors = true;
  auto rx = w.bus(0).attach(o);
  const CanFrame frames[] = {frame(0x181, 8), frame(0x182, 8), frame(0x181, 2)};
  ASSERT_EQ(tx->send(frames, 3).count, 3U);
  w.advance_to(1'000'000);
  auto got = drain(*rx);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[1].frame.len, 2);
  w.bus(0).inject_error_frame(0, CAN_ERR_CRTL_TX_PASSIVE);
  got = drain(*rx);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_TRUE(got[0].frame.is_error());
  EXPECT_TRUE(decode_error_frame(got[0].frame).error_passive);
  EXPECT_EQ(drain(*tx).size(), 0U) << "error frames only for ports that asked";
}

TEST(VirtualCan, TxQueueFullAndRxOverflow) {
  VirtualBusConfig vc;
  vc.port_tx_capacity = 4;
  vc.port_rx_capacity = 3;
  VirtualCanWorld w(1, vc);
  auto tx = w.bus(0).attach({});
  auto rx = w.bus(0).attach({});
  std::vector<CanFrame> f(6, frame(0x300, 8));
  const CanIoResult r = tx->send(f.data(), f.size());
  EXPECT_EQ(r.count, 4U);
  EXPECT_EQ(r.status, CanStatus::kTxFull);
  tx->set_tx_full(true);
  EXPECT_EQ(tx->send(f.data(), 1).status, CanStatus::kTxFull);
  tx->set_tx_full(false);
  w.advance_to(10'000'000);
  EXPECT_EQ(rx->rx_pending(), 3U);
  EXPECT_EQ(rx->rx_dropped(), 1U);
  EXPECT_EQ(drain(*rx).size(), 3U);
}

TEST(VirtualCan, InvalidFramesAreRefused) {
  VirtualCanWorld w(1);
  auto tx = w.bus(0).attach({});
  CanFrame bad = frame(0x900, 1);
  EXPECT_EQ(tx->send(&bad, 1).status, CanStatus::kInvalidArgument);
  CanFrame fd = frame(0x100, 12);
  fd.flags = kCanFlagFd;
  EXPECT_EQ(tx->send(&fd, 1).status, CanStatus::kInvalidArgument) << "port without fd option";
}

TEST(VirtualCan, RulesDropDelayCorrupt) {
  VirtualCanWorld w(1);
  auto tx = w.bus(0).attach({});
  auto rx = w.bus(0).attach({});
  FaultRule drop;
  drop.id = 0x181;
  drop.action = FaultAction::kDrop;
  drop.skip = 1;
  drop.count = 2;
  ASSERT_TRUE(w.bus(0).add_rule(drop));
  FaultRule delay;
  delay.id = 0x182;
  delay.action = FaultAction::kDelay;
  delay.delay_ns = 3'000'000;
  ASSERT_TRUE(w.bus(0).add_rule(delay));
  FaultRule corrupt;
  corrupt.id = 0x183;
  corrupt.action = FaultAction::kCorrupt;
  corrupt.corrupt_byte = 0;
  corrupt.corrupt_xor = 0xFF;
  corrupt.corrupt_len = 5;
  ASSERT_TRUE(w.bus(0).add_rule(corrupt));

  for (int i = 0; i < 4; ++i) {
    const CanFrame f = frame(0x181, 8);
    ASSERT_EQ(tx->send(&f, 1).count, 1U);
  }
  const CanFrame d = frame(0x182, 8);
  const CanFrame c = frame(0x183, 8);
  ASSERT_EQ(tx->send(&d, 1).count, 1U);
  ASSERT_EQ(tx->send(&c, 1).count, 1U);
  w.advance_to(1'000'000);
  auto got = drain(*rx);
  // 0x181: first passes (skip 1), next two dropped, fourth passes; 0x182 held; 0x183 bent.
  ASSERT_EQ(got.size(), 3U);
  EXPECT_EQ(got[0].frame.id, 0x181U);
  EXPECT_EQ(got[1].frame.id, 0x181U);
  EXPECT_EQ(got[2].frame.id, 0x183U);
  EXPECT_EQ(got[2].frame.len, 5);
  EXPECT_EQ(got[2].frame.data[0], 0x01 ^ 0xFF);
  w.advance_to(5'000'000);
  got = drain(*rx);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].frame.id, 0x182U);
  EXPECT_GE(got[0].timestamp_ns, 3'000'000);
  EXPECT_EQ(w.bus(0).stats().dropped_by_rule, 2U);
  EXPECT_EQ(w.bus(0).rule(0).applied, 2U);
}

TEST(VirtualCan, BusOffAndRecovery) {
  VirtualCanWorld w(1);
  auto tx = w.bus(0).attach({});
  ChannelOptions o;
  o.receive_errors = true;
  auto rx = w.bus(0).attach(o);
  const CanFrame f = frame(0x200, 6);
  ASSERT_EQ(tx->send(&f, 1).count, 1U);
  w.bus(0).set_bus_off(true);
  EXPECT_EQ(tx->send(&f, 1).status, CanStatus::kBusOff);
  w.advance_to(1'000'000);
  auto got = drain(*rx);
  ASSERT_EQ(got.size(), 1U) << "the queued frame is lost; only the error frame arrives";
  EXPECT_TRUE(decode_error_frame(got[0].frame).bus_off);
  EXPECT_EQ(w.bus(0).stats().discarded_bus_off, 1U);
  w.bus(0).set_bus_off(false);
  got = drain(*rx);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_TRUE(decode_error_frame(got[0].frame).restarted);
  EXPECT_EQ(tx->send(&f, 1).count, 1U);
}

TEST(VirtualCan, BusesAreIndependentAndTheWorldIsDeterministic) {
  const auto run = [] {
    VirtualCanWorld w(2);
    auto a0 = w.bus(0).attach({});
    auto b0 = w.bus(0).attach({});
    auto b1 = w.bus(1).attach({});
    std::vector<std::int64_t> stamps;
    for (int i = 0; i < 50; ++i) {
      const CanFrame f = frame(static_cast<std::uint32_t>(0x100 + (i * 37) % 0x600), 8);
      (void)a0->send(&f, 1);
      w.advance_to(w.now() + 70'000);
      for (const auto& r : drain(*b0)) {
        stamps.push_back(r.timestamp_ns);
      }
    }
    EXPECT_EQ(drain(*b1).size(), 0U);
    return stamps;
  };
  EXPECT_EQ(run(), run());
}

struct Counter final : SimParticipant {
  std::vector<std::int64_t> steps;
  void step(std::int64_t now) noexcept override { steps.push_back(now); }
};

TEST(VirtualCan, WorldStepsParticipantsInFixedSteps) {
  VirtualCanWorld w(1, {}, 100'000);
  Counter c;
  w.add_participant(&c);
  w.advance_to(350'000);
  EXPECT_EQ(c.steps, (std::vector<std::int64_t>{100'000, 200'000, 300'000, 350'000}));
  EXPECT_EQ(w.now(), 350'000);
  std::unique_ptr<CanChannel> ch;
  EXPECT_EQ(w.open_channel(3, {}, ch), CanStatus::kNoDevice);
  ASSERT_EQ(w.open_channel(0, {}, ch), CanStatus::kOk);
  ch->wait_readable(1'000'000);  // simulated wait: one step
  EXPECT_EQ(w.now(), 450'000);
}

}  // namespace
}  // namespace c3::hal
