// In-process newest-frame mailbox: semantics (newest wins, timeout, poll, close), the
// futex wake-up, no torn read under a fast writer, and no allocation on the reader side.
#include "c3/comms/mailbox.hpp"

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "c3/test/alloc_guard.hpp"

#include "checked_frame.hpp"

namespace c3::comms {
namespace {

using test::is_consistent;
using test::make_checked_frame;

TEST(Mailbox, EmptyMailboxTimesOutAndPolls) {
  FrameMailbox mb;
  HandFrame f;
  {
    c3::test::NoAllocGuard g;
    EXPECT_FALSE(mb.read_latest(f));
    EXPECT_EQ(mb.wait_next(0, 0, f), WaitStatus::kTimeout);
    EXPECT_EQ(mb.wait_next(0, 2'000'000, f), WaitStatus::kTimeout);  // 2 ms
  }
  EXPECT_EQ(mb.published(), 0U);
}

TEST(Mailbox, NewestFrameWinsAndOlderSequencesWait) {
  FrameMailbox mb;
  for (std::uint64_t s = 1; s <= 5; ++s) {
    mb.publish(make_checked_frame(s));
  }
  HandFrame f;
  {
    c3::test::NoAllocGuard g;
    ASSERT_EQ(mb.wait_next(0, 0, f), WaitStatus::kOk);
    EXPECT_EQ(f.sequence, 5U);  // 1..4 were overwritten: the caller sees the skip
    EXPECT_TRUE(is_consistent(f));
    EXPECT_EQ(mb.wait_next(5, 0, f), WaitStatus::kTimeout);  // nothing newer than 5
    EXPECT_EQ(mb.wait_next(4, 0, f), WaitStatus::kOk);
    ASSERT_TRUE(mb.read_latest(f));
    EXPECT_EQ(f.sequence, 5U);
  }
  EXPECT_EQ(mb.published(), 5U);
}

TEST(Mailbox, WaiterIsWokenByPublish) {
  FrameMailbox mb;
  std::atomic<int> result{-1};
  std::atomic<std::uint64_t> got{0};
  std::thread reader([&] {
    HandFrame f;
    WaitStatus s;
    {
      c3::test::NoAllocGuard g;
      s = mb.wait_next(0, 10'000'000'000, f);  // 10 s: only a wake-up ends it early
    }
    got = f.sequence;
    result = static_cast<int>(s);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  mb.publish(make_checked_frame(1));
  reader.join();
  EXPECT_EQ(result.load(), static_cast<int>(WaitStatus::kOk));
  EXPECT_EQ(got.load(), 1U);
}

TEST(Mailbox, CloseWakesWaitersWithClosed) {
  FrameMailbox mb;
  mb.publish(make_checked_frame(1));
  std::atomic<int> result{-1};
  std::thread reader([&] {
    HandFrame f;
    result = static_cast<int>(mb.wait_next(1, 10'000'000'000, f));
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  mb.close();
  reader.join();
  EXPECT_EQ(result.load(), static_cast<int>(WaitStatus::kClosed));
  EXPECT_TRUE(mb.closed());
  HandFrame f;
  EXPECT_EQ(mb.wait_next(0, 0, f), WaitStatus::kOk);  // a frame newer than 0 is still there
  mb.reopen();
  EXPECT_EQ(mb.wait_next(1, 0, f), WaitStatus::kTimeout);
}

// poll = true: the reader spins on wait_next(..., 0, ...) so that its copies overlap the
// writer's; false: it sleeps on the futex between frames.
class MailboxRace : public ::testing::TestWithParam<bool> {};

TEST_P(MailboxRace, NoTornReadUnderAFastWriter) {
  const bool poll = GetParam();
  FrameMailbox mb;
  std::atomic<bool> stop{false};
  constexpr std::uint64_t kWrites = 200'000;
  std::thread writer([&] {
    for (std::uint64_t s = 1; s <= kWrites; ++s) {
      mb.publish(make_checked_frame(s));
    }
    stop = true;
  });
  std::uint64_t reads = 0;
  std::uint64_t torn = 0;
  std::uint64_t backwards = 0;
  std::uint64_t last = 0;
  while (!stop.load() || last < kWrites) {
    HandFrame f;
    WaitStatus s;
    {
      c3::test::NoAllocGuard g;
      s = mb.wait_next(last, poll ? 0 : 100'000'000, f);
    }
    if (s != WaitStatus::kOk) {
      continue;
    }
    ++reads;
    torn += is_consistent(f) ? 0 : 1;
    backwards += f.sequence <= last ? 1 : 0;
    last = f.sequence;
  }
  writer.join();
  EXPECT_EQ(torn, 0U);
  EXPECT_EQ(backwards, 0U);
  EXPECT_EQ(last, kWrites);
  EXPECT_GT(reads, 10U);  // the reader really raced the writer
  std::printf("mailbox (%s): %llu writes, %llu reads, %llu torn\n", poll ? "polling" : "futex",
              static_cast<unsigned long long>(kWrites), static_cast<unsigned long long>(reads),
              static_cast<unsigned long long>(torn));
}

INSTANTIATE_TEST_SUITE_P(Readers, MailboxRace, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& i) {
                           return std::string(i.param ? "polling" : "futex");
                         });

}  // namespace
}  // namespace c3::comms
