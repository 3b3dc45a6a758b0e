#include "c3/comms/dds_bridge.hpp"

#include <pthread.h>

#include <utility>

#include "dds_entities.hpp"
#include "ros2_messages.h"

namespace c3::comms {

namespace {

using dds_detail::Entity;

builtin_interfaces_msg_dds__Time_ ros_time(std::int64_t stamp_ns) noexcept {
  std::int64_t sec = stamp_ns / 1'000'000'000;
  std::int64_t ns = stamp_ns % 1'000'000'000;
  if (ns < 0) {
    ns += 1'000'000'000;
    --sec;
  }
  return {static_cast<std::int32_t>(sec), static_cast<std::uint32_t>(ns)};
}

// The C types point into our buffers; nothing is released by DDS.
char* text(const std::string& s) noexcept {
  return const_cast<char*>(s.c_str());  // NOLINT(cppcoreguidelines-pro-type-const-cast): read only
}

geometry_msgs_msg_dds__Quaternion_ ros_quat(const RosQuaternion& q) noexcept {
  return {q.x, q.y, q.z, q.w};
}

}  // namespace

std::string dds_joint_name(std::size_t j) {
  return std::string(j < kDdsJoints / 2 ? "left" : "right") + "_joint_" +
         std::to_string(j % (kDdsJoints / 2) + 1);
}

struct DdsBridge::Writers {
  Entity participant;
  Entity joint_states;
  Entity joint_commands;
  Entity tf;
  Entity diagnostics;
  std::array<Entity, 2> targets;
  std::array<std::string, kDdsJoints> names;
  std::array<char*, kDdsJoints> name_ptrs{};
  std::string empty;
};

std::unique_ptr<DdsBridge> DdsBridge::create(const DdsConfig& config, std::string* error) {
  if (const ConfigError e = config.validate(); !e.ok()) {
    if (error != nullptr) {
      *error = e.message();
    }
    return nullptr;
  }
  auto w = std::make_unique<Writers>();
  w->participant = dds_detail::make_participant(config.domain_id, error);
  if (!w->participant.ok()) {
    return nullptr;
  }
  const dds_entity_t p = w->participant.get();
  auto writer = [&](const char* name, const dds_topic_descriptor_t* desc, const RosQos& q,
                    Entity& out) {
    const std::string topic_name = dds_topic_name(config.ros_namespace, name);
    const dds_entity_t t = dds_create_topic(p, desc, topic_name.c_str(), nullptr, nullptr);
    dds_qos_t* qos = dds_detail::make_qos(q);
    const dds_entity_t wr = t < 0 ? t : dds_create_writer(p, t, qos, nullptr);
    dds_delete_qos(qos);
    if (wr < 0) {
      if (error != nullptr) {
        *error = "dds: cannot create the writer of " + topic_name + ": " + dds_strretcode(wr);
      }
      return false;
    }
    out = Entity{wr};
    return true;
  };
  const RosQos state = config.state_ros_qos();
  if (!writer("joint_states", &sensor_msgs_msg_dds__JointState__desc, state, w->joint_states) ||
      !writer("joint_commands", &sensor_msgs_msg_dds__JointState__desc, state, w->joint_commands) ||
      !writer("tf", &tf2_msgs_msg_dds__TFMessage__desc, kTfQos, w->tf) ||
      !writer("diagnostics", &diagnostic_msgs_msg_dds__DiagnosticArray__desc, kDefaultQos,
              w->diagnostics) ||
      !writer("left_hand_target", &geometry_msgs_msg_dds__PoseStamped__desc, state,
              w->targets[0]) ||
      !writer("right_hand_target", &geometry_msgs_msg_dds__PoseStamped__desc, state,
              w->targets[1])) {
    return nullptr;
  }
  for (std::size_t j = 0; j < kDdsJoints; ++j) {
    w->names[j] = dds_joint_name(j);
    w->name_ptrs[j] = text(w->names[j]);
  }
  return std::unique_ptr<DdsBridge>(new DdsBridge(std::move(w)));
}

DdsBridge::DdsBridge(std::unique_ptr<Writers> w) : w_(std::move(w)) {
  thread_ = std::thread([this] { run(); });
  (void)pthread_setname_np(thread_.native_handle(), "c3-dds");
}

DdsBridge::~DdsBridge() {
  stop();
}

bool DdsBridge::post(DdsMessage m) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_ || queue_.size() >= kQueueCapacity) {
      ++counters_.dropped;
      return false;
    }
    queue_.push_back(std::move(m));
    ++counters_.posted;
  }
  cv_.notify_one();
  return true;
}

void DdsBridge::stop() noexcept {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) {
    thread_.join();
  }
  if (w_) {
    w_->participant.reset();  // deletes every writer and topic with it
  }
}

DdsBridgeCounters DdsBridge::counters() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counters_;
}

void DdsBridge::run() {
  for (;;) {
    DdsMessage m;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) {
        return;  // stopped, everything written
      }
      m = std::move(queue_.front());
      queue_.pop_front();
    }
    write(m);  // outside the lock: a reliable writer may wait for its readers
  }
}

namespace {

dds_return_t write_joints(dds_entity_t wr, const JointStateMsg& j, char** names, char* frame) {
  sensor_msgs_msg_dds__JointState_ m{};
  m.header.stamp = ros_time(j.stamp_ns);
  m.header.frame_id = frame;
  m.name = {kDdsJoints, kDdsJoints, names, false};
  // position and velocity are read only by dds_write; the C type has no const.
  auto* pos =
      const_cast<double*>(j.position.data());  // NOLINT(cppcoreguidelines-pro-type-const-cast)
  auto* vel =
      const_cast<double*>(j.velocity.data());  // NOLINT(cppcoreguidelines-pro-type-const-cast)
  m.position = {kDdsJoints, kDdsJoints, pos, false};
  const std::uint32_t nv = j.has_velocity ? kDdsJoints : 0;
  m.velocity = {nv, nv, vel, false};
  m.effort = {0, 0, nullptr, false};
  return dds_write(wr, &m);
}

dds_return_t write_tf(dds_entity_t wr, const TfMsg& tf) {
  std::vector<geometry_msgs_msg_dds__TransformStamped_> ts(tf.transforms.size());
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const TransformMsg& t = tf.transforms[i];
    ts[i].header.stamp = ros_time(tf.stamp_ns);
    ts[i].header.frame_id = text(t.parent);
    ts[i].child_frame_id = text(t.child);
    ts[i].transform.translation = {t.translation.x, t.translation.y, t.translation.z};
    ts[i].transform.rotation = ros_quat(t.rotation);
  }
  tf2_msgs_msg_dds__TFMessage_ m{};
  const auto n = static_cast<std::uint32_t>(ts.size());
  m.transforms = {n, n, ts.data(), false};
  return dds_write(wr, &m);
}

dds_return_t write_pose(dds_entity_t wr, const PoseMsg& p) {
  geometry_msgs_msg_dds__PoseStamped_ m{};
  m.header.stamp = ros_time(p.stamp_ns);
  m.header.frame_id = text(p.frame_id);
  m.pose.position = {p.position.x, p.position.y, p.position.z};
  m.pose.orientation = ros_quat(p.orientation);
  return dds_write(wr, &m);
}

dds_return_t write_diagnostics(dds_entity_t wr, const DiagnosticsMsg& d, char* frame) {
  std::vector<diagnostic_msgs_msg_dds__DiagnosticStatus_> st(d.status.size());
  std::vector<std::vector<diagnostic_msgs_msg_dds__KeyValue_>> kv(d.status.size());
  for (std::size_t i = 0; i < st.size(); ++i) {
    const DiagStatusMsg& s = d.status[i];
    for (const auto& [k, v] : s.values) {
      kv[i].push_back({text(k), text(v)});
    }
    st[i].level = static_cast<std::uint8_t>(s.level);
    st[i].name = text(s.name);
    st[i].message = text(s.message);
    st[i].hardware_id = text(s.hardware_id);
    const auto n = static_cast<std::uint32_t>(kv[i].size());
    st[i].values = {n, n, kv[i].data(), false};
  }
  diagnostic_msgs_msg_dds__DiagnosticArray_ m{};
  m.header.stamp = ros_time(d.stamp_ns);
  m.header.frame_id = frame;
  const auto n = static_cast<std::uint32_t>(st.size());
  m.status = {n, n, st.data(), false};
  return dds_write(wr, &m);
}

}  // namespace

void DdsBridge::write(const DdsMessage& m) {
  Writers& w = *w_;
  char* none = text(w.empty);
  dds_return_t rc = DDS_RETCODE_OK;
  if (const auto* j = std::get_if<JointStateMsg>(&m)) {
    rc = write_joints(j->commanded ? w.joint_commands.get() : w.joint_states.get(), *j,
                      w.name_ptrs.data(), none);
  } else if (const auto* t = std::get_if<TfMsg>(&m)) {
    rc = write_tf(w.tf.get(), *t);
  } else if (const auto* p = std::get_if<PoseMsg>(&m)) {
    rc = write_pose(w.targets[p->arm < 2 ? p->arm : 0].get(), *p);
  } else if (const auto* d = std::get_if<DiagnosticsMsg>(&m)) {
    rc = write_diagnostics(w.diagnostics.get(), *d, none);
  }
  std::lock_guard<std::mutex> lock(mu_);
  ++(rc == DDS_RETCODE_OK ? counters_.written : counters_.write_errors);
}

}  // namespace c3::comms
