// Internal: the DH step shared by FK, Jacobian and IK (not a public header).
#pragma once

#include <cmath>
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
  constexpr double h = std::numbers::pi / 2.0;
  if (alpha == 0.0) {
    return {1.0, 0.0};
  }
  if (alpha == h) {
    return {0.0, 1.0};
  }
  if (alpha == -h) {
    return {0.0, -1.0};
  }
  return {std::cos(alpha), std::sin(alpha)};
}

// T <- T * RotZ(theta) TransZ(d) TransX(a) RotX(alpha), with ct/st = cos/sin(theta).
// Scalar code on the column-major storage: the hot path of FK and IK, and fast in debug
// builds too (Eigen expressions at -O0 are ~30x slower).
inline void dh_step(Pose& T, double ct, double st, const DhRow& r, const TwistTrig& tw) noexcept {
  double* R = T.R.data();  // column j at R + 3 j
  double* t = T.t.data();
  for (int k = 0; k < 3; ++k) {
    const double c0 = R[k];
    const double c1 = R[3 + k];
    const double c2 = R[6 + k];
    const double x = ct * c0 + st * c1;    // new x axis
    const double y0 = -st * c0 + ct * c1;  // y after RotZ
    t[k] += r.a * x + r.d * c2;
    R[k] = x;
    R[3 + k] = tw.c * y0 + tw.s * c2;
    R[6 + k] = -tw.s * y0 + tw.c * c2;
  }
}

// a * b, and a * b^-1, in scalar code on the column-major storage (same reason as dh_step).
inline Pose compose(const Pose& a, const Pose& b) noexcept {
  Pose o;
  const double* A = a.R.data();
  const double* B = b.R.data();
  const double* bt = b.t.data();
  double* O = o.R.data();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      O[3 * j + i] = A[i] * B[3 * j] + A[3 + i] * B[3 * j + 1] + A[6 + i] * B[3 * j + 2];
    }
    o.t.data()[i] = A[i] * bt[0] + A[3 + i] * bt[1] + A[6 + i] * bt[2] + a.t.data()[i];
  }
  return o;
}
inline Pose compose_inverse(const Pose& a, const Pose& b) noexcept {
  Pose o;  // R = Ra Rb^T, t = ta - R tb
  const double* A = a.R.data();
  const double* B = b.R.data();
  const double* bt = b.t.data();
  double* O = o.R.data();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      O[3 * j + i] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
    }
  }
  for (int i = 0; i < 3; ++i) {
    o.t.data()[i] = a.t.data()[i] - (O[i] * bt[0] + O[3 + i] * bt[1] + O[6 + i] * bt[2]);
  }
  return o;
}

}  // namespace c3::kin::detail
