#include "c3/rt/sim_driver.hpp"

namespace c3::rt {

SimDriver::SimDriver(Controller& c, std::int64_t start_ns) noexcept
    : ctl_(c), now_ns_(start_ns), period_ns_(c.config().period_ns) {
  ctl_.set_runtime_info(false, true);
}

void SimDriver::tick() noexcept {
  ctl_.rt_step(now_ns_);
  now_ns_ += period_ns_;
}

void SimDriver::deliver(const comms::HandFrame& f) noexcept {
  if (last_frame_seq_ != 0 && f.sequence > last_frame_seq_ + 1) {
    ctl_.ik_note_skipped(f.sequence - last_frame_seq_ - 1);
  }
  last_frame_seq_ = f.sequence;
  ctl_.ik_process(f, now_ns_);
}

SimRunStats SimDriver::run(const comms::HandFrame* frames, std::size_t n, std::size_t& next,
                           std::int64_t t_end_ns, SimHook hook, void* ctx,
                           std::uint32_t drain_every) noexcept {
  SimRunStats s;
  const std::uint32_t every = drain_every == 0 ? 1 : drain_every;
  while (now_ns_ < t_end_ns) {
    while (next < n && frames[next].timestamp_ns <= now_ns_) {
      deliver(frames[next]);
      ++next;
      ++s.frames_delivered;
    }
    tick();
    ++s.ticks;
    if (hook != nullptr && s.ticks % every == 0) {
      hook(ctx, ctl_, now_ns_);
    }
  }
  if (hook != nullptr) {
    hook(ctx, ctl_, now_ns_);
  }
  s.end_ns = now_ns_;
  return s;
}

}  // namespace c3::rt
