#include "ui_scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "c3/kin/fk.hpp"
#include "c3/kin/orientation.hpp"
#include "c3/rt/supervisor.hpp"

#include "audit.hpp"

namespace c3::teleop {
namespace {

using nlohmann::json;
constexpr const char* kArmName[kin::kArms] = {"left", "right"};
constexpr double kDeg = 180.0 / std::numbers::pi;

json vec(const kin::Vec3& v) {
  return json::array({v.x(), v.y(), v.z()});
}

json vec(const c3::Vec3& v) {
  return json::array({v.x, v.y, v.z});
}

json frame(const kin::Pose& p) {
  json r = json::array();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      r.push_back(p.R(i, j));
    }
  }
  return {{"p", vec(p.t)}, {"R", r}};
}

template <typename A>
json scaled(const A& a, double k) {
  json r = json::array();
  for (const double x : a) {
    r.push_back(x * k);
  }
  return r;
}

// The axis-aligned world box of a base-frame box (the bases are rotated by multiples of
// 90 degrees about world axes, so the corners' bounds are the box itself).
json world_box(const kin::Pose& world_from_base, const kin::Box& b) {
  kin::Vec3 lo = kin::Vec3::Constant(1e9);
  kin::Vec3 hi = kin::Vec3::Constant(-1e9);
  for (int c = 0; c < 8; ++c) {
    const kin::Vec3 p{(c & 1) != 0 ? b.hi.x() : b.lo.x(), (c & 2) != 0 ? b.hi.y() : b.lo.y(),
                      (c & 4) != 0 ? b.hi.z() : b.lo.z()};
    const kin::Vec3 w = world_from_base * p;
    lo = lo.cwiseMin(w);
    hi = hi.cwiseMax(w);
  }
  return {{"lo", vec(lo)}, {"hi", vec(hi)}};
}

json zones(const FixedVector<rt::Zone, rt::kMaxZonesPerArm>& zs) {
  json out = json::array();
  for (std::size_t i = 0; i < zs.size(); ++i) {
    json v = json::array();
    for (std::size_t k = 0; k < zs[i].vertices.size(); ++k) {
      v.push_back({zs[i].vertices[k].u * kDeg, zs[i].vertices[k].v * kDeg});
    }
    out.push_back(
        {{"plane", zs[i].plane == rt::ZonePlane::kQ1Q2 ? "q1q2" : "q2q3"}, {"vertices_deg", v}});
  }
  return out;
}

kin::JointArray joints(const rt::JointVec& q) {
  kin::JointArray out{};
  std::copy(q.begin(), q.end(), out.begin());
  return out;
}

// The supervisor's link points of one arm at q (cell frame): the capsules it checks.
rt::LinkPoints body(const rt::SafetyConfig& s, std::size_t arm, const rt::JointVec& q) {
  rt::LinkPoints p{};
  rt::link_points(s.model, s.mount[arm], s.tool_length, q, p);
  return p;
}

json points(const rt::LinkPoints& pts) {
  json out = json::array();
  for (const c3::Vec3& p : pts) {
    out.push_back(vec(p));
  }
  return out;
}

json mount_frame(const rt::Pose3& m) {
  return {{"p", vec(m.t)}, {"R", m.r}};
}

SegmentPoint seg(const c3::Vec3& v) {
  return {v.x, v.y, v.z};
}

kin::Vec3 eig(const SegmentPoint& p) {
  return {p[0], p[1], p[2]};
}

}  // namespace

json scene_model(const TeleopConfig& cfg) {
  const rt::ControllerConfig& c = cfg.controller;
  const kin::CellModel cell = kin::make_cell(c.ik.cell, c.safety.model);
  json arms = json::object();
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const kin::JointLimits& lim = cell.arm[a].limits;
    rt::JointVec cap{};
    for (std::size_t j = 0; j < cap.size(); ++j) {
      cap[j] = lim.qd_max[j] * c.safety.velocity_fraction[j];
    }
    arms[kArmName[a]] = {
        {"world_from_base", mount_frame(c.safety.mount[a])},
        {"capsule_radius_m", c.safety.capsule_radius},
        {"safe_box_world", world_box(cell.world_from_base[a], c.ik.mapping.safe_box[a])},
        {"zones", zones(c.safety.zones[a])},
        {"q_min_deg", scaled(lim.q_min, kDeg)},
        {"q_max_deg", scaled(lim.q_max, kDeg)},
        {"qd_cap_deg_s", scaled(cap, kDeg)},
    };
  }
  return {{"arms", arms},
          {"cell_box_world", {{"lo", vec(c.safety.box_min)}, {"hi", vec(c.safety.box_max)}}},
          {"min_distance_m", c.safety.min_distance},
          {"zone_margin_deg", c.safety.zone_margin * kDeg},
          {"rate_hz", cfg.ui.rate_hz}};
}

SceneTracker::SceneTracker(const TeleopConfig& cfg)
    : cell_(kin::make_cell(cfg.controller.ik.cell, cfg.controller.safety.model)),
      safety_(cfg.controller.safety),
      period_s_(static_cast<double>(cfg.controller.period_ns) * 1e-9) {}

rt::LoggerTap SceneTracker::tap(const rt::LoggerTap& next) noexcept {
  next_ = next;
  return {this, &SceneTracker::on_rt, &SceneTracker::on_ik, &SceneTracker::on_event};
}

void SceneTracker::on_rt(void* ctx, const rt::RtTelemetry& row) {
  auto* self = static_cast<SceneTracker*>(ctx);
  {
    const std::lock_guard<std::mutex> lock(self->m_);
    // A new target taken: matched with its IK row now if the logger has drained it, else
    // when it comes (the logger drains the RT rows of a batch before its IK rows).
    if (row.state != rt::State::kTeleop) {
      self->latency_ms_.fill(-1.0);  // nothing followed: no latency to show
    } else if (self->have_rt_ && row.target_seq != self->rt_.target_seq) {
      const Take take{row.target_seq, row.t_ns};
      self->takes_[self->takes_next_] = take;
      self->takes_next_ = (self->takes_next_ + 1) % kTakes;
      for (const rt::IkTelemetry& k : self->history_) {
        self->time_pipeline(k, take);
      }
    }
    self->rt_ = row;
    self->have_rt_ = true;
  }
  if (self->next_.rt != nullptr) {
    self->next_.rt(self->next_.ctx, row);
  }
}

void SceneTracker::on_ik(void* ctx, const rt::IkTelemetry& row) {
  auto* self = static_cast<SceneTracker*>(ctx);
  {
    const std::lock_guard<std::mutex> lock(self->m_);
    self->ik_ = row;
    self->have_ik_ = true;
    self->history_[self->history_next_] = row;
    self->history_next_ = (self->history_next_ + 1) % kIkHistory;
    for (const Take& t : self->takes_) {
      self->time_pipeline(row, t);
    }
  }
  if (self->next_.ik != nullptr) {
    self->next_.ik(self->next_.ctx, row);
  }
}

// The hand frame's age when the RT task took its target, plus the segment the interpolator
// takes to reach it: how long the hand's motion took to become setpoints.
void SceneTracker::time_pipeline(const rt::IkTelemetry& k, const Take& t) noexcept {
  if (t.seq != k.target_seq || k.target_seq == 0 || k.frame_time_ns == 0) {
    return;
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (k.valid[a]) {
      latency_ms_[a] = static_cast<double>(t.t_ns - k.frame_time_ns) * 1e-6 + k.segment_s * 1e3;
    }
  }
}

void SceneTracker::on_event(void* ctx, const rt::Event& e, bool from_ik) {
  auto* self = static_cast<SceneTracker*>(ctx);
  if (self->next_.event != nullptr) {
    self->next_.event(self->next_.ctx, e, from_ik);
  }
}

json SceneTracker::scene() const {
  rt::RtTelemetry r;
  rt::IkTelemetry k;
  std::array<double, kin::kArms> latency{};
  bool have_ik = false;
  {
    const std::lock_guard<std::mutex> lock(m_);
    if (!have_rt_) {
      return nullptr;
    }
    r = rt_;
    k = ik_;
    have_ik = have_ik_;
    latency = latency_ms_;
  }
  std::array<rt::LinkPoints, kin::kArms> cmd{};
  json arms = json::object();
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    cmd[a] = body(safety_, a, r.q_cmd[a]);
    json arm = {{"cmd_points", points(cmd[a])},
                {"act_points", points(body(safety_, a, r.q_act[a]))},
                {"q_cmd_deg", scaled(r.q_cmd[a], kDeg)},
                {"q_act_deg", scaled(r.q_act[a], kDeg)},
                {"qd_cmd_deg_s", scaled(r.qd_cmd[a], kDeg)},
                {"target", nullptr},
                {"pos_error_mm", nullptr},
                {"ori_error_deg", nullptr},
                {"latency_ms", latency[a] >= 0.0 ? json(latency[a]) : json(nullptr)}};
    if (have_ik && k.valid[a]) {
      kin::Pose des_base;
      des_base.t = kin::Vec3{k.pos_des[a][0], k.pos_des[a][1], k.pos_des[a][2]};
      des_base.R = kin::rotation_from_euler_xyz(
          kin::Vec3{k.rpy_des[a][0], k.rpy_des[a][1], k.rpy_des[a][2]});
      const kin::Pose& base = cell_.world_from_base[a];
      kin::Pose des;
      des.R = base.R * des_base.R;
      des.t = base * des_base.t;
      arm["target"] = frame(des);
      // The commanded TCP as the IK sees it (its cell and tool), against the hand's target.
      const kin::Pose tcp = base * kin::fk_tcp(cell_.arm[a], joints(r.q_cmd[a]));
      arm["pos_error_mm"] = (des.t - tcp.t).norm() * 1e3;
      const double c = std::clamp(((des.R.transpose() * tcp.R).trace() - 1.0) / 2.0, -1.0, 1.0);
      arm["ori_error_deg"] = std::acos(c) * kDeg;
    }
    arms[kArmName[a]] = std::move(arm);
  }
  // The pair of capsules nearest each other, and the closest points of their axes: the
  // line the page draws, with the distance between the surfaces the supervisor keeps.
  double best = 1e9;
  json closest = nullptr;
  const auto& radius = safety_.capsule_radius;
  for (std::size_t i = 0; i < rt::kCapsuleCount; ++i) {
    for (std::size_t j = 0; j < rt::kCapsuleCount; ++j) {
      // The audit's closest points: the page's line is not the supervisor's own code.
      const auto [sa, sb] = segment_closest_points(seg(cmd[0][i]), seg(cmd[0][i + 1]),
                                                   seg(cmd[1][j]), seg(cmd[1][j + 1]));
      const kin::Vec3 pa = eig(sa);
      const kin::Vec3 pb = eig(sb);
      const double d = (pa - pb).norm() - radius[i] - radius[j];
      if (d < best) {
        best = d;
        closest = {{"a", vec(pa)}, {"b", vec(pb)}, {"distance_m", d}};
      }
    }
  }
  return {{"t_s", static_cast<double>(r.tick) * period_s_}, {"arms", arms}, {"closest", closest}};
}

}  // namespace c3::teleop
