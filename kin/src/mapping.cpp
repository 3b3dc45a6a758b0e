#include "c3/kin/mapping.hpp"

#include <cmath>

#include "c3/kin/orientation.hpp"
#include "c3/kin/robot.hpp"

namespace c3::kin {

namespace {

Vec3 vec(const c3::Vec3& a) noexcept {
  return Vec3{a[0], a[1], a[2]};
}

bool finite(const HandInput& h) noexcept {
  for (std::size_t i = 0; i < 3; ++i) {
    if (!std::isfinite(h.palm_position_mm[i]) || !std::isfinite(h.palm_velocity_mm_s[i]) ||
        !std::isfinite(h.palm_normal[i]) || !std::isfinite(h.direction[i])) {
      return false;
    }
  }
  return true;
}

bool valid_box(const Box& b) noexcept {
  return b.lo.allFinite() && b.hi.allFinite() && (b.lo.array() < b.hi.array()).all();
}

// The seed's manipulator frame M from the device frame L (eq. 3.11-3.13 without the
// scale): x_M = x_L, y_M = -z_L, z_M = y_L.
Mat3 m_from_device() noexcept {
  Mat3 p;
  p << 1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0;
  return p;
}

// World from M: x_M = robot's right = -y_W, y_M = robot's forward = +x_W, z_M = up = +z_W.
Mat3 world_from_m() noexcept {
  Mat3 r;
  r << 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  return r;
}

void zero_masked(Vec3& v, std::uint8_t mask) noexcept {
  for (int i = 0; i < 3; ++i) {
    if ((mask & (1U << static_cast<unsigned>(i))) != 0U) {
      v[i] = 0.0;
    }
  }
}

}  // namespace

const char* to_string(MapMode m) noexcept {
  switch (m) {
    case MapMode::kMirror: return "mirror";
    case MapMode::kDirect: return "direct";
  }
  return "?";
}

const char* to_string(MapStatus s) noexcept {
  switch (s) {
    case MapStatus::kOk: return "ok";
    case MapStatus::kInvalidInput: return "invalid hand sample";
    case MapStatus::kNoReference: return "no reference captured";
    case MapStatus::kReferenceOutsideBox: return "arm TCP outside its safe box at capture";
  }
  return "?";
}

JointArray default_teleop_home() noexcept {
  return JointArray{0.0, 0.0, 0.0, 0.0, deg2rad(90.0), 0.0};
}

kin::Hand hand_for_arm(MapMode mode, kin::Arm arm) noexcept {
  const bool left_arm = arm == kin::Arm::kLeft;
  if (mode == MapMode::kMirror) {
    return left_arm ? kin::Hand::kRight : kin::Hand::kLeft;
  }
  return left_arm ? kin::Hand::kLeft : kin::Hand::kRight;
}

Mat3 base_from_device(MapMode mode, const Pose& world_from_base) noexcept {
  Mat3 s = Mat3::Identity();
  if (mode == MapMode::kMirror) {
    s(0, 0) = -1.0;  // the lateral axis of M
  }
  return world_from_base.R.transpose() * world_from_m() * s * m_from_device();
}

ConfigError MapperConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kMapperParams, *this); !e.ok()) {
    return e;
  }
  if (mode != MapMode::kMirror && mode != MapMode::kDirect) {
    return ConfigError::bad("mapping.mode", "must be mirror or direct");
  }
  // The lower corner's key names the box (its upper corner's key is the next entry).
  constexpr std::array<std::string_view, 4> kBoxKeys{
      params::key(kMapperParams, "mapping.interaction_box.left.lo_mm"),
      params::key(kMapperParams, "mapping.safe_box.left.lo_m"),
      params::key(kMapperParams, "mapping.interaction_box.right.lo_mm"),
      params::key(kMapperParams, "mapping.safe_box.right.lo_m")};
  const std::array<const Box*, 4> boxes{
      &interaction_box_mm[kin::index(kin::Hand::kLeft)], &safe_box[kin::index(kin::Arm::kLeft)],
      &interaction_box_mm[kin::index(kin::Hand::kRight)], &safe_box[kin::index(kin::Arm::kRight)]};
  for (std::size_t b = 0; b < boxes.size(); ++b) {
    if (!valid_box(*boxes[b])) {
      return ConfigError::bad(
          kBoxKeys[b],
          "the lower corner must be below the upper corner (its hi key) on every axis");
    }
  }
  return ConfigError::none();
}

HandMapper::HandMapper(const MapperConfig& config, const CellModel& cell, kin::Arm arm) noexcept
    : cfg_(config), arm_(arm), hand_(hand_for_arm(config.mode, arm)) {
  box_mm_ = cfg_.interaction_box_mm[kin::index(hand_)];
  safe_ = cfg_.safe_box[kin::index(arm_)];
  axis_map_ = base_from_device(cfg_.mode, cell.base(arm_));
  // Eq. 3.11-3.13: device axis j spans the safe box along the base axis it maps onto.
  const Vec3 box_m = box_mm_.size() * 1e-3;
  const Vec3 safe = safe_.size();
  for (int j = 0; j < 3; ++j) {
    Eigen::Index i = 0;
    axis_map_.col(j).cwiseAbs().maxCoeff(&i);
    k_[j] = safe[i] / box_m[j];
  }
  gain_ = axis_map_ * k_.asDiagonal() * 1e-3;
}

void HandMapper::reset() noexcept {
  has_ref_ = false;
}

MapStatus HandMapper::capture(const HandInput& hand, const Pose& tcp_ref) noexcept {
  if (!finite(hand) || !tcp_ref.t.allFinite() || !is_rotation(tcp_ref.R)) {
    return MapStatus::kInvalidInput;
  }
  const auto r = hand_rotation(vec(hand.palm_normal), vec(hand.direction));
  if (!r.ok()) {
    return MapStatus::kInvalidInput;
  }
  constexpr double kTol = 1e-9;  // m: a TCP on the box surface is inside
  if (!Box{safe_.lo.array() - kTol, safe_.hi.array() + kTol}.contains(tcp_ref.t)) {
    return MapStatus::kReferenceOutsideBox;
  }
  Vec3 h = vec(hand.palm_position_mm);
  // Whether it was outside does not matter here: the clamped point is the reference, as
  // map() clamps every later sample the same way.
  (void)box_mm_.clamp(h);
  hand_ref_mm_ = h;
  hand_rot_ref_ = r.value();
  tcp_ref_ = tcp_ref;
  // The tool axis at the reference, in device coordinates: the cone bounds its tilt.
  tool_axis_dev_ = axis_map_.transpose() * tcp_ref.R.col(2);
  prev_rel_ = Mat3::Identity();
  prev_t_ns_ = hand.timestamp_ns;
  has_ref_ = true;
  return MapStatus::kOk;
}

Result<MappedTarget, MapStatus> HandMapper::map(const HandInput& hand) noexcept {
  if (!has_ref_) {
    return MapStatus::kNoReference;
  }
  if (!finite(hand)) {
    return MapStatus::kInvalidInput;
  }
  const auto r = hand_rotation(vec(hand.palm_normal), vec(hand.direction));
  if (!r.ok()) {
    return MapStatus::kInvalidInput;
  }
  const Mat3& rot_now = r.value();

  MappedTarget out;
  Vec3 h = vec(hand.palm_position_mm);
  out.hand_clamped = box_mm_.clamp(h);
  Vec3 p = tcp_ref_.t + gain_ * (h - hand_ref_mm_);
  out.target_clamped = safe_.clamp(p);
  out.pose.t = p;

  // The palm's rotation since the reference, scaled, with the tool axis's tilt bounded by
  // the cone (mapping.tilt_max_deg): the wrist gives up orientation, never position.
  const double s = cfg_.orientation_enabled ? cfg_.orientation_scale : 0.0;
  Mat3 rel = Mat3::Identity();
  if (s != 0.0) {
    const TiltLimit lim = limit_tilt(scale_rotation(relative_rotation(rot_now, hand_rot_ref_), s),
                                     tool_axis_dev_, cfg_.tilt_max);
    rel = lim.rot;
    out.tilt_limited = lim.limited;
  }
  out.pose.R = rotation_in(axis_map_, rel) * tcp_ref_.R;

  // Linear: the derivative of the position map; nothing moves along a clamped axis.
  Vec3 v_dev = vec(hand.palm_velocity_mm_s);
  zero_masked(v_dev, out.hand_clamped);
  Vec3 v = gain_ * v_dev;
  zero_masked(v, out.target_clamped);
  // Angular: the tracker gives none; difference consecutive target orientations (after
  // the scale and the cone, so the twist is the derivative of the pose map).
  Vec3 w = Vec3::Zero();
  const double dt = static_cast<double>(hand.timestamp_ns - prev_t_ns_) * 1e-9;
  if (s != 0.0 && dt > 0.0 && dt <= cfg_.max_sample_gap_s) {
    Vec3 w_dev = rotation_log(rel * prev_rel_.transpose()) / dt;
    const double n = w_dev.norm();
    if (n > cfg_.max_angular_rate) {
      w_dev *= cfg_.max_angular_rate / n;
    }
    w = angular_velocity_in(axis_map_, w_dev);
  }
  out.twist.head<3>() = v;
  out.twist.tail<3>() = w;
  prev_rel_ = rel;
  prev_t_ns_ = hand.timestamp_ns;
  return out;
}

}  // namespace c3::kin
