// Helpers shared by the kin tests: seeded random joints, pose errors, the KDL reference chain.
#pragma once

#include <cmath>
#include <random>

#include "c3/kin/kin.hpp"

#if C3_HAVE_KDL
#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#endif

namespace c3::kin::test {

// Uniform joints inside the model's ranges.
class JointSampler {
 public:
  explicit JointSampler(const ArmModel& m, std::uint64_t seed = 20261212) : m_(m), rng_(seed) {}
  JointArray operator()() {
    JointArray q{};
    for (std::size_t i = 0; i < kDof; ++i) {
      std::uniform_real_distribution<double> u(m_.limits.q_min[i], m_.limits.q_max[i]);
      q[i] = u(rng_);
    }
    return q;
  }
  double uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng_);
  }
  std::mt19937_64& rng() { return rng_; }

 private:
  ArmModel m_;
  std::mt19937_64 rng_;
};

// Position error (m) and rotation error (rad). The rotation error is ||Ra - Rb||_F / sqrt(2),
// which equals 2 sin(angle / 2) of Ra Rb^T (the angle to first order); both are scalar
// loops so that the 1e5 round trips stay fast in the ASan debug build.
inline double pos_err(const Pose& a, const Pose& b) {
  const double* x = a.t.data();
  const double* y = b.t.data();
  return std::sqrt((x[0] - y[0]) * (x[0] - y[0]) + (x[1] - y[1]) * (x[1] - y[1]) +
                   (x[2] - y[2]) * (x[2] - y[2]));
}
inline double rot_err(const Pose& a, const Pose& b) {
  const double* x = a.R.data();
  const double* y = b.R.data();
  double s = 0.0;
  for (int i = 0; i < 9; ++i) {
    s += (x[i] - y[i]) * (x[i] - y[i]);
  }
  return std::sqrt(0.5 * s);
}
inline double max_abs_diff(const JointArray& a, const JointArray& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < kDof; ++i) {
    m = std::max(m, std::abs(a[i] - b[i]));
  }
  return m;
}

inline Pose pose_of(const Vec3& t, const Vec3& euler_xyz) {
  return Pose{rotation_from_euler_xyz(euler_xyz), t};
}

#if C3_HAVE_KDL
// The seed's DH table as a KDL chain (KDL::Frame::DH on RotZ joints, C3.md), plus the tool
// as a fixed segment. KDL joint values are DH theta.
inline KDL::Chain kdl_chain(const ArmModel& m) {
  KDL::Chain chain;
  for (const DhRow& r : dh_table(m.dim)) {
    chain.addSegment(
        KDL::Segment(KDL::Joint(KDL::Joint::RotZ), KDL::Frame::DH(r.a, r.alpha, r.d, 0.0)));
  }
  const Mat3& R = m.tool.R;
  const KDL::Rotation kr(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1),
                         R(2, 2));
  chain.addSegment(
      KDL::Segment(KDL::Joint(KDL::Joint::None),
                   KDL::Frame(kr, KDL::Vector(m.tool.t.x(), m.tool.t.y(), m.tool.t.z()))));
  return chain;
}

inline KDL::JntArray kdl_joints(const ArmModel& m, const JointArray& q) {
  const JointArray th = dh_from_epson(m.mapping, q);
  KDL::JntArray j(kDof);
  for (std::size_t i = 0; i < kDof; ++i) {
    j(static_cast<unsigned>(i)) = th[i];
  }
  return j;
}

inline Pose from_kdl(const KDL::Frame& f) {
  Pose p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      p.R(r, c) = f.M(static_cast<unsigned>(r), static_cast<unsigned>(c));
    }
    p.t[r] = f.p(static_cast<unsigned>(r));
  }
  return p;
}
#endif

}  // namespace c3::kin::test
