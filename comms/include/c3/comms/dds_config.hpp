// The DDS bridge's settings (dds.* keys) and the ROS 2 naming rules it follows on the wire.
//
// ROS 2 over DDS (rmw_cyclonedds_cpp, docs/dds.md): a ROS topic /NS/NAME is the DDS topic
// "rt/NS/NAME"; a message pkg/msg/Type is the DDS type "pkg::msg::dds_::Type_"; QoS as the
// rclcpp profiles (sensor data: best effort, keep last 5; default: reliable, keep last 10;
// tf2's broadcaster: reliable, keep last 100), all volatile.
//
// Host code (target c3_dds), start-up only; no DDS call here, so the rules are testable
// without a participant. Errors: DdsConfig::validate() names the key.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/core/vec3.hpp"

namespace c3::comms {

// geometry_msgs/msg/Quaternion.
struct RosQuaternion {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
  double w = 1.0;
};

// A ROS 2 QoS profile as it maps onto DDS.
struct RosQos {
  bool reliable = true;
  std::int32_t depth = 10;  // KEEP_LAST depth
};
inline constexpr RosQos kSensorDataQos{false, 5};  // rclcpp::SensorDataQoS
inline constexpr RosQos kDefaultQos{true, 10};     // rclcpp default (rmw_qos_profile_default)
inline constexpr RosQos kTfQos{true, 100};         // tf2_ros::DynamicBroadcasterQoS

struct DdsConfig {
  bool enabled = false;        // the state publisher (an --input dds: works without it)
  std::int64_t domain_id = 0;  // ROS_DOMAIN_ID
  std::string ros_namespace;   // "" (topics at the root) or "/c3", "/cell_1/c3"...
  // ROS QoS of joint_states, joint_commands and the hand targets: "default" (reliable,
  // what robot_state_publisher and RViz ask for) or "sensor_data" (best effort).
  std::string state_qos = "default";
  double joint_states_rate_hz = 250.0;  // joint_states and joint_commands
  double tf_rate_hz = 50.0;             // tf
  double diagnostics_rate_hz = 1.0;     // diagnostics (also on every state change)
  // --input dds:TOPIC: the frame every hand pose must name (header.frame_id).
  std::string input_frame_id = "leap";
  // Samples of both hands with one stamp form one frame: the first waits this long for
  // the other hand's before the frame is handed on without it.
  double input_pair_wait_s = 0.002;
  // A hand whose latest sample is older than this (arrival time) is no longer carried
  // into the other hand's frames: it is lost.
  double input_hand_timeout_s = 0.1;
  // A hand's writer silent for this long may be replaced by another writer on its topic.
  double input_writer_timeout_s = 0.25;

  // The ranges of kDdsParams, the namespace and frame id syntax, the QoS name.
  [[nodiscard]] ConfigError validate() const;
  [[nodiscard]] RosQos state_ros_qos() const noexcept {
    return state_qos == "sensor_data" ? kSensorDataQos : kDefaultQos;
  }
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kDdsParams{
    params::flag<&DdsConfig::enabled>("dds.enabled", "publish joint_states, joint_commands, tf, diagnostics and the hand targets over DDS (ROS 2 wire format)"),
    params::integer<&DdsConfig::domain_id>("dds.domain_id", "", params::closed(0, 232), "DDS domain (ROS_DOMAIN_ID)"),
    params::text<&DdsConfig::ros_namespace>("dds.namespace", "ROS namespace of the topics (\"\" or /NAME[/NAME...])"),
    params::text<&DdsConfig::state_qos>("dds.state_qos", "QoS of joint_states, joint_commands and the hand targets: default (reliable) or sensor_data (best effort)"),
    params::number<&DdsConfig::joint_states_rate_hz>("dds.joint_states_rate_hz", "Hz", params::closed(1.0, 1000.0), "joint_states and joint_commands rate (RT time)"),
    params::number<&DdsConfig::tf_rate_hz>("dds.tf_rate_hz", "Hz", params::closed(1.0, 1000.0), "tf rate (RT time)"),
    params::number<&DdsConfig::diagnostics_rate_hz>("dds.diagnostics_rate_hz", "Hz", params::closed(0.1, 100.0), "diagnostics rate (and on every state change)"),
    params::text<&DdsConfig::input_frame_id>("dds.input_frame_id", "--input dds: the header.frame_id every hand pose must carry"),
    params::number<&DdsConfig::input_pair_wait_s>("dds.input_pair_wait_ms", "ms", params::closed(0.0, 20.0), "--input dds: wait for the other hand's sample of the same stamp").scaled(params::kMs),
    params::number<&DdsConfig::input_hand_timeout_s>("dds.input_hand_timeout_ms", "ms", params::closed(5.0, 1000.0), "--input dds: a hand older than this is not carried into frames (lost)").scaled(params::kMs),
    params::number<&DdsConfig::input_writer_timeout_s>("dds.input_writer_timeout_ms", "ms", params::closed(10.0, 10000.0), "--input dds: a silent writer may be replaced after this").scaled(params::kMs),
};
// clang-format on

// ROS 2 name rules (design article "Topic and Service name mapping to DDS"): a token is
// [A-Za-z_][A-Za-z0-9_]*, no "__", tokens joined by '/', no trailing '/'.
bool valid_ros_namespace(std::string_view ns) noexcept;  // "" or "/tok[/tok...]"
bool valid_ros_topic(std::string_view name) noexcept;    // "tok[/tok...]" or "/tok[/tok...]"

// The DDS topic of ROS topic `name` under namespace `ns`: an absolute name ("/x") ignores
// the namespace. "rt/" + the fully qualified name without its leading '/'.
std::string dds_topic_name(std::string_view ns, std::string_view name);

}  // namespace c3::comms
