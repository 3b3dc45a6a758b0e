// CAN frame helpers: validity, FD lengths, error-frame decoding, candump text round trips
// and frame lengths on the wire (the CANOPEN.md table).
#include "c3/hal/can/can_frame.hpp"

#include <linux/can/error.h>

#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "c3/hal/can/can_timing.hpp"

namespace c3::hal {
namespace {

CanFrame make(std::uint32_t id, std::initializer_list<std::uint8_t> bytes, std::uint8_t flags = 0) {
  CanFrame f;
  f.id = id;
  f.flags = flags;
  for (const std::uint8_t b : bytes) {
    f.data[f.len++] = b;
  }
  return f;
}

std::string fmt(const CanFrame& f, std::int64_t t = 1'436'509'052'249'713'000) {
  char buf[kCandumpLineMax];
  const std::size_t n = format_candump(buf, sizeof buf, t, "can0", f);
  return std::string(buf, n);
}

TEST(CanFrame, Validity) {
  EXPECT_TRUE(is_valid(make(0x123, {1, 2, 3})));
  EXPECT_FALSE(is_valid(make(0x800, {})));  // 12-bit id without the extended flag
  EXPECT_TRUE(is_valid(make(0x1ABCDEF0, {}, kCanFlagExtended)));
  CanFrame nine = make(0x100, {1, 2, 3, 4, 5, 6, 7, 8});
  nine.len = 9;
  EXPECT_FALSE(is_valid(nine));
  nine.flags = kCanFlagFd;
  EXPECT_FALSE(is_valid(nine));  // 9 is not an FD length
  nine.len = 12;
  EXPECT_TRUE(is_valid(nine));
  CanFrame brs_classic = make(0x100, {});
  brs_classic.flags = kCanFlagBrs;
  EXPECT_FALSE(is_valid(brs_classic));
}

TEST(CanFrame, FdRoundLength) {
  EXPECT_EQ(can_fd_round_len(0), 0);
  EXPECT_EQ(can_fd_round_len(8), 8);
  EXPECT_EQ(can_fd_round_len(9), 12);
  EXPECT_EQ(can_fd_round_len(17), 20);
  EXPECT_EQ(can_fd_round_len(33), 48);
  EXPECT_EQ(can_fd_round_len(64), 64);
}

TEST(CanFrame, LittleEndianHelpers) {
  std::uint8_t b[4]{};
  put_u32(b, 0x11223344U);
  EXPECT_EQ(b[0], 0x44);
  EXPECT_EQ(b[3], 0x11);
  EXPECT_EQ(get_u32(b), 0x11223344U);
  put_u16(b, 0xBEEF);
  EXPECT_EQ(get_u16(b), 0xBEEF);
}

TEST(CanFrame, ErrorFrames) {
  const CanErrorInfo off = decode_error_frame(make_error_frame(CAN_ERR_BUSOFF));
  EXPECT_TRUE(off.bus_off);
  EXPECT_FALSE(off.restarted);
  const CanErrorInfo passive =
      decode_error_frame(make_error_frame(0, CAN_ERR_CRTL_TX_PASSIVE | CAN_ERR_CRTL_RX_OVERFLOW));
  EXPECT_TRUE(passive.error_passive);
  EXPECT_TRUE(passive.rx_overflow);
  EXPECT_FALSE(passive.bus_off);
  EXPECT_TRUE(decode_error_frame(make_error_frame(CAN_ERR_RESTARTED)).restarted);
  EXPECT_TRUE(decode_error_frame(make_error_frame(CAN_ERR_ACK)).no_ack);
  // An ordinary frame decodes as no error at all.
  EXPECT_FALSE(decode_error_frame(make(CAN_ERR_BUSOFF, {})).bus_off);
}

TEST(Candump, FormatsLikeCandump) {
  EXPECT_EQ(fmt(make(0x123, {0x11, 0x22, 0x33, 0x44})), "(1436509052.249713) can0 123#11223344");
  EXPECT_EQ(fmt(make(0x080, {})), "(1436509052.249713) can0 080#");
  EXPECT_EQ(fmt(make(0x1ABCDEF0, {0xAA}, kCanFlagExtended)),
            "(1436509052.249713) can0 1ABCDEF0#AA");
  EXPECT_EQ(fmt(make(0x181, {1, 2}, kCanFlagFd | kCanFlagBrs)),
            "(1436509052.249713) can0 181##50102");
  EXPECT_EQ(fmt(make(0x7FF, {}, kCanFlagRtr)), "(1436509052.249713) can0 7FF#R");
  EXPECT_EQ(fmt(make_error_frame(CAN_ERR_BUSOFF)),
            "(1436509052.249713) can0 20000040#0000000000000000");
  EXPECT_EQ(fmt(make(0x001, {}), 5'000), "(0000000000.000005) can0 001#");
}

TEST(Candump, TooSmallBufferWritesNothing) {
  char buf[10];
  EXPECT_EQ(format_candump(buf, sizeof buf, 0, "can0", make(0x123, {1})), 0U);
  EXPECT_EQ(buf[0], '\0');
}

TEST(Candump, RoundTrip) {
  const CanFrame frames[] = {
      make(0x123, {0x11, 0x22, 0x33, 0x44}),
      make(0x000, {0x82, 0x00}),
      make(0x1ABCDEF0, {1, 2, 3, 4, 5, 6, 7, 8}, kCanFlagExtended),
      make(0x281, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}, kCanFlagFd | kCanFlagBrs),
      make_error_frame(CAN_ERR_RESTARTED),
  };
  for (const CanFrame& f : frames) {
    const std::string line = fmt(f) + "\n";
    CandumpRecord rec;
    ASSERT_EQ(parse_candump(line.c_str(), line.size(), rec), CandumpStatus::kOk) << line;
    EXPECT_EQ(rec.realtime_ns, 1'436'509'052'249'713'000);
    EXPECT_STREQ(rec.iface.data(), "can0");
    EXPECT_EQ(rec.frame.id, f.id) << line;
    EXPECT_EQ(rec.frame.len, f.len) << line;
    EXPECT_EQ(rec.frame.flags, f.flags) << line;
    EXPECT_EQ(0, std::memcmp(rec.frame.data.data(), f.data.data(), f.len)) << line;
  }
}

TEST(Candump, RejectsMalformedLines) {
  const struct {
    const char* line;
    CandumpStatus want;
  } cases[] = {
      {"1436509052.249713 can0 123#11", CandumpStatus::kBadTimestamp},
      {"(1436509052.2497) can0 123#11", CandumpStatus::kBadTimestamp},
      {"(1436509052.249713) 123#11", CandumpStatus::kBadInterface},
      {"(1436509052.249713) can0 1234#11", CandumpStatus::kBadId},
      {"(1436509052.249713) can0 800#11", CandumpStatus::kBadId},
      {"(1436509052.249713) can0 123#1", CandumpStatus::kBadData},
      {"(1436509052.249713) can0 123#zz", CandumpStatus::kBadData},
      {"(1436509052.249713) can0 123#112233445566778899", CandumpStatus::kBadData},
      {"(1436509052.249713) can0 123##5112233445566778899", CandumpStatus::kBadData},
      {"(1436509052.249713) averyveryverylongname 123#11", CandumpStatus::kBadInterface},
  };
  for (const auto& c : cases) {
    CandumpRecord rec;
    rec.frame.id = 0x555;
    EXPECT_EQ(parse_candump(c.line, std::strlen(c.line), rec), c.want) << c.line;
    EXPECT_EQ(rec.frame.id, 0x555U) << "a refused line must change nothing: " << c.line;
  }
}

TEST(CanTiming, ClassicFrameBitsMatchTheDesignTable) {
  // CANOPEN.md: SYNC 47/55, RPDO (6 bytes) 95/115, TPDO (8 bytes) 111/135.
  EXPECT_EQ(can_frame_bits(0, false, false, false, Stuffing::kNone).nominal_bits, 47U);
  EXPECT_EQ(can_frame_bits(0, false, false, false, Stuffing::kWorstCase).nominal_bits, 55U);
  EXPECT_EQ(can_frame_bits(6, false, false, false, Stuffing::kNone).nominal_bits, 95U);
  EXPECT_EQ(can_frame_bits(6, false, false, false, Stuffing::kWorstCase).nominal_bits, 115U);
  EXPECT_EQ(can_frame_bits(8, false, false, false, Stuffing::kNone).nominal_bits, 111U);
  EXPECT_EQ(can_frame_bits(8, false, false, false, Stuffing::kWorstCase).nominal_bits, 135U);
  EXPECT_EQ(can_frame_bits(8, false, false, true, Stuffing::kNone).nominal_bits, 131U);
  EXPECT_EQ(
      can_frame_time_ns(can_frame_bits(8, false, false, false, Stuffing::kWorstCase), 1'000'000, 0),
      135'000);
}

TEST(CanTiming, FdWithBitRateSwitchIsShorterOnTheWire) {
  const CanFrameBits classic = can_frame_bits(8, false, false, false, Stuffing::kWorstCase);
  const CanFrameBits fd = can_frame_bits(8, true, true, false, Stuffing::kWorstCase);
  EXPECT_GT(fd.data_bits, 0U);
  const std::int64_t t_classic = can_frame_time_ns(classic, 1'000'000, 0);
  const std::int64_t t_fd = can_frame_time_ns(fd, 1'000'000, 5'000'000);
  EXPECT_LT(t_fd, t_classic / 2);
  // Without BRS every bit is at the nominal rate, and FD's longer CRC costs time.
  const CanFrameBits fd_nobrs = can_frame_bits(8, true, false, false, Stuffing::kWorstCase);
  EXPECT_EQ(fd_nobrs.data_bits, 0U);
  EXPECT_GT(fd_nobrs.nominal_bits, classic.nominal_bits);
}

}  // namespace
}  // namespace c3::hal
