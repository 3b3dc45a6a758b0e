// PeriodicExecutive: the RT thread. One pthread on absolute-time
// clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) at a fixed period, SCHED_FIFO at the
// given priority, pinned to a CPU, with the process memory locked (mlockall) and its
// stack prefaulted before the first cycle. Every cycle it measures the wake-up latency
// (actual wake - planned release) and the execution time of the cycle function, counts
// slips (a cycle that ends after the next release) and skips missed releases instead of
// bursting to catch up. The next cycle's TickTiming carries how many releases were missed
// (a stall of N periods misses about N), so the slip budget counts the stall's length, not
// one late wake-up.
//
// Where SCHED_FIFO, affinity or mlockall is not permitted it runs with what it got and
// says so in SchedulingReport (never silently); require_rt refuses to start instead.
//
// RT safety: start()/join() are NOT RT-safe (thread creation, mlockall). The cycle loop
// itself does not allocate, lock or log; stats are written only by the RT thread and read
// after join() (or approximately, via relaxed atomics in live()).
#pragma once

#include <pthread.h>

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/rt/sizes.hpp"

namespace c3::rt {

struct TickTiming;

struct ExecutiveConfig {
  std::int64_t period_ns = cfg::kRtPeriodNs;
  int priority = cfg::kRtTask.priority;                // SCHED_FIFO 1..99
  int cpu = cfg::kRtTask.cpu;                          // -1: no pinning
  std::size_t stack_bytes = cfg::kRtTask.stack_bytes;  // thread stack, prefaulted
  bool lock_memory = true;                             // mlockall(MCL_CURRENT | MCL_FUTURE)
  bool require_rt = false;  // fail start() when SCHED_FIFO is not permitted
  // PM QoS: /dev/cpu_dma_latency held at this value (us) from start() to join(), so that no
  // CPU enters an idle state whose exit latency exceeds it (cyclictest holds 0 the same
  // way). -1: left alone. Not holding it is reported, never fatal (ADR 0111).
  int cpu_dma_latency_us = 0;
  std::int64_t loops = 0;        // stop after this many cycles (0: no limit)
  std::int64_t duration_ns = 0;  // stop after this long (0: no limit)
  const char* name = "c3-rt";
  // The ranges of kExecutiveParams, the period (rt.period_ms sets it), loops and duration.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// The RT task's parameters (the period is the controller's rt.period_ms).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kExecutiveParams{
    params::integer<&ExecutiveConfig::priority>("rt.priority", "", params::closed(1, 99), "RT task SCHED_FIFO priority"),
    params::integer<&ExecutiveConfig::cpu>("rt.cpu", "", params::below(-1, CPU_SETSIZE), "RT task CPU (-1: no pinning)"),
    params::integer<&ExecutiveConfig::stack_bytes>("rt.stack_bytes", "bytes", params::closed(64.0 * 1024, 64.0 * 1024 * 1024), "RT task stack (prefaulted)"),
    params::flag<&ExecutiveConfig::lock_memory>("rt.lock_memory", "mlockall before the first tick"),
    params::integer<&ExecutiveConfig::cpu_dma_latency_us>("rt.cpu_dma_latency_us", "us", params::closed(-1, 100000), "PM QoS held while the RT task runs: the longest idle-state exit latency any CPU may take (0: no deep C-state; -1: leave /dev/cpu_dma_latency alone)"),
    params::flag<&ExecutiveConfig::require_rt>("rt.require_rt", "refuse to start without SCHED_FIFO (else: run with normal scheduling, reported at start and in status)"),
};
// clang-format on

struct SchedulingReport {
  bool fifo = false;      // SCHED_FIFO in effect
  bool affinity = false;  // pinned as asked (or no pinning asked)
  bool mlocked = false;   // mlockall succeeded (or was not asked)
  int priority = 0;
  int cpu = -1;
  int pm_qos_us = -1;            // the cpu_dma_latency value held; -1: none held
  std::array<char, 256> note{};  // human-readable summary, always filled
  // The PM QoS line: what is held, or why not (asked for and refused, or left alone).
  std::array<char, 128> pm_qos_note{};
};

struct CycleSample {
  std::int32_t wake_ns = 0;
  std::int32_t exec_ns = 0;
};

struct ExecutiveStats {
  std::uint64_t cycles = 0;
  std::uint64_t slips = 0;            // cycles that ended after the next release
  std::uint64_t missed_releases = 0;  // releases skipped after overruns (>= slips)
  std::int64_t wake_min_ns = 0;
  std::int64_t wake_max_ns = 0;
  double wake_sum_ns = 0.0;
  std::int64_t exec_min_ns = 0;
  std::int64_t exec_max_ns = 0;
  double exec_sum_ns = 0.0;
  // 1 us buckets (cyclictest --histogram style); overflow counts beyond the last bucket.
  std::array<std::uint64_t, rt::kJitterHistogramBuckets> wake_hist{};
  std::array<std::uint64_t, rt::kJitterHistogramBuckets> exec_hist{};
  std::uint64_t wake_overflow = 0;
  std::uint64_t exec_overflow = 0;
};

// The cycle function: now_ns is the cycle's planned release time (t_start + n x period),
// not the measured wake-up (timing.wake_latency_ns has that): setpoints are samples of
// the trajectory at evenly spaced instants, as the drives' cyclic synchronous mode
// expects, so wake-up jitter does not turn into velocity and acceleration noise.
using CycleFn = void (*)(void* ctx, std::int64_t now_ns, const TickTiming& timing) noexcept;

enum class [[nodiscard]] ExecStatus : std::uint8_t{
    kOk = 0,         kInvalidConfig,
    kRtNotPermitted,  // require_rt and SCHED_FIFO (or mlockall) refused
    kThreadFailed,   kAlreadyRunning,
};
const char* to_string(ExecStatus s) noexcept;

class PeriodicExecutive {
 public:
  PeriodicExecutive() = default;
  PeriodicExecutive(const PeriodicExecutive&) = delete;
  PeriodicExecutive& operator=(const PeriodicExecutive&) = delete;
  ~PeriodicExecutive();

  // Starts the RT thread. samples (optional, caller-owned, preallocated) receive one
  // CycleSample per cycle up to capacity (for percentiles); later cycles only update stats.
  ExecStatus start(const ExecutiveConfig& cfg, CycleFn fn, void* ctx,
                   CycleSample* samples = nullptr, std::size_t capacity = 0) noexcept;
  void request_stop() noexcept { stop_.store(true, std::memory_order_relaxed); }
  void join() noexcept;
  [[nodiscard]] const SchedulingReport& report() const noexcept { return report_; }
  // Valid after join().
  [[nodiscard]] const ExecutiveStats& stats() const noexcept { return stats_; }
  [[nodiscard]] std::size_t samples_written() const noexcept { return samples_n_; }

 private:
  static void* thread_main(void* self) noexcept;
  void loop() noexcept;
  void release_pm_qos() noexcept;

  ExecutiveConfig cfg_{};
  CycleFn fn_ = nullptr;
  void* ctx_ = nullptr;
  CycleSample* samples_ = nullptr;
  std::size_t capacity_ = 0;
  std::size_t samples_n_ = 0;
  pthread_t thread_{};
  bool joinable_ = false;
  int pm_qos_fd_ = -1;  // open while the PM QoS request is held
  std::atomic<bool> stop_{false};
  SchedulingReport report_{};
  ExecutiveStats stats_{};
};

// PM QoS (the kernel's pm_qos_interface): opens `path` (/dev/cpu_dma_latency) and writes
// `latency_us`; the request holds while the returned fd stays open and ends when it is
// closed. -1 when it could not be held; `note` says what happened either way. NOT RT-safe.
int hold_cpu_dma_latency(const char* path, int latency_us, std::array<char, 128>& note) noexcept;

// Creates a thread with SCHED_FIFO `priority` (falling back to normal scheduling when not
// permitted, unless require_rt) pinned to `cpu` (-1: none). Fills `report`. NOT RT-safe.
ExecStatus spawn_thread(pthread_t& t, void* (*fn)(void*), void* arg, int priority, int cpu,
                        std::size_t stack_bytes, bool require_rt, const char* name,
                        SchedulingReport& report) noexcept;

// The start and the end of an RT thread's body run at normal priority. Both take locks
// (the allocator's, a sanitizer's), some of which spin: a SCHED_FIFO thread spinning on one
// that a lower-priority thread pinned to the same CPU holds never lets it run again, and
// the process hangs (c3-rt and c3-ik under ASan on a busy host, ADR 0087).
// begin_rt_thread: drops to SCHED_OTHER, touches `prefault_bytes` of the stack (so that no
// page fault happens later; pthread_getattr_np allocates), returns to
// the policy the thread was created with (a failure to return is said on stderr; the
// thread then runs at normal priority). end_rt_thread: drops to SCHED_OTHER for the exit.
// Init and exit time only: NOT RT-safe.
void begin_rt_thread(std::size_t prefault_bytes, const char* name) noexcept;
void end_rt_thread() noexcept;

}  // namespace c3::rt
