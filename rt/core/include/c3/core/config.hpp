// System configuration: every size, period, priority and capacity the real-time side is
// built with lives here, so that nothing on the RT path is sized anywhere else.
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

// --- Robot ---------------------------------------------------------------------------
inline constexpr std::size_t kArms = 2;          // index 0 = left arm, 1 = right arm
inline constexpr std::size_t kJointsPerArm = 6;  // Epson C3: 6R, spherical wrist
inline constexpr std::size_t kJoints = kArms * kJointsPerArm;
inline constexpr std::size_t kHands = 2;  // index 0 = left hand, 1 = right hand

enum class Arm : std::uint8_t { kLeft = 0, kRight = 1 };
enum class Hand : std::uint8_t { kLeft = 0, kRight = 1 };

constexpr std::size_t index(Arm a) {
  return static_cast<std::size_t>(a);
}
constexpr std::size_t index(Hand h) {
  return static_cast<std::size_t>(h);
}
constexpr std::size_t joint_index(Arm a, std::size_t j) {
  return index(a) * kJointsPerArm + j;
}

// --- Timing --------------------------------------------------------------------------
inline constexpr std::int64_t kRtPeriodNs = 100'000;  // 100 us interpolation/supervision tick
inline constexpr std::int64_t kMinRtPeriodNs = 20'000;
inline constexpr std::int64_t kMaxRtPeriodNs = 10'000'000;
// The servo bus exchanges setpoints every kBusExchangeTicks RT ticks (see docs/canopen.md:
// 12 axes cannot be updated at 10 kHz on CAN); 25 ticks = 2.5 ms = 400 Hz.
inline constexpr std::int32_t kBusExchangeTicks = 25;

// --- Kinematics ----------------------------------------------------------------------
// 8 IK branches x (J4: 2 equivalents within +-200 deg) x (J6: 3 within +-360 deg).
inline constexpr std::size_t kMaxIkCandidates = 48;

// --- Safety geometry -----------------------------------------------------------------
inline constexpr std::size_t kCapsulesPerArm = 8;
inline constexpr std::size_t kMaxZonesPerArm = 8;  // forbidden joint-space polygons
inline constexpr std::size_t kMaxZoneVertices = 16;

// --- Queues and rings (element counts, powers of two) --------------------------------
inline constexpr std::size_t kTelemetryRingCapacity = 1U << 15;  // 3.2 s of ticks at 10 kHz
inline constexpr std::size_t kIkTelemetryRingCapacity = 1U << 10;
inline constexpr std::size_t kEventRingCapacity = 1U << 10;
inline constexpr std::size_t kTargetQueueCapacity = 8;      // IK task -> RT task
inline constexpr std::size_t kHandFrameQueueCapacity = 16;  // input -> IK task

// --- RT core (rt/) -------------------------------------------------------------------
inline constexpr std::size_t kCommandQueueCapacity = 32;      // control API -> RT task
inline constexpr std::size_t kStatusFaultsKept = 8;           // last faults in the status snapshot
inline constexpr std::size_t kLinkPointsPerArm = 8;           // FK points the capsules are built on
inline constexpr std::size_t kJitterHistogramBuckets = 1000;  // c3-jitter, 1 us buckets

// --- Hand input ----------------------------------------------------------------------
// Hands one tracker frame may carry into validation (more is a malformed frame); two of
// them can be used (left, right), the rest exist so that "two hands of one type" is seen.
inline constexpr std::size_t kMaxCandidateHands = 4;

// --- CAN -----------------------------------------------------------------------------
inline constexpr std::size_t kMaxCanBuses = 4;
inline constexpr std::size_t kCanRxBatch = 64;  // frames drained per RT tick and bus
inline constexpr std::size_t kCanTxBatch = 32;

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
inline constexpr TaskSpec kRtTask{"c3-rt", Sched::kFifo, 90, 1, 256U * 1024U};
inline constexpr TaskSpec kIkTask{"c3-ik", Sched::kFifo, 80, 1, 256U * 1024U};
inline constexpr TaskSpec kBusServiceTask{"c3-bus", Sched::kOther, 0, 0, 256U * 1024U};
inline constexpr TaskSpec kInputTask{"c3-input", Sched::kOther, 0, 0, 1024U * 1024U};
inline constexpr TaskSpec kLoggerTask{"c3-log", Sched::kOther, 0, 0, 1024U * 1024U};

inline constexpr std::array<TaskSpec, 5> kTaskTable{kRtTask, kIkTask, kBusServiceTask, kInputTask,
                                                    kLoggerTask};

// --- Sanity --------------------------------------------------------------------------
constexpr bool is_pow2(std::size_t n) {
  return n != 0 && (n & (n - 1)) == 0;
}
static_assert(is_pow2(kTelemetryRingCapacity) && is_pow2(kIkTelemetryRingCapacity) &&
              is_pow2(kEventRingCapacity) && is_pow2(kTargetQueueCapacity) &&
              is_pow2(kHandFrameQueueCapacity));
static_assert(is_pow2(kCommandQueueCapacity));
static_assert(kRtTask.priority > kIkTask.priority, "RT task must preempt the IK task");
static_assert(kRtPeriodNs >= kMinRtPeriodNs && kRtPeriodNs <= kMaxRtPeriodNs);
static_assert(kBusExchangeTicks >= 1);

}  // namespace c3::cfg
