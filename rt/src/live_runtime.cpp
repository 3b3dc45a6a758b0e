#include "c3/rt/live_runtime.hpp"

#include <cstdio>

#include "c3/rt/clock.hpp"

namespace c3::rt {

ConfigError LiveConfig::validate() const noexcept {
  for (ConfigError e : {params::check_ranges(kLiveParams, *this), rt.validate()}) {
    if (!e.ok()) {
      return e;
    }
  }
  if (ik_priority >= rt.priority) {
    return ConfigError::bad(params::key(kLiveParams, "rt.ik_priority"),
                            "must be below rt.priority");
  }
  if (ik_wait_timeout_ns < 1'000'000 || ik_wait_timeout_ns > 1'000'000'000) {
    return ConfigError::bad("LiveConfig::ik_wait_timeout_ns", "must be in [1 ms, 1 s]");
  }
  return ConfigError::none();
}

LiveRuntime::LiveRuntime(Controller& c, comms::FrameSource& frames, const LiveConfig& cfg) noexcept
    : ctl_(c), frames_(frames), cfg_(cfg) {
  cfg_.rt.period_ns = c.config().period_ns;
}

LiveRuntime::~LiveRuntime() {
  stop();
}

void LiveRuntime::rt_cycle(void* self, std::int64_t now_ns, const TickTiming& t) noexcept {
  static_cast<LiveRuntime*>(self)->ctl_.rt_step(now_ns, t);
}

void* LiveRuntime::ik_main(void* self) noexcept {
  auto* r = static_cast<LiveRuntime*>(self);
  begin_rt_thread(std::size_t{64} * 1024U, "c3-ik");
  std::uint64_t last_seq = 0;
  std::int64_t prev_exec = 0;
  comms::HandFrame f;
  while (!r->stop_.load(std::memory_order_relaxed)) {
    const comms::WaitStatus ws = r->frames_.wait_next(last_seq, r->cfg_.ik_wait_timeout_ns, f);
    if (ws == comms::WaitStatus::kTimeout) {
      continue;
    }
    if (ws != comms::WaitStatus::kOk) {
      r->ik_closed_.store(true, std::memory_order_relaxed);
      break;
    }
    if (last_seq != 0 && f.sequence > last_seq + 1) {
      r->ctl_.ik_note_skipped(f.sequence - last_seq - 1);
    }
    last_seq = f.sequence;
    const std::int64_t t0 = monotonic_ns();
    r->ctl_.ik_process(f, t0, prev_exec);
    prev_exec = monotonic_ns() - t0;
  }
  end_rt_thread();
  return nullptr;
}

ExecStatus LiveRuntime::start() noexcept {
  if (!cfg_.validate().ok()) {
    return ExecStatus::kInvalidConfig;
  }
  stop_.store(false);
  const ExecStatus is =
      spawn_thread(ik_thread_, &LiveRuntime::ik_main, this, cfg_.ik_priority, cfg_.ik_cpu,
                   cfg_.ik_stack_bytes, cfg_.rt.require_rt, "c3-ik", report_.ik);
  if (is != ExecStatus::kOk) {
    return is;
  }
  ik_joinable_ = true;
  const ExecStatus rs = exec_.start(cfg_.rt, &LiveRuntime::rt_cycle, this);
  report_.rt = exec_.report();
  if (rs != ExecStatus::kOk) {
    stop();
    return rs;
  }
  report_.rt_scheduling = report_.rt.fifo && report_.rt.mlocked && report_.ik.fifo;
  ctl_.set_runtime_info(report_.rt_scheduling, false);
  // Said at start, always (and kept in status().rt_scheduling): a fallback to normal
  // scheduling must never go unnoticed.
  std::fprintf(stderr, "%s\n%s\n", report_.rt.note.data(), report_.ik.note.data());
  if (!report_.rt_scheduling) {
    std::fprintf(stderr, "c3-rt: WARNING: real-time scheduling is NOT in effect\n");
  }
  return ExecStatus::kOk;
}

void LiveRuntime::stop() noexcept {
  stop_.store(true);
  exec_.request_stop();
  exec_.join();
  if (ik_joinable_) {
    pthread_join(ik_thread_, nullptr);
    ik_joinable_ = false;
  }
}

}  // namespace c3::rt
