#include "audit.hpp"

#include <algorithm>
#include <cmath>

#include "c3/kin/fk.hpp"
#include "c3/kin/robot.hpp"

namespace c3::teleop {
namespace {

using P3 = std::array<double, 3>;

P3 sub(const P3& a, const P3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
double dot(const P3& a, const P3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// Closest distance between segments [p0, p1] and [q0, q1].
double segment_distance(const P3& p0, const P3& p1, const P3& q0, const P3& q1) {
  const auto [cp, cq] = segment_closest_points(p0, p1, q0, q1);
  const P3 d = sub(cp, cq);
  return std::sqrt(dot(d, d));
}

// Even-odd rule: a point on the boundary may go either way, which the tolerance of the
// supervisor's margin covers.
bool inside_polygon(double u, double v, const rt::Zone& z) {
  bool in = false;
  const std::size_t n = z.vertices.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const rt::Point2& a = z.vertices[i];
    const rt::Point2& b = z.vertices[j];
    if ((a.v > v) != (b.v > v)) {
      const double x = a.u + (v - a.v) * (b.u - a.u) / (b.v - a.v);
      if (u < x) {
        in = !in;
      }
    }
  }
  return in;
}

bool commanding(rt::State s) {
  return s == rt::State::kStandby || s == rt::State::kTeleop || s == rt::State::kStopping;
}

// Capsule chain of one arm in the world: base, column top, shoulder, elbow, wrist,
// flange, tool tip (flange + tool_length along the flange z).
std::array<P3, 7> chain(const kin::ArmModel& m, const rt::Pose3& mount, double tool_length,
                        const rt::JointVec& q) {
  kin::Pose world_from_base;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      world_from_base.R(i, j) =
          mount.r[3 * static_cast<std::size_t>(i) + static_cast<std::size_t>(j)];
    }
  }
  world_from_base.t = kin::Vec3(mount.t.x, mount.t.y, mount.t.z);
  const kin::ArmKinematics k = kin::fk_all_world(m, world_from_base, q);
  std::array<P3, 7> out{};
  for (std::size_t i = 0; i < 6; ++i) {
    const kin::Vec3& p = k.point[i];
    out[i] = {p.x(), p.y(), p.z()};
  }
  const kin::Pose& fl = k.flange();
  const kin::Vec3 tip = fl.t + tool_length * fl.R.col(2);
  out[6] = {tip.x(), tip.y(), tip.z()};
  return out;
}

}  // namespace

std::pair<SegmentPoint, SegmentPoint> segment_closest_points(const SegmentPoint& p0,
                                                             const SegmentPoint& p1,
                                                             const SegmentPoint& q0,
                                                             const SegmentPoint& q1) {
  const P3 d1 = sub(p1, p0);
  const P3 d2 = sub(q1, q0);
  const P3 r = sub(p0, q0);
  const double a = dot(d1, d1);
  const double e = dot(d2, d2);
  const double f = dot(d2, r);
  double s = 0.0;
  double t = 0.0;
  constexpr double kEps = 1e-12;
  if (a <= kEps && e <= kEps) {
    return {p0, q0};
  }
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = dot(d1, r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = dot(d1, d2);
      const double den = a * e - b * b;
      s = den > kEps ? std::clamp((b * f - c * e) / den, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return {P3{p0[0] + d1[0] * s, p0[1] + d1[1] * s, p0[2] + d1[2] * s},
          P3{q0[0] + d2[0] * t, q0[1] + d2[1] * t, q0[2] + d2[2] * t}};
}

SafetyAudit::SafetyAudit(const rt::ControllerConfig& cfg)
    : cfg_(cfg), dt_(static_cast<double>(cfg.period_ns) * 1e-9) {
  for (std::size_t j = 0; j < 6; ++j) {
    vcap_[j] = cfg.safety.model.limits.qd_max[j] * cfg.safety.velocity_fraction[j];
    acap_[j] = cfg.safety.model.limits.qd_max[j] / cfg.safety.accel_ramp_s[j];
  }
  for (const char* k : {"joint_range", "joint_velocity", "joint_acceleration", "zone",
                        "arm_distance", "cell_box", "tcp_speed", "measured_not_finite"}) {
    v_[k] = 0;
  }
}

std::uint64_t SafetyAudit::total() const {
  std::uint64_t n = 0;
  for (const auto& [k, c] : v_) {
    n += c;
  }
  return n;
}

void SafetyAudit::flag(const char* kind, const rt::RtTelemetry& row, std::size_t arm, int joint) {
  ++v_[kind];
  if (first_.empty()) {
    first_ = std::string(kind) + " at tick " + std::to_string(row.tick) + ", " +
             (arm == 0 ? "left" : "right") + " arm" +
             (joint >= 0 ? ", J" + std::to_string(joint + 1) : std::string());
  }
}

void SafetyAudit::check_measured(const rt::RtTelemetry& row) {
  // A measured value that is not a number hides the plant from every check: on every row,
  // whatever the state (a live session's feedback, or a file from someone else).
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (std::size_t j = 0; j < 6; ++j) {
      if (!std::isfinite(row.q_act[a][j])) {
        flag("measured_not_finite", row, a, static_cast<int>(j));
      }
    }
    if (!std::isfinite(row.grip_measured[a])) {
      flag("measured_not_finite", row, a, -1);
    }
  }
}

void SafetyAudit::add(const rt::RtTelemetry& row) {
  check_measured(row);
  const bool cmd = commanding(row.state);
  if (!cmd) {
    have1_ = have2_ = have_tip_ = false;
    return;
  }
  ++checked_;
  const kin::JointLimits& lim = cfg_.safety.model.limits;
  // A small tolerance for floating-point rounding of limits that are met exactly.
  constexpr double kRel = 1e-6;
  std::array<std::array<P3, 7>, 2> ch{};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const rt::JointVec& q = row.q_cmd[a];
    for (std::size_t j = 0; j < 6; ++j) {
      if (!(q[j] >= lim.q_min[j] - 1e-9 && q[j] <= lim.q_max[j] + 1e-9)) {
        flag("joint_range", row, a, static_cast<int>(j));
      }
      if (have1_) {
        const double v = (q[j] - prev1_.q_cmd[a][j]) / dt_;
        if (std::abs(v) > vcap_[j] * (1.0 + kRel) + 1e-9) {
          flag("joint_velocity", row, a, static_cast<int>(j));
        }
        if (have2_) {
          const double acc = (q[j] - 2.0 * prev1_.q_cmd[a][j] + prev2_.q_cmd[a][j]) / (dt_ * dt_);
          // The supervisor bounds acceleration between velocity samples; allow one tick of
          // rounding on top.
          if (std::abs(acc) > acap_[j] * (1.0 + 1e-3) + 1e-6 / (dt_ * dt_)) {
            flag("joint_acceleration", row, a, static_cast<int>(j));
          }
        }
      }
    }
    for (const rt::Zone& z : cfg_.safety.zones[a]) {
      const double u = z.plane == rt::ZonePlane::kQ1Q2 ? q[0] : q[1];
      const double v = z.plane == rt::ZonePlane::kQ1Q2 ? q[1] : q[2];
      if (inside_polygon(u, v, z)) {
        flag("zone", row, a, -1);
      }
    }
    ch[a] = chain(cfg_.safety.model, cfg_.safety.mount[a], cfg_.safety.tool_length, q);
    for (std::size_t i = 1; i < 7; ++i) {  // the base point is fixed on the ceiling
      for (std::size_t d = 0; d < 3; ++d) {
        const double lo = (&cfg_.safety.box_min.x)[d];
        const double hi = (&cfg_.safety.box_max.x)[d];
        if (ch[a][i][d] < lo - 1e-9 || ch[a][i][d] > hi + 1e-9) {
          flag("cell_box", row, a, -1);
          break;
        }
      }
    }
    if (have_tip_) {
      const P3 d = sub(ch[a][6], prev_tip_[a]);
      const double speed = std::sqrt(dot(d, d)) / dt_;
      // The cap is hard (ADR 0060): only rounding is tolerated.
      if (speed > cfg_.safety.tcp_speed_max * (1.0 + 1e-6)) {
        flag("tcp_speed", row, a, -1);
      }
    }
  }
  if (cfg_.arm_enabled[0] && cfg_.arm_enabled[1]) {
    double dmin = 1e9;
    for (std::size_t i = 0; i < 6; ++i) {
      for (std::size_t k = 0; k < 6; ++k) {
        const double d = segment_distance(ch[0][i], ch[0][i + 1], ch[1][k], ch[1][k + 1]) -
                         cfg_.safety.capsule_radius[i] - cfg_.safety.capsule_radius[k];
        dmin = std::min(dmin, d);
      }
    }
    min_distance_ = std::min(min_distance_, dmin);
    if (dmin < cfg_.safety.min_distance - 1e-6) {
      flag("arm_distance", row, 0, -1);
    }
  }
  prev_tip_ = {ch[0][6], ch[1][6]};
  have_tip_ = true;
  prev2_ = prev1_;
  have2_ = have1_;
  prev1_ = row;
  have1_ = true;
}

}  // namespace c3::teleop
