#include "c3/rt/state_machine.hpp"

namespace c3::rt {

const char* to_string(State s) noexcept {
  switch (s) {
    case State::kServoOff: return "ServoOff";
    case State::kStandby: return "Standby";
    case State::kTeleop: return "Teleop";
    case State::kStopping: return "Stopping";
    case State::kFault: return "Fault";
  }
  return "unknown";
}

const char* to_string(ArmActivity a) noexcept {
  switch (a) {
    case ArmActivity::kOff: return "off";
    case ArmActivity::kPoweringUp: return "powering_up";
    case ArmActivity::kHolding: return "holding";
    case ArmActivity::kFollowing: return "following";
    case ArmActivity::kHoming: return "homing";
    case ArmActivity::kStopping: return "stopping";
    case ArmActivity::kLeaving: return "leaving";
    case ArmActivity::kJogging: return "jogging";
  }
  return "unknown";
}

const char* to_string(CommandKind k) noexcept {
  switch (k) {
    case CommandKind::kNone: return "none";
    case CommandKind::kServoOn: return "servo_on";
    case CommandKind::kServoOff: return "servo_off";
    case CommandKind::kEstop: return "estop";
    case CommandKind::kReset: return "reset";
    case CommandKind::kInjectFault: return "inject_fault";
    case CommandKind::kMoveHome: return "move_home";
    case CommandKind::kJog: return "jog";
    case CommandKind::kGripOpen: return "grip_open";
    case CommandKind::kGripClose: return "grip_close";
  }
  return "unknown";
}

const char* to_string(CommandReason r) noexcept {
  switch (r) {
    case CommandReason::kNone: return "accepted";
    case CommandReason::kNotServoOff: return "not_servo_off";
    case CommandReason::kInFault: return "in_fault";
    case CommandReason::kAlreadyRequested: return "already_requested";
    case CommandReason::kAlreadyOff: return "already_off";
    case CommandReason::kNotInFault: return "not_in_fault";
    case CommandReason::kEstopNewer: return "estop_newer";
    case CommandReason::kInvalid: return "invalid";
    case CommandReason::kBusRefused: return "bus_refused";
    case CommandReason::kNotStandby: return "not_standby";
    case CommandReason::kBusy: return "busy";
    case CommandReason::kNoArm: return "no_arm";
    case CommandReason::kPathBlocked: return "path_blocked";
    case CommandReason::kMoved: return "moved";
    case CommandReason::kAlreadyOn: return "already_on";
    case CommandReason::kNotEnabled: return "not_enabled";
    case CommandReason::kDoorOpen: return "door_open";
    case CommandReason::kInputsUnhealthy: return "inputs_unhealthy";
    case CommandReason::kNoGripper: return "no_gripper";
    case CommandReason::kNotPowered: return "not_powered";
    case CommandReason::kGripperUnavailable: return "gripper_unavailable";
  }
  return "unknown";
}

Transition next_state(State s, const StateInputs& in) noexcept {
  // Faults first, from every state but Fault itself: they win over everything else.
  if (s != State::kFault) {
    if (in.estop) {
      return {State::kFault, FaultReason::kEstop};
    }
    if (in.io_fault != FaultReason::kNone) {
      return {State::kFault, in.io_fault};
    }
    if (in.bus_fault) {
      return {State::kFault, FaultReason::kDriveFault};
    }
    if (in.slip_budget_exceeded) {
      return {State::kFault, FaultReason::kSlipBudget};
    }
    if (in.supervisor_fault != FaultReason::kNone) {
      return {State::kFault, in.supervisor_fault};
    }
    if (in.feedback_error && s != State::kServoOff) {
      return {State::kFault, FaultReason::kFeedbackError};
    }
  }
  switch (s) {
    case State::kServoOff:
      if (in.servo_on_requested && in.powered) {
        return {State::kStandby, FaultReason::kNone};
      }
      return {State::kServoOff, FaultReason::kNone};
    case State::kStandby:
      // A move-home in progress is stopped first (the shell asks the stop), never engaged.
      if (in.servo_off_requested) {
        return {in.at_rest ? State::kServoOff : State::kStandby, FaultReason::kNone};
      }
      if (in.engaged && !in.stop_request && !in.guard_stop) {
        return {State::kTeleop, FaultReason::kNone};
      }
      return {State::kStandby, FaultReason::kNone};
    case State::kTeleop:
      if (in.servo_off_requested || !in.engaged || in.stale || in.stop_request || in.guard_stop) {
        return {State::kStopping, FaultReason::kNone};
      }
      return {State::kTeleop, FaultReason::kNone};
    case State::kStopping:
      if (in.at_rest) {
        return {in.servo_off_requested ? State::kServoOff : State::kStandby, FaultReason::kNone};
      }
      return {State::kStopping, FaultReason::kNone};
    case State::kFault:
      if (in.reset_requested && !in.estop && !in.bus_fault && in.io_fault == FaultReason::kNone) {
        return {State::kServoOff, FaultReason::kNone};
      }
      return {State::kFault, FaultReason::kNone};
  }
  return {State::kFault, FaultReason::kCommandedFault};
}

}  // namespace c3::rt
