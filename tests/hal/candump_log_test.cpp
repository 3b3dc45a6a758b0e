// The candump log: what is logged is written in candump -L form, in order; a full ring drops
// and counts instead of blocking; the producer never waits. Labelled tsan: the ring is the
// one cross-thread hand-off of the CANopen stack.
#include "c3/hal/can/candump_log.hpp"

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "c3/test/alloc_guard.hpp"

namespace c3::hal {
namespace {

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  std::string l;
  while (std::getline(in, l)) {
    out.push_back(l);
  }
  return out;
}

TEST(CandumpLog, WritesEveryFrameInOrder) {
  const std::string path = ::testing::TempDir() + "c3_candump_order.log";
  CandumpLog log;
  ASSERT_TRUE(log.open(path, 4096, 1'700'000'000'000'000'000, {"can0", "can1"}));
  for (int i = 0; i < 1000; ++i) {
    CanFrame f;
    f.id = static_cast<std::uint32_t>(0x100 + i % 0x600);
    f.len = 2;
    f.data[0] = static_cast<std::uint8_t>(i);
    f.data[1] = static_cast<std::uint8_t>(i >> 8);
    ASSERT_TRUE(log.log(static_cast<std::uint8_t>(i % 2), i * 1000, f));
  }
  log.close();
  EXPECT_EQ(log.written(), 1000U);
  EXPECT_EQ(log.dropped(), 0U);
  const auto lines = lines_of(path);
  ASSERT_EQ(lines.size(), 1000U);
  for (int i = 0; i < 1000; ++i) {
    CandumpRecord r;
    ASSERT_EQ(parse_candump(lines[i].c_str(), lines[i].size(), r), CandumpStatus::kOk) << lines[i];
    EXPECT_EQ(r.frame.id, static_cast<std::uint32_t>(0x100 + i % 0x600));
    EXPECT_EQ(r.frame.data[0] | (r.frame.data[1] << 8), i);
    EXPECT_STREQ(r.iface.data(), i % 2 ? "can1" : "can0");
    EXPECT_EQ(r.realtime_ns, 1'700'000'000'000'000'000 + (i * 1000) / 1000 * 1000);
  }
  EXPECT_EQ(lines[1], "(1700000000.000001) can1 101#0100");
}

TEST(CandumpLog, FullRingDropsAndCountsWithoutBlocking) {
  const std::string path = ::testing::TempDir() + "c3_candump_drop.log";
  CandumpLog log;
  ASSERT_TRUE(log.open(path, 64, 0, {"can0"}));
  CanFrame f;
  f.id = 0x80;
  std::uint64_t accepted = 0;
  {
    c3::test::NoAllocGuard guard;  // log() is RT code
    for (int i = 0; i < 100000; ++i) {
      accepted += log.log(0, i, f) ? 1U : 0U;
    }
  }
  log.close();
  EXPECT_EQ(accepted + log.dropped(), 100000U);
  EXPECT_EQ(log.written(), accepted);
  EXPECT_GT(log.dropped(), 0U) << "100000 frames in a tight loop cannot all fit 64 slots";
  EXPECT_EQ(lines_of(path).size(), accepted);
  EXPECT_FALSE(log.log(0, 0, f)) << "closed: refused";
}

TEST(CandumpLog, ReportsAFileThatCannotBeCreated) {
  CandumpLog log;
  EXPECT_FALSE(log.open("/nonexistent-dir/x.log", 64, 0, {"can0"}));
  EXPECT_NE(log.error_text().find("/nonexistent-dir/x.log"), std::string::npos);
  EXPECT_FALSE(log.is_open());
}

}  // namespace
}  // namespace c3::hal
