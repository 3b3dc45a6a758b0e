// Randomised adversarial run: >= 1e6 RT ticks of jumping, extreme and flickering input,
// with an INDEPENDENT checker on every setpoint that leaves for the bus; the soak
// (Adversarial.Soak, label soak) runs the same phases with other seeds in shards of
// 2.5e6 ticks, 1e7 per CI run (tests/rt/CMakeLists.txt). The checker
// shares no code with the supervisor: its own DH forward kinematics (4x4 matrices, the
// q -> theta mapping re-typed from C3.md), its own capsule distance (golden-section
// search), its own polygon test (winding number), and limits taken from the catalogue
// data and the config's numbers, not from the supervisor's derived caps. It checks joint
// positions, velocities and accelerations, zones, the inter-arm distance and the tool
// tip's speed (TCP cap, hard since ADR 0060).
//   phase A: hand frames through the whole IK step (jumps, extreme positions and
//            velocities, random orientations, NaNs, presence flicker, id changes,
//            irregular and missing frames)
//   phase B: raw JointTargets over the whole joint range (zones, collisions, limits),
//            bypassing the IK step, so the supervisor alone must keep everything safe
//   phase C: as B with the zones removed and J1 driven toward the other arm, so that the
//            capsule distance alone has to keep the arms apart
// The test links an optimised build of the RT sources (c3_rt_opt, still sanitised) so
// that a million ticks stay fast under ASan.
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "c3/hal/sim_bus.hpp"
#include "c3/kin/fk.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/controller.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// ---------------------------------------------------------------------------------------
// Independent checker.
struct M4 {
  double m[4][4];
};

M4 mul(const M4& a, const M4& b) {
  M4 r{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      double s = 0;
      for (int k = 0; k < 4; ++k)
        s += a.m[i][k] * b.m[k][j];
      r.m[i][j] = s;
    }
  return r;
}

M4 dh(double a, double alpha, double d, double theta) {
  const double ct = std::cos(theta), st = std::sin(theta), ca = std::cos(alpha),
               sa = std::sin(alpha);
  return M4{{{ct, -st * ca, st * sa, a * ct},
             {st, ct * ca, -ct * sa, a * st},
             {0, sa, ca, d},
             {0, 0, 0, 1}}};
}

struct P3 {
  double x, y, z;
};
P3 sub(P3 a, P3 b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
P3 add(P3 a, P3 b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
P3 scl(double s, P3 a) {
  return {s * a.x, s * a.y, s * a.z};
}
double dotp(P3 a, P3 b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
double len(P3 a) {
  return std::sqrt(dotp(a, a));
}

double point_segment(P3 p, P3 a, P3 b) {
  const P3 ab = sub(b, a);
  const double l2 = dotp(ab, ab);
  const double t = l2 > 0 ? std::clamp(dotp(sub(p, a), ab) / l2, 0.0, 1.0) : 0.0;
  return len(sub(p, add(a, scl(t, ab))));
}

// Convex in s: golden-section search plus both end points.
double seg_seg(P3 a0, P3 a1, P3 b0, P3 b1) {
  auto f = [&](double s) { return point_segment(add(a0, scl(s, sub(a1, a0))), b0, b1); };
  double lo = 0, hi = 1;
  const double g = (std::sqrt(5.0) - 1) / 2;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo), f1 = f(x1), f2 = f(x2);
  for (int i = 0; i < 55; ++i) {  // interval 0.618^55 < 1e-11 of the segment
    if (f1 < f2) {
      hi = x2, x2 = x1, f2 = f1, x1 = hi - g * (hi - lo), f1 = f(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2, x2 = lo + g * (hi - lo), f2 = f(x2);
    }
  }
  return std::min({f1, f2, f(0.0), f(1.0)});
}

struct Checker {
  // Data straight from the sources: Epson ranges (C3.md), Table 4.1 speeds, the config's
  // fractions, the C3.md DH table and q -> theta mapping, kin's default cell (0.6 m apart).
  double q_min[6] = {-170 * kDeg, -160 * kDeg, -51 * kDeg, -200 * kDeg, -135 * kDeg, -360 * kDeg};
  double q_max[6] = {170 * kDeg, 65 * kDeg, 225 * kDeg, 200 * kDeg, 135 * kDeg, 360 * kDeg};
  double speed[6] = {450 * kDeg, 450 * kDeg, 514 * kDeg, 553 * kDeg, 553 * kDeg, 720 * kDeg};
  std::array<double, 6> v_frac{}, accel_ramp_s{};
  double dt, min_dist, tool, tcp_max;
  std::array<double, 6> radius{};
  const SafetyConfig* safety;
  double base_y[2] = {0.30, -0.30};

  std::array<std::array<double, 6>, 2> q_prev{}, v_prev{};
  std::array<P3, 2> tip_prev{};
  std::array<bool, 2> was_active{};
  std::uint64_t checked = 0, violations = 0, near_pairs = 0;
  double min_seen = 1e9;
  double max_v_ratio = 0, max_a_ratio = 0, max_tcp_ratio = 0;

  void points(std::size_t arm, const std::array<double, 6>& q, std::array<P3, 7>& out) const {
    const double th[6] = {q[0], -q[1] - kPi / 2, -q[2], -q[3], -q[4], -q[5]};
    const double a[6] = {0.100, 0.250, 0, 0, 0, 0};
    const double al[6] = {-kPi / 2, 0, -kPi / 2, kPi / 2, -kPi / 2, 0};
    const double d[6] = {0.320, 0, 0, 0.250, 0, 0.065};
    // world_from_base = Trans(0, y, 0) * RotX(pi).
    M4 t{{{1, 0, 0, 0}, {0, -1, 0, base_y[arm]}, {0, 0, -1, 0}, {0, 0, 0, 1}}};
    auto pt = [](const M4& m) { return P3{m.m[0][3], m.m[1][3], m.m[2][3]}; };
    out[0] = pt(t);
    M4 col = mul(t, M4{{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0.320}, {0, 0, 0, 1}}});
    out[1] = pt(col);
    std::array<M4, 7> f{};
    f[0] = t;
    for (int i = 0; i < 6; ++i)
      f[i + 1] = mul(f[i], dh(a[i], al[i], d[i], th[i]));
    out[2] = pt(f[1]);
    out[3] = pt(f[2]);
    out[4] = pt(f[4]);
    out[5] = pt(f[6]);
    out[6] = add(out[5], scl(tool, P3{f[6].m[0][2], f[6].m[1][2], f[6].m[2][2]}));
  }

  static bool in_polygon(const Zone& z, double u, double v) {
    // Winding number (boundary counts as inside via a tiny tolerance on the edge).
    int wn = 0;
    const std::size_t n = z.vertices.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Point2 a = z.vertices[i], b = z.vertices[(i + 1) % n];
      const double cross = (b.u - a.u) * (v - a.v) - (u - a.u) * (b.v - a.v);
      const double seg = std::hypot(b.u - a.u, b.v - a.v);
      if (std::fabs(cross) <= 1e-12 * seg && u >= std::min(a.u, b.u) - 1e-12 &&
          u <= std::max(a.u, b.u) + 1e-12 && v >= std::min(a.v, b.v) - 1e-12 &&
          v <= std::max(a.v, b.v) + 1e-12)
        return true;
      if (a.v <= v) {
        if (b.v > v && cross > 0)
          ++wn;
      } else if (b.v <= v && cross < 0) {
        --wn;
      }
    }
    return wn != 0;
  }

  void fail(const char* what, std::size_t arm, int j, double value, double limit) {
    ++violations;
    if (violations <= 10) {
      ADD_FAILURE() << "checker: " << what << " arm " << arm << " joint " << j + 1 << " value "
                    << value << " limit " << limit << " (setpoint " << checked << ")";
    }
  }

  void check(const hal::Setpoints& sp) {
    ++checked;
    std::array<std::array<P3, 7>, 2> pts{};
    std::array<bool, 2> active{sp.active[0], sp.active[1]};
    for (std::size_t arm = 0; arm < 2; ++arm) {
      std::array<double, 6> q{};
      for (int j = 0; j < 6; ++j)
        q[j] = sp.q_rad[arm * 6 + j];
      points(arm, q, pts[arm]);
      if (!active[arm]) {
        was_active[arm] = false;
        continue;
      }
      for (int j = 0; j < 6; ++j) {
        if (!(q[j] >= q_min[j] && q[j] <= q_max[j]))
          fail("position", arm, j, q[j], q[j] < 0 ? q_min[j] : q_max[j]);
        if (was_active[arm]) {
          const double v = (q[j] - q_prev[arm][j]) / dt;
          const double acc = (v - v_prev[arm][j]) / dt;
          const double vcap = v_frac[j] * speed[j];
          const double acap = speed[j] / accel_ramp_s[j];
          max_v_ratio = std::max(max_v_ratio, std::fabs(v) / vcap);
          max_a_ratio = std::max(max_a_ratio, std::fabs(acc) / acap);
          if (std::fabs(v) > vcap * (1 + 1e-6) + 1e-9)
            fail("velocity", arm, j, v, vcap);
          if (std::fabs(acc) > acap * (1 + 1e-6) + 1e-6)
            fail("acceleration", arm, j, acc, acap);
          v_prev[arm][j] = v;
        } else {
          v_prev[arm][j] = 0.0;  // activation starts at rest (servo on)
        }
        q_prev[arm][j] = q[j];
      }
      if (was_active[arm]) {
        const double tcp = len(sub(pts[arm][6], tip_prev[arm])) / dt;
        max_tcp_ratio = std::max(max_tcp_ratio, tcp / tcp_max);
        if (tcp > tcp_max * (1 + 1e-9))
          fail("tool tip speed", arm, -1, tcp, tcp_max);
      }
      tip_prev[arm] = pts[arm][6];
      was_active[arm] = true;
      for (const Zone& z : safety->zones[arm]) {
        const bool p12 = z.plane == ZonePlane::kQ1Q2;
        if (in_polygon(z, p12 ? q[0] : q[1], p12 ? q[1] : q[2]))
          fail("zone", arm, p12 ? 0 : 1, q[0], 0);
      }
    }
    if (!active[0] && !active[1])
      return;
    // Capsules: consecutive key points, tool included.
    double best = 1e9;
    for (int i = 0; i < 6; ++i) {
      for (int k = 0; k < 6; ++k) {
        const P3 ca = scl(0.5, add(pts[0][i], pts[0][i + 1]));
        const P3 cb = scl(0.5, add(pts[1][k], pts[1][k + 1]));
        const double ra = 0.5 * len(sub(pts[0][i + 1], pts[0][i])) + radius[i];
        const double rb = 0.5 * len(sub(pts[1][k + 1], pts[1][k])) + radius[k];
        const double lower = len(sub(ca, cb)) - ra - rb;
        if (lower > min_dist + 0.05) {
          best = std::min(best, lower);
          continue;
        }
        ++near_pairs;
        best = std::min(best, seg_seg(pts[0][i], pts[0][i + 1], pts[1][k], pts[1][k + 1]) -
                                  radius[i] - radius[k]);
      }
    }
    min_seen = std::min(min_seen, best);
    if (best < min_dist - 1e-9)
      fail("inter-arm distance", 2, -1, best, min_dist);
  }
};

// A bus that runs the checker on every setpoint that leaves, then forwards to the plant.
class CheckedBus final : public hal::ServoBus {
 public:
  CheckedBus(hal::ServoBus& inner, Checker& c) : inner_(inner), c_(c) {}
  hal::BusStatus open() override { return inner_.open(); }
  void close() override { inner_.close(); }
  hal::BusStatus read_feedback(std::int64_t now, hal::Feedback& out) noexcept override {
    return inner_.read_feedback(now, out);
  }
  hal::BusStatus write_setpoints(std::int64_t now, const hal::Setpoints& sp) noexcept override {
    c_.check(sp);
    return inner_.write_setpoints(now, sp);
  }
  hal::BusStatus request_power(kin::Arm a, bool on) noexcept override {
    return inner_.request_power(a, on);
  }
  hal::BusStatus quick_stop(kin::Arm a) noexcept override { return inner_.quick_stop(a); }
  hal::BusStatus disable_now(kin::Arm a) noexcept override { return inner_.disable_now(a); }
  hal::BusStatus fault_reset() noexcept override { return inner_.fault_reset(); }
  std::int32_t exchange_period_ticks() const noexcept override { return 1; }
  const char* name() const noexcept override { return "checked"; }

 private:
  hal::ServoBus& inner_;
  Checker& c_;
};

TEST(Adversarial, CheckerAgreesWithKinForwardKinematics) {
  // The checker's FK must itself be right, or its verdicts mean nothing.
  Checker c;
  c.tool = 0.0;
  const kin::CellModel cell = kin::make_default_cell();
  std::mt19937_64 rng(11);
  for (int i = 0; i < 200; ++i) {
    std::array<double, 6> q{};
    for (int j = 0; j < 6; ++j)
      q[j] = std::uniform_real_distribution<double>(c.q_min[j], c.q_max[j])(rng);
    for (std::size_t arm = 0; arm < 2; ++arm) {
      std::array<P3, 7> p{};
      c.points(arm, q, p);
      const kin::ArmKinematics k = kin::fk_all_world(cell.arm[arm], cell.world_from_base[arm], q);
      const kin::Vec3 f = k.at(kin::KeyPoint::kFlange);
      ASSERT_NEAR(p[5].x, f.x(), 1e-9);
      ASSERT_NEAR(p[5].y, f.y(), 1e-9);
      ASSERT_NEAR(p[5].z, f.z(), 1e-9);
      const kin::Vec3 e = k.at(kin::KeyPoint::kElbow);
      ASSERT_NEAR(p[3].x, e.x(), 1e-9);
      ASSERT_NEAR(p[3].z, e.z(), 1e-9);
    }
  }
}

struct Adversary {
  std::mt19937_64 rng{20260613};
  double u(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  bool chance(double p) { return u(0, 1) < p; }
  c3::Vec3 unit() {
    c3::Vec3 v{u(-1, 1), u(-1, 1), u(-1, 1)};
    const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + 1e-12;
    return {v[0] / n, v[1] / n, v[2] / n};
  }
};

struct Totals {
  std::uint64_t ticks = 0, faults = 0, teleop_ticks = 0, stops = 0;
  std::array<std::uint64_t, 5> in_state{};
  std::uint64_t jogs = 0;
  FaultReason last_fault = FaultReason::kNone;
};

enum class Phase { kHands, kTargets, kTargetsNoZones };

void run_phase(Phase phase, int ticks, std::uint64_t seed, Checker& chk, Totals& tot) {
  ControllerConfig cfg = default_controller_config();
  if (phase == Phase::kTargetsNoZones)
    cfg.safety.zones = {};
  chk.safety = &cfg.safety;
  chk.v_frac = cfg.safety.velocity_fraction;
  chk.accel_ramp_s = cfg.safety.accel_ramp_s;
  chk.dt = static_cast<double>(cfg.period_ns) * 1e-9;
  chk.min_dist = cfg.safety.min_distance;
  chk.tool = cfg.safety.tool_length;
  chk.tcp_max = cfg.safety.tcp_speed_max;
  for (std::size_t i = 0; i < 6; ++i)
    chk.radius[i] = cfg.safety.capsule_radius[i];
  chk.was_active = {false, false};

  hal::SimBusConfig sc;
  sc.initial_q = test_rig::home_all();
  sc.enable_delay_s = 0.002;
  auto plant = std::make_unique<hal::SimBus>(sc);
  CheckedBus bus(*plant, chk);
  EXPECT_EQ(bus.open(), hal::BusStatus::kOk);
  auto ctl = std::make_unique<Controller>(cfg, bus);
  Adversary adv;
  adv.rng.seed(seed);

  std::int64_t now = 1'000'000'000;
  std::int64_t next_frame = now;
  std::uint64_t seq = 0;
  State prev = State::kServoOff;
  std::array<std::int32_t, 2> ids{1, 2};
  std::array<c3::Vec3, 2> pos{c3::Vec3{-80, 220, 0}, c3::Vec3{80, 220, 0}};
  std::array<c3::Vec3, 2> nrm{c3::Vec3{0, -1, 0}, c3::Vec3{0, -1, 0}};
  std::array<c3::Vec3, 2> dir{c3::Vec3{0, 0, -1}, c3::Vec3{0, 0, -1}};
  std::uint64_t target_seq = 0;
  int standby_run = 0;

  for (int tick = 0; tick < ticks; ++tick) {
    const State s = ctl->state();
    if (s == State::kServoOff)
      (void)ctl->servo_on();
    if (s == State::kFault) {
      ++tot.faults;
      tot.last_fault = ctl->last_fault();
      (void)ctl->reset();
    }
    if (s == State::kStopping && prev != State::kStopping)
      ++tot.stops;
    // Wild input can leave an arm at rest beyond the clutch's capture tolerance of its
    // safe box; then, as an operator would, jog it home (servo off, move, servo on).
    if (s == State::kStandby) {
      ++standby_run;
    } else {
      standby_run = 0;
    }
    if (phase == Phase::kHands && standby_run > 20000) {
      (void)ctl->servo_off();
      ctl->rt_step(now);
      now += cfg.period_ns;
      plant->set_state(test_rig::home_all());
      standby_run = 0;
      ++tot.jogs;
      ++tot.ticks;
      continue;
    }
    if (s == State::kTeleop)
      ++tot.teleop_ticks;
    ++tot.in_state[static_cast<std::size_t>(s)];
    prev = s;

    if (now >= next_frame) {
      if (phase == Phase::kHands) {
        comms::HandFrame f;
        f.timestamp_ns = now;
        f.sequence = ++seq;
        for (std::size_t h = 0; h < 2; ++h) {
          comms::HandSample& hs = f.hands[h];
          if (adv.chance(0.005))
            ids[h] += 1;           // re-acquired
          if (adv.chance(0.03)) {  // jump anywhere, far beyond the box too
            pos[h] = {adv.u(-400, 400), adv.u(-50, 700), adv.u(-400, 400)};
          } else {  // or wander fast
            for (int k = 0; k < 3; ++k)
              pos[h][k] += adv.u(-12, 12);
          }
          if (adv.chance(0.03))
            nrm[h] = adv.unit(), dir[h] = adv.unit();
          hs.present = !adv.chance(0.01);  // flicker
          hs.tracking_id = ids[h];
          hs.palm_position_mm = pos[h];
          hs.palm_velocity_mm_s =
              adv.chance(0.05) ? c3::Vec3{adv.u(-1e4, 1e4), adv.u(-1e4, 1e4), adv.u(-1e4, 1e4)}
                               : c3::Vec3{adv.u(-150, 150), adv.u(-150, 150), adv.u(-150, 150)};
          hs.palm_normal = nrm[h];
          hs.direction = adv.chance(0.01) ? nrm[h] : dir[h];  // degenerate basis
          hs.confidence = static_cast<float>(adv.u(0, 1));
          if (adv.chance(0.002))
            hs.palm_position_mm[1] = std::nan("");
        }
        ctl->ik_process(f, now);
      } else {
        const RtPublished p = ctl->published();
        JointTarget t;
        t.seq = ++target_seq;
        t.epoch = p.epoch;
        t.segment_s = adv.u(0.001, 0.06);
        for (std::size_t a = 0; a < 2; ++a) {
          t.arm[a].valid = !adv.chance(0.01);
          for (std::size_t j = 0; j < 6; ++j) {
            double lo = chk.q_min[j] - 0.3, hi = chk.q_max[j] + 0.3;  // beyond the range
            if (phase == Phase::kTargetsNoZones && j == 0) {
              lo = a == 0 ? -0.2 : -2.2;  // J1 toward the other arm
              hi = a == 0 ? 2.2 : 0.2;
            }
            if (adv.chance(0.2)) {
              t.arm[a].q[j] = adv.u(lo, hi);  // jump
            } else {
              t.arm[a].q[j] = std::clamp(p.q_cmd[a][j] + adv.u(-0.3, 0.3), lo, hi);
            }
            t.arm[a].qd[j] = adv.u(-20, 20);
          }
        }
        (void)ctl->submit_target(t);
      }
      // Irregular frame timing, sometimes a long gap (stale input).
      next_frame = now + static_cast<std::int64_t>(adv.chance(0.003) ? adv.u(0.05, 0.2) * 1e9
                                                                     : adv.u(0.001, 0.03) * 1e9);
    }
    ctl->rt_step(now);
    now += cfg.period_ns;
    ++tot.ticks;
    if (std::getenv("C3_ADV_DEBUG") != nullptr && tick % 20000 == 0) {
      std::printf(
          "tick %d state %s ik status %s/%s engaged %llu/%llu mapfail %llu/%llu ikfail %llu/%llu\n",
          tick, to_string(ctl->state()), to_string(ctl->ik().arm_status(0)),
          to_string(ctl->ik().arm_status(1)), (unsigned long long)ctl->ik().counters(0).engaged,
          (unsigned long long)ctl->ik().counters(1).engaged,
          (unsigned long long)ctl->ik().counters(0).map_failures,
          (unsigned long long)ctl->ik().counters(1).map_failures,
          (unsigned long long)ctl->ik().counters(0).ik_failures,
          (unsigned long long)ctl->ik().counters(1).ik_failures);
    }
    if (tick % 4096 == 0) {  // drain the rings like the logger
      RtTelemetry rt;
      while (ctl->rt_telemetry().try_pop(rt)) {
      }
      IkTelemetry ik;
      while (ctl->ik_telemetry().try_pop(ik)) {
      }
      Event e;
      while (ctl->rt_events().try_pop(e)) {
      }
      while (ctl->ik_events().try_pop(e)) {
      }
    }
  }
}

// Phases A, B, C with ticks ta, tb, tc and seeds s, s + 1, s + 2, then every check.
void run_and_check(std::uint64_t s, int ta, int tb, int tc) {
  Checker chk;
  std::array<Totals, 3> tot{};
  run_phase(Phase::kHands, ta, s, chk, tot[0]);
  const std::uint64_t near_a = chk.near_pairs;
  run_phase(Phase::kTargets, tb, s + 1, chk, tot[1]);
  const std::uint64_t near_b = chk.near_pairs - near_a;
  run_phase(Phase::kTargetsNoZones, tc, s + 2, chk, tot[2]);
  const std::uint64_t near_c = chk.near_pairs - near_a - near_b;
  for (std::size_t i = 0; i < 3; ++i) {
    std::printf(
        "phase %c: ticks %llu (off/standby/teleop/stopping/fault %llu/%llu/%llu/%llu/%llu), "
        "teleop ticks %llu, stops %llu, jogs home %llu, faults %llu (last %s)\n",
        static_cast<char>('A' + i), static_cast<unsigned long long>(tot[i].ticks),
        static_cast<unsigned long long>(tot[i].in_state[0]),
        static_cast<unsigned long long>(tot[i].in_state[1]),
        static_cast<unsigned long long>(tot[i].in_state[2]),
        static_cast<unsigned long long>(tot[i].in_state[3]),
        static_cast<unsigned long long>(tot[i].in_state[4]),
        static_cast<unsigned long long>(tot[i].teleop_ticks),
        static_cast<unsigned long long>(tot[i].stops), static_cast<unsigned long long>(tot[i].jogs),
        static_cast<unsigned long long>(tot[i].faults), to_string(tot[i].last_fault));
  }
  std::printf(
      "checker: %llu setpoints, %llu violations, min distance %.4f m, max |v|/cap %.4f, "
      "max |a|/cap %.4f, max TCP speed/cap %.4f, near capsule pairs A/B/C %llu/%llu/%llu\n",
      static_cast<unsigned long long>(chk.checked), static_cast<unsigned long long>(chk.violations),
      chk.min_seen, chk.max_v_ratio, chk.max_a_ratio, chk.max_tcp_ratio,
      static_cast<unsigned long long>(near_a), static_cast<unsigned long long>(near_b),
      static_cast<unsigned long long>(near_c));
  EXPECT_GE(chk.checked, static_cast<std::uint64_t>(ta) + static_cast<std::uint64_t>(tb) +
                             static_cast<std::uint64_t>(tc));
  EXPECT_EQ(chk.violations, 0U);
  for (const Totals& t : tot)
    EXPECT_EQ(t.faults, 0U) << to_string(t.last_fault);
  // The run must have been adversarial for real: teleoperation in every phase, many
  // stops, the caps reached, and the arms close to each other in phase C.
  EXPECT_GT(tot[0].teleop_ticks, tot[0].ticks / 5);
  EXPECT_GT(tot[1].teleop_ticks, tot[1].ticks / 10);
  // C keeps the arms in each other's margin band.
  EXPECT_GT(tot[2].teleop_ticks, static_cast<std::uint64_t>(tc) / 60);
  for (const Totals& t : tot)
    EXPECT_GT(t.stops, 20U);
  EXPECT_GT(near_c, 10000U);
  EXPECT_LT(chk.min_seen, chk.min_dist + 0.05);
  EXPECT_GT(chk.max_v_ratio, 0.99);
  EXPECT_GT(chk.max_a_ratio, 0.99);
  EXPECT_GT(chk.max_tcp_ratio, 0.9);  // the TCP cap was reached too
}

TEST(Adversarial, MillionTicksNothingUnsafeLeaves) {
  run_and_check(1, 400'000, 300'000, 300'000);
}

// The soak (label soak): C3_SOAK_SHARD=i runs 2.5e6 ticks (1e6 A, 0.75e6 B, 0.75e6 C) with
// seeds of its own; CTest runs the shards as separate tests, in parallel. Without the
// variable (a plain run of the binary) it is skipped.
TEST(Adversarial, Soak) {
  const char* shard = std::getenv("C3_SOAK_SHARD");
  if (shard == nullptr)
    GTEST_SKIP() << "C3_SOAK_SHARD not set (CTest's test_rt_adversarial_soak_* set it)";
  const auto i = static_cast<std::uint64_t>(std::strtoull(shard, nullptr, 10));
  std::printf("soak shard %llu\n", static_cast<unsigned long long>(i));
  run_and_check(1000 + 10 * i, 1'000'000, 750'000, 750'000);
}

}  // namespace
}  // namespace c3::rt
