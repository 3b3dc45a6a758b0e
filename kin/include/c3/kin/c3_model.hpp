// The Epson C3 arm as data: link dimensions, the DH structure, joint ranges, joint speed
// limits, the optional tool (flange -> TCP), and the one place where Epson's joint angles q
// map to the seed's Denavit-Hartenberg angles theta.
//
// Every public API of the controller speaks Epson q (what the Epson controller, manual and
// pendant show). DH theta exists only inside the kinematics.
//
// Sources: Epson ProSix C3 brochure (2011) for dimensions and ranges; the seed thesis
// Table 4.1 for speeds and Table 4.2 for the DH structure; ../shared/design/C3.md for the
// q <-> theta mapping and its uncertainty (J4/J6 signs). docs/kinematics.md explains how to
// correct the mapping from a real robot.
// Units: m, rad, rad/s. RT safety: plain data and pure functions, noexcept, no allocation.
// Errors: validate() names the bad key; the other functions take validated models.
#pragma once

#include <array>
#include <cstddef>
#include <numbers>

#include "c3/core/config.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

inline constexpr std::size_t kDof = kin::kJointsPerArm;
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

// One row of the standard (Siciliano / KDL::Frame::DH) Denavit-Hartenberg table:
// A_i = RotZ(theta_i) TransZ(d) TransX(a) RotX(alpha).
struct DhRow {
  double a;
  double alpha;
  double d;
};

// Seed Table 4.2: (a1, -pi/2, d1), (a2, 0, 0), (0, -pi/2, 0), (0, +pi/2, d4), (0, -pi/2, 0),
// (0, 0, d6). The closed-form IK depends on this structure; only the lengths are data.
constexpr std::array<DhRow, kDof> dh_table(const C3Dimensions& d) {
  constexpr double kHalfPi = std::numbers::pi / 2.0;
  return {DhRow{d.a1, -kHalfPi, d.d1}, DhRow{d.a2, 0.0, 0.0},     DhRow{0.0, -kHalfPi, 0.0},
          DhRow{0.0, +kHalfPi, d.d4},  DhRow{0.0, -kHalfPi, 0.0}, DhRow{0.0, 0.0, d.d6}};
}

// The q <-> theta mapping: theta_i = sign_i * q_i + offset_i. Correct it here, and only
// here, if a real robot disagrees (docs/kinematics.md explains how to measure it).
// C3.md: theta = (q1, -q2 - 90 deg, -q3, -q4, -q5, -q6).
struct JointMapping {
  JointArray sign{1.0, -1.0, -1.0, -1.0, -1.0, -1.0};
  JointArray offset{0.0, -std::numbers::pi / 2.0, 0.0, 0.0, 0.0, 0.0};
};

struct JointLimits {
  JointArray q_min;   // rad, Epson q
  JointArray q_max;   // rad, Epson q
  JointArray qd_max;  // rad/s, catalogue maximum operating speed (> 0)
};

struct ArmModel {
  C3Dimensions dim{};
  JointMapping mapping{};
  JointLimits limits{};
  Pose tool{};  // flange_from_tcp: the tool centre point in the flange (DH frame 6); identity
                // = no tool, TCP at the flange centre

  // Dimensions > 0 and finite; signs +-1; offsets finite; q_min < q_max; ranges no wider
  // than the IK's capacity assumes (J1/J2/J3/J5 <= 360 deg, J4 < 720, J6 <= 720); qd_max > 0;
  // tool rotation proper. Keys: "arm.dim.*", "arm.mapping.*", "arm.limits.*", "arm.tool".
  [[nodiscard]] ConfigError validate() const noexcept;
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

inline ArmModel c3_default_model() {
  return ArmModel{C3Dimensions{}, JointMapping{}, c3_default_limits(), Pose{}};
}

// theta (DH, seed Table 4.2) from Epson q.
JointArray dh_from_epson(const JointMapping& m, const JointArray& q) noexcept;
// Epson q from DH theta; not wrapped: the caller decides which 2*pi-equivalent it wants.
JointArray epson_from_dh(const JointMapping& m, const JointArray& theta) noexcept;

// True when every q_i is finite and within [q_min_i, q_max_i].
bool within_limits(const JointLimits& lim, const JointArray& q) noexcept;
// Bit i set when q_i is outside [q_min_i, q_max_i] or not finite.
std::uint8_t limit_violations(const JointLimits& lim, const JointArray& q) noexcept;

// Wraps an angle into (-pi, pi].
double wrap_pi(double a) noexcept;

}  // namespace c3::kin
