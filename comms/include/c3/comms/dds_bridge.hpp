// DdsBridge: the controller's state on ROS 2 topics, over Eclipse Cyclone DDS.
//
// Topics (under dds.namespace; QoS in dds_config.hpp):
//   joint_states     sensor_msgs/msg/JointState  measured joints (feedback), both arms
//   joint_commands   sensor_msgs/msg/JointState  the supervised setpoints and velocities
//   tf               tf2_msgs/msg/TFMessage      world -> <arm>_tool0_measured, <arm>_hand_target
//   diagnostics      diagnostic_msgs/msg/DiagnosticArray  controller, arms, input
//   <arm>_hand_target  geometry_msgs/msg/PoseStamped  the TCP pose IK aims at (arm base frame)
// Joint names: left_joint_1 .. left_joint_6, right_joint_1 .. right_joint_6 (the URDF's).
//
// Threads: post() is called by the producer (c3-teleop's logger thread, from the telemetry
// it drains); a bridge thread ("c3-dds") takes the queue and writes. post() never waits
// for DDS: a full queue drops the message and counts it. Nothing here runs on an RT
// thread; the RT task never sees the bridge.
//
// Host only (target c3_dds). Units: m, rad, rad/s; stamps in ns of CLOCK_REALTIME (ROS
// time). Errors: create() returns nullptr with a message (DDS could not start).
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "c3/comms/dds_config.hpp"
#include "c3/core/vec3.hpp"

namespace c3::comms {

inline constexpr std::size_t kDdsJoints = 12;  // both arms, left first

struct JointStateMsg {
  bool commanded = false;  // joint_commands (else joint_states)
  std::int64_t stamp_ns = 0;
  std::array<double, kDdsJoints> position{};
  std::array<double, kDdsJoints> velocity{};
  bool has_velocity = false;  // measured joints carry no velocity (empty sequence)
};

struct TransformMsg {
  std::string parent;
  std::string child;
  Vec3 translation{};
  RosQuaternion rotation{};
};
struct TfMsg {
  std::int64_t stamp_ns = 0;
  std::vector<TransformMsg> transforms;
};

struct PoseMsg {
  std::size_t arm = 0;  // 0 left, 1 right: <arm>_hand_target
  std::int64_t stamp_ns = 0;
  std::string frame_id;
  Vec3 position{};
  RosQuaternion orientation{};
};

// diagnostic_msgs/msg/DiagnosticStatus levels.
enum class DiagLevel : std::uint8_t { kOk = 0, kWarn = 1, kError = 2, kStale = 3 };
struct DiagStatusMsg {
  DiagLevel level = DiagLevel::kOk;
  std::string name;
  std::string message;
  std::string hardware_id;
  std::vector<std::pair<std::string, std::string>> values;
};
struct DiagnosticsMsg {
  std::int64_t stamp_ns = 0;
  std::vector<DiagStatusMsg> status;
};

using DdsMessage = std::variant<JointStateMsg, TfMsg, PoseMsg, DiagnosticsMsg>;

struct DdsBridgeCounters {
  std::uint64_t posted = 0;
  std::uint64_t dropped = 0;  // queue full
  std::uint64_t written = 0;
  std::uint64_t write_errors = 0;
};

// "left_joint_1" .. "right_joint_6": joint j (0..11) of the JointState messages.
std::string dds_joint_name(std::size_t j);

class DdsBridge {
 public:
  static constexpr std::size_t kQueueCapacity = 512;  // messages (about 1 s at the defaults)

  // A participant in dds.domain_id, its writers, and the bridge thread (started).
  static std::unique_ptr<DdsBridge> create(const DdsConfig& config, std::string* error);
  ~DdsBridge();
  DdsBridge(const DdsBridge&) = delete;
  DdsBridge& operator=(const DdsBridge&) = delete;

  // Queues m for the bridge thread; false (counted) if the queue is full.
  bool post(DdsMessage m);
  // Stops the thread after it wrote what is queued; deletes the participant. Idempotent.
  void stop() noexcept;
  [[nodiscard]] DdsBridgeCounters counters() const;

 private:
  struct Writers;
  explicit DdsBridge(std::unique_ptr<Writers> w);
  void run();
  void write(const DdsMessage& m);

  std::unique_ptr<Writers> w_;
  mutable std::mutex mu_;  // guards queue_, counters_, stop_ (host threads only)
  std::condition_variable cv_;
  std::deque<DdsMessage> queue_;
  DdsBridgeCounters counters_{};
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace c3::comms
