#include "dds_publish.hpp"

#include <time.h>

#include <Eigen/Geometry>
#include <string>

#include "c3/kin/fk.hpp"
#include "c3/kin/orientation.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::teleop {

namespace {

constexpr const char* kArmName[kin::kArms] = {"left", "right"};

std::int64_t clock_ns(clockid_t id) noexcept {
  timespec ts{};
  (void)clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::int64_t period_ns(double rate_hz) noexcept {
  return static_cast<std::int64_t>(1e9 / rate_hz);
}

comms::RosQuaternion quaternion(const kin::Mat3& r) {
  const Eigen::Quaterniond q(r);
  return {q.x(), q.y(), q.z(), q.w()};
}

comms::TransformMsg transform(std::string child, const kin::Pose& world_from) {
  return {"world",
          std::move(child),
          {world_from.t.x(), world_from.t.y(), world_from.t.z()},
          quaternion(world_from.R)};
}

// The next due time after `due` was taken at t_ns: the first point of the rate's grid after
// t_ns. The grid keeps its phase across missed ticks, so the streams of two rates that
// started on the same row stay on common stamps (every tf stamp is a joint_states stamp).
std::int64_t next_due(std::int64_t due, std::int64_t t_ns, std::int64_t period) noexcept {
  if (due <= 0) {
    return t_ns + period;  // the first row
  }
  return due + period * ((t_ns - due) / period + 1);
}

comms::DiagStatusMsg controller_status(const rt::ControllerStatus& st) {
  comms::DiagStatusMsg d;
  d.name = "c3/controller";
  d.hardware_id = "c3_cell";
  d.level = st.state == rt::State::kFault      ? comms::DiagLevel::kError
            : st.state == rt::State::kStopping ? comms::DiagLevel::kWarn
                                               : comms::DiagLevel::kOk;
  d.message = rt::to_string(st.state);
  if (st.state == rt::State::kFault) {
    d.message += std::string(": ") + rt::to_string(st.last_fault);
  }
  d.values = {{"state", rt::to_string(st.state)},
              {"tick", std::to_string(st.tick)},
              {"last_fault", rt::to_string(st.last_fault)},
              {"faults", std::to_string(st.faults_count)},
              {"min_distance_m", std::to_string(st.min_distance)},
              {"stop_requests", std::to_string(st.stop_requests)},
              {"commands_accepted", std::to_string(st.commands_accepted)},
              {"commands_refused", std::to_string(st.commands_refused)},
              {"slips", std::to_string(st.timing.slips)},
              {"wake_max_ns", std::to_string(st.timing.wake_max_ns)},
              {"exec_max_ns", std::to_string(st.timing.exec_max_ns)}};
  return d;
}

comms::DiagStatusMsg arm_status(const rt::ControllerStatus& st, std::size_t a) {
  comms::DiagStatusMsg d;
  d.name = std::string("c3/") + kArmName[a] + "_arm";
  d.hardware_id = std::string("c3_cell/") + kArmName[a];
  std::uint64_t interventions = 0;
  for (const std::uint64_t n : st.interventions[a]) {
    interventions += n;
  }
  d.level = st.power[a] == hal::PowerState::kFault ? comms::DiagLevel::kError
            : st.warnings[a] != 0                  ? comms::DiagLevel::kWarn
                                                   : comms::DiagLevel::kOk;
  d.message = rt::to_string(st.arm_activity[a]);
  d.values = {{"activity", rt::to_string(st.arm_activity[a])},
              {"power", hal::to_string(st.power[a])},
              {"servo", st.arm_servo[a] ? "true" : "false"},
              {"following", st.arm_following[a] ? "true" : "false"},
              {"homing", st.arm_homing[a] ? "true" : "false"},
              {"warnings", std::to_string(st.warnings[a])},
              {"interventions", std::to_string(interventions)}};
  if (st.grippers_enabled) {  // gripper.enabled: its command, who set it, and the jaws
    const rt::GripperView& g = st.grippers[a];
    d.values.push_back({"gripper", g.closed ? "closed" : "open"});
    d.values.push_back({"gripper_source", rt::to_string(g.source)});
    d.values.push_back({"gripper_closes", std::to_string(g.closes)});
    d.values.push_back({"gripper_opens", std::to_string(g.opens)});
    if (g.measured.present) {
      d.values.push_back({"gripper_closed_fraction", std::to_string(g.measured.closed_fraction)});
    }
  }
  return d;
}

// The safety inputs (safety_io.enabled): error while they stop the cell (e-stop, a
// discrepancy, a silent node), warn while a guard holds motion back, else ok.
comms::DiagStatusMsg safety_io_status(const rt::SafetyIoView& io) {
  comms::DiagStatusMsg d;
  d.name = "c3/safety_io";
  d.hardware_id = "c3_cell/safety_io";
  const bool stopping = io.lost || io.estop || io.discrepancy;
  d.level = stopping               ? comms::DiagLevel::kError
            : !io.permits_motion() ? comms::DiagLevel::kWarn
                                   : comms::DiagLevel::kOk;
  d.message = io.lost           ? "node lost"
              : io.discrepancy  ? "e-stop channels disagree"
              : io.estop        ? "e-stop pressed"
              : !io.door_closed ? "door open"
              : !io.enabled     ? "enabling switch released"
                                : "ok";
  auto flag = [](bool b) { return std::string(b ? "true" : "false"); };
  d.values = {{"node", io.lost ? "lost" : "ok"}, {"inputs", std::to_string(io.inputs)},
              {"estop", flag(io.estop)},         {"discrepancy", flag(io.discrepancy)},
              {"enabled", flag(io.enabled)},     {"door_closed", flag(io.door_closed)}};
  return d;
}

comms::DiagStatusMsg input_status(const comms::SourceStatus& in) {
  comms::DiagStatusMsg d;
  d.name = "c3/input";
  d.hardware_id = in.spec;
  d.level =
      in.state == comms::SourceState::kFailed ? comms::DiagLevel::kError
      : in.state == comms::SourceState::kStreaming || in.state == comms::SourceState::kFinished
          ? comms::DiagLevel::kOk
          : comms::DiagLevel::kWarn;
  d.message = comms::to_string(in.state);
  d.values = {{"published", std::to_string(in.published)},
              {"frames_accepted", std::to_string(in.validation.frames_accepted)},
              {"frames_rejected", std::to_string(in.validation.frames_rejected)},
              {"rate_hz", std::to_string(in.validation.rate_hz)}};
  return d;
}

}  // namespace

DdsStatePublisher::DdsStatePublisher(const TeleopConfig& cfg, comms::DdsBridge& bridge)
    : bridge_(bridge),
      cell_(kin::make_cell(cfg.controller.ik.cell, cfg.controller.safety.model)),
      joint_period_ns_(period_ns(cfg.dds.joint_states_rate_hz)),
      tf_period_ns_(period_ns(cfg.dds.tf_rate_hz)),
      diag_period_ns_(period_ns(cfg.dds.diagnostics_rate_hz)),
      realtime_offset_ns_(clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC)) {}

rt::LoggerTap DdsStatePublisher::tap() noexcept {
  return {this, &DdsStatePublisher::on_rt, &DdsStatePublisher::on_ik, nullptr};
}

void DdsStatePublisher::on_rt(void* ctx, const rt::RtTelemetry& row) {
  auto* self = static_cast<DdsStatePublisher*>(ctx);
  if (row.t_ns >= self->next_joint_ns_) {
    self->post_joints(row);
    self->next_joint_ns_ = next_due(self->next_joint_ns_, row.t_ns, self->joint_period_ns_);
  }
  if (row.t_ns >= self->next_tf_ns_) {
    self->post_tf(row);
    self->next_tf_ns_ = next_due(self->next_tf_ns_, row.t_ns, self->tf_period_ns_);
  }
}

void DdsStatePublisher::post_joints(const rt::RtTelemetry& row) {
  comms::JointStateMsg measured;
  measured.stamp_ns = stamp(row.t_ns);
  comms::JointStateMsg commanded = measured;
  commanded.commanded = true;
  commanded.has_velocity = true;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const std::size_t k = a * kin::kJointsPerArm + j;
      measured.position[k] = row.q_act[a][j];
      commanded.position[k] = row.q_cmd[a][j];
      commanded.velocity[k] = row.qd_cmd[a][j];
    }
  }
  (void)bridge_.post(measured);
  (void)bridge_.post(commanded);
}

void DdsStatePublisher::post_tf(const rt::RtTelemetry& row) {
  comms::TfMsg tf;
  tf.stamp_ns = stamp(row.t_ns);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const auto arm = static_cast<kin::Arm>(a);
    kin::JointArray q{};
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      q[j] = row.q_act[a][j];
    }
    const kin::Pose& base = cell_.base(arm);
    tf.transforms.push_back(transform(std::string(kArmName[a]) + "_tool0_measured",
                                      base * kin::fk_flange(cell_.model(arm), q)));
    if (target_valid_[a]) {
      tf.transforms.push_back(
          transform(std::string(kArmName[a]) + "_hand_target", base * target_[a]));
    }
  }
  (void)bridge_.post(std::move(tf));
}

void DdsStatePublisher::on_ik(void* ctx, const rt::IkTelemetry& row) {
  auto* self = static_cast<DdsStatePublisher*>(ctx);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    self->target_valid_[a] = row.valid[a];
    if (!row.valid[a]) {
      continue;
    }
    const kin::Vec3 p(row.pos_des[a][0], row.pos_des[a][1], row.pos_des[a][2]);
    const kin::Vec3 rpy(row.rpy_des[a][0], row.rpy_des[a][1], row.rpy_des[a][2]);
    self->target_[a] = kin::Pose::from(kin::rotation_from_euler_xyz(rpy), p);
    comms::PoseMsg m;
    m.arm = a;
    m.stamp_ns = self->stamp(row.frame_time_ns);
    m.frame_id = std::string(kArmName[a]) + "_base_link";
    m.position = {p.x(), p.y(), p.z()};
    m.orientation = quaternion(self->target_[a].R);
    (void)self->bridge_.post(std::move(m));
  }
}

void DdsStatePublisher::on_status(const rt::ControllerStatus& st, const comms::SourceStatus& input,
                                  std::int64_t now_monotonic_ns) {
  const bool changed = !have_state_ || st.state != last_state_;
  if (!changed && now_monotonic_ns < next_diag_ns_) {
    return;
  }
  have_state_ = true;
  last_state_ = st.state;
  next_diag_ns_ = now_monotonic_ns + diag_period_ns_;
  comms::DiagnosticsMsg d;
  d.stamp_ns = stamp(now_monotonic_ns);
  d.status.push_back(controller_status(st));
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    d.status.push_back(arm_status(st, a));
  }
  if (st.io.monitored) {
    d.status.push_back(safety_io_status(st.io));
  }
  d.status.push_back(input_status(input));
  const comms::DdsBridgeCounters c = bridge_.counters();
  comms::DiagStatusMsg b;
  b.name = "c3/dds";
  b.hardware_id = "c3_cell";
  b.level = c.dropped != 0 || c.write_errors != 0 ? comms::DiagLevel::kWarn : comms::DiagLevel::kOk;
  b.message = c.dropped != 0 ? "messages dropped (queue full)" : "ok";
  b.values = {{"posted", std::to_string(c.posted)},
              {"written", std::to_string(c.written)},
              {"dropped", std::to_string(c.dropped)},
              {"write_errors", std::to_string(c.write_errors)}};
  d.status.push_back(std::move(b));
  (void)bridge_.post(std::move(d));
}

}  // namespace c3::teleop
