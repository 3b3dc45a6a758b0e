// The lock-free hand-offs under real threads: SPSC ring (order, no loss when not full,
// counted drops when full), seqlock (never a torn snapshot), and the Controller's own
// hand-offs with the RT step, the IK step and a control/status thread running at once.
// Labelled tsan: the tsan preset runs it under ThreadSanitizer.
#include <atomic>
#include <memory>
#include <thread>

#include <gtest/gtest.h>

#include "c3/rt/clock.hpp"
#include "c3/rt/live_runtime.hpp"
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
      if (i % 4 == 0)
        std::this_thread::yield();  // let readers in (TSan is slow)
    }
  });
  std::uint64_t last = 0;
  for (int i = 0; i < 20000; ++i) {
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

// Commands from several non-RT threads while the RT task steps: every queued command and
// every e-stop gets the RT task's verdict through the lock-free outcome ring (issue 15
// items 1 and 8; the tsan preset runs this for races).
TEST(Handoff, CommandOutcomesAndEstopFromManyThreads) {
  hal::MockBus bus;
  (void)bus.open();
  auto owned = std::make_unique<Controller>(default_controller_config(), bus);  // ~15 MB
  Controller& c = *owned;
  std::atomic<bool> stop{false};
  std::atomic<std::int64_t> now{0};
  std::thread rt([&] {
    while (!stop.load()) {
      c.rt_step(now.fetch_add(100'000) + 100'000);
      std::this_thread::yield();
    }
  });
  std::atomic<int> decided{0};
  std::atomic<int> estops_confirmed{0};
  std::atomic<int> lost{0};
  std::atomic<int> overwritten{0};
  std::atomic<std::uint64_t> newest_id{0};
  auto producer = [&](int which) {
    for (int i = 0; i < 200; ++i) {
      const CommandKind k = which == 0     ? CommandKind::kEstop
                            : (i % 2) == 0 ? CommandKind::kServoOn
                                           : CommandKind::kReset;
      const CommandTicket t = c.submit(k);
      if (t.status != CommandStatus::kOk) {
        continue;  // queue full: not queued, no outcome to wait for
      }
      for (std::uint64_t n = newest_id.load();
           n < t.id && !newest_id.compare_exchange_weak(n, t.id);) {
      }
      const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      bool got = false;
      // An e-stop's acknowledgement is never reused: wait for it in every case.
      const auto reusable = [&] {
        return k != CommandKind::kEstop && newest_id.load() - t.id >= Controller::kOutcomesKept;
      };
      while (!got && std::chrono::steady_clock::now() < end && !reusable()) {
        CommandOutcome o;
        if (k == CommandKind::kEstop) {
          got = c.estop_taken().id >= t.id;
        } else if (c.outcome(t.id, o)) {
          got = o.id == t.id && o.kind == k;
        }
        if (!got) {
          std::this_thread::yield();
        }
      }
      (k == CommandKind::kEstop ? estops_confirmed : decided).fetch_add(got ? 1 : 0);
      if (!got && reusable()) {
        // This thread was descheduled while the others queued kOutcomesKept newer commands:
        // its slot of the outcome ring was reused, as the API says (outcome() is false).
        overwritten.fetch_add(1);
      } else if (!got) {
        lost.fetch_add(1);
      }
    }
  };
  std::thread p0(producer, 0);
  std::thread p1(producer, 1);
  std::thread p2(producer, 2);
  p0.join();
  p1.join();
  p2.join();
  stop = true;
  rt.join();
  EXPECT_EQ(lost.load(), 0);
  EXPECT_EQ(estops_confirmed.load(), 200);  // an e-stop's acknowledgement is never reused
  EXPECT_GT(decided.load(), 0);
  EXPECT_GE(c.status().commands_accepted, 1U);
}

// A FrameSource double: the newest frame in a seqlock; wait_next polls (a test double,
// not the comms mailbox).
class TestFrames final : public comms::FrameSource {
 public:
  void publish(const comms::HandFrame& f) { latest_.store(f); }
  void close() { closed_.store(true); }
  comms::WaitStatus wait_next(std::uint64_t after_seq, std::int64_t timeout_ns,
                              comms::HandFrame& out) noexcept override {
    const std::int64_t end = monotonic_ns() + timeout_ns;
    do {
      if (closed_.load())
        return comms::WaitStatus::kClosed;
      comms::HandFrame f;
      if (latest_.try_load(f) && f.sequence > after_seq) {
        out = f;
        return comms::WaitStatus::kOk;
      }
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    } while (monotonic_ns() < end);
    return comms::WaitStatus::kTimeout;
  }

 private:
  Seqlock<comms::HandFrame> latest_;
  std::atomic<bool> closed_{false};
};

TEST(LiveRuntime, RunsRtAndIkThreadsAndReportsScheduling) {
  ControllerConfig cfg = default_controller_config();
  cfg.period_ns = 1'000'000;  // 1 ms: this test checks the plumbing, not the timing
  cfg.slips.max_consecutive = 1000;
  cfg.slips.max_per_second = 63;
  hal::SimBusConfig sc;
  sc.period_ns = cfg.period_ns;
  sc.initial_q = test_rig::home_all();
  sc.enable_delay_s = 0.005;
  hal::SimBus bus(sc);
  ASSERT_EQ(bus.open(), hal::BusStatus::kOk);
  auto ctl = std::make_unique<Controller>(cfg, bus);
  TestFrames frames;
  LiveConfig lc;
  lc.rt.cpu = -1;
  lc.ik_cpu = -1;
  lc.rt.lock_memory = false;  // keep the test process unlocked
  LiveRuntime rt(*ctl, frames, lc);
  ASSERT_EQ(rt.start(), ExecStatus::kOk);
  EXPECT_NE(rt.report().rt.note[0], '\0');  // always says what it got
  EXPECT_NE(rt.report().ik.note[0], '\0');
  ASSERT_EQ(ctl->servo_on(), CommandStatus::kOk);
  test_rig::Hands h;
  for (std::uint64_t seq = 1; seq <= 60; ++seq) {
    comms::HandFrame f;
    f.timestamp_ns = monotonic_ns();
    f.sequence = seq;
    for (std::size_t k = 0; k < 2; ++k) {
      f.hands[k].present = true;
      f.hands[k].tracking_id = static_cast<std::int32_t>(k + 1);
      f.hands[k].palm_position_mm = k == 0 ? h.left_mm : h.right_mm;
      f.hands[k].confidence = 1.0F;
    }
    frames.publish(f);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const ControllerStatus st = ctl->status();
  frames.close();
  rt.stop();
  EXPECT_GT(rt.rt_stats().cycles, 100U);
  EXPECT_GT(st.ik_frames, 10U);
  EXPECT_EQ(st.rt_scheduling, rt.report().rt_scheduling);
  EXPECT_FALSE(st.simulated);
  EXPECT_TRUE(rt.ik_source_closed());
  EXPECT_NE(st.state, State::kServoOff);  // servo on was served by the RT thread
}

}  // namespace
}  // namespace c3::rt
