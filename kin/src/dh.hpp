// Internal: the DH step shared by FK, Jacobian and IK (not a public header).
#pragma once

#include <cmath>
#include <cstddef>
#include <numbers>

#include "c3/kin/c3_model.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin::detail {

// cos/sin of a twist angle alpha, exact for the multiples of pi/2 the C3 table uses (so
// that structural zeros stay zeros), std::cos/sin otherwise.
struct TwistTrig {
  double c;
  double s;
};
inline TwistTrig twist_trig(double alpha) noexcept {
  constexpr double kHalfPi = std::numbers::pi / 2.0;
  if (alpha == 0.0) {
    return {1.0, 0.0};
  }
  if (alpha == kHalfPi) {
    return {0.0, 1.0};
  }
  if (alpha == -kHalfPi) {
    return {0.0, -1.0};
  }
  return {std::cos(alpha), std::sin(alpha)};
}

// pose <- pose * RotZ(theta) TransZ(d) TransX(a) RotX(alpha), with ct/st = cos/sin(theta).
// Scalar code on the column-major storage: the hot path of FK and IK, and fast in debug
// builds too (Eigen expressions at -O0 are ~30x slower).
inline void dh_step(Pose& pose, double ct, double st, const DhRow& r,
                    const TwistTrig& tw) noexcept {
  double* rot = pose.R.data();  // column j at rot + 3 j
  double* t = pose.t.data();
  for (std::size_t k = 0; k < 3; ++k) {
    const double c0 = rot[k];
    const double c1 = rot[3 + k];
    const double c2 = rot[6 + k];
    const double x = ct * c0 + st * c1;    // new x axis
    const double y0 = -st * c0 + ct * c1;  // y after RotZ
    t[k] += r.a * x + r.d * c2;
    rot[k] = x;
    rot[3 + k] = tw.c * y0 + tw.s * c2;
    rot[6 + k] = -tw.s * y0 + tw.c * c2;
  }
}

// a * b, and a * b^-1, in scalar code on the column-major storage (same reason as dh_step).
inline Pose compose(const Pose& a, const Pose& b) noexcept {
  Pose o;
  const double* ra = a.R.data();
  const double* rb = b.R.data();
  const double* bt = b.t.data();
  double* ro = o.R.data();
  for (std::size_t i = 0; i < 3; ++i) {
    for (std::size_t j = 0; j < 3; ++j) {
      ro[3 * j + i] = ra[i] * rb[3 * j] + ra[3 + i] * rb[3 * j + 1] + ra[6 + i] * rb[3 * j + 2];
    }
    o.t.data()[i] = ra[i] * bt[0] + ra[3 + i] * bt[1] + ra[6 + i] * bt[2] + a.t.data()[i];
  }
  return o;
}
inline Pose compose_inverse(const Pose& a, const Pose& b) noexcept {
  Pose o;  // R = Ra Rb^T, t = ta - R tb
  const double* ra = a.R.data();
  const double* rb = b.R.data();
  const double* bt = b.t.data();
  double* ro = o.R.data();
  for (std::size_t i = 0; i < 3; ++i) {
    for (std::size_t j = 0; j < 3; ++j) {
      ro[3 * j + i] = ra[i] * rb[j] + ra[3 + i] * rb[3 + j] + ra[6 + i] * rb[6 + j];
    }
  }
  for (std::size_t i = 0; i < 3; ++i) {
    o.t.data()[i] = a.t.data()[i] - (ro[i] * bt[0] + ro[3 + i] * bt[1] + ro[6 + i] * bt[2]);
  }
  return o;
}

}  // namespace c3::kin::detail
