// Safety supervisor: each limit with crafted inputs. The wanted positions are pushed far
// beyond the limits on purpose; what leaves the supervisor must stay inside them.
#include "c3/rt/supervisor.hpp"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "c3/kin/fk.hpp"
#include "c3/rt/controller.hpp"
#include "c3/test/alloc_guard.hpp"

namespace c3::rt {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Recorder final : EventSink {
  void emit(const Event& e) noexcept override {
    if (n < events.size())
      events[n] = e;
    ++n;
  }
  std::array<Event, 256> events{};
  std::size_t n = 0;
  bool saw(EventKind k) const {
    for (std::size_t i = 0; i < std::min(n, events.size()); ++i) {
      if (events[i].kind == k)
        return true;
    }
    return false;
  }
};

SafetyConfig base_config() {
  SafetyConfig c = default_controller_config().safety;
  c.period_s = 1e-4;
  return c;
}

JointVec home() {
  return default_home_q();
}

struct DriveResult {
  std::array<JointVec, 2> q_prev{};
  std::array<JointVec, 2> qd_prev{};
  double max_v_ratio = 0.0;
  double max_a_ratio = 0.0;
  bool any_fault = false;
  bool any_stop = false;
  std::uint32_t flags = 0;
  double min_dist = 1e9;
  double max_tcp = 0.0;
};

// Steps the supervisor `ticks` times toward `want` and checks velocity/accel/range on
// every tick from the outputs alone (finite differences).
DriveResult drive(Supervisor& s, const std::array<JointVec, 2>& want, int ticks,
                  Recorder* rec = nullptr) {
  DriveResult r;
  const double dt = s.config().period_s;
  const JointCaps& c = s.caps();
  for (std::size_t a = 0; a < 2; ++a)
    r.q_prev[a] = s.cmd(a).q, r.qd_prev[a] = s.cmd(a).qd;
  for (int k = 0; k < ticks; ++k) {
    SupervisorResult res;
    {
      test::NoAllocGuard g;
      res = s.step(k, std::int64_t{k} * 100'000, want, rec);
    }
    r.any_fault |= res.fault != FaultReason::kNone;
    r.any_stop |= res.stop_request;
    r.flags |= res.flags;
    r.min_dist = std::min(r.min_dist, res.min_distance);
    r.max_tcp = std::max({r.max_tcp, res.tcp_speed[0], res.tcp_speed[1]});
    for (std::size_t a = 0; a < 2; ++a) {
      if (!s.cmd(a).active)
        continue;
      for (std::size_t j = 0; j < 6; ++j) {
        const double q = s.cmd(a).q[j];
        const double v = (q - r.q_prev[a][j]) / dt;
        const double acc = (v - r.qd_prev[a][j]) / dt;
        EXPECT_GE(q, c.q_min[j]) << "arm " << a << " joint " << j << " tick " << k;
        EXPECT_LE(q, c.q_max[j]) << "arm " << a << " joint " << j << " tick " << k;
        r.max_v_ratio = std::max(r.max_v_ratio, std::fabs(v) / c.v_max[j]);
        r.max_a_ratio = std::max(r.max_a_ratio, std::fabs(acc) / c.a_max[j]);
        r.q_prev[a][j] = q;
        r.qd_prev[a][j] = v;
      }
    }
  }
  return r;
}

TEST(Supervisor, ConfigValidates) {
  EXPECT_TRUE(base_config().validate().ok());
  SafetyConfig c = base_config();
  c.velocity_fraction[2] = 1.5;
  EXPECT_FALSE(c.validate().ok());
  c = base_config();
  c.box_min.x = 2.0;
  EXPECT_FALSE(c.validate().ok());
}

TEST(Supervisor, AccelerationCapFromRest) {
  Supervisor s(base_config());
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  std::array<JointVec, 2> want{home(), home()};
  want[0][3] += 1.0;  // a 1 rad jump on J4 in one tick
  Recorder rec;
  const DriveResult r = drive(s, want, 1, &rec);
  EXPECT_NEAR(s.cmd(0).qd[3], s.caps().a_max[3] * 1e-4, 1e-9);
  EXPECT_LE(r.max_a_ratio, 1.0 + 1e-9);
  EXPECT_TRUE(r.flags & kSupAcc);
  EXPECT_TRUE(rec.saw(EventKind::kClampAccel));
  EXPECT_EQ(rec.events[0].arm, 0);
  EXPECT_EQ(rec.events[0].joint, 3);
}

TEST(Supervisor, VelocityCap) {
  Supervisor s(base_config());
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  std::array<JointVec, 2> want{home(), home()};
  want[0][5] += 6.0;  // J6 far away
  const DriveResult r = drive(s, want, 3000);
  EXPECT_LE(r.max_v_ratio, 1.0 + 1e-9);
  EXPECT_GT(r.max_v_ratio, 0.999);  // it does reach the cap
  EXPECT_LE(r.max_a_ratio, 1.0 + 1e-9);
  EXPECT_TRUE(r.flags & kSupVel);
}

TEST(Supervisor, RangeWithBrakingDistance) {
  Supervisor s(base_config());
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  std::array<JointVec, 2> want{home(), home()};
  want[0][3] = 10.0;  // far beyond J4's +200 deg
  const DriveResult r = drive(s, want, 20000);
  EXPECT_LE(r.max_a_ratio, 1.0 + 1e-9);  // it braked within the acceleration cap
  EXPECT_LE(s.cmd(0).q[3], s.caps().q_hi[3] + 1e-9);
  EXPECT_NEAR(s.cmd(0).q[3], s.caps().q_hi[3], 1e-3);  // and it got there
  EXPECT_NEAR(s.cmd(0).qd[3], 0.0, 1e-6);              // creeps to the limit, never past it
  EXPECT_TRUE(r.flags & kSupRange);
  // The lower side too.
  want[0][3] = -10.0;
  const DriveResult r2 = drive(s, want, 30000);
  EXPECT_GE(s.cmd(0).q[3], s.caps().q_lo[3] - 1e-9);
  EXPECT_LE(r2.max_a_ratio, 1.0 + 1e-9);
}

TEST(Supervisor, TcpSpeedCap) {
  SafetyConfig cfg = base_config();
  cfg.zones = {};
  cfg.tcp_speed_max = 0.8;  // J1 at its cap moves the tool tip well above 0.8 m/s here
  Supervisor s(cfg);
  JointVec q = home();
  q[2] = 0.0;  // forearm forward: long lever about J1
  ASSERT_EQ(s.reset_arm(0, q, true), FaultReason::kNone);
  std::array<JointVec, 2> want{q, home()};
  want[0][0] -= 1.2;  // swing J1 outward at full speed
  const DriveResult r = drive(s, want, 3000);
  EXPECT_TRUE(r.flags & kSupTcp);
  EXPECT_LE(r.max_tcp, cfg.tcp_speed_max);  // hard (ADR 0060)
  EXPECT_GT(r.max_tcp, 0.9 * cfg.tcp_speed_max);
  EXPECT_LE(r.max_a_ratio, 1.0 + 1e-9);
}

// The tool tip from kin's FK (not the supervisor's link FK), cell frame.
kin::Vec3 tip_of(const SafetyConfig& c, std::size_t arm, const JointVec& q) {
  kin::Pose wb;
  const Pose3& m = c.mount[arm];
  wb.R << m.r[0], m.r[1], m.r[2], m.r[3], m.r[4], m.r[5], m.r[6], m.r[7], m.r[8];
  wb.t = kin::Vec3(m.t.x, m.t.y, m.t.z);
  const kin::ArmKinematics k = kin::fk_all_world(c.model, wb, q);
  return k.flange().t + c.tool_length * k.flange().R.col(2);
}

// Crafted wants that ask for far more than the TCP cap while the direction of motion and
// the Jacobian keep changing: random far targets (full joint speed), reversals, sweeps of
// the lever arm. The tool tip's speed, measured from consecutive setpoints with kin's FK,
// must never exceed the cap (issue 15: 2.053 m/s against 2.0 on ordinary frame loss).
TEST(Supervisor, TcpSpeedIsHardWhileDirectionAndJacobianChange) {
  for (const double cap : {2.0, 1.0, 0.5}) {
    SafetyConfig cfg = base_config();
    cfg.zones = {};  // only the TCP cap (and the joint caps) shape the motion here
    cfg.tcp_speed_max = cap;
    Supervisor s(cfg);
    ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
    ASSERT_EQ(s.reset_arm(1, home(), false), FaultReason::kNone);
    std::mt19937_64 rng(static_cast<std::uint64_t>(cap * 100));
    auto u = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
    std::array<JointVec, 2> want{home(), home()};
    kin::Vec3 prev = tip_of(cfg, 0, s.cmd(0).q);
    double max_speed = 0.0;
    std::uint64_t over = 0, tcp_ticks = 0;
    int hold = 0;
    for (int t = 0; t < 20'000; ++t) {
      if (--hold <= 0) {
        hold = static_cast<int>(u(20, 400));
        const double mode = u(0, 1);
        if (mode < 0.5) {  // a far target anywhere in a wide, reachable box
          want[0] = {u(-2.5, -0.2), u(-2.0, 0.9), u(-0.6, 3.0), u(-3, 3), u(-2, 2), u(-5, 5)};
        } else if (mode < 0.8) {  // reverse: back where it came from, past it
          for (std::size_t j = 0; j < 6; ++j)
            want[0][j] = s.cmd(0).q[j] - 2.0 * (want[0][j] - s.cmd(0).q[j]);
        } else {  // swing J1 while J2/J3 stretch or fold the arm (the lever changes)
          want[0] = s.cmd(0).q;
          want[0][0] += u(-2, 2);
          want[0][1] += u(-1.5, 1.5);
          want[0][2] += u(-2, 2);
        }
        for (std::size_t j = 0; j < 6; ++j)
          want[0][j] = std::clamp(want[0][j], s.caps().q_lo[j], s.caps().q_hi[j]);
      }
      const SupervisorResult res = s.step(t, 0, want, nullptr);
      ASSERT_EQ(res.fault, FaultReason::kNone) << t;
      if (res.flags & kSupTcp)
        ++tcp_ticks;
      const kin::Vec3 tip = tip_of(cfg, 0, s.cmd(0).q);
      const double speed = (tip - prev).norm() / cfg.period_s;
      prev = tip;
      max_speed = std::max(max_speed, speed);
      if (speed > cap * (1.0 + 1e-9))
        ++over;
    }
    EXPECT_EQ(over, 0U) << "cap " << cap << ": max tool tip speed " << max_speed;
    EXPECT_LE(max_speed, cap * (1.0 + 1e-9)) << cap;
    EXPECT_GT(max_speed, 0.9 * cap) << cap;  // the cap was reached: the test could fail
    EXPECT_GT(tcp_ticks, 500U) << cap;
  }
}

TEST(Supervisor, TcpBrakeBoundCoversTheBrake) {
  // The bound the TCP layer admits states with, against the brake it stands for: from
  // random fast states, brake at the caps tick by tick and measure each tick's tool-tip
  // speed with kin's FK. Every one is within the bound computed at the start.
  SafetyConfig cfg = base_config();
  cfg.zones = {};
  Supervisor s(cfg);
  std::mt19937_64 rng(77);
  auto u = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  double worst = 0.0;  // max over states of (max brake speed / bound)
  for (int i = 0; i < 80; ++i) {
    JointVec q{u(-2, 2), u(-1.5, 0.8), u(0, 2.5), u(-3, 3), u(-2, 2), u(-3, 3)};
    JointVec v{};
    for (std::size_t j = 0; j < 6; ++j)
      v[j] = u(-1, 1) * s.caps().v_max[j];
    LinkPoints p{};
    TipJacobian jac{};
    link_points(cfg.model, cfg.mount[0], cfg.tool_length, q, p, &jac);
    const double bound = s.tcp_brake_bound(jac, v);
    kin::Vec3 prev = tip_of(cfg, 0, q);
    double mx = 0.0;
    for (int n = 0; n < 2000; ++n) {
      bool moving = false;
      for (std::size_t j = 0; j < 6; ++j) {
        const double dv = s.caps().a_max[j] * cfg.period_s;
        v[j] = std::fabs(v[j]) <= dv ? 0.0 : v[j] - std::copysign(dv, v[j]);
        q[j] += v[j] * cfg.period_s;
        moving = moving || v[j] != 0.0;
      }
      const kin::Vec3 tip = tip_of(cfg, 0, q);
      mx = std::max(mx, (tip - prev).norm() / cfg.period_s);
      prev = tip;
      if (!moving)
        break;
    }
    ASSERT_LE(mx, bound * (1.0 + 1e-9)) << i;
    worst = std::max(worst, mx / bound);
  }
  std::printf("max brake speed / bound over 80 states: %.3f\n", worst);
}

TEST(Supervisor, ForbiddenZoneIsNeverEntered) {
  SafetyConfig cfg = base_config();
  Supervisor s(cfg);
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  std::array<JointVec, 2> want{home(), home()};
  want[0][0] = 90 * kDeg;  // left arm J1 straight at the right arm: inside zone 0
  Recorder rec;
  const DriveResult r = drive(s, want, 10000, &rec);
  EXPECT_TRUE(r.flags & kSupBrakeZone);
  EXPECT_TRUE(r.flags & kSupPredictZone);
  EXPECT_TRUE(r.any_stop);
  EXPECT_FALSE(r.any_fault);
  EXPECT_LE(r.max_a_ratio, 1.0 + 1e-9);
  for (const Zone& z : cfg.zones[0]) {
    const JointVec& q = s.cmd(0).q;
    const Point2 p = z.plane == ZonePlane::kQ1Q2 ? Point2{q[0], q[1]} : Point2{q[1], q[2]};
    EXPECT_FALSE(point_in_polygon(z, p));
  }
  EXPECT_LT(s.cmd(0).q[0], 60 * kDeg);
  EXPECT_GT(s.cmd(0).q[0], 40 * kDeg);  // it got close: the zone, not something else, stopped it
  EXPECT_TRUE(rec.saw(EventKind::kBrakeZone));
}

TEST(Supervisor, InterArmDistanceKeepsTheMinimum) {
  SafetyConfig cfg = base_config();
  cfg.zones = {};  // only the capsules protect here
  cfg.tcp_speed_max = 5.0;
  Supervisor s(cfg);
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  ASSERT_EQ(s.reset_arm(1, home(), true), FaultReason::kNone);
  std::array<JointVec, 2> want{home(), home()};
  want[0][0] = 90 * kDeg;   // left arm toward the right one
  want[1][0] = -90 * kDeg;  // right arm toward the left one
  const DriveResult r = drive(s, want, 10000);
  EXPECT_TRUE(r.flags & kSupBrakeDistance);
  EXPECT_TRUE(r.any_stop);
  EXPECT_FALSE(r.any_fault);
  EXPECT_GE(r.min_dist, cfg.min_distance);
  EXPECT_LT(r.min_dist, cfg.min_distance + 0.15);  // it came close: the distance stopped it
  EXPECT_LE(r.max_a_ratio, 1.0 + 1e-9);
  EXPECT_GE(s.arm_distance(s.points(0), s.points(1)), cfg.min_distance);
}

TEST(Supervisor, CellBox) {
  SafetyConfig cfg = base_config();
  cfg.box_min.z = -0.75;  // a raised floor
  Supervisor s(cfg);
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  std::array<JointVec, 2> want{home(), home()};
  want[0][1] = 60 * kDeg;  // swing the upper arm: the tool goes down and out
  want[0][2] = -40 * kDeg;
  const DriveResult r = drive(s, want, 10000);
  EXPECT_TRUE(r.flags & (kSupBrakeBox | kSupPredictBox));
  EXPECT_FALSE(r.any_fault);
  for (std::size_t i = kShoulder; i < kLinkPointCount; ++i) {
    EXPECT_GE(s.points(0)[i].z, cfg.box_min.z);
  }
}

TEST(Supervisor, NonFiniteTargetIsRefusedAndFaults) {
  Supervisor s(base_config());
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  std::array<JointVec, 2> want{home(), home()};
  want[0][2] = std::nan("");
  const SupervisorResult res = s.step(0, 0, want, nullptr);
  EXPECT_EQ(res.fault, FaultReason::kNonFiniteTarget);
  EXPECT_TRUE(res.flags & kSupNonFinite);
  for (double q : s.cmd(0).q)
    EXPECT_TRUE(std::isfinite(q));
}

TEST(Supervisor, UnsafeStartStateIsAFault) {
  Supervisor s(base_config());
  JointVec q = home();
  q[0] = 90 * kDeg;  // inside the left arm's (q1,q2) zone
  EXPECT_EQ(s.reset_arm(0, q, true), FaultReason::kUnsafeStartState);
  q = home();
  q[1] = 80 * kDeg;  // beyond J2's +65 deg
  EXPECT_EQ(s.reset_arm(0, q, true), FaultReason::kUnsafeStartState);
  EXPECT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
}

TEST(Supervisor, OrdinaryMotionIsNotClipped) {
  // A 1 Hz, 0.1 rad sine on every joint: well inside every cap; nothing may intervene.
  Supervisor s(base_config());
  ASSERT_EQ(s.reset_arm(0, home(), true), FaultReason::kNone);
  ASSERT_EQ(s.reset_arm(1, home(), true), FaultReason::kNone);
  std::uint32_t flags = 0;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * 1e-4;
    std::array<JointVec, 2> want{home(), home()};
    for (std::size_t j = 0; j < 6; ++j) {
      want[0][j] += 0.1 * (1.0 - std::cos(2 * std::numbers::pi * 1.0 * t));
      want[1][j] += 0.1 * (1.0 - std::cos(2 * std::numbers::pi * 1.0 * t));
    }
    want[1][0] = -want[1][0];
    const SupervisorResult r = s.step(k, std::int64_t{k} * 100'000, want, nullptr);
    flags |= r.flags;
    for (std::size_t j = 0; j < 6; ++j) {
      ASSERT_NEAR(s.cmd(0).q[j], want[0][j], 1e-9) << k;
    }
  }
  EXPECT_EQ(flags & (kSupVel | kSupAcc | kSupRange | kSupTcp | kSupBrakeZone | kSupBrakeBox |
                     kSupBrakeDistance),
            0U);
}

}  // namespace
}  // namespace c3::rt
