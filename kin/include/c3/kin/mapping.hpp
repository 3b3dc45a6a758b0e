// Hand-to-robot mapping (seed 3.4-3.5): one HandMapper per arm turns a tracked palm into a
// desired TCP pose and twist in that arm's base frame.
//
//   capture(hand, tcp_ref)      the clutch: remembers the hand (clamped into the interaction
//                               box) and the arm's current TCP pose; no jump on engage
//   map(hand)                   clamp the palm into the interaction box (seed 3.5), take its
//                               displacement from the reference, scale it per axis so that
//                               the interaction box spans the safe box (eq. 3.11-3.13), swap
//                               and sign the axes, mirror the lateral axis in mirror mode,
//                               add it to the reference and clamp into the safe box; the
//                               palm's rotation relative to its reference, mapped the same
//                               way, with the tool axis's tilt bounded by a cone
//                               (tilt_max), is applied to the reference orientation.
//
// Frames. Input: the tracker's device frame (Leap: +x right, +y up, +z toward the user,
// positions mm, velocities mm/s). The seed's manipulator frame M (eq. 3.11-3.13) is the
// robot's own view: x_M = the robot's right, y_M = the robot's forward, z_M = up:
//   x_M = kx * dx_L,   y_M = -ky * dz_L,   z_M = kz * dy_L,   k = safe extent / box extent
// i.e. the operator's right, forward (away from themselves) and up become the robot's. In
// the world frame (cell.hpp) x_M = -y_W, y_M = +x_W, z_M = +z_W, and the base frame of a
// ceiling-mounted arm is RotX(pi) from the world. Modes:
//   kDirect  right hand -> right arm, left -> left; as if the operator were the robot
//            (standing behind it, or watching from its viewpoint).
//   kMirror  the operator faces the robot, which acts as their mirror image: the right hand
//            drives the left arm (on the operator's right), and x_M is negated, so a hand
//            moving to the operator's right moves its arm to the operator's right too.
// A = base_from_device (a signed permutation; a reflection in mirror mode) is the one matrix
// both position and orientation go through. Velocities scale the same way, so the twist is
// the time derivative of the pose map (zero along an axis while that axis is clamped).
//
// Units: device mm, mm/s in HandInput; m, m/s, rad, rad/s out.
// RT safety: capture(), map(), reset() are noexcept and allocation-free.
// Errors: MapStatus; MapperConfig::validate() names the bad key; a failed call changes nothing.
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/core/result.hpp"
#include "c3/core/vec3.hpp"
#include "c3/kin/cell.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

enum class MapMode : std::uint8_t {
  kMirror = 0,  // operator faces the robot; right hand -> left arm; lateral axis mirrored
  kDirect = 1,  // right hand -> right arm; the operator's axes are the robot's
};
const char* to_string(MapMode m) noexcept;

// Which hand drives `arm` in `mode`.
kin::Hand hand_for_arm(MapMode mode, kin::Arm arm) noexcept;

// One hand sample in plain values (the rt IK task fills it from comms::HandSample).
struct HandInput {
  c3::Vec3 palm_position_mm{};           // device frame
  c3::Vec3 palm_velocity_mm_s{};         // device frame
  c3::Vec3 palm_normal{0.0, -1.0, 0.0};  // unit, out of the palm
  c3::Vec3 direction{0.0, 0.0, -1.0};    // unit, palm centre -> fingers
  std::int64_t timestamp_ns = 0;         // monotonic; used to estimate the angular velocity
};

struct MapperConfig {
  MapMode mode = MapMode::kMirror;
  // Per hand ([0] left, [1] right), device frame, mm. Default: the Leap's standard
  // interaction box, 240 x 240 x 160 mm centred 220 mm above the device.
  std::array<Box, kin::kHands> interaction_box_mm{
      Box{Vec3{-120.0, 100.0, -80.0}, Vec3{120.0, 340.0, 80.0}},
      Box{Vec3{-120.0, 100.0, -80.0}, Vec3{120.0, 340.0, 80.0}}};
  // Per arm ([0] left, [1] right), TCP position in that arm's base frame, m. Default
  // (derived, ADR 0090, docs/kinematics.md "Reach"): the box `c3-kin reach` grows around
  // default_teleop_home() in each arm's usable workspace (home orientation and the tilt
  // cone, off the singularities and range ends, clear of the zones, the cell box and the
  // other arm), 0.19..0.39 x -0.14..0.14 x 0.575..0.715 m, less 10 mm per face, on 5 mm:
  // 0.20..0.38 m in front of J1, +-0.13 m across, 0.585..0.705 m below the plate. The same
  // for both arms (mirror-symmetric in the world), 0.34 m apart at the default separation;
  // tests/kin/reach_test checks every point of it. With the default interaction box the
  // scale k is 1.08 across, 1.125 forward and 0.5 up (k = safe extent / interaction extent).
  std::array<Box, kin::kArms> safe_box{Box{Vec3{0.20, -0.13, 0.585}, Vec3{0.38, 0.13, 0.705}},
                                       Box{Vec3{0.20, -0.13, 0.585}, Vec3{0.38, 0.13, 0.705}}};
  bool orientation_enabled = true;  // false: keep the reference orientation
  double orientation_scale = 1.0;   // [0, 2]: gain on the relative rotation angle
  // The cone (rad, [0, pi]): the tool axis tilts at most this far from its direction at the
  // clutch's capture, whatever the palm does; rotation about the tool axis is kept. It keeps
  // J5 off its range ends and off the wrist singularity (J5 = 0) from the teleop home
  // (docs/kinematics.md).
  double tilt_max = 30.0 * params::kDeg;
  double max_sample_gap_s = 0.1;  // (0, 1]: longer gaps give zero angular velocity
  double max_angular_rate = 6.0;  // rad/s, > 0: estimated hand rates are clamped to this

  // The ranges of kMapperParams; then every box needs lo < hi on each axis, and the mode
  // (the app's mapping.mode key) must be one of MapMode.
  [[nodiscard]] ConfigError validate() const noexcept;
};

namespace detail {
// Corner `Hi` (false: lo) of box `B` of the member `Boxes` (interaction_box_mm or safe_box).
template <auto Boxes, std::size_t B, bool Hi>
constexpr params::Param<MapperConfig> box_corner(std::string_view key, std::string_view unit,
                                                 std::string_view doc) {
  return params::numbers_at<MapperConfig>(
      key, unit, params::any(), doc, 3,
      [](const MapperConfig& c, std::size_t i) {
        const Box& b = (c.*Boxes)[B];
        return (Hi ? b.hi : b.lo)[static_cast<Eigen::Index>(i)];
      },
      [](MapperConfig& c, std::size_t i, double v) {
        Box& b = (c.*Boxes)[B];
        (Hi ? b.hi : b.lo)[static_cast<Eigen::Index>(i)] = v;
      });
}
}  // namespace detail

// MapperConfig's parameters but mapping.mode (an enumeration the app binds by name).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kMapperParams{
    detail::box_corner<&MapperConfig::interaction_box_mm, 0, false>("mapping.interaction_box.left.lo_mm", "mm", "left hand's interaction box, lower corner (device frame)"),
    detail::box_corner<&MapperConfig::interaction_box_mm, 0, true>("mapping.interaction_box.left.hi_mm", "mm", "left hand's interaction box, upper corner (device frame)"),
    detail::box_corner<&MapperConfig::safe_box, 0, false>("mapping.safe_box.left.lo_m", "m", "left arm's safe box, lower corner (arm base frame)"),
    detail::box_corner<&MapperConfig::safe_box, 0, true>("mapping.safe_box.left.hi_m", "m", "left arm's safe box, upper corner (arm base frame)"),
    detail::box_corner<&MapperConfig::interaction_box_mm, 1, false>("mapping.interaction_box.right.lo_mm", "mm", "right hand's interaction box, lower corner (device frame)"),
    detail::box_corner<&MapperConfig::interaction_box_mm, 1, true>("mapping.interaction_box.right.hi_mm", "mm", "right hand's interaction box, upper corner (device frame)"),
    detail::box_corner<&MapperConfig::safe_box, 1, false>("mapping.safe_box.right.lo_m", "m", "right arm's safe box, lower corner (arm base frame)"),
    detail::box_corner<&MapperConfig::safe_box, 1, true>("mapping.safe_box.right.hi_m", "m", "right arm's safe box, upper corner (arm base frame)"),
    params::flag<&MapperConfig::orientation_enabled>("mapping.orientation_enabled", "follow the palm's orientation (false: keep the reference orientation)"),
    params::number<&MapperConfig::orientation_scale>("mapping.orientation_scale", "", params::closed(0.0, 2.0), "gain on the palm's relative rotation angle"),
    params::number<&MapperConfig::tilt_max>("mapping.tilt_max_deg", "deg", params::closed(0.0, 180.0), "cone: the tool axis tilts at most this far from its direction at the clutch's capture (rotation about it is kept)").scaled(params::kDeg),
    params::number<&MapperConfig::max_sample_gap_s>("mapping.max_sample_gap_ms", "ms", params::closed(1.0, 1000.0), "longer gaps give zero angular velocity").scaled(params::kMs),
    params::number<&MapperConfig::max_angular_rate>("mapping.max_angular_rate_rad_s", "rad/s", params::closed(0.01, 100.0), "estimated hand rotation rates are clamped to this"),
};
// clang-format on

enum class [[nodiscard]] MapStatus : std::uint8_t{
    kOk = 0,
    kInvalidInput,         // non-finite values, or a degenerate palm normal/direction
    kNoReference,          // map() before capture()
    kReferenceOutsideBox,  // capture(): the arm's TCP is not inside its safe box
};
const char* to_string(MapStatus s) noexcept;

struct MappedTarget {
  Pose pose{};                      // desired TCP pose in the arm base frame
  Vec6 twist = Vec6::Zero();        // desired TCP twist (v; w) in the base frame, m/s and rad/s
  std::uint8_t hand_clamped = 0;    // bit i: device axis i was clamped to the interaction box
  std::uint8_t target_clamped = 0;  // bit i: base axis i was clamped to the safe box
  bool tilt_limited = false;        // the cone bounded the orientation (tilt_max)
};

class HandMapper {
 public:
  // `config` must be valid. The mapper keeps copies; it references neither argument.
  HandMapper(const MapperConfig& config, const CellModel& cell, kin::Arm arm) noexcept;

  // Engage: reference hand sample and the arm's TCP pose (base frame) at this instant.
  [[nodiscard]] MapStatus capture(const HandInput& hand, const Pose& tcp_ref) noexcept;
  // Desired TCP pose and twist for a hand sample.
  [[nodiscard]] Result<MappedTarget, MapStatus> map(const HandInput& hand) noexcept;
  // Disengage: forget the reference.
  void reset() noexcept;

  [[nodiscard]] bool has_reference() const noexcept { return has_ref_; }
  [[nodiscard]] kin::Arm arm() const noexcept { return arm_; }
  [[nodiscard]] kin::Hand hand() const noexcept { return hand_; }
  // base_from_device axis map A (unitless signed permutation, det -1 in mirror mode).
  [[nodiscard]] const Mat3& axis_map() const noexcept { return axis_map_; }
  // Per device axis: safe extent / interaction extent (m per m).
  [[nodiscard]] const Vec3& scale() const noexcept { return k_; }
  // A * diag(scale) * 1e-3: base displacement (m) per device displacement (mm).

 private:
  Box box_mm_{};
  Box safe_{};
  Mat3 axis_map_ = Mat3::Identity();
  Mat3 gain_ = Mat3::Identity();
  Vec3 k_ = Vec3::Ones();
  MapperConfig cfg_{};
  kin::Arm arm_ = kin::Arm::kLeft;
  kin::Hand hand_ = kin::Hand::kLeft;

  bool has_ref_ = false;
  Vec3 hand_ref_mm_ = Vec3::Zero();
  Mat3 hand_rot_ref_ = Mat3::Identity();
  Pose tcp_ref_{};
  Vec3 tool_axis_dev_ = Vec3::UnitZ();  // the reference tool axis in device coordinates
  Mat3 prev_rel_ = Mat3::Identity();    // the previous target's rotation since the reference
  std::int64_t prev_t_ns_ = 0;
};

// A start pose for teleoperation: Epson zero with J5 at +90 deg, i.e. upper arm hanging
// down, forearm forward, flange pointing down (+z_B, toward the floor) at (0.350, 0, 0.635) m
// in the base frame, inside the default safe box; singularity measures 1, 1 and 0.58.
JointArray default_teleop_home() noexcept;

// The base_from_device axis map for (mode, arm) in a cell (exposed for tests and the CLI).
Mat3 base_from_device(MapMode mode, const Pose& world_from_base) noexcept;

}  // namespace c3::kin
