#include "c3/kin/c3_model.hpp"

#include <cmath>

namespace c3::kin {

JointArray dh_from_epson(const JointMapping& m, const JointArray& q) noexcept {
  JointArray theta{};
  for (std::size_t i = 0; i < kDof; ++i) {
    theta[i] = m.sign[i] * q[i] + m.offset[i];
  }
  return theta;
}

JointArray epson_from_dh(const JointMapping& m, const JointArray& theta) noexcept {
  JointArray q{};
  for (std::size_t i = 0; i < kDof; ++i) {
    q[i] = (theta[i] - m.offset[i]) / m.sign[i];  // sign is +-1
  }
  return q;
}

bool within_limits(const JointLimits& lim, const JointArray& q) noexcept {
  for (std::size_t i = 0; i < kDof; ++i) {
    if (!std::isfinite(q[i]) || q[i] < lim.q_min[i] || q[i] > lim.q_max[i]) {
      return false;
    }
  }
  return true;
}

}  // namespace c3::kin
