#include <gtest/gtest.h>

#include "c3/core/config.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/core/result.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/clock.hpp"
#include "c3/test/alloc_guard.hpp"

namespace {

enum class DemoStatus : std::uint8_t { kOk = 0, kBad, kWorse };

c3::Result<double, DemoStatus> half_of_positive(double x) {
  if (x <= 0.0) {
    return DemoStatus::kBad;
  }
  return x / 2.0;
}

TEST(Result, CarriesValueOrError) {
  c3::test::NoAllocGuard g;
  auto ok = half_of_positive(4.0);
  ASSERT_TRUE(ok.ok());
  EXPECT_DOUBLE_EQ(ok.value(), 2.0);
  auto bad = half_of_positive(-1.0);
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.error(), DemoStatus::kBad);
  EXPECT_DOUBLE_EQ(bad.value_or(9.0), 9.0);
}

TEST(FixedVector, RefusesBeyondCapacityAndChangesNothing) {
  c3::test::NoAllocGuard g;
  c3::FixedVector<int, 3> v;
  EXPECT_TRUE(v.push_back(1));
  EXPECT_TRUE(v.push_back(2));
  EXPECT_TRUE(v.push_back(3));
  EXPECT_FALSE(v.push_back(4));
  ASSERT_EQ(v.size(), 3U);
  EXPECT_EQ(v.back(), 3);
  EXPECT_FALSE(v.resize(4));
  EXPECT_EQ(v.size(), 3U);
  EXPECT_TRUE(v.resize(1));
  int sum = 0;
  for (int x : v) {
    sum += x;
  }
  EXPECT_EQ(sum, 1);
}

TEST(Config, TaskTableIsConsistent) {
  namespace cfg = c3::cfg;
  namespace kin = c3::kin;
  EXPECT_EQ(kin::kJoints, 12U);
  EXPECT_GT(cfg::kRtTask.priority, cfg::kIkTask.priority);
  for (const auto& t : cfg::kTaskTable) {
    EXPECT_LE(t.name.size(), 15U) << t.name;  // pthread_setname_np limit
    if (t.sched == cfg::Sched::kFifo) {
      EXPECT_GE(t.priority, 1);
      EXPECT_LE(t.priority, 99);
    }
  }
  EXPECT_EQ(kin::joint_index(kin::Arm::kRight, 0), 6U);
}

TEST(Clock, TimespecArithmeticNormalises) {
  timespec ts{};
  ts.tv_sec = 5;
  ts.tv_nsec = 999'999'900;
  const timespec next = c3::rt::add_ns(ts, 200);
  EXPECT_EQ(next.tv_sec, 6);
  EXPECT_EQ(next.tv_nsec, 100);
  const timespec back = c3::rt::add_ns(next, -300);
  EXPECT_EQ(back.tv_sec, 5);
  EXPECT_EQ(back.tv_nsec, 999'999'800);
  const std::int64_t a = c3::rt::monotonic_ns();
  const std::int64_t b = c3::rt::monotonic_ns();
  EXPECT_LE(a, b);
}

}  // namespace
