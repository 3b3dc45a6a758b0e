// The control channel's sim-io line (firmware/c3-teleop/sim_io_command.hpp): each input by
// name onto its configured bit, several at once, unwired inputs and bad lines refused.
#include "sim_io_command.hpp"

#include <gtest/gtest.h>

namespace c3::teleop {
namespace {

std::optional<SimIoChange> parse(const std::vector<std::string>& w, std::uint8_t current,
                                 const rt::SafetyIoConfig& io = rt::SafetyIoConfig{}) {
  std::string err;
  auto c = parse_sim_io(w, io, current, &err);
  if (!c) {
    ADD_FAILURE() << err;
  }
  return c;
}

std::string refusal(const std::vector<std::string>& w,
                    const rt::SafetyIoConfig& io = rt::SafetyIoConfig{}) {
  std::string err;
  EXPECT_FALSE(parse_sim_io(w, io, 0x17, &err).has_value());
  return err;
}

TEST(SimIoCommand, EachInputSetsItsOwnBit) {
  const std::uint8_t healthy = rt::healthy_inputs(rt::SafetyIoConfig{});  // 0x17
  EXPECT_EQ(parse({"sim-io", "estop", "pressed"}, healthy)->inputs, healthy & ~0x03);
  EXPECT_EQ(parse({"sim-io", "estop", "a-open"}, healthy)->inputs, healthy & ~0x01);
  EXPECT_EQ(parse({"sim-io", "estop", "b-open"}, healthy)->inputs, healthy & ~0x02);
  EXPECT_EQ(parse({"sim-io", "estop", "released"}, 0x14)->inputs, healthy);
  EXPECT_EQ(parse({"sim-io", "enable", "released"}, healthy)->inputs, healthy & ~0x04);
  EXPECT_EQ(parse({"sim-io", "door", "open"}, healthy)->inputs, healthy & ~0x10);
  EXPECT_EQ(parse({"sim-io", "reset", "down"}, healthy)->inputs, healthy | 0x08);
  const auto lost = parse({"sim-io", "node", "lost"}, healthy);
  EXPECT_EQ(lost->inputs, healthy);
  EXPECT_EQ(lost->lost, true);
  EXPECT_FALSE(parse({"sim-io", "door", "closed"}, healthy)->lost.has_value());
}

TEST(SimIoCommand, SeveralAtOnceAndOtherWiring) {
  const auto c = parse({"sim-io", "enable", "released", "door", "open", "reset", "down"}, 0x17);
  EXPECT_EQ(c->inputs, 0x0B);
  rt::SafetyIoConfig io;
  io.estop_a_bit = 6;
  io.estop_b_bit = 7;
  EXPECT_EQ(parse({"sim-io", "estop", "a-open"}, 0xC0, io)->inputs, 0x80);
}

TEST(SimIoCommand, BadLinesAndUnwiredInputsAreRefusedWithTheReason) {
  EXPECT_NE(refusal({"sim-io"}).find("usage: sim-io"), std::string::npos);
  EXPECT_NE(refusal({"sim-io", "estop"}).find("usage: sim-io"), std::string::npos);
  EXPECT_NE(refusal({"sim-io", "estop", "sideways"}).find("pressed, released"), std::string::npos);
  EXPECT_NE(refusal({"sim-io", "lamp", "on"}).find("unknown input 'lamp'"), std::string::npos);
  // One bad pair refuses the whole line.
  EXPECT_NE(refusal({"sim-io", "door", "open", "enable", "half"}).find("held or released"),
            std::string::npos);
  rt::SafetyIoConfig io;
  io.door_bit = -1;
  EXPECT_NE(refusal({"sim-io", "door", "open"}, io).find("safety_io.door_bit = -1"),
            std::string::npos);
}

}  // namespace
}  // namespace c3::teleop
