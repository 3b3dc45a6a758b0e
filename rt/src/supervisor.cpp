#include "c3/rt/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "c3/core/assert.hpp"
#include "c3/kin/robot.hpp"

namespace c3::rt {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// x lies in the box [lo, hi] shrunk by m on every face.
bool inside(const Vec3& x, const Vec3& lo, const Vec3& hi, double m) noexcept {
  return x.x >= lo.x + m && x.x <= hi.x - m && x.y >= lo.y + m && x.y <= hi.y - m &&
         x.z >= lo.z + m && x.z <= hi.z - m;
}

bool finite(const JointVec& v) noexcept {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

Zone make_zone(ZonePlane plane, std::initializer_list<Point2> deg) noexcept {
  Zone z;
  z.plane = plane;
  for (const Point2& p : deg) {
    // The default zones are literals of at most 6 vertices: a full vector is a coding error.
    (void)C3_ASSERT(z.vertices.push_back(Point2{p.u * kDeg, p.v * kDeg}));
  }
  return z;
}

// Moving link points (the base column never moves).
constexpr std::array<std::size_t, 5> kMovingPoints{kShoulder, kElbow, kWrist, kFlange, kToolTip};

std::uint32_t bit_index(std::uint32_t flag) noexcept {
  std::uint32_t i = 0;
  while ((flag >> i) != 1U) {
    ++i;
  }
  return i;
}

EventKind kind_of(std::uint32_t flag) noexcept {
  switch (flag) {
    case kSupVel: return EventKind::kClampVelocity;
    case kSupAcc: return EventKind::kClampAccel;
    case kSupRange: return EventKind::kClampRange;
    case kSupTcp: return EventKind::kScaleTcpSpeed;
    case kSupBrakeZone: return EventKind::kBrakeZone;
    case kSupBrakeBox: return EventKind::kBrakeBox;
    case kSupBrakeDistance: return EventKind::kBrakeDistance;
    case kSupPredictZone: return EventKind::kPredictZone;
    case kSupPredictBox: return EventKind::kPredictBox;
    case kSupPredictDistance: return EventKind::kPredictDistance;
    case kSupNonFinite: return EventKind::kNonFinite;
    default: return EventKind::kNone;
  }
}

}  // namespace

const char* to_string(FaultReason r) noexcept {
  switch (r) {
    case FaultReason::kNone: return "none";
    case FaultReason::kNonFiniteTarget: return "non_finite_target";
    case FaultReason::kUnsafeStartState: return "unsafe_start_state";
    case FaultReason::kBrakeInsufficient: return "brake_insufficient";
    case FaultReason::kEstop: return "estop";
    case FaultReason::kDriveFault: return "drive_fault";
    case FaultReason::kBusError: return "bus_error";
    case FaultReason::kSlipBudget: return "slip_budget";
    case FaultReason::kFeedbackError: return "feedback_error";
    case FaultReason::kCommandedFault: return "commanded_fault";
    case FaultReason::kAssert: return "assert";
    case FaultReason::kEstopInput: return "estop_input";
    case FaultReason::kEstopDiscrepancy: return "estop_discrepancy";
    case FaultReason::kSafetyIoLost: return "safety_io_lost";
  }
  return "unknown";
}

void add_default_zones(SafetyConfig& cfg) noexcept {
  for (auto& z : cfg.zones) {
    z.clear();
  }
  // Left arm (mount y = +0.30 m, SafetyConfig::mount: bases 0.60 m apart): q1 > 0 turns
  // it toward the right arm. A hexagon in (q1, q2) where the forearm reaches across the
  // middle plane. Two zones per arm fit kMaxZonesPerArm (8): a push cannot fail.
  (void)C3_ASSERT(cfg.zones[0].push_back(make_zone(
      ZonePlane::kQ1Q2, {{60, 65}, {120, 65}, {130, -40}, {110, -120}, {70, -120}, {50, -40}})));
  (void)C3_ASSERT(cfg.zones[1].push_back(
      make_zone(ZonePlane::kQ1Q2,
                {{-60, 65}, {-120, 65}, {-130, -40}, {-110, -120}, {-70, -120}, {-50, -40}})));
  // Both arms: upper arm swung far back with the forearm folded onto it (q2, q3).
  for (auto& z : cfg.zones) {
    (void)C3_ASSERT(z.push_back(
        make_zone(ZonePlane::kQ2Q3, {{-160, 170}, {-115, 170}, {-115, 225}, {-160, 225}})));
  }
}

ConfigError SafetyConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kSafetyParams, *this); !e.ok()) {
    return e;
  }
  if (!(period_s >= 1e-6 && period_s <= 0.01)) {
    return ConfigError::bad("rt.period_ms", "the supervisor's tick must be in [0.001, 10] ms");
  }
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double span = model.limits.q_max[j] - model.limits.q_min[j];
    if (!(2.0 * range_margin[j] < span)) {
      return ConfigError::bad(params::key(kSafetyParams, "safety.range_margin_deg"),
                              "must leave a non-empty range on joint " + std::to_string(j + 1));
    }
  }
  if (!(box_min.x < box_max.x && box_min.y < box_max.y && box_min.z < box_max.z)) {
    return ConfigError::bad(params::key(kSafetyParams, "safety.box_min_m"),
                            "must be below safety.box_max_m on every axis");
  }
  constexpr std::array<std::string_view, kin::kArms> kZoneKeys{"safety.zones.left",
                                                               "safety.zones.right"};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (const Zone& z : zones[a]) {
      if (z.vertices.size() < 3) {
        return ConfigError::bad(kZoneKeys[a], "a zone needs at least 3 vertices");
      }
    }
  }
  return ConfigError::none();
}

JointCaps derive_caps(const SafetyConfig& cfg) noexcept {
  JointCaps c;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double qd_max = cfg.model.limits.qd_max[j];
    c.v_max[j] = cfg.velocity_fraction[j] * qd_max;
    c.a_max[j] = qd_max / cfg.accel_ramp_s[j];
    c.a_stop[j] = cfg.stop_decel_fraction * c.a_max[j];
    c.jerk_stop[j] = c.a_stop[j] / cfg.stop_jerk_time_s;
    c.q_min[j] = cfg.model.limits.q_min[j];
    c.q_max[j] = cfg.model.limits.q_max[j];
    c.q_lo[j] = c.q_min[j] + cfg.range_margin[j];
    c.q_hi[j] = c.q_max[j] - cfg.range_margin[j];
  }
  return c;
}

Supervisor::Supervisor(const SafetyConfig& cfg) noexcept : cfg_(cfg), caps_(derive_caps(cfg)) {
  // Tool tip to the axis of joint j (turning about z_(j-1)): the DH offsets a_i (i >= j)
  // and d_i (i > j; d_j lies along the axis itself) plus the tool, whatever the pose.
  const kin::C3Dimensions& d = cfg_.model.dim;
  const std::array<double, 6> dh_a{d.a1, d.a2, 0.0, 0.0, 0.0, 0.0};
  const std::array<double, 6> dh_d{d.d1, 0.0, 0.0, d.d4, 0.0, d.d6};
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    double r = cfg_.tool_length;
    for (std::size_t i = j; i < kin::kJointsPerArm; ++i) {
      r += std::fabs(dh_a[i]) + (i > j ? std::fabs(dh_d[i]) : 0.0);
    }
    tip_reach_[j] = r;
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    deactivate_arm(a, JointVec{});
  }
}

double Supervisor::tcp_brake_bound(const TipJacobian& jac, const JointVec& v) const noexcept {
  // Hard brake from velocity v: v_j(t) = sign(v_j) max(|v_j| - a_j t, 0), piecewise linear
  // in t, so |jac v(t)| is convex between the joints' stop times t_b = |v_b| / a_b and its
  // maximum over t >= 0 is at t = 0 or at one of them. Brake ticks n sample v(n dt).
  double lin2 = 0.0;
  for (std::size_t b = 0; b <= kin::kJointsPerArm; ++b) {
    const double t = b == 0 ? 0.0 : std::fabs(v[b - 1]) / caps_.a_max[b - 1];
    Vec3 s{};
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const double m = std::fabs(v[j]) - caps_.a_max[j] * t;
      if (m > 0.0) {
        s = s + std::copysign(m, v[j]) * jac[j];
      }
    }
    lin2 = std::max(lin2, dot(s, s));
  }
  // While braking the Jacobian changes: |d jac_j / d q_i| <= tip_reach[max(i, j)] (the
  // tip's distance from the later joint's axis), so column j moves by at most
  // sum_i reach * D_i(t) with D_i(t) the travel of joint i so far, and the speed by
  // sum_ij reach * D_i(t) |v_j(t)|. Per pair: D_i(t) <= |v_i| t and <= v_i^2 / (2 a_i),
  // |v_j(t)| <= |v_j| - a_j t, so D_i |v_j| <= min(|v_i| v_j^2 / (4 a_j), v_i^2 |v_j| / (2 a_i)).
  // A brake tick's chord is at most the speed's maximum over its segment.
  double e = 0.0;
  for (std::size_t i = 0; i < kin::kJointsPerArm; ++i) {
    const double vi = std::fabs(v[i]);
    if (vi == 0.0) {
      continue;
    }
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const double vj = std::fabs(v[j]);
      const double pair =
          std::min(vi * vj * vj / (4.0 * caps_.a_max[j]), vi * vi * vj / (2.0 * caps_.a_max[i]));
      e += tip_reach_[std::max(i, j)] * pair;
    }
  }
  return std::sqrt(lin2) + e;
}

void Supervisor::capsules(const LinkPoints& p,
                          std::array<Capsule, kCapsuleCount>& out) const noexcept {
  const auto& r = cfg_.capsule_radius;
  out[kCapBaseColumn] = {p[kBase], p[kJ2Column], r[kCapBaseColumn]};
  out[kCapShoulder] = {p[kJ2Column], p[kShoulder], r[kCapShoulder]};
  out[kCapUpperArm] = {p[kShoulder], p[kElbow], r[kCapUpperArm]};
  out[kCapForearm] = {p[kElbow], p[kWrist], r[kCapForearm]};
  out[kCapWrist] = {p[kWrist], p[kFlange], r[kCapWrist]};
  out[kCapTool] = {p[kFlange], p[kToolTip], r[kCapTool]};
}

double Supervisor::arm_distance(const LinkPoints& a, const LinkPoints& b) const noexcept {
  std::array<Capsule, kCapsuleCount> ca{};
  std::array<Capsule, kCapsuleCount> cb{};
  capsules(a, ca);
  capsules(b, cb);
  // Broad phase: bounding spheres (centre = segment midpoint, radius = half length + r).
  std::array<Vec3, kCapsuleCount> ma{};
  std::array<Vec3, kCapsuleCount> mb{};
  std::array<double, kCapsuleCount> ra{};
  std::array<double, kCapsuleCount> rb{};
  for (std::size_t i = 0; i < kCapsuleCount; ++i) {
    ma[i] = 0.5 * (ca[i].a + ca[i].b);
    mb[i] = 0.5 * (cb[i].a + cb[i].b);
    ra[i] = 0.5 * norm(ca[i].b - ca[i].a) + ca[i].radius;
    rb[i] = 0.5 * norm(cb[i].b - cb[i].a) + cb[i].radius;
  }
  double best = 1e9;
  for (std::size_t i = 0; i < kCapsuleCount; ++i) {
    for (std::size_t j = 0; j < kCapsuleCount; ++j) {
      // |ma - mb| - ra - rb <= true distance: skip the pair when that lower bound cannot
      // beat the best so far (compared squared, no square root).
      const Vec3 dm = ma[i] - mb[j];
      const double reach = best + ra[i] + rb[j];
      if (reach > 0.0 && dot(dm, dm) >= reach * reach) {
        continue;
      }
      best = std::min(best, capsule_distance(ca[i], cb[j]));
    }
  }
  return best;
}

void Supervisor::set_arm(std::size_t arm, const JointVec& q, bool active) noexcept {
  cmd_[arm].q = q;
  cmd_[arm].qd.fill(0.0);
  cmd_[arm].active = active;
  acc_[arm].fill(0.0);
  link_points(cfg_.model, cfg_.mount[arm], cfg_.tool_length, q, pts_[arm]);
}

void Supervisor::deactivate_arm(std::size_t arm, const JointVec& q) noexcept {
  set_arm(arm, q, false);
}

FaultReason Supervisor::reset_arm(std::size_t arm, const JointVec& q, bool active) noexcept {
  set_arm(arm, q, active);
  if (!active) {
    return FaultReason::kNone;
  }
  std::array<JointVec, kin::kArms> all{cmd_[0].q, cmd_[1].q};
  return check_static(all);
}

FaultReason Supervisor::check_static(const std::array<JointVec, kin::kArms>& q) const noexcept {
  std::array<LinkPoints, kin::kArms> p{};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!finite(q[a])) {
      return FaultReason::kNonFiniteTarget;
    }
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      if (q[a][j] < caps_.q_min[j] || q[a][j] > caps_.q_max[j]) {
        return FaultReason::kUnsafeStartState;
      }
    }
    for (const Zone& z : cfg_.zones[a]) {
      const Point2 pt =
          z.plane == ZonePlane::kQ1Q2 ? Point2{q[a][0], q[a][1]} : Point2{q[a][1], q[a][2]};
      if (point_in_polygon(z, pt)) {
        return FaultReason::kUnsafeStartState;
      }
    }
    link_points(cfg_.model, cfg_.mount[a], cfg_.tool_length, q[a], p[a]);
  }
  if (arm_distance(p[0], p[1]) < cfg_.min_distance) {
    return FaultReason::kUnsafeStartState;
  }
  return FaultReason::kNone;
}

const char* to_string(PoseIssue p) noexcept {
  switch (p) {
    case PoseIssue::kNone: return "none";
    case PoseIssue::kNonFinite: return "non_finite";
    case PoseIssue::kRange: return "joint_range";
    case PoseIssue::kZone: return "forbidden_zone";
    case PoseIssue::kCellBox: return "cell_box";
    case PoseIssue::kDistance: return "arm_distance";
  }
  return "unknown";
}

PoseCheck Supervisor::pose_check(const std::array<JointVec, kin::kArms>& q,
                                 const std::array<JointVec, kin::kArms>& qd,
                                 bool soft) const noexcept {
  std::array<LinkPoints, kin::kArms> p{};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const auto arm = static_cast<std::uint8_t>(a);
    if (!finite(q[a]) || !finite(qd[a])) {
      return {PoseIssue::kNonFinite, arm};
    }
    const JointVec& lo = soft ? caps_.q_lo : caps_.q_min;
    const JointVec& hi = soft ? caps_.q_hi : caps_.q_max;
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      if (q[a][j] < lo[j] || q[a][j] > hi[j]) {
        return {PoseIssue::kRange, arm};
      }
    }
    if (zone_hit(a, q[a], soft ? qd[a] : JointVec{}, soft)) {
      return {PoseIssue::kZone, arm};
    }
    link_points(cfg_.model, cfg_.mount[a], cfg_.tool_length, q[a], p[a]);
    if (box_hit(p[a], 0.0, soft ? cfg_.box_soft_margin : 0.0)) {
      return {PoseIssue::kCellBox, arm};
    }
  }
  const double min_d = cfg_.min_distance + (soft ? cfg_.distance_soft_margin : 0.0);
  if (arm_distance(p[0], p[1]) < min_d) {
    return {PoseIssue::kDistance, 0};
  }
  return {};
}

void Supervisor::filter_joint_space(std::size_t arm, const JointVec& want, JointVec& v_out,
                                    std::uint32_t& flags, std::uint32_t& jmask) const noexcept {
  const double dt = cfg_.period_s;
  const ArmCmd& c = cmd_[arm];
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double a = caps_.a_max[j];
    const double vp = c.qd[j];
    double v = (want[j] - c.q[j]) / dt;
    const double vmax = caps_.v_max[j];
    if (std::fabs(v) > vmax) {
      v = std::copysign(vmax, v);
      flags |= kSupVel;
      jmask |= 1U << j;
    }
    const double lo = vp - a * dt;
    const double hi = vp + a * dt;
    if (v < lo || v > hi) {
      v = std::clamp(v, lo, hi);
      flags |= kSupAcc;
      jmask |= 1U << j;
    }
    // Braking distance to the range with margin: after this tick (q + v dt) the joint
    // must still stop inside at a_max, with one tick of slack for the discretisation:
    //   q + 2 v dt + v^2 / (2 a) <= q_hi   ->   v <= a (-2 dt + sqrt(4 dt^2 + 2 room / a)).
    if (v > 0.0) {
      const double room = caps_.q_hi[j] - c.q[j];
      const double vlim =
          room > 0.0 ? a * (-2.0 * dt + std::sqrt(4.0 * dt * dt + 2.0 * room / a)) : 0.0;
      if (v > vlim) {
        v = std::max(vlim, lo);
        flags |= kSupRange;
        jmask |= 1U << j;
      }
    } else if (v < 0.0) {
      const double room = c.q[j] - caps_.q_lo[j];
      const double vlim =
          room > 0.0 ? a * (-2.0 * dt + std::sqrt(4.0 * dt * dt + 2.0 * room / a)) : 0.0;
      if (-v > vlim) {
        v = std::min(-vlim, hi);
        flags |= kSupRange;
        jmask |= 1U << j;
      }
    }
    v_out[j] = v;
  }
}

void Supervisor::brake_step(std::size_t arm, JointVec& v_out) const noexcept {
  const double dt = cfg_.period_s;
  const ArmCmd& c = cmd_[arm];
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double dv = caps_.a_max[j] * dt;
    const double vp = c.qd[j];
    v_out[j] = std::fabs(vp) <= dv ? 0.0 : vp - std::copysign(dv, vp);
  }
}

double Supervisor::brake_time(std::size_t, const JointVec& v, bool soft) const noexcept {
  double t = 0.0;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double a = soft ? caps_.a_stop[j] : caps_.a_max[j];
    double tj = std::fabs(v[j]) / a;
    if (soft) {
      tj += caps_.a_stop[j] / caps_.jerk_stop[j];
    }
    t = std::max(t, tj);
  }
  return t + cfg_.period_s;
}

bool Supervisor::zone_hit(std::size_t arm, const JointVec& q, const JointVec& v,
                          bool soft) const noexcept {
  if (cfg_.zones[arm].empty()) {
    return false;
  }
  const double dt = cfg_.period_s;
  // Per joint the interval swept while braking (monotone per joint, so the joint-space
  // path stays inside the box spanned by these intervals).
  std::array<double, 3> lo{};
  std::array<double, 3> hi{};
  for (std::size_t j = 0; j < 3; ++j) {
    const double av = std::fabs(v[j]);
    double travel = 0.0;
    if (soft) {
      travel = av * av / (2.0 * caps_.a_stop[j]) + av * (caps_.a_stop[j] / caps_.jerk_stop[j] + dt);
    } else {
      travel = av * av / (2.0 * caps_.a_max[j]) + av * dt;
    }
    const double end = q[j] + std::copysign(travel, v[j]);
    const double m = soft ? cfg_.zone_margin : 0.0;
    lo[j] = std::min(q[j], end) - m;
    hi[j] = std::max(q[j], end) + m;
  }
  for (const Zone& z : cfg_.zones[arm]) {
    const bool p12 = z.plane == ZonePlane::kQ1Q2;
    const Point2 rlo = p12 ? Point2{lo[0], lo[1]} : Point2{lo[1], lo[2]};
    const Point2 rhi = p12 ? Point2{hi[0], hi[1]} : Point2{hi[1], hi[2]};
    if (rect_intersects_polygon(z, rlo, rhi)) {
      return true;
    }
  }
  return false;
}

bool Supervisor::box_hit(const LinkPoints& p, double travel, double margin) const noexcept {
  for (std::size_t i : kMovingPoints) {
    if (!inside(p[i], cfg_.box_min, cfg_.box_max, travel + margin)) {
      return true;
    }
  }
  return false;
}

bool Supervisor::box_ahead(std::size_t arm, const Tick& t, double horizon,
                           double margin) const noexcept {
  // Per axis, not the fastest point's speed in every direction: a point moving along a
  // face keeps its distance to it. The hard layer (isotropic braking travel) bounds the
  // case of a point that turns toward a face while stopping.
  const double k = horizon / cfg_.period_s;
  for (std::size_t i : kMovingPoints) {
    if (!inside(t.pn[arm][i] + k * (t.pn[arm][i] - pts_[arm][i]), cfg_.box_min, cfg_.box_max,
                margin)) {
      return true;
    }
  }
  return false;
}

void Supervisor::note(std::int64_t tick, std::int64_t now_ns, std::size_t arm, std::uint32_t flags,
                      std::uint32_t jmask_first, EventSink* events) noexcept {
  std::uint32_t f = flags;
  while (f != 0U) {
    const std::uint32_t bit = f & (~f + 1U);
    f &= ~bit;
    const std::uint32_t b = bit_index(bit);
    ++counters_.by_flag[arm][b];
    // Log an episode once: an intervention that was already active within the last
    // kEventQuietTicks ticks is counted, not logged again (tracker noise makes the
    // acceleration clamp flicker; the counters carry the totals).
    const bool new_episode = tick - last_active_[arm][b] > kEventQuietTicks;
    last_active_[arm][b] = tick;
    if (events != nullptr && new_episode) {
      Event e;
      e.tick = tick;
      e.t_ns = now_ns;
      e.kind = kind_of(bit);
      e.arm = static_cast<std::uint8_t>(arm);
      e.joint = kNoJoint;
      if ((bit & (kSupVel | kSupAcc | kSupRange)) != 0U && jmask_first != 0U) {
        e.joint = static_cast<std::uint8_t>(__builtin_ctz(jmask_first));
      }
      events->emit(e);
    }
  }
}

Supervisor::Tick Supervisor::begin_tick() const noexcept {
  Tick t;
  t.pn = pts_;
  return t;
}

void Supervisor::apply(std::size_t a, Tick& t) const noexcept {
  const double dt = cfg_.period_s;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    t.qn[a][j] = cmd_[a].q[j] + t.v[a][j] * dt;
  }
  link_points(cfg_.model, cfg_.mount[a], cfg_.tool_length, t.qn[a], t.pn[a], &t.jn[a]);
  double s = 0.0;
  for (std::size_t i : kMovingPoints) {
    s = std::max(s, norm(t.pn[a][i] - pts_[a][i]));
  }
  t.vpt[a] = s / dt;
  t.res.tcp_speed[a] = norm(t.pn[a][kToolTip] - pts_[a][kToolTip]) / dt;
}

void Supervisor::brake(std::size_t a, Tick& t) const noexcept {
  brake_step(a, t.v[a]);
  apply(a, t);
  t.res.stop_request = true;
}

bool Supervisor::joint_layer(std::size_t a, const JointVec& want, Tick& t) const noexcept {
  if (!cmd_[a].active) {
    t.v[a].fill(0.0);
    t.qn[a] = cmd_[a].q;
    return false;
  }
  if (!finite(want)) {
    t.fl[a] |= kSupNonFinite;
    t.res.fault = FaultReason::kNonFiniteTarget;
    brake(a, t);
    return false;
  }
  filter_joint_space(a, want, t.v[a], t.fl[a], t.jm[a]);
  apply(a, t);
  return true;
}

void Supervisor::tcp_layer(std::size_t a, Tick& t) const noexcept {
  // TCP speed (hard, ADR 0060): admit the step only if its own tool-tip speed and the
  // bound along the hard brake from it are within the cap. Else move it toward the brake
  // step (the same acceleration window, range and velocity caps hold on the segment
  // between the two) as far as needed; the brake step itself needs no check: it is the
  // next tick of the brake that an earlier admitted state was checked with.
  const double vtcp = cfg_.tcp_speed_max * (1.0 - 1e-9);
  auto tcp_ok = [&]() noexcept {
    return t.res.tcp_speed[a] <= vtcp && tcp_brake_bound(t.jn[a], t.v[a]) <= vtcp;
  };
  if (tcp_ok()) {
    return;
  }
  t.fl[a] |= kSupTcp;
  const JointVec vc = t.v[a];
  JointVec vb{};
  brake_step(a, vb);
  auto blend = [&](double k) noexcept {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      t.v[a][j] = vb[j] + k * (vc[j] - vb[j]);
    }
    apply(a, t);
  };
  double lo = 0.0;
  double hi = 1.0;
  for (int it = 0; it < kTcpBisections; ++it) {
    const double mid = 0.5 * (lo + hi);
    blend(mid);
    if (tcp_ok()) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  blend(lo);  // lo == 0: exactly the brake step
}

void Supervisor::zone_box_layer(std::size_t a, Tick& t) const noexcept {
  if (zone_hit(a, t.qn[a], t.v[a], false)) {
    t.fl[a] |= kSupBrakeZone;
    brake(a, t);
    if (zone_hit(a, t.qn[a], t.v[a], false)) {
      t.res.fault = FaultReason::kBrakeInsufficient;
    }
  }
  if (box_hit(t.pn[a], t.vpt[a] * brake_time(a, t.v[a], false), 0.0)) {
    t.fl[a] |= kSupBrakeBox;
    brake(a, t);
    if (box_hit(t.pn[a], 0.0, 0.0)) {
      t.res.fault = FaultReason::kBrakeInsufficient;
    }
  }
}

void Supervisor::distance_layer(Tick& t) const noexcept {
  // Inter-arm distance (hard): surfaces must keep min_distance plus what both arms can
  // still travel while braking at the cap.
  double d = arm_distance(t.pn[0], t.pn[1]);
  const double t_hard = std::max(brake_time(0, t.v[0], false), brake_time(1, t.v[1], false));
  if (d < cfg_.min_distance + (t.vpt[0] + t.vpt[1]) * t_hard) {
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      if (cmd_[a].active) {
        t.fl[a] |= kSupBrakeDistance;
        brake(a, t);
      }
    }
    d = arm_distance(t.pn[0], t.pn[1]);
    if (d < cfg_.min_distance) {
      t.res.fault = FaultReason::kBrakeInsufficient;
    }
  }
  t.res.min_distance = d;
}

void Supervisor::predict_layer(Tick& t) noexcept {
  // Soft predictions with the Stopping profile: ask for a controlled stop in time. They
  // fire when motion carries an arm into its margin band (not while it rests in it or
  // moves out of it), so an arm stopped near a limit can be driven away again; inside
  // the band the hard checks still hold the line.
  // Distance (ADR 0092): the hard band of this speed, plus the margin, plus what the arms
  // close at their present closing rate over a Stopping-profile stop. Arms moving fast
  // side by side keep their distance and are not stopped; arms that turn toward each other
  // meet the closing rate at the next tick, and the hard layer bounds the worst case.
  const double d = t.res.min_distance;
  const double t_soft = std::max(brake_time(0, t.v[0], true), brake_time(1, t.v[1], true));
  const double t_hard = std::max(brake_time(0, t.v[0], false), brake_time(1, t.v[1], false));
  // m/s, > 0 converging. The surfaces' closest points move no faster than the link points
  // (convex combinations of them), so the sum of both arms' speeds bounds it; the bound
  // also covers the first tick, before a previous distance exists.
  const double closing = std::min((last_distance_ - d) / cfg_.period_s, t.vpt[0] + t.vpt[1]);
  const bool any_active = cmd_[0].active || cmd_[1].active;
  if (any_active && closing > 0.0 &&
      d < cfg_.min_distance + cfg_.distance_soft_margin + (t.vpt[0] + t.vpt[1]) * t_hard +
              closing * t_soft) {
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      if (cmd_[a].active) {
        t.fl[a] |= kSupPredictDistance;
      }
    }
    t.res.stop_request = true;
  }
  last_distance_ = d;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!cmd_[a].active) {
      continue;
    }
    const JointVec zero{};
    if (zone_hit(a, t.qn[a], t.v[a], true) && !zone_hit(a, cmd_[a].q, zero, true)) {
      t.fl[a] |= kSupPredictZone;
      t.res.stop_request = true;
    }
    if (box_ahead(a, t, brake_time(a, t.v[a], true), cfg_.box_soft_margin) &&
        !box_hit(pts_[a], 0.0, cfg_.box_soft_margin)) {
      t.fl[a] |= kSupPredictBox;
      t.res.stop_request = true;
    }
  }
}

SupervisorResult Supervisor::commit(std::int64_t tick, std::int64_t now_ns, Tick& t,
                                    EventSink* events) noexcept {
  const double dt = cfg_.period_s;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!cmd_[a].active) {
      continue;
    }
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      acc_[a][j] = (t.v[a][j] - cmd_[a].qd[j]) / dt;
    }
    cmd_[a].q = t.qn[a];
    cmd_[a].qd = t.v[a];
    pts_[a] = t.pn[a];
    t.res.flags |= t.fl[a];
    note(tick, now_ns, a, t.fl[a], t.jm[a], events);
  }
  if (t.res.stop_request) {
    ++counters_.stop_requests;
  }
  if (t.res.fault != FaultReason::kNone) {
    ++counters_.faults;
  }
  return t.res;
}

SupervisorResult Supervisor::step(std::int64_t tick, std::int64_t now_ns,
                                  const std::array<JointVec, kin::kArms>& want,
                                  EventSink* events) noexcept {
  Tick t = begin_tick();
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (joint_layer(a, want[a], t)) {
      tcp_layer(a, t);
      zone_box_layer(a, t);
    }
  }
  distance_layer(t);
  predict_layer(t);
  return commit(tick, now_ns, t, events);
}

}  // namespace c3::rt
