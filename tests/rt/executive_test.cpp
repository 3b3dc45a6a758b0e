// PeriodicExecutive on a real thread: a cycle that blocks for many periods must reach the
// next cycle as that many missed releases (not as one late wake-up), skipped without a
// burst, and a controller on it must fault on its slip budget (issue 15: a 1.2 s stall
// counted as one slip). Bounds are lower bounds only: a slow or busy host adds misses, it
// never removes them, so these hold on any machine.
#include "c3/rt/executive.hpp"

#include <fcntl.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "c3/hal/mock_bus.hpp"
#include "c3/rt/clock.hpp"
#include "c3/rt/controller.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

constexpr std::int64_t kPeriodNs = 1'000'000;  // 1 ms: a thread a shared host can mostly hold
constexpr std::int64_t kStallNs = 60'000'000;  // the one long cycle: 60 periods

void block_for(std::int64_t ns) noexcept {
  const std::int64_t end = monotonic_ns() + ns;
  while (monotonic_ns() < end) {
    const timespec ts{0, 1'000'000};
    nanosleep(&ts, nullptr);
  }
}

struct StallCtx {
  std::int64_t cycle = 0;
  std::int64_t stall_at = 10;
  std::int64_t release_stalled = 0;  // planned release of the stalled cycle
  std::int64_t release_after = 0;    // planned release of the cycle after it
  TickTiming after{};                // what the cycle after it was told
  std::int64_t sum_missed = 0;
};

void stall_cycle(void* p, std::int64_t now_ns, const TickTiming& t) noexcept {
  auto* c = static_cast<StallCtx*>(p);
  c->sum_missed += t.missed_releases;
  if (c->cycle == c->stall_at) {
    c->release_stalled = now_ns;
    block_for(kStallNs);
  } else if (c->cycle == c->stall_at + 1) {
    c->release_after = now_ns;
    c->after = t;
  }
  ++c->cycle;
}

ExecutiveConfig test_config(std::int64_t loops) {
  ExecutiveConfig e;
  e.period_ns = kPeriodNs;
  e.lock_memory = false;  // not needed for this and not permitted everywhere
  e.cpu = -1;
  e.loops = loops;
  e.name = "c3-test-rt";
  return e;
}

TEST(Executive, LongCycleIsReportedAsItsMissedReleases) {
  StallCtx ctx;
  PeriodicExecutive ex;
  ASSERT_EQ(ex.start(test_config(40), &stall_cycle, &ctx), ExecStatus::kOk);
  ex.join();
  ASSERT_GE(ctx.cycle, 12);
  // The stalled cycle ended >= 60 ms after its release, i.e. >= 59 ms after the next one:
  // releases r + 1 ms ... r + 60 ms all passed, so >= 60 were missed.
  EXPECT_TRUE(ctx.after.slipped);
  EXPECT_GE(ctx.after.missed_releases, kStallNs / kPeriodNs);
  EXPECT_GE(ctx.after.late_ns, kStallNs - kPeriodNs);
  // Skipped, not run in a burst: the next planned release is after all the missed ones.
  EXPECT_EQ(ctx.release_after - ctx.release_stalled, (ctx.after.missed_releases + 1) * kPeriodNs);
  const ExecutiveStats& st = ex.stats();
  EXPECT_GE(st.missed_releases, static_cast<std::uint64_t>(kStallNs / kPeriodNs));
  EXPECT_GE(st.missed_releases, st.slips);
  // What the cycles were told adds up to what the executive counted (the last cycle's
  // misses, if any, have no next cycle to be told to).
  EXPECT_LE(ctx.sum_missed, static_cast<std::int64_t>(st.missed_releases));
  EXPECT_GE(ctx.sum_missed, ctx.after.missed_releases);
}

struct CtlCtx {
  Controller* ctl = nullptr;
  std::int64_t cycle = 0;
  std::int64_t stall_at = 200;
  State before = State::kServoOff;  // state on the cycle that stalls, before it stalls
  std::int32_t consecutive_before = 0;
};

void controller_cycle(void* p, std::int64_t now_ns, const TickTiming& t) noexcept {
  auto* c = static_cast<CtlCtx*>(p);
  c->ctl->rt_step(now_ns, t);
  if (c->cycle == c->stall_at) {
    c->before = c->ctl->state();
    block_for(10 * kStallNs);  // 600 ms, like a SIGSTOP of the process
  }
  ++c->cycle;
}

TEST(Executive, ControllerFaultsOnAStallOfManyPeriods) {
  ControllerConfig cfg = default_controller_config();
  cfg.period_ns = kPeriodNs;
  // 50 missed releases in a row (50 ms) is the budget: a busy host rarely stalls that long
  // by itself, the 600 ms stall exceeds it twelvefold. The per-second budget is out of the
  // way, so the fault can only come from counting the stall's missed releases.
  cfg.slips.max_consecutive = 50;
  cfg.slips.max_per_second = 100'000;
  cfg.feedback_timeout_s = 1.0;
  ASSERT_TRUE(cfg.validate().ok());
  hal::MockBus bus;
  bus.set_positions(test_rig::home_all());
  ASSERT_EQ(bus.open(), hal::BusStatus::kOk);
  auto ctl = std::make_unique<Controller>(cfg, bus);
  ASSERT_EQ(ctl->servo_on(), CommandStatus::kOk);
  CtlCtx ctx;
  ctx.ctl = ctl.get();
  PeriodicExecutive ex;
  ASSERT_EQ(ex.start(test_config(260), &controller_cycle, &ctx), ExecStatus::kOk);
  ex.join();
  ASSERT_GT(ctx.cycle, ctx.stall_at + 1);
  if (ctx.before == State::kFault) {
    GTEST_SKIP() << "the host stalled this thread for >= 50 ms before the test's own stall "
                    "(last fault "
                 << to_string(ctl->last_fault()) << "): too slow to tell";
  }
  EXPECT_EQ(ctx.before, State::kStandby);
  EXPECT_EQ(ctl->state(), State::kFault);
  EXPECT_EQ(ctl->last_fault(), FaultReason::kSlipBudget);
  EXPECT_GE(ctl->status().timing.missed_releases, 10U * kStallNs / kPeriodNs);
}

// PM QoS (issue 28 item 1): the request is the value written to the file, held while the fd
// stays open. A regular file stands in for /dev/cpu_dma_latency so that the test runs as
// any user.
TEST(PmQos, HoldWritesTheValueAsAnS32AndSaysWhatItHeld) {
  const std::string path = "/tmp/c3-test-pmqos-" + std::to_string(getpid());
  const int seed = ::open(path.c_str(), O_CREAT | O_TRUNC | O_WRONLY, 0600);
  ASSERT_GE(seed, 0);
  ::close(seed);
  std::array<char, 128> note{};
  const int fd = hold_cpu_dma_latency(path.c_str(), 7, note);
  ASSERT_GE(fd, 0) << note.data();
  ::close(fd);
  std::FILE* f = std::fopen(path.c_str(), "rb");
  ASSERT_NE(f, nullptr);
  std::int32_t v = -1;
  EXPECT_EQ(std::fread(&v, sizeof(v), 1, f), 1U);
  std::fclose(f);
  EXPECT_EQ(v, 7);
  EXPECT_NE(std::string(note.data()).find("held at 7 us"), std::string::npos) << note.data();
  ::unlink(path.c_str());
}

TEST(PmQos, AFileThatCannotBeOpenedIsSaidNotHeld) {
  std::array<char, 128> note{};
  EXPECT_LT(hold_cpu_dma_latency("/nonexistent/cpu_dma_latency", 0, note), 0);
  EXPECT_NE(std::string(note.data()).find("NOT held"), std::string::npos) << note.data();
}

void idle_cycle(void* /*ctx*/, std::int64_t /*now_ns*/, const TickTiming& /*t*/) noexcept {}

// The executive holds it from start() to join(); -1 leaves it alone and says so.
TEST(PmQos, TheExecutiveHoldsItWhileRunningOrSaysWhy) {
  ExecutiveConfig e = test_config(50);
  e.cpu_dma_latency_us = 0;
  PeriodicExecutive ex;
  ASSERT_EQ(ex.start(e, &idle_cycle, nullptr), ExecStatus::kOk);
  const SchedulingReport r = ex.report();
  // While it runs, the kernel's aggregate is the lowest request: 0 if ours is held.
  std::int32_t now_us = -1;
  if (const int fd = ::open("/dev/cpu_dma_latency", O_RDONLY | O_CLOEXEC); fd >= 0) {
    EXPECT_EQ(::read(fd, &now_us, sizeof(now_us)), static_cast<ssize_t>(sizeof(now_us)));
    ::close(fd);
  }
  ex.join();
  const std::string note = r.note.data();
  EXPECT_NE(note.find("PM QoS"), std::string::npos) << note;
  if (r.pm_qos_us >= 0) {
    EXPECT_EQ(r.pm_qos_us, 0);
    EXPECT_EQ(now_us, 0);
    EXPECT_NE(note.find("held at 0 us"), std::string::npos) << note;
  } else {
    EXPECT_NE(note.find("NOT held"), std::string::npos) << note;  // not root: said, not fatal
  }
  e.cpu_dma_latency_us = -1;
  PeriodicExecutive alone;
  ASSERT_EQ(alone.start(e, &idle_cycle, nullptr), ExecStatus::kOk);
  alone.join();
  EXPECT_EQ(alone.report().pm_qos_us, -1);
  EXPECT_NE(std::string(alone.report().pm_qos_note.data()).find("left alone"), std::string::npos);
}

}  // namespace
}  // namespace c3::rt
