#include "c3/kin/jacobian.hpp"

#include <algorithm>
#include <cmath>

namespace c3::kin {

Mat6 jacobian(const ArmModel& m, const ArmKinematics& k) noexcept {
  Mat6 jac;
  const Vec3& p = k.tcp.t;
  for (std::size_t i = 0; i < kDof; ++i) {
    // Joint i+1 turns about z of DH frame i, through its origin.
    const Vec3 z = k.frame[i].R.col(2);
    const Vec3 v = z.cross(p - k.frame[i].t);
    const double s = m.mapping.sign[i];  // d theta / d q
    const auto c = static_cast<Eigen::Index>(i);
    jac.block<3, 1>(0, c) = s * v;
    jac.block<3, 1>(3, c) = s * z;
  }
  return jac;
}

Mat6 jacobian(const ArmModel& m, const JointArray& q) noexcept {
  return jacobian(m, fk_all(m, q));
}

double SingularityMeasures::min() const noexcept {
  return std::min({wrist, elbow, shoulder});
}

double SingularityMeasures::det_abs(const C3Dimensions& d) const noexcept {
  return d.a2 * d.d4 * elbow * r_wc * wrist;
}

SingularityMeasures singularity_measures(const ArmModel& m, const JointArray& q) noexcept {
  // Evaluated on the DH angles so that a corrected mapping stays consistent:
  // |sin q5| = |sin theta5| and |cos q3| = |cos theta3| for the default mapping, and the
  // factorisation of det J is in theta.
  const JointArray th = dh_from_epson(m.mapping, q);
  const double c2 = std::cos(th[1]);
  const double s23 = std::sin(th[1] + th[2]);
  const double x1 = m.dim.a2 * c2 - m.dim.d4 * s23;  // wrist centre along x1 from the J2 axis
  SingularityMeasures s;
  s.r_wc = std::abs(m.dim.a1 + x1);
  s.wrist = std::abs(std::sin(th[4]));
  s.elbow = std::abs(std::cos(th[2]));
  const double reach = m.dim.a1 + m.dim.a2 + m.dim.d4;
  s.shoulder = std::min(1.0, s.r_wc / reach);
  return s;
}

}  // namespace c3::kin
