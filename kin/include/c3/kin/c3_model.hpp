// The Epson C3 arm as data: link dimensions, joint ranges, joint speed limits, and the one
// place where Epson's joint angles q map to the seed's Denavit-Hartenberg angles theta.
//
// Every public API of the controller speaks Epson q (what the Epson controller, manual and
// pendant show). DH theta exists only inside the kinematics.
//
// Sources: Epson ProSix C3 brochure (2011) for dimensions and ranges; the seed thesis
// Table 4.1 for speeds and Table 4.2 for the DH structure; ../shared/design/C3.md for the
// q <-> theta mapping and its uncertainty (J4/J6 signs).
// Units: m, rad, rad/s. RT safety: pure functions, noexcept, no allocation.
#pragma once

#include <array>
#include <cstddef>
#include <numbers>

#include "c3/core/config.hpp"

namespace c3::kin {

inline constexpr std::size_t kDof = cfg::kJointsPerArm;
static_assert(kDof == 6, "the closed-form IK is for a 6R arm");

using JointArray = std::array<double, kDof>;

constexpr double deg2rad(double deg) {
  return deg * std::numbers::pi / 180.0;
}
constexpr double rad2deg(double rad) {
  return rad * 180.0 / std::numbers::pi;
}

// Link dimensions of one arm (m); see C3.md for the sources of each.
struct C3Dimensions {
  double d1 = 0.320;  // base plate to J2 axis
  double a1 = 0.100;  // J1 axis to J2 axis, horizontal
  double a2 = 0.250;  // J2 axis to J3 axis (upper arm)
  double d4 = 0.250;  // J3 axis to wrist centre (forearm)
  double d6 = 0.065;  // wrist centre to flange
};

// The q <-> theta mapping: theta_i = sign_i * q_i + offset_i. Correct it here, and only
// here, if a real robot disagrees (docs/kinematics.md explains how to measure it).
struct JointMapping {
  JointArray sign{1.0, -1.0, -1.0, -1.0, -1.0, -1.0};
  JointArray offset{0.0, -std::numbers::pi / 2.0, 0.0, 0.0, 0.0, 0.0};
};

struct JointLimits {
  JointArray q_min;   // rad, Epson q
  JointArray q_max;   // rad, Epson q
  JointArray qd_max;  // rad/s, catalogue maximum operating speed
};

struct ArmModel {
  C3Dimensions dim{};
  JointMapping mapping{};
  JointLimits limits{};
};

// Epson brochure ranges (J1 +-170, not the seed's +-180) and Table 4.1 speeds.
constexpr JointLimits c3_default_limits() {
  return JointLimits{
      {deg2rad(-170.0), deg2rad(-160.0), deg2rad(-51.0), deg2rad(-200.0), deg2rad(-135.0),
       deg2rad(-360.0)},
      {deg2rad(170.0), deg2rad(65.0), deg2rad(225.0), deg2rad(200.0), deg2rad(135.0),
       deg2rad(360.0)},
      {deg2rad(450.0), deg2rad(450.0), deg2rad(514.0), deg2rad(553.0), deg2rad(553.0),
       deg2rad(720.0)},
  };
}

constexpr ArmModel c3_default_model() {
  return ArmModel{C3Dimensions{}, JointMapping{}, c3_default_limits()};
}

// theta (DH, seed Table 4.2) from Epson q.
JointArray dh_from_epson(const JointMapping& m, const JointArray& q) noexcept;
// Epson q from DH theta; not wrapped: the caller decides which 2*pi-equivalent it wants.
JointArray epson_from_dh(const JointMapping& m, const JointArray& theta) noexcept;

// True when every q_i is finite and within [q_min_i, q_max_i].
bool within_limits(const JointLimits& lim, const JointArray& q) noexcept;

}  // namespace c3::kin
