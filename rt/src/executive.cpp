#include "c3/rt/executive.hpp"

#include <alloca.h>
#include <fcntl.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>

#include "c3/rt/clock.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/sizes.hpp"

namespace c3::rt {

const char* to_string(ExecStatus s) noexcept {
  switch (s) {
    case ExecStatus::kOk: return "ok";
    case ExecStatus::kInvalidConfig: return "invalid_config";
    case ExecStatus::kRtNotPermitted: return "rt_not_permitted";
    case ExecStatus::kThreadFailed: return "thread_failed";
    case ExecStatus::kAlreadyRunning: return "already_running";
  }
  return "unknown";
}

ConfigError ExecutiveConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kExecutiveParams, *this); !e.ok()) {
    return e;
  }
  if (period_ns < cfg::kMinRtPeriodNs || period_ns > cfg::kMaxRtPeriodNs) {
    return ConfigError::bad("rt.period_ms", "the RT task period must be in [0.02, 10] ms");
  }
  if (loops < 0 || duration_ns < 0) {
    return ConfigError::bad("ExecutiveConfig::loops/duration_ns", "must be >= 0");
  }
  return ConfigError::none();
}

namespace {

void prefault_stack(std::size_t bytes) noexcept {
  // Never beyond what this thread's stack has left (glibc carves TLS out of the stack,
  // and sanitizers use a lot of TLS): keep 32 KiB below the current frame free.
  pthread_attr_t attr;
  if (pthread_getattr_np(pthread_self(), &attr) == 0) {
    void* addr = nullptr;
    std::size_t size = 0;
    if (pthread_attr_getstack(&attr, &addr, &size) == 0) {
      volatile char here = 0;
      const auto top = reinterpret_cast<std::uintptr_t>(&here);
      const auto low = reinterpret_cast<std::uintptr_t>(addr);
      constexpr std::size_t kReserve = std::size_t{32} * 1024U;
      const std::size_t avail = top > low ? static_cast<std::size_t>(top - low) : 0U;
      bytes = avail > kReserve ? std::min(bytes, avail - kReserve) : 0U;
    }
    pthread_attr_destroy(&attr);
  }
  if (bytes == 0) {
    return;
  }
  // Writes every page of a stack block of `bytes` (the frame is released on return, but
  // the pages stay mapped and, with mlockall(MCL_FUTURE), resident).
  auto* p = static_cast<volatile unsigned char*>(alloca(bytes));
  for (std::size_t i = 0; i < bytes; i += 4096) {
    p[i] = 0;
  }
}

// Lowering one's own priority needs no privilege: this cannot fail for the calling thread.
void drop_to_normal_priority() noexcept {
  sched_param normal{};
  normal.sched_priority = 0;
  (void)pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
}

}  // namespace

void begin_rt_thread(std::size_t prefault_bytes, const char* name) noexcept {
  int policy = SCHED_OTHER;
  sched_param param{};
  const bool known = pthread_getschedparam(pthread_self(), &policy, &param) == 0;
  drop_to_normal_priority();
  prefault_stack(prefault_bytes);
  if (known && policy != SCHED_OTHER) {
    const int rc = pthread_setschedparam(pthread_self(), policy, &param);
    if (rc != 0) {
      std::fprintf(stderr, "%s: WARNING: could not return to SCHED_FIFO after start-up (%s)\n",
                   name, std::strerror(rc));
    }
  }
}

void end_rt_thread() noexcept {
  drop_to_normal_priority();
}

ExecStatus spawn_thread(pthread_t& t, void* (*fn)(void*), void* arg, int priority, int cpu,
                        std::size_t stack_bytes, bool require_rt, const char* name,
                        SchedulingReport& report) noexcept {
  report.priority = priority;
  report.cpu = cpu;
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstacksize(&attr, stack_bytes);
  pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
  pthread_attr_setschedpolicy(&attr, SCHED_FIFO);
  sched_param sp{};
  sp.sched_priority = priority;
  pthread_attr_setschedparam(&attr, &sp);
  cpu_set_t set;
  CPU_ZERO(&set);
  if (cpu >= 0) {
    CPU_SET(static_cast<unsigned>(cpu), &set);
    pthread_attr_setaffinity_np(&attr, sizeof(set), &set);
  }
  int rc = pthread_create(&t, &attr, fn, arg);
  report.fifo = rc == 0;
  report.affinity = rc == 0;
  if (rc == EPERM && require_rt) {
    pthread_attr_destroy(&attr);
    std::snprintf(report.note.data(), report.note.size(),
                  "%s: SCHED_FIFO %d not permitted and require_rt is set: not started", name,
                  priority);
    return ExecStatus::kRtNotPermitted;
  }
  if (rc == EPERM || rc == EINVAL) {
    // Not permitted (no CAP_SYS_NICE / RLIMIT_RTPRIO): normal scheduling, still pinned.
    pthread_attr_setinheritsched(&attr, PTHREAD_INHERIT_SCHED);
    rc = pthread_create(&t, &attr, fn, arg);
    report.affinity = rc == 0;
    if (rc != 0 && cpu >= 0) {
      // The CPU may not exist here: no pinning either.
      pthread_attr_destroy(&attr);
      pthread_attr_init(&attr);
      pthread_attr_setstacksize(&attr, stack_bytes);
      rc = pthread_create(&t, &attr, fn, arg);
      report.affinity = false;
    }
  }
  if (cpu < 0) {
    report.affinity = true;
  }
  pthread_attr_destroy(&attr);
  if (rc != 0) {
    std::snprintf(report.note.data(), report.note.size(), "%s: pthread_create failed: %s", name,
                  std::strerror(rc));
    return ExecStatus::kThreadFailed;
  }
  pthread_setname_np(t, name);
  if (report.fifo) {
    std::snprintf(report.note.data(), report.note.size(), "%s: SCHED_FIFO priority %d, cpu %d",
                  name, priority, cpu);
  } else {
    std::snprintf(report.note.data(), report.note.size(),
                  "%s: WARNING: SCHED_FIFO not permitted, running with normal scheduling "
                  "(SCHED_OTHER), cpu %d: timing is not guaranteed",
                  name, cpu);
  }
  return ExecStatus::kOk;
}

int hold_cpu_dma_latency(const char* path, int latency_us, std::array<char, 128>& note) noexcept {
  const int fd = ::open(path, O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    std::snprintf(note.data(), note.size(), "PM QoS NOT held: %s: %s (idle states unbounded)", path,
                  std::strerror(errno));
    return -1;
  }
  // The binary form: a native s32 (the ASCII form would need hex).
  const auto v = static_cast<std::int32_t>(latency_us);
  if (::write(fd, &v, sizeof(v)) != static_cast<ssize_t>(sizeof(v))) {
    std::snprintf(note.data(), note.size(), "PM QoS NOT held: writing %s: %s", path,
                  std::strerror(errno));
    ::close(fd);
    return -1;
  }
  std::snprintf(note.data(), note.size(), "PM QoS: %s held at %d us", path, latency_us);
  return fd;
}

PeriodicExecutive::~PeriodicExecutive() {
  request_stop();
  join();
}

ExecStatus PeriodicExecutive::start(const ExecutiveConfig& cfg, CycleFn fn, void* ctx,
                                    CycleSample* samples, std::size_t capacity) noexcept {
  if (joinable_) {
    return ExecStatus::kAlreadyRunning;
  }
  if (!cfg.validate().ok() || fn == nullptr) {
    return ExecStatus::kInvalidConfig;
  }
  cfg_ = cfg;
  fn_ = fn;
  ctx_ = ctx;
  samples_ = samples;
  capacity_ = samples != nullptr ? capacity : 0;
  samples_n_ = 0;
  stats_ = ExecutiveStats{};
  stop_.store(false);
  report_ = SchedulingReport{};
  report_.mlocked = !cfg.lock_memory;
  if (cfg.lock_memory) {
    report_.mlocked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    if (!report_.mlocked && cfg.require_rt) {
      std::snprintf(report_.note.data(), report_.note.size(),
                    "%s: mlockall failed (%s) and require_rt is set: not started", cfg.name,
                    std::strerror(errno));
      return ExecStatus::kRtNotPermitted;
    }
  }
  if (cfg.cpu_dma_latency_us >= 0) {
    pm_qos_fd_ =
        hold_cpu_dma_latency("/dev/cpu_dma_latency", cfg.cpu_dma_latency_us, report_.pm_qos_note);
    report_.pm_qos_us = pm_qos_fd_ >= 0 ? cfg.cpu_dma_latency_us : -1;
  } else {
    std::snprintf(report_.pm_qos_note.data(), report_.pm_qos_note.size(),
                  "PM QoS left alone (rt.cpu_dma_latency_us = -1)");
  }
  // Touch the sample buffer so the RT loop never page-faults on it.
  for (std::size_t i = 0; i < capacity_; i += 512) {
    samples_[i] = CycleSample{};
  }
  const ExecStatus s = spawn_thread(thread_, &PeriodicExecutive::thread_main, this, cfg.priority,
                                    cfg.cpu, cfg.stack_bytes, cfg.require_rt, cfg.name, report_);
  if (s != ExecStatus::kOk) {
    release_pm_qos();
    return s;
  }
  const std::size_t n = std::strlen(report_.note.data());
  std::snprintf(report_.note.data() + n, report_.note.size() - n, "%s; %s",
                report_.mlocked ? "" : "; mlockall not permitted", report_.pm_qos_note.data());
  joinable_ = true;
  return ExecStatus::kOk;
}

void PeriodicExecutive::join() noexcept {
  if (joinable_) {
    pthread_join(thread_, nullptr);
    joinable_ = false;
  }
  release_pm_qos();
}

void PeriodicExecutive::release_pm_qos() noexcept {
  if (pm_qos_fd_ >= 0) {
    ::close(pm_qos_fd_);  // ends the request: the idle states are the system's again
    pm_qos_fd_ = -1;
  }
}

void* PeriodicExecutive::thread_main(void* self) noexcept {
  auto* e = static_cast<PeriodicExecutive*>(self);
  begin_rt_thread(std::min<std::size_t>(e->cfg_.stack_bytes / 2, std::size_t{128} * 1024U),
                  e->cfg_.name);
  e->loop();
  end_rt_thread();
  return nullptr;
}

void PeriodicExecutive::loop() noexcept {
  const std::int64_t period = cfg_.period_ns;
  ExecutiveStats& st = stats_;
  st.wake_min_ns = INT64_MAX;
  st.exec_min_ns = INT64_MAX;
  const std::int64_t t_start = monotonic_ns();
  std::int64_t next = t_start + period;
  TickTiming timing{};
  while (!stop_.load(std::memory_order_relaxed)) {
    const timespec ts = to_timespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::int64_t t_wake = monotonic_ns();
    const std::int64_t wake = t_wake - next;
    timing.wake_latency_ns = wake;
    fn_(ctx_, next, timing);  // the planned release: see CycleFn
    const std::int64_t t_end = monotonic_ns();
    const std::int64_t exec = t_end - t_wake;

    // Slip: this cycle ended after the next release. Every release that passed while it
    // ran (or while the thread was not scheduled, stopped, or asleep too long: t_end
    // includes the wake-up latency) is missed and skipped, not run in a burst. The count
    // goes to the next cycle, so that the slip budget weighs a stall by its length.
    next += period;
    timing.slipped = t_end > next;
    timing.late_ns = t_end - next;
    timing.prev_exec_ns = exec;
    timing.missed_releases = 0;
    if (timing.slipped) {
      ++st.slips;
      const std::int64_t missed = (t_end - next) / period + 1;
      st.missed_releases += static_cast<std::uint64_t>(missed);
      timing.missed_releases = missed;
      next += missed * period;  // skip, do not burst
    }

    ++st.cycles;
    st.wake_min_ns = std::min(st.wake_min_ns, wake);
    st.wake_max_ns = std::max(st.wake_max_ns, wake);
    st.wake_sum_ns += static_cast<double>(wake);
    st.exec_min_ns = std::min(st.exec_min_ns, exec);
    st.exec_max_ns = std::max(st.exec_max_ns, exec);
    st.exec_sum_ns += static_cast<double>(exec);
    const std::int64_t wb = std::max<std::int64_t>(wake, 0) / 1000;
    const std::int64_t eb = exec / 1000;
    if (wb < static_cast<std::int64_t>(rt::kJitterHistogramBuckets)) {
      ++st.wake_hist[static_cast<std::size_t>(wb)];
    } else {
      ++st.wake_overflow;
    }
    if (eb < static_cast<std::int64_t>(rt::kJitterHistogramBuckets)) {
      ++st.exec_hist[static_cast<std::size_t>(eb)];
    } else {
      ++st.exec_overflow;
    }
    if (samples_n_ < capacity_) {
      samples_[samples_n_++] =
          CycleSample{static_cast<std::int32_t>(std::min<std::int64_t>(wake, INT32_MAX)),
                      static_cast<std::int32_t>(std::min<std::int64_t>(exec, INT32_MAX))};
    }
    if (cfg_.loops > 0 && static_cast<std::int64_t>(st.cycles) >= cfg_.loops) {
      break;
    }
    if (cfg_.duration_ns > 0 && t_end - t_start >= cfg_.duration_ns) {
      break;
    }
  }
  if (st.cycles == 0) {
    st.wake_min_ns = 0;
    st.exec_min_ns = 0;
  }
}

}  // namespace c3::rt
