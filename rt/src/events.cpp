#include "c3/rt/events.hpp"

namespace c3::rt {

const char* to_string(EventKind k) noexcept {
  switch (k) {
    case EventKind::kNone: return "none";
    case EventKind::kClampVelocity: return "clamp_velocity";
    case EventKind::kClampAccel: return "clamp_accel";
    case EventKind::kClampRange: return "clamp_range";
    case EventKind::kScaleTcpSpeed: return "scale_tcp_speed";
    case EventKind::kBrakeZone: return "brake_zone";
    case EventKind::kBrakeDistance: return "brake_distance";
    case EventKind::kBrakeBox: return "brake_box";
    case EventKind::kPredictZone: return "predict_zone";
    case EventKind::kPredictDistance: return "predict_distance";
    case EventKind::kPredictBox: return "predict_box";
    case EventKind::kNonFinite: return "non_finite";
    case EventKind::kStateChange: return "state_change";
    case EventKind::kFault: return "fault";
    case EventKind::kClutch: return "clutch";
    case EventKind::kHandLost: return "hand_lost";
    case EventKind::kStale: return "stale";
    case EventKind::kSlip: return "slip";
    case EventKind::kCommand: return "command";
    case EventKind::kCommandRefused: return "command_refused";
    case EventKind::kIkFailed: return "ik_failed";
    case EventKind::kAssert: return "assert";
    case EventKind::kBusRefused: return "bus_refused";
    case EventKind::kNearSingularity: return "near_singularity";
    case EventKind::kNearLimit: return "near_limit";
    case EventKind::kHomeDone: return "home_done";
    case EventKind::kHomeAborted: return "home_aborted";
    case EventKind::kJogStarted: return "jog_started";
    case EventKind::kJogStopped: return "jog_stopped";
    case EventKind::kSafetyInput: return "safety_input";
    case EventKind::kGrip: return "grip";
    case EventKind::kGripperState: return "gripper_state";
  }
  return "unknown";
}

const char* to_string(SafetyInputChange c) noexcept {
  switch (c) {
    case SafetyInputChange::kEstopPressed: return "estop_pressed";
    case SafetyInputChange::kEstopReleased: return "estop_released";
    case SafetyInputChange::kDiscrepancy: return "estop_discrepancy";
    case SafetyInputChange::kDiscrepancyCleared: return "estop_discrepancy_cleared";
    case SafetyInputChange::kNodeLost: return "io_node_lost";
    case SafetyInputChange::kNodeBack: return "io_node_back";
    case SafetyInputChange::kEnableReleased: return "enable_released";
    case SafetyInputChange::kEnableHeld: return "enable_held";
    case SafetyInputChange::kDoorOpened: return "door_opened";
    case SafetyInputChange::kDoorClosed: return "door_closed";
    case SafetyInputChange::kResetPressed: return "reset_pressed";
  }
  return "unknown";
}

}  // namespace c3::rt
