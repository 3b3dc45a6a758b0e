// C3_ASSERT (c3/core/assert.hpp), compiled with NDEBUG as a release build is: it stays on.
// Default mode: the site goes to stderr and the process aborts (death tests). Latch mode
// (a Controller exists): the call site's fallback, and the next rt_step enters Fault with
// the site, the bus having seen a quick stop.
//
// NDEBUG is defined for this file only (before any include). The other headers it pulls
// in (Eigen through the controller) then differ from the library's in their own asserts
// only, which no test here relies on.
#ifndef NDEBUG
#define NDEBUG 1
#endif

#include "c3/core/assert.hpp"

#include <cassert>
#include <cstring>

#include <gtest/gtest.h>

#include "c3/core/fixed_vector.hpp"
#include "c3/core/result.hpp"
#include "c3/kin/robot.hpp"

#include "rig.hpp"

namespace c3 {
namespace {

enum class TestStatus : std::uint8_t { kOk = 0, kBad };

// Empties the process-wide latch so that one test's failure does not reach the next.
void drain_latch() {
  AssertSite s;
  while (take_assert(s)) {
  }
}

TEST(C3Assert, PlainAssertIsGoneButC3AssertIsNot) {
  int evaluated = 0;
  assert(++evaluated == 100);  // NDEBUG: not even evaluated
  EXPECT_EQ(evaluated, 0);
  ScopedAssertLatch latch;
  EXPECT_TRUE(C3_ASSERT(++evaluated == 1));  // evaluated once, in every build
  EXPECT_EQ(evaluated, 1);
  EXPECT_FALSE(C3_ASSERT(evaluated == 2));
  drain_latch();
}

TEST(C3AssertDeathTest, DefaultModeWritesTheSiteAndAborts) {
  ASSERT_FALSE(assert_latch_armed());
  EXPECT_DEATH((void)C3_ASSERT(1 + 1 == 3),
               "C3_ASSERT failed: .*assert_test\\.cpp:[0-9]+: 1 \\+ 1 == 3");
}

TEST(C3AssertDeathTest, FixedVectorOutOfRangeAbortsWithoutALatch) {
  FixedVector<int, 4> v;
  EXPECT_DEATH((void)v[2], "C3_ASSERT failed: .*fixed_vector\\.hpp:[0-9]+: i < size_");
}

TEST(C3Assert, LatchKeepsTheFirstSiteAndCountsTheRest) {
  ScopedAssertLatch latch;
  drain_latch();
  const std::uint64_t before = assert_failures();
  const int line = __LINE__ + 1;
  EXPECT_FALSE(C3_ASSERT(line < 0));
  EXPECT_FALSE(C3_ASSERT(false));
  EXPECT_EQ(assert_failures(), before + 2);
  AssertSite s;
  ASSERT_TRUE(take_assert(s));
  EXPECT_NE(std::strstr(s.file, "assert_test.cpp"), nullptr);
  EXPECT_EQ(s.line, line);
  EXPECT_STREQ(s.expr, "line < 0");
  EXPECT_FALSE(take_assert(s));  // taken: empty until the next failure
}

TEST(C3Assert, ContainerFallbacksInLatchMode) {
  ScopedAssertLatch latch;
  FixedVector<int, 4> v;
  ASSERT_TRUE(v.push_back(7));
  EXPECT_EQ(v[3], 7);  // out of range: element 0
  v.pop_back();
  v.pop_back();  // empty: nothing happens
  EXPECT_EQ(v.size(), 0U);
  const Result<int, TestStatus> r(TestStatus::kBad);
  EXPECT_EQ(r.value(), 0);  // an error's value(): T{}
  AssertSite s;
  ASSERT_TRUE(take_assert(s));
  EXPECT_STREQ(s.expr, "i < size_");
  drain_latch();
}

}  // namespace

namespace rt {
namespace {

TEST(C3AssertController, FailedAssertFaultsTheRtCoreWithTheSiteAndAQuickStop) {
  test_rig::Rig r;
  ASSERT_TRUE(assert_latch_armed());  // the Controller armed it
  ASSERT_EQ(r.ctl->servo_on(), CommandStatus::kOk);
  ASSERT_GE(r.ticks_until(State::kStandby, 10), 0);
  const std::uint64_t qs_left = r.mock->quick_stops(kin::Arm::kLeft);
  const std::uint64_t qs_right = r.mock->quick_stops(kin::Arm::kRight);
  // A programming error on a path of the running core (an out-of-range index): the call
  // returns its fallback instead of aborting the process.
  FixedVector<int, 4> v;
  ASSERT_TRUE(v.push_back(1));
  EXPECT_EQ(v[9], 1);
  r.tick();  // the next tick takes the latch
  EXPECT_EQ(r.ctl->state(), State::kFault);
  EXPECT_EQ(r.ctl->last_fault(), FaultReason::kAssert);
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kLeft), qs_left + 1);
  EXPECT_EQ(r.mock->quick_stops(kin::Arm::kRight), qs_right + 1);
  EXPECT_FALSE(r.ctl->last_setpoints().active[0]);
  for (int i = 0; i < 20; ++i) {
    r.tick();
  }
  const ControllerStatus st = r.ctl->status();
  EXPECT_EQ(st.last_fault, FaultReason::kAssert);
  ASSERT_FALSE(st.assert_site.empty());
  EXPECT_NE(std::strstr(st.assert_site.file, "fixed_vector.hpp"), nullptr);
  EXPECT_STREQ(st.assert_site.expr, "i < size_");
  EXPECT_GE(st.assert_failures, 1U);
  bool evented = false;
  Event e;
  while (r.ctl->rt_events().try_pop(e)) {
    evented = evented || (e.kind == EventKind::kAssert && e.value == st.assert_site.line);
  }
  EXPECT_TRUE(evented);
  // A reset clears it; Fault does not come back without a new failure.
  ASSERT_EQ(r.ctl->reset(), CommandStatus::kOk);
  EXPECT_GE(r.ticks_until(State::kServoOff, 100), 0);
}

}  // namespace
}  // namespace rt
}  // namespace c3
