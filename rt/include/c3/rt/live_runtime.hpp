// LiveRuntime: runs a Controller in real time. The RT task is a PeriodicExecutive calling
// Controller::rt_step() every period; the IK task is a second thread (SCHED_FIFO below the
// RT task, same CPU by default) that waits on a FrameSource and calls
// Controller::ik_process() for each new frame, counting the frames it had to skip.
//
// start() is NOT RT-safe (threads, mlockall); it prints what scheduling it obtained to
// stderr, keeps it in report() and tells the controller (status().rt_scheduling), so a
// fallback to normal scheduling is never silent.
#pragma once

#include <pthread.h>

#include <atomic>
#include <cstdint>

#include "c3/comms/frame_source.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/executive.hpp"

namespace c3::rt {

struct LiveConfig {
  ExecutiveConfig rt{};  // period_ns is taken from the controller's config
  int ik_priority = cfg::kIkTask.priority;
  int ik_cpu = cfg::kIkTask.cpu;
  std::size_t ik_stack_bytes = cfg::kIkTask.stack_bytes;
  std::int64_t ik_wait_timeout_ns = 50'000'000;  // wake up at least this often to check stop
  // The ranges of kLiveParams, rt.validate(), then the IK priority below the RT task's.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// The IK task's parameters (the RT task's are kExecutiveParams, bound to LiveConfig::rt).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kLiveParams{
    params::integer<&LiveConfig::ik_priority>("rt.ik_priority", "", params::closed(1, 98), "IK task SCHED_FIFO priority"),
    params::integer<&LiveConfig::ik_cpu>("rt.ik_cpu", "", params::below(-1, CPU_SETSIZE), "IK task CPU (-1: no pinning)"),
};
// clang-format on

struct LiveReport {
  SchedulingReport rt{};
  SchedulingReport ik{};
  bool rt_scheduling = false;  // both threads SCHED_FIFO and memory locked
};

class LiveRuntime {
 public:
  LiveRuntime(Controller& c, comms::FrameSource& frames, const LiveConfig& cfg) noexcept;
  LiveRuntime(const LiveRuntime&) = delete;
  LiveRuntime& operator=(const LiveRuntime&) = delete;
  ~LiveRuntime();

  ExecStatus start() noexcept;
  void stop() noexcept;  // stops and joins both threads (the controller keeps its state)
  [[nodiscard]] const LiveReport& report() const noexcept { return report_; }
  [[nodiscard]] const ExecutiveStats& rt_stats() const noexcept { return exec_.stats(); }
  [[nodiscard]] bool ik_source_closed() const noexcept {
    return ik_closed_.load(std::memory_order_relaxed);
  }

 private:
  static void rt_cycle(void* self, std::int64_t now_ns, const TickTiming& t) noexcept;
  static void* ik_main(void* self) noexcept;

  Controller& ctl_;
  comms::FrameSource& frames_;
  LiveConfig cfg_;
  PeriodicExecutive exec_;
  pthread_t ik_thread_{};
  bool ik_joinable_ = false;
  std::atomic<bool> stop_{false};
  std::atomic<bool> ik_closed_{false};
  LiveReport report_{};
};

}  // namespace c3::rt
