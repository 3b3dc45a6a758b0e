// The 6x6 geometric Jacobian of one C3 arm and its three normalised singularity measures.
//
// jacobian(m, q) maps Epson joint rates qd (rad/s) to the TCP twist in the base frame:
// (v; w) = J qd, v the linear velocity of the TCP (m/s), w the angular velocity (rad/s).
// Columns are for Epson q, i.e. the DH columns times JointMapping::sign.
//
// Singularities (C3.md, verified in tests/kin against |det J|):
//   |det J| = a2 * d4 * |cos q3| * r_wc * |sin q5|
// with r_wc the distance of the wrist centre from the J1 axis. Hence three measures in
// [0, 1], each 0 exactly on its singularity:
//   wrist    = |sin q5|                     (J4 and J6 aligned; Epson's zero pose is on it)
//   elbow    = |cos q3|                     (arm stretched, q3 = +90 deg)
//   shoulder = min(1, r_wc / (a1 + a2 + d4))  (wrist centre on the J1 axis)
// and |det J| = a2 * d4 * (a1 + a2 + d4) * wrist * elbow * shoulder while r_wc <= reach.
// Units: m, rad. RT safety: noexcept, no allocation. Errors: none.
#pragma once

#include "c3/kin/c3_model.hpp"
#include "c3/kin/fk.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

// Geometric Jacobian at the TCP (the flange when the model has no tool), base frame.
Mat6 jacobian(const ArmModel& m, const JointArray& q) noexcept;
// Same, from an ArmKinematics already computed for q (saves the FK).
Mat6 jacobian(const ArmModel& m, const ArmKinematics& k) noexcept;

struct SingularityMeasures {
  double wrist = 0.0;     // |sin q5|
  double elbow = 0.0;     // |cos q3|
  double shoulder = 0.0;  // r_wc / (a1 + a2 + d4), clamped to 1
  double r_wc = 0.0;      // m, wrist-centre distance from the J1 axis (unnormalised)

  double min() const noexcept;
  // |det J| reconstructed from the factors (m^2 * m): a2 * d4 * |cos q3| * r_wc * |sin q5|.
  double det_abs(const C3Dimensions& d) const noexcept;
};

SingularityMeasures singularity_measures(const ArmModel& m, const JointArray& q) noexcept;

}  // namespace c3::kin
