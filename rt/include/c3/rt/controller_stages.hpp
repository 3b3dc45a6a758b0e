// The decisions inside Controller::rt_step, as pure functions of their inputs (the PX4
// model: a pure step beside a thin shell that does the I/O). rt_step calls them in this
// order; tests call them one by one (tests/rt/controller_stages_test.cpp).
//
//   command stage   command_verdict: accept or refuse a control command in a state
//   timing stage    slip_budget_exceeded
//   feedback stage  is_powered_state, FeedbackWatchdog, following_error, power_summary
//   input stage     stale_limit_s
//   state stage     fault_reason (which FaultReason a transition into Fault carries)
//
// Units: rad, s, ns. RT safety: noexcept, allocation-free, no I/O.
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/safety_io.hpp"
#include "c3/rt/state_machine.hpp"
#include "c3/rt/supervisor.hpp"
#include "c3/rt/types.hpp"

namespace c3::rt {

// What the command stage needs to know about the RT task.
struct CommandContext {
  State state = State::kServoOff;
  bool servo_on_pending = false;     // a servo-on is powering the drives up
  std::uint64_t estop_taken_id = 0;  // newest e-stop acted on
  std::uint8_t enabled = kArmsBoth;  // kArm*Bit: rt.arms
  std::uint8_t servo = kArmsBoth;    // kArm*Bit: arms powered or powering up (servo set)
  bool io_healthy = true;            // SafetyIoView::healthy(): a reset may be accepted
  CommandReason motion_block = CommandReason::kNone;  // why no motion may start (guards)
  bool gripper = false;                               // gripper.enabled
  std::uint8_t grip_unavailable = 0;  // kArm*Bit: a sensed gripper that is not valid (its drive)
};
// The verdict on `c` (kNone: accepted) before any effect; the shell then acts on it.
// Servo-on/off act on c.arms & enabled (none: kNoArm). Servo-on in ServoOff powers those
// arms; in Standby or Teleop it adds those not yet in the servo set (all in it:
// kAlreadyOn). Servo-off takes arms out of the servo set (none in it: kAlreadyOff).
// Reset needs healthy safety inputs (kInputsUnhealthy); move-home needs the guards closed
// (motion_block: kNotEnabled, kDoorOpen).
[[nodiscard]] CommandReason command_verdict(const Command& c, const CommandContext& ctx) noexcept;

// The verdict on a jog request of an arm: Fault -> kInFault; not Standby -> kNotStandby
// (teleoperating, stopping, off); the arm not enabled or not powered -> kNoArm; the arm in a
// move-home, a controlled stop of its own, leaving, or a servo-off pending -> kBusy. A jog
// that is already running (or stopping out of a jog) takes a new request; a guard open
// (motion_block: kNotEnabled, kDoorOpen) refuses it.
[[nodiscard]] CommandReason jog_verdict(State s, bool arm_active, bool arm_busy,
                                        CommandReason motion_block = CommandReason::kNone) noexcept;

// The verdict on a grip command (open or close) of `arms`: no grippers -> kNoGripper;
// Fault -> kInFault; ServoOff -> kNotPowered (Standby, Teleop and Stopping take it); no arm of
// `arms` enabled and in the servo set -> kNoArm; a guard open (motion_block) refuses it as it
// refuses motion.
[[nodiscard]] CommandReason grip_verdict(std::uint8_t arms, const CommandContext& ctx) noexcept;

// Why no motion may start (kNone: it may): the enabling switch not in its middle position
// (kNotEnabled) or the door open (kDoorOpen). Unmonitored inputs never block.
[[nodiscard]] CommandReason motion_block(const SafetyIoView& io) noexcept;

// Fault when too many releases were missed in a row or within the last second.
[[nodiscard]] bool slip_budget_exceeded(const TimingStats& t, const SlipBudget& b) noexcept;

// Standby, Teleop, Stopping: the drives are meant to be on and feedback must keep coming.
[[nodiscard]] bool is_powered_state(State s) noexcept;

// FeedbackWatchdog (controller.hpp, a member of the Controller) is this stage's state.

// True when an active arm's joint is farther than max_rad from its commanded position, or
// the feedback is not a number.
[[nodiscard]] bool following_error(const hal::Feedback& fb, const Supervisor& sup,
                                   double max_rad) noexcept;

struct PowerSummary {
  bool powered = true;    // every enabled arm reports kOn
  bool unpowered = true;  // every arm reports kOff
};
[[nodiscard]] PowerSummary power_summary(const std::array<hal::PowerState, kin::kArms>& p,
                                         const std::array<bool, kin::kArms>& enabled) noexcept;

// How long without a target makes the input stale: stale_intervals x the measured frame
// interval, clamped to [stale_min_s, stale_max_s].
[[nodiscard]] double stale_limit_s(const ControllerConfig& c, double frame_interval_s) noexcept;

// The reason a transition carries. The state machine reports every bus problem as a drive
// fault; when the bus itself failed (I/O error, or it refused the controller's calls) and
// no drive reported a fault, the reason is kBusError.
[[nodiscard]] FaultReason fault_reason(const Transition& tr, const StateInputs& in, bool bus_error,
                                       bool bus_fatal) noexcept;

}  // namespace c3::rt
