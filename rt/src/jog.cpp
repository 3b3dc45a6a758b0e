#include "c3/rt/jog.hpp"

#include <algorithm>
#include <cmath>

#include "c3/kin/fk.hpp"
#include "c3/kin/jacobian.hpp"

namespace c3::rt {

const char* to_string(JogFrame f) noexcept {
  switch (f) {
    case JogFrame::kJoint: return "joint";
    case JogFrame::kBase: return "base";
    case JogFrame::kTool: return "tool";
  }
  return "unknown";
}

bool valid(const JogRequest& r) noexcept {
  if (r.arm >= kin::kArms || static_cast<std::uint8_t>(r.frame) > 2) {
    return false;
  }
  return std::all_of(r.axis.begin(), r.axis.end(),
                     [](double x) { return std::isfinite(x) && std::abs(x) <= 1.0; });
}

JogLimits jog_limits(const JogConfig& c, const JointCaps& caps,
                     const kin::JointLimits& limits) noexcept {
  JogLimits l;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    l.v[j] = std::min(c.joint_speed_fraction * limits.qd_max[j], caps.v_max[j]);
    l.a[j] = c.accel_fraction * caps.a_max[j];
  }
  l.tcp_speed = std::min(c.tcp_speed, kReducedSpeedMS);
  l.angular_speed = c.angular_speed;
  return l;
}

double jog_stop_bound_s(const JogConfig& c, const JogLimits& l, double dt) noexcept {
  // Released, the jog ramps every joint down together within its jog acceleration: from
  // the jog speed that takes v / a at most, on the slowest joint.
  double stop = 0.0;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    stop = std::max(stop, l.v[j] / l.a[j]);
  }
  // The tick that finds the deadline passed, and one of discretisation at each end.
  return c.timeout_s + 3.0 * dt + stop;
}

JogStep::JogStep(const kin::ArmModel& model, const kin::DlsConfig& dls,
                 const JogLimits& limits) noexcept
    : model_(model), dls_(model, dls), lim_(limits) {}

double JogStep::tcp_speed(const JointVec& q, const JointVec& qd) const noexcept {
  const kin::Mat6 jac = kin::jacobian(model_, q);
  kin::Vec6 v;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    v[static_cast<Eigen::Index>(j)] = qd[j];
  }
  return (jac * v).head<3>().norm();
}

JointVec JogStep::desired(const JogRequest& r, const JointVec& q) const noexcept {
  JointVec qd{};
  if (!valid(r)) {
    return qd;
  }
  if (r.frame == JogFrame::kJoint) {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      qd[j] = r.axis[j] * lim_.v[j];
    }
  } else {
    kin::Vec3 v(r.axis[0], r.axis[1], r.axis[2]);
    kin::Vec3 w(r.axis[3], r.axis[4], r.axis[5]);
    v *= lim_.tcp_speed;
    w *= lim_.angular_speed;
    if (r.frame == JogFrame::kTool) {
      const kin::Mat3 rot = kin::fk_tcp(model_, q).R;  // base_from_tcp
      v = rot * v;
      w = rot * w;
    }
    kin::Vec6 twist;
    twist << v, w;
    const auto s = dls_.solve(q, twist);
    if (!s) {
      return qd;  // holds
    }
    qd = s.value().qd;
  }
  // One factor for all joints: the direction (in joint space, and so the Cartesian one)
  // holds while the slowest constraint is met.
  double scale = 1.0;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if (std::abs(qd[j]) > lim_.v[j]) {
      scale = std::min(scale, lim_.v[j] / std::abs(qd[j]));
    }
  }
  const double tcp = tcp_speed(q, qd) * scale;
  const double cap = lim_.tcp_speed * kJogTcpCapMargin;
  if (tcp > cap) {
    scale *= cap / tcp;
  }
  for (double& x : qd) {
    x *= scale;
  }
  return qd;
}

void JogStep::advance(const JointVec& q, const JointVec& qd, const JointVec& qd_des, double dt,
                      JointVec& q_next, JointVec& qd_next) const noexcept {
  double s = 1.0;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double d = std::abs(qd_des[j] - qd[j]);
    const double room = lim_.a[j] * dt;
    if (d > room) {
      s = std::min(s, room / d);
    }
  }
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    qd_next[j] = qd[j] + s * (qd_des[j] - qd[j]);
    // The supervisor takes (q_next - q) / dt as this tick's velocity: it must be qd_next,
    // or the next tick would ramp from an average and brake at half the acceleration.
    q_next[j] = q[j] + qd_next[j] * dt;
  }
}

}  // namespace c3::rt
