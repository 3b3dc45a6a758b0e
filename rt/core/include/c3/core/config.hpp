// System configuration shared by every module: the RT period, the hand-off queue and ring
// capacities, and the task table. Each module owns its own sizes beside its code (the
// 6-axis arm and the two-arm cell: c3/kin/robot.hpp; CAN buses and batches:
// c3/hal/sizes.hpp; hand candidates: c3/comms/sizes.hpp; supervisor geometry and RT-core
// tables: c3/rt/sizes.hpp).
//
// Values that an operator may change per deployment (priorities, CPUs, period) have their
// defaults here and can be overridden at start-up by the TOML config; capacities cannot:
// they size static storage.
//
// Units: SI unless the name says otherwise (_ns, _us, _bytes).
// RT safety: constants only; safe anywhere.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace c3::cfg {

// --- Timing --------------------------------------------------------------------------
inline constexpr std::int64_t kRtPeriodNs = 100'000;  // 100 us interpolation/supervision tick
inline constexpr std::int64_t kMinRtPeriodNs = 20'000;
inline constexpr std::int64_t kMaxRtPeriodNs = 10'000'000;

// --- Queues and rings (element counts, powers of two) --------------------------------
inline constexpr std::size_t kTelemetryRingCapacity = 1U << 15;  // 3.2 s of ticks at 10 kHz
inline constexpr std::size_t kIkTelemetryRingCapacity = 1U << 10;
inline constexpr std::size_t kEventRingCapacity = 1U << 10;
inline constexpr std::size_t kTargetQueueCapacity = 8;      // IK task -> RT task
inline constexpr std::size_t kHandFrameQueueCapacity = 16;  // input -> IK task

// --- Task table ----------------------------------------------------------------------
// SCHED_FIFO priorities (1..99), CPU (-1 = no pinning), stack size to prefault.
enum class Sched : std::uint8_t { kFifo, kOther };

struct TaskSpec {
  std::string_view name;  // thread name (<= 15 chars for pthread_setname_np)
  Sched sched;
  int priority;
  int cpu;
  std::size_t stack_bytes;
};

// On the 2-core reference machine CPU 1 holds both RT threads: the IK task runs in the
// time the 100 us task leaves (it uses ~2 % of each period). Non-RT threads stay on CPU 0.
inline constexpr TaskSpec kRtTask{"c3-rt", Sched::kFifo, 90, 1, std::size_t{256} * 1024U};
inline constexpr TaskSpec kIkTask{"c3-ik", Sched::kFifo, 80, 1, std::size_t{256} * 1024U};
inline constexpr TaskSpec kBusServiceTask{"c3-bus", Sched::kOther, 0, 0, std::size_t{256} * 1024U};
inline constexpr TaskSpec kInputTask{"c3-input", Sched::kOther, 0, 0, std::size_t{1024} * 1024U};
inline constexpr TaskSpec kLoggerTask{"c3-log", Sched::kOther, 0, 0, std::size_t{1024} * 1024U};

inline constexpr std::array<TaskSpec, 5> kTaskTable{kRtTask, kIkTask, kBusServiceTask, kInputTask,
                                                    kLoggerTask};

// --- Sanity --------------------------------------------------------------------------
constexpr bool is_pow2(std::size_t n) {
  return n != 0 && (n & (n - 1)) == 0;
}
static_assert(is_pow2(kTelemetryRingCapacity) && is_pow2(kIkTelemetryRingCapacity) &&
              is_pow2(kEventRingCapacity) && is_pow2(kTargetQueueCapacity) &&
              is_pow2(kHandFrameQueueCapacity));
static_assert(kRtTask.priority > kIkTask.priority, "RT task must preempt the IK task");
static_assert(kRtPeriodNs >= kMinRtPeriodNs && kRtPeriodNs <= kMaxRtPeriodNs);

}  // namespace c3::cfg
