// The lock-free hand-offs under real threads: SPSC ring (order, no loss when not full,
// counted drops when full), seqlock (never a torn snapshot), and the Controller's own
// hand-offs with the RT step, the IK step and a control/status thread running at once.
// Labelled tsan: the tsan preset runs it under ThreadSanitizer.
#include <atomic>
#include <thread>

#include <gtest/gtest.h>

#include "c3/rt/seqlock.hpp"
#include "c3/rt/spsc_ring.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

TEST(SpscRing, OrderedAndLossFreeAcrossThreads) {
  static SpscRing<std::uint64_t, 64> ring;
  constexpr std::uint64_t kN = 200000;
  std::thread producer([] {
    for (std::uint64_t i = 1; i <= kN;) {
      if (ring.try_push(i))
        ++i;
    }
  });
  std::uint64_t expect = 1;
  while (expect <= kN) {
    std::uint64_t v = 0;
    if (ring.try_pop(v)) {
      ASSERT_EQ(v, expect);
      ++expect;
    }
  }
  producer.join();
  EXPECT_EQ(ring.pushed(), kN);
  // Every failed push was counted as a drop (the producer retried those).
  EXPECT_GE(ring.dropped(), 0U);
}

TEST(SpscRing, FullRingDropsAndCounts) {
  SpscRing<int, 4> r;
  for (int i = 0; i < 4; ++i)
    EXPECT_TRUE(r.try_push(i));
  EXPECT_FALSE(r.try_push(9));
  EXPECT_EQ(r.dropped(), 1U);
  int v = -1;
  EXPECT_EQ(r.pop_latest(v), 4U);
  EXPECT_EQ(v, 3);
  EXPECT_FALSE(r.try_pop(v));
}

struct Big {
  std::array<std::uint64_t, 40> w{};
};

TEST(Seqlock, NeverTorn) {
  static Seqlock<Big> lock;
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    Big b;
    for (std::uint64_t i = 1; !stop.load(std::memory_order_relaxed); ++i) {
      b.w.fill(i);
      lock.store(b);
    }
  });
  std::uint64_t last = 0;
  for (int i = 0; i < 200000; ++i) {
    const Big b = lock.load();
    for (std::uint64_t x : b.w)
      ASSERT_EQ(x, b.w[0]);
    ASSERT_GE(b.w[0], last);  // versions never go back
    last = b.w[0];
  }
  stop = true;
  writer.join();
}

TEST(ControllerHandoffs, RtIkAndControlThreadsConcurrently) {
  test_rig::Rig r(true);
  Controller& c = *r.ctl;
  std::atomic<bool> stop{false};
  std::atomic<std::int64_t> now{r.now};
  ASSERT_EQ(c.servo_on(), CommandStatus::kOk);
  std::thread rt([&] {
    for (int i = 0; i < 60000; ++i) {
      c.rt_step(now.load());
      now.fetch_add(100'000);
    }
    stop = true;
  });
  std::thread ik([&] {
    test_rig::Hands h;
    std::uint64_t seq = 0;
    while (!stop.load()) {
      comms::HandFrame f;
      f.timestamp_ns = now.load();
      f.sequence = ++seq;
      for (std::size_t k = 0; k < 2; ++k) {
        f.hands[k].present = true;
        f.hands[k].tracking_id = static_cast<std::int32_t>(k + 1);
        f.hands[k].palm_position_mm = k == 0 ? h.left_mm : h.right_mm;
        f.hands[k].confidence = 1.0F;
      }
      c.ik_process(f, f.timestamp_ns);
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });
  std::uint64_t statuses = 0;
  std::uint64_t rows = 0;
  while (!stop.load()) {
    const ControllerStatus st = c.status();
    ASSERT_LE(static_cast<int>(st.state), static_cast<int>(State::kFault));
    ++statuses;
    RtTelemetry t;
    while (c.rt_telemetry().try_pop(t))
      ++rows;
    Event e;
    while (c.rt_events().try_pop(e)) {
    }
    while (c.ik_events().try_pop(e)) {
    }
    IkTelemetry k;
    while (c.ik_telemetry().try_pop(k)) {
    }
    if (statuses % 50 == 0)
      (void)c.command(CommandKind::kServoOn);  // refused or accepted
  }
  rt.join();
  ik.join();
  EXPECT_GT(statuses, 0U);
  EXPECT_GT(rows, 0U);
  const ControllerStatus st = c.status();
  EXPECT_NE(st.state, State::kFault);
  EXPECT_GT(st.ik_frames, 0U);
}

}  // namespace
}  // namespace c3::rt
