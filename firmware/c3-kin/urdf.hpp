// The dual-arm cell as a URDF robot description, and its numbers as a YAML file for xacro,
// both generated from the controller's own data (docs/urdf.md, ADR 0089):
//  - joint origins from kin's DH table and q <-> theta mapping (ArmModel), so a URDF joint
//    angle is Epson's q, the value on joint_states, and URDF FK is kin's FK;
//  - the arm mounts from kin's cell (kin::make_cell of the cell.* keys);
//  - position limits from the joint ranges, velocity limits from the supervisor's caps
//    (rt::derive_caps: velocity_fraction x catalogue speed), effort a placeholder;
//  - collision (and visual) geometry from the supervisor's capsules (rt::link_points and
//    safety.capsule_radius_m): URDF has no capsule, so each one is a cylinder and a sphere
//    at each end.
//
// Frames (one tree, root `world` = the cell frame of kin/cell.hpp):
//   world -> base_link (identity) -> <arm>_base_link (world_from_base: the ceiling mount)
//   -> <arm>_link_1 .. <arm>_link_6 through <arm>_joint_1 .. <arm>_joint_6
//   -> <arm>_flange (ROS-Industrial: x out of the flange) -> <arm>_tool0 (kin's flange: DH
//   frame 6, z out of the flange) -> <arm>_tcp (tool0 * ArmModel::tool).
// <arm>_link_i is DH frame i-1 turned by theta_i about its z: its origin is on joint i's
// axis, and it moves with joint i.
//
// Host code (not RT): allocates, returns strings. Units: m, rad, rad/s (SI), effort N m.
// Errors: the generators take a validated config (rt::ControllerConfig::validate(), as
// c3-teleop's finalize() leaves it) and have no failure mode of their own.
#pragma once

#include <array>
#include <cstddef>
#include <string>

#include "c3/kin/cell.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/types.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::urdf {

// The URDF's effort limit of every joint (N m): a placeholder, not a rating. The controller
// commands positions and never reads it; URDF requires the attribute.
inline constexpr double kPlaceholderEffortNm = 100.0;

// "left" / "right".
std::string arm_prefix(kin::Arm a);
// "<arm>_joint_<j + 1>" for j = 0..5 (the names on joint_states).
std::string joint_name(kin::Arm a, std::size_t j);
// "<arm>_base_link" for k = 0, "<arm>_link_<k>" for k = 1..6.
std::string link_name(kin::Arm a, std::size_t k);

// Origin of joint j (0..5) in its parent link: the previous DH row (none for j = 0), then
// RotZ(offset_j). Joint j turns about (0, 0, sign_j), so that its angle is Epson q_j.
kin::Pose joint_origin(const kin::ArmModel& m, std::size_t j);
// <arm>_link_6 -> <arm>_tool0: the last DH row.
kin::Pose tool0_origin(const kin::ArmModel& m);
// <arm>_link_6 -> <arm>_flange: tool0 turned so that x is tool0's z (ROS-Industrial).
kin::Pose flange_origin(const kin::ArmModel& m);

// URDF rpy (fixed axes X, then Y, then Z: R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation;
// at pitch = +-pi/2 the yaw is 0. Exact inverse of rotation_from_rpy up to rounding.
kin::Vec3 rpy_from_rotation(const kin::Mat3& r);
kin::Mat3 rotation_from_rpy(const kin::Vec3& rpy);

// One supervisor capsule, in the frame of the link that carries it.
struct LinkCapsule {
  std::size_t link = 0;  // link_name index: 0 = <arm>_base_link, 1..6 = <arm>_link_k
  kin::Vec3 a{};         // end points (m), link frame
  kin::Vec3 b{};
  double radius = 0.0;  // m
  const char* name = "";
};
// The supervisor's capsules (rt::CapsuleIndex order), each in its link's frame: the same
// for both arms (the points are the arm's; the mount is the cell's).
std::array<LinkCapsule, rt::kCapsuleCount> arm_capsules(const rt::ControllerConfig& c);

// The URDF (robot name "c3_cell").
std::string make_urdf(const rt::ControllerConfig& c);
// The same numbers as YAML (xacro: xacro.load_yaml), with a header naming the source.
std::string make_params_yaml(const rt::ControllerConfig& c);

}  // namespace c3::urdf
