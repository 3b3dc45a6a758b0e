// What c3-teleop publishes over DDS (comms/dds_bridge.hpp), built from what the logger
// drains: the telemetry logger's tap gives every RT row and IK row; this picks rows at the
// dds.* rates in RT time and posts joint_states (q_act), joint_commands (q_cmd, qd_cmd),
// tf (world -> <arm>_tool0_measured from kin's FK of q_act, world -> <arm>_hand_target
// from the IK target) and the hand targets (PoseStamped in <arm>_base_link). Diagnostics
// come from the status the main loop reads.
//
// Runs on the logger's thread (c3-teleop's main loop), never on an RT thread: the RT task
// only fills the rings it fills anyway. post() never waits (a full queue drops, counted).
// Stamps: the rows' CLOCK_MONOTONIC times moved onto CLOCK_REALTIME (ROS time) by the
// offset taken at construction.
#pragma once

#include <cstdint>

#include "c3/comms/dds_bridge.hpp"
#include "c3/comms/input_source.hpp"
#include "c3/kin/cell.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/telemetry.hpp"

#include "teleop_config.hpp"

namespace c3::teleop {

class DdsStatePublisher {
 public:
  DdsStatePublisher(const TeleopConfig& cfg, comms::DdsBridge& bridge);

  // The logger tap that feeds this (ctx = this): keep this object alive while it is set.
  rt::LoggerTap tap() noexcept;
  // Diagnostics at dds.diagnostics_rate_hz and whenever the state changes.
  void on_status(const rt::ControllerStatus& st, const comms::SourceStatus& input,
                 std::int64_t now_monotonic_ns);

  // The stamp (ns, CLOCK_REALTIME) of a CLOCK_MONOTONIC time.
  [[nodiscard]] std::int64_t stamp(std::int64_t monotonic_ns) const noexcept {
    return monotonic_ns + realtime_offset_ns_;
  }

 private:
  static void on_rt(void* ctx, const rt::RtTelemetry& row);
  static void on_ik(void* ctx, const rt::IkTelemetry& row);
  void post_joints(const rt::RtTelemetry& row);
  void post_tf(const rt::RtTelemetry& row);

  comms::DdsBridge& bridge_;
  kin::CellModel cell_;
  std::int64_t joint_period_ns_;
  std::int64_t tf_period_ns_;
  std::int64_t diag_period_ns_;
  std::int64_t realtime_offset_ns_;
  std::int64_t next_joint_ns_ = 0;
  std::int64_t next_tf_ns_ = 0;
  std::int64_t next_diag_ns_ = 0;
  bool have_state_ = false;
  rt::State last_state_ = rt::State::kServoOff;
  // The latest IK target per arm (for tf): valid, TCP pose in the arm's base frame.
  std::array<bool, kin::kArms> target_valid_{};
  std::array<kin::Pose, kin::kArms> target_{};
};

}  // namespace c3::teleop
