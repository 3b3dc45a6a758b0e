// The robot kin models: two 6-axis Epson C3 arms, driven by two hands. Sizes that size
// static storage everywhere (joint arrays, per-arm tables), owned here with the kinematics.
//
// Units: counts unless the name says otherwise. RT safety: constants only; safe anywhere.
#pragma once

#include <cstddef>
#include <cstdint>

namespace c3::kin {

// --- Robot ---------------------------------------------------------------------------
inline constexpr std::size_t kArms = 2;          // index 0 = left arm, 1 = right arm
inline constexpr std::size_t kJointsPerArm = 6;  // Epson C3: 6R, spherical wrist
inline constexpr std::size_t kJoints = kArms * kJointsPerArm;
inline constexpr std::size_t kHands = 2;  // index 0 = left hand, 1 = right hand

enum class Arm : std::uint8_t { kLeft = 0, kRight = 1 };
enum class Hand : std::uint8_t { kLeft = 0, kRight = 1 };

constexpr std::size_t index(Arm a) {
  return static_cast<std::size_t>(a);
}
constexpr std::size_t index(Hand h) {
  return static_cast<std::size_t>(h);
}
constexpr std::size_t joint_index(Arm a, std::size_t j) {
  return index(a) * kJointsPerArm + j;
}

// --- Kinematics ----------------------------------------------------------------------
// 8 IK branches x (J4: 2 equivalents within +-200 deg) x (J6: 3 within +-360 deg).
inline constexpr std::size_t kMaxIkCandidates = 48;

}  // namespace c3::kin
