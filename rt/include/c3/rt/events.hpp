// Events: what the RT side tells the operator and the log: every supervisor intervention,
// every state change and every fault, with arm, joint and tick. Produced on the RT/IK
// tasks into an SPSC ring (never blocking), drained by the non-RT logger.
// RT safety: plain data.
#pragma once

#include <cstdint>

namespace c3::rt {

enum class EventKind : std::uint8_t {
  kNone = 0,
  // Supervisor interventions (soft: clamp/scale; hard: brake).
  kClampVelocity,    // joint velocity capped
  kClampAccel,       // joint acceleration capped
  kClampRange,       // joint range / braking distance capped the velocity
  kScaleTcpSpeed,    // TCP speed cap scaled the step
  kBrakeZone,        // a forbidden joint-space zone would be entered: brake
  kBrakeDistance,    // arms closer than the minimum distance plus margin: brake
  kBrakeBox,         // a link point would leave the cell box: brake
  kPredictZone,      // soft prediction: zone ahead -> controlled stop
  kPredictDistance,  // soft prediction: arms converging -> controlled stop
  kPredictBox,       // soft prediction: box boundary ahead -> controlled stop
  kNonFinite,        // a NaN/inf target was refused
  // State machine.
  kStateChange,  // value = new state, limit = old state
  kFault,        // value = FaultReason
  kClutch,       // reference captured (IK task), joint = hand index
  kHandLost,     // arm's hand lost
  kStale,        // input stale
  kSlip,         // executive cycle slip (value = lateness ns, limit = missed releases)
  kCommand,      // control command accepted (value = Command kind)
  kCommandRefused,
  kIkFailed,    // IK found no admissible branch for a frame (joint = arm)
  kAssert,      // a C3_ASSERT failed (value = line; file and expression in the status)
  kBusRefused,  // the bus refused a call (value = BusOp, limit = hal::BusStatus)
  // Operator warnings (IK task, on the target; kin/warnings.hpp), when they start.
  kNearSingularity,  // value = kin::WarningBit set (wrist 1, elbow 2, shoulder 4)
  kNearLimit,        // joint within ik.warn_limit_margin_deg of its range: value = q, limit = end
  // Move-home (the start is the accepted kCommand).
  kHomeDone,     // the arm reached its home pose; value = the move's duration (s)
  kHomeAborted,  // stopped before home: value = HomeAbort
  // Jog (hold-to-run).
  kJogStarted,  // an arm started jogging: value = JogFrame
  kJogStopped,  // its jog ends (the Stopping profile follows): value = JogEnd
  // Safety inputs (rt/safety_io.hpp): one event per change; value = SafetyInputChange.
  kSafetyInput,
  // A gripper's command changed: value 1 closed / 0 open, limit = GripSource.
  kGrip,
  // A sensed gripper became unavailable (value 1: its drive lost, faulted or not enabled;
  // grip commands for it are refused) or available again (value 0).
  kGripperState,
};

// Why a move-home stopped before it arrived (kHomeAborted's value).
// kGuard: the enabling switch was released or the door opened.
enum class HomeAbort : std::uint8_t { kStopRequest = 1, kServoOff, kStateLeft, kGuard };
// Why a jog ended (kJogStopped's value): the requests stopped coming (the button was
// released, the client went away), or as a move-home is aborted.
enum class JogEnd : std::uint8_t { kReleased = 1, kStopRequest, kServoOff, kStateLeft, kGuard };
// What changed in the safety inputs (kSafetyInput's value).
enum class SafetyInputChange : std::uint8_t {
  kEstopPressed = 1,
  kEstopReleased,
  kDiscrepancy,  // the e-stop channels disagreed too long
  kDiscrepancyCleared,
  kNodeLost,
  kNodeBack,
  kEnableReleased,  // the enabling switch left its middle position
  kEnableHeld,
  kDoorOpened,
  kDoorClosed,
  kResetPressed,
};
const char* to_string(SafetyInputChange c) noexcept;

const char* to_string(EventKind k) noexcept;

inline constexpr std::uint8_t kNoJoint = 0xFF;
inline constexpr std::uint8_t kBothArms = 0xFE;

struct Event {
  std::int64_t tick = 0;  // RT tick number (IK events: tick of the last RT tick seen)
  std::int64_t t_ns = 0;
  EventKind kind = EventKind::kNone;
  std::uint8_t arm = kBothArms;
  std::uint8_t joint = kNoJoint;
  double value = 0.0;  // what was wanted (rad/s, rad/s^2, m, m/s...) or a code
  double limit = 0.0;  // the limit it met
};

}  // namespace c3::rt
