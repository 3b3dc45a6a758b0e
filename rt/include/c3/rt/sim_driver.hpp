// SimDriver: runs a Controller in simulated time, faster than real time, with exactly the
// code of the live runtime. Frames are delivered at their timestamps: before each RT tick
// at time t, every frame with timestamp_ns <= t goes through Controller::ik_process()
// synchronously (the IK task's work), so the tick sees its JointTarget; then
// Controller::rt_step(t). A hook runs every drain_every ticks (e.g. a TelemetryLogger
// draining the rings: with drain_every * 1 row < ring capacity nothing is lost).
//
// Not RT (it is the simulation's main loop); the steps it calls are the RT ones.
#pragma once

#include <cstddef>
#include <cstdint>

#include "c3/comms/hand_frame.hpp"
#include "c3/rt/controller.hpp"

namespace c3::rt {

using SimHook = void (*)(void* ctx, Controller& c, std::int64_t now_ns);

struct SimRunStats {
  std::uint64_t ticks = 0;
  std::uint64_t frames_delivered = 0;
  std::int64_t end_ns = 0;
};

class SimDriver {
 public:
  SimDriver(Controller& c, std::int64_t start_ns) noexcept;

  [[nodiscard]] std::int64_t now_ns() const noexcept { return now_ns_; }

  // One RT tick at now, then advances now by one period.
  void tick() noexcept;
  // The IK step for one frame, now (synchronously).
  void deliver(const comms::HandFrame& f) noexcept;
  // Runs ticks while now < t_end_ns, delivering frames[next..n) at their timestamps.
  // Returns the number of frames delivered; `next` is advanced (resumable).
  SimRunStats run(const comms::HandFrame* frames, std::size_t n, std::size_t& next,
                  std::int64_t t_end_ns, SimHook hook = nullptr, void* ctx = nullptr,
                  std::uint32_t drain_every = 1000) noexcept;

 private:
  Controller& ctl_;
  std::int64_t now_ns_;
  std::int64_t period_ns_;
  std::uint64_t last_frame_seq_ = 0;
};

}  // namespace c3::rt
