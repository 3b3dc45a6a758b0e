// Records that cross threads in the RT core: the IK task's JointTarget, control commands,
// telemetry rows and what the RT task publishes for the IK task. All plain data, copied by
// value through SpscRing / Seqlock.
// Units: rad, rad/s, m, ns. RT safety: plain data.
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/gripper.hpp"
#include "c3/rt/interpolator.hpp"

namespace c3::rt {

enum class State : std::uint8_t { kServoOff = 0, kStandby, kTeleop, kStopping, kFault };
const char* to_string(State s) noexcept;

// What one arm is doing within the controller's state (status, c3-ctl status).
enum class ArmActivity : std::uint8_t {
  kOff = 0,     // not in the servo set
  kPoweringUp,  // in the servo set, its drives not on yet (servo-on, or joining)
  kHolding,     // commanded, at rest
  kFollowing,   // following its hand's targets
  kHoming,      // in a move-home
  kStopping,    // a controlled stop (hand lost, stop request, move-home aborted)
  kLeaving,     // a partial servo-off: stopping, then off
  kJogging,     // in a jog (hold-to-run), or stopping out of one
};
const char* to_string(ArmActivity a) noexcept;

// One arm's target from the IK task for the segment that starts when the RT task takes it.
struct ArmTarget {
  bool valid = false;  // false: no engaged hand (not captured, lost, IK failed) -> stop arm
  JointVec q{};        // rad, Epson q: end of segment
  JointVec qd{};       // rad/s: end velocity (DLS from the palm velocity)
  // The gripper level of the hand that drives this arm (GripHands; kUnknown: no opinion,
  // or gripper.enabled false). The RT task applies it only while the arm follows.
  GripLevel grip = GripLevel::kUnknown;
};

struct JointTarget {
  std::uint64_t seq = 0;           // IK output sequence, strictly increasing
  std::uint64_t frame_seq = 0;     // HandFrame::sequence it came from
  std::int64_t frame_time_ns = 0;  // HandFrame::timestamp_ns
  std::int64_t produced_ns = 0;    // when the IK step finished
  double segment_s = 0.0;          // measured frame interval: the cubic's duration
  std::uint64_t epoch = 0;         // RT engagement epoch the clutch was captured in
  std::array<ArmTarget, kin::kArms> arm{};
};

// Published by the RT task every tick for the IK task (clutch capture, epoch).
struct RtPublished {
  std::int64_t tick = 0;
  std::int64_t t_ns = 0;
  State state = State::kServoOff;
  std::uint64_t epoch = 0;                       // increments on each entry to Standby
  std::array<JointVec, kin::kArms> q_cmd{};      // commanded (supervised) positions
  std::array<bool, kin::kArms> arm_following{};  // arm is following targets in Teleop
  // Arm is in a move-home or a jog (or stopping out of one): the IK task must not capture
  // a clutch reference from a pose that is still moving.
  std::array<bool, kin::kArms> arm_moving{};
  // Arm is commanded (powered, in the supervisor): only such an arm may be engaged.
  std::array<bool, kin::kArms> arm_active{};
};

// Which arms a command acts on: bit index(arm).
inline constexpr std::uint8_t kArmLeftBit = 1U << 0;
inline constexpr std::uint8_t kArmRightBit = 1U << 1;
inline constexpr std::uint8_t kArmsBoth = kArmLeftBit | kArmRightBit;
[[nodiscard]] constexpr bool has_arm(std::uint8_t arms, std::size_t a) noexcept {
  return (arms & (1U << a)) != 0U;
}

enum class CommandKind : std::uint8_t {
  kNone = 0,
  kServoOn,
  kServoOff,
  kEstop,
  kReset,
  kInjectFault,  // tests/diagnostics: raise Fault(kCommandedFault)
  kMoveHome,     // Standby: the planned move-home of Command::arms (Controller::move_home)
  kJog,          // Standby: a jog request (Controller::jog; not queued as a Command)
  kGripOpen,     // powered (Standby, Teleop, Stopping): open the grippers of Command::arms
  kGripClose,    // powered: close them
};
const char* to_string(CommandKind k) noexcept;

struct Command {
  CommandKind kind = CommandKind::kNone;
  std::uint64_t id = 0;  // caller's id, echoed in events
  // kArm*Bit: the arms it acts on (servo-on/off, move-home); those of rt.arms among them.
  std::uint8_t arms = kArmsBoth;
};

// Why the RT task refused a command (kNone: accepted). Decided against the state the RT
// task is in when it takes the command, so it is the controller's verdict, not a guess of
// the caller's.
enum class CommandReason : std::uint8_t {
  kNone = 0,
  kNotServoOff,         // servo-on while Stopping (wait for the stop)
  kInFault,             // servo-on / servo-off in Fault: reset first (the drives are off)
  kAlreadyRequested,    // servo-on while one is still powering up
  kAlreadyOff,          // servo-off in ServoOff with nothing powering up
  kNotInFault,          // reset outside Fault: nothing to reset
  kEstopNewer,          // reset older than an e-stop the RT task already took: the e-stop wins
  kInvalid,             // kNone or an unknown kind
  kBusRefused,          // the bus refused the servo-on's power request or the fault reset
  kNotStandby,          // move-home: only in Standby (powered, not teleoperating)
  kBusy,                // move-home: an arm it names is already moving
  kNoArm,               // move-home: no arm named, or one not enabled (rt.arms)
  kPathBlocked,         // move-home: the path leaves the limits or enters a margin (planner)
  kMoved,               // move-home: the arm moved between planning and the RT task's verdict
  kAlreadyOn,           // servo-on of arms that are all powered (or powering up) already
  kNotEnabled,          // move-home / jog: the enabling switch is not in its middle position
  kDoorOpen,            // move-home / jog: the door is open or the light curtain broken
  kInputsUnhealthy,     // reset: the e-stop is pressed, its channels disagree, or no I/O node
  kNoGripper,           // grip: gripper.enabled is false
  kNotPowered,          // grip: only while powered (Standby, Teleop, Stopping), not in ServoOff
  kGripperUnavailable,  // grip: the arm's gripper drive is not heard or not enabled (electric)
};
const char* to_string(CommandReason r) noexcept;

// The RT task's verdict on one command, published per command id (Controller::outcome).
struct CommandOutcome {
  std::uint64_t id = 0;  // 0: no command (empty slot)
  CommandKind kind = CommandKind::kNone;
  CommandReason reason = CommandReason::kNone;  // kNone: accepted
  State state = State::kServoOff;               // the state the RT task decided in
  std::int64_t tick = 0;                        // RT tick that decided
  std::int64_t t_ns = 0;                        // that tick's time (live: CLOCK_MONOTONIC)
  [[nodiscard]] bool accepted() const noexcept { return reason == CommandReason::kNone; }
};

// One telemetry row per RT tick (the logger may decimate).
struct RtTelemetry {
  std::int64_t tick = 0;
  std::int64_t t_ns = 0;
  State state = State::kServoOff;
  std::uint32_t sup_flags = 0;
  std::array<JointVec, kin::kArms> q_want{};  // interpolator output
  std::array<JointVec, kin::kArms> q_cmd{};   // supervised setpoint
  std::array<JointVec, kin::kArms> qd_cmd{};  // supervised velocity
  std::array<JointVec, kin::kArms> q_act{};   // feedback
  double min_distance = 0.0;                  // m
  std::uint64_t target_seq = 0;               // newest JointTarget taken
  std::int32_t exec_ns = 0;                   // step execution time (live runtime)
  std::int32_t wake_latency_ns = 0;
  std::array<std::uint8_t, kin::kArms> interp_phase{};  // SegmentPhase after this tick
  std::array<bool, kin::kArms> grip_closed{};           // gripper commanded closed
  std::array<float, kin::kArms> grip_measured{};        // jaws 0 open .. 1 closed (-1: unsensed)
};

// One IK telemetry row per processed hand frame.
struct IkTelemetry {
  std::int64_t frame_time_ns = 0;
  std::uint64_t frame_seq = 0;
  std::uint64_t target_seq = 0;
  std::int64_t exec_ns = 0;  // IK step execution (0 in simulation)
  std::array<bool, kin::kArms> valid{};
  std::array<std::array<double, 3>, kin::kArms> pos_des{};  // m, desired TCP, arm base frame
  std::array<std::array<double, 3>, kin::kArms> rpy_des{};  // rad, desired TCP orientation
  std::array<JointVec, kin::kArms> q_target{};              // selected IK target
  std::array<JointVec, kin::kArms> qd_target{};
  double segment_s = 0.0;                         // the targets' segment duration
  std::array<std::uint8_t, kin::kArms> status{};  // IkArmStatus
  // kin::ArmWarnings::packed() of the target (singularity and cone bits | near-limit
  // joints << 8); 0 without a target.
  std::array<std::uint16_t, kin::kArms> warnings{};
};

}  // namespace c3::rt
