// Forward kinematics of one C3 arm: flange, TCP, wrist centre, every DH link frame, and the
// key points the safety supervisor builds its collision capsules from.
//
// Input joints are Epson q (rad); poses are in the arm base frame B (cell.hpp) unless the
// function says world. The flange frame is DH frame 6 (z along J6, out of the flange).
// Units: m, rad. RT safety: noexcept, no allocation, no branches on data except trig.
// Errors: none; q is not range-checked here (FK of any finite q is well defined).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "c3/kin/c3_model.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

// DH frames 0..6 in the base frame: frame[0] = identity (base), frame[i] = A_1 ... A_i.
// Origins: frame[1] on the J2 axis (shoulder), frame[2] = frame[3] origin on the J3 axis
// (elbow), frame[4] = frame[5] origin at the wrist centre, frame[6] at the flange centre.
using LinkFrames = std::array<Pose, kDof + 1>;

// Key points along one arm's body, base to tool, for collision capsules. Consecutive points
// span the arm's rigid segments: capsule k runs from point k to point k+1 (6 segments):
//   kBase -> kColumnTop    J1 column (on the J1 axis, plate to J2 height)
//   kColumnTop -> kShoulder  shoulder offset a1 (horizontal, to the J2 axis)
//   kShoulder -> kElbow      upper arm a2 (J2 axis to J3 axis)
//   kElbow -> kWrist         forearm d4 (J3 axis to wrist centre)
//   kWrist -> kFlange        wrist d6 (wrist centre to flange)
//   kFlange -> kTcp          tool (zero length when the model has no tool)
// The points are on the joint axes; the supervisor adds the link radii.
enum class KeyPoint : std::uint8_t {
  kBase = 0,
  kColumnTop = 1,
  kShoulder = 2,
  kElbow = 3,
  kWrist = 4,
  kFlange = 5,
  kTcp = 6,
};
inline constexpr std::size_t kKeyPoints = 7;
inline constexpr std::size_t kArmSegments = kKeyPoints - 1;

struct ArmKinematics {
  LinkFrames frame{};                    // DH frames 0..6
  Pose tcp{};                            // frame[6] * model.tool
  std::array<Vec3, kKeyPoints> point{};  // indexed by KeyPoint

  const Vec3& at(KeyPoint k) const noexcept { return point[static_cast<std::size_t>(k)]; }
  const Pose& flange() const noexcept { return frame[kDof]; }
  const Vec3& wrist_centre() const noexcept { return frame[4].t; }
};

// Flange pose (DH frame 6) in the base frame.
Pose fk_flange(const ArmModel& m, const JointArray& q) noexcept;
// TCP pose in the base frame: fk_flange * m.tool.
Pose fk_tcp(const ArmModel& m, const JointArray& q) noexcept;
// Wrist centre (intersection of J4, J5, J6) in the base frame; depends on q1..q3 only.
Vec3 wrist_centre(const ArmModel& m, const JointArray& q) noexcept;

// Every frame and key point, in the base frame.
ArmKinematics fk_all(const ArmModel& m, const JointArray& q) noexcept;
// The same, transformed into the world frame by world_from_base (CellModel::base(arm)).
ArmKinematics fk_all_world(const ArmModel& m, const Pose& world_from_base,
                           const JointArray& q) noexcept;
// Transforms an ArmKinematics computed in the base frame into the world frame.
ArmKinematics to_world(const ArmKinematics& in_base, const Pose& world_from_base) noexcept;

}  // namespace c3::kin
