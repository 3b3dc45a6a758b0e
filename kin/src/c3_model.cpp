#include "c3/kin/c3_model.hpp"

#include <cmath>

#include "c3/kin/robot.hpp"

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
    q[i] = (theta[i] - m.offset[i]) * m.sign[i];  // sign is +-1, so 1/sign == sign
  }
  return q;
}

bool within_limits(const JointLimits& lim, const JointArray& q) noexcept {
  return limit_violations(lim, q) == 0;
}

std::uint8_t limit_violations(const JointLimits& lim, const JointArray& q) noexcept {
  unsigned mask = 0;
  for (std::size_t i = 0; i < kDof; ++i) {
    // Written so that NaN fails the test.
    if (!(std::isfinite(q[i]) && q[i] >= lim.q_min[i] && q[i] <= lim.q_max[i])) {
      mask |= 1U << i;
    }
  }
  return static_cast<std::uint8_t>(mask);
}

double wrap_pi(double a) noexcept {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  double r = std::remainder(a, kTwoPi);  // [-pi, pi]
  if (r <= -std::numbers::pi) {
    r += kTwoPi;
  }
  return r;
}

namespace {
bool positive_finite(double v) {
  return std::isfinite(v) && v > 0.0;
}
}  // namespace

ConfigError ArmModel::validate() const noexcept {
  if (!positive_finite(dim.d1)) {
    return ConfigError::bad("arm.dim.d1", "must be finite and > 0");
  }
  if (!positive_finite(dim.a1)) {
    return ConfigError::bad("arm.dim.a1", "must be finite and > 0");
  }
  if (!positive_finite(dim.a2)) {
    return ConfigError::bad("arm.dim.a2", "must be finite and > 0");
  }
  if (!positive_finite(dim.d4)) {
    return ConfigError::bad("arm.dim.d4", "must be finite and > 0");
  }
  if (!positive_finite(dim.d6)) {
    return ConfigError::bad("arm.dim.d6", "must be finite and > 0");
  }
  for (std::size_t i = 0; i < kDof; ++i) {
    if (mapping.sign[i] != 1.0 && mapping.sign[i] != -1.0) {
      return ConfigError::bad("arm.mapping.sign", "every sign must be +1 or -1");
    }
    if (!std::isfinite(mapping.offset[i])) {
      return ConfigError::bad("arm.mapping.offset", "every offset must be finite");
    }
    if (!std::isfinite(limits.q_min[i]) || !std::isfinite(limits.q_max[i]) ||
        !(limits.q_min[i] < limits.q_max[i])) {
      return ConfigError::bad("arm.limits.q_min", "need finite q_min < q_max for every joint");
    }
    if (!positive_finite(limits.qd_max[i])) {
      return ConfigError::bad("arm.limits.qd_max", "every speed limit must be finite and > 0");
    }
    // The IK enumerates one value of J1, J2, J3, J5, at most 2 of J4 and 3 of J6: that is
    // what sizes kin::kMaxIkCandidates (8 x 2 x 3).
    constexpr double kTwoPi = 2.0 * std::numbers::pi;
    const double span = limits.q_max[i] - limits.q_min[i];
    const double max_span = i == 3 ? 2.0 * kTwoPi - 1e-9 : (i == 5 ? 2.0 * kTwoPi : kTwoPi);
    if (span > max_span) {
      return ConfigError::bad("arm.limits.q_max",
                              "range too wide: J1/J2/J3/J5 <= 360 deg, J4 < 720, J6 <= 720");
    }
  }
  if (!is_rotation(tool.R, 1e-9) || !tool.t.allFinite()) {
    return ConfigError::bad("arm.tool", "rotation must be proper orthonormal, offset finite");
  }
  return ConfigError::none();
}

}  // namespace c3::kin
