// Damped least squares: exact away from singularities, thresholds derived from the arm,
// bounded joint rates on every singularity, speed-limit scaling, statuses, no allocation.
#include <array>
#include <cmath>

#include <gtest/gtest.h>

#include "c3/test/alloc_guard.hpp"

#include "kin_test_util.hpp"

namespace {

using namespace c3::kin;
using c3::Result;
using c3::kin::test::JointSampler;

TEST(Dls, ThresholdsAreDerivedFromThisArm) {
  const ArmModel m = c3_default_model();
  const DlsTuning t = dls_tuning(m, DlsConfig{});
  // docs/kinematics.md: 1 rad/s / 553 deg/s; 0.5 m/s * 0.5 m / (0.0625 m^2 * 514 deg/s);
  // 0.5 m/s / (450 deg/s * 0.6 m); max(1, 1) / (2 * 450 deg/s).
  EXPECT_NEAR(t.m0_wrist, 1.0 / deg2rad(553.0), 1e-15);
  EXPECT_NEAR(t.m0_wrist, 0.1036, 1e-4);
  EXPECT_NEAR(rad2deg(std::asin(t.m0_wrist)), 5.9, 0.05);  // C3.md: 5.9 deg at 1 rad/s
  EXPECT_NEAR(t.m0_elbow, 0.4459, 1e-4);
  EXPECT_NEAR(t.m0_shoulder, 0.1061, 1e-4);
  EXPECT_NEAR(t.lambda_max, 0.0637, 1e-4);
}

TEST(Dls, ConfigValidation) {
  DlsConfig c;
  EXPECT_TRUE(c.validate().ok());
  c.linear_speed_design = 0.0;
  EXPECT_EQ(c.validate().key, "dls.linear_speed_design_m_s");
  c = DlsConfig{};
  c.angular_speed_design = INFINITY;
  EXPECT_EQ(c.validate().key, "dls.angular_speed_design_rad_s");
  c = DlsConfig{};
  c.char_length = -0.5;
  EXPECT_EQ(c.validate().key, "dls.char_length_m");
}

TEST(Dls, ExactInverseAwayFromSingularities) {
  const ArmModel m = c3_default_model();
  DlsConfig cfg;
  cfg.scale_to_limits = false;
  const DlsSolver dls(m, cfg);
  const DlsTuning& t = dls.tuning();
  JointSampler s(m, 21);
  int checked = 0;
  for (int n = 0; n < 3000 && checked < 500; ++n) {
    const JointArray q = s();
    const SingularityMeasures sm = singularity_measures(m, q);
    if (sm.wrist < t.m0_wrist || sm.elbow < t.m0_elbow || sm.shoulder < t.m0_shoulder) {
      continue;
    }
    ++checked;
    Vec6 tw;
    tw << s.uniform(-0.5, 0.5), s.uniform(-0.5, 0.5), s.uniform(-0.5, 0.5), s.uniform(-1, 1),
        s.uniform(-1, 1), s.uniform(-1, 1);
    Result<DlsOutput, DlsStatus> r = DlsStatus::kInvalidInput;
    {
      c3::test::NoAllocGuard g;
      r = dls.solve(q, tw);
    }
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r.value().lambda, 0.0);
    Vec6 qd;
    for (std::size_t i = 0; i < kDof; ++i) {
      qd[static_cast<Eigen::Index>(i)] = r.value().qd[i];
    }
    EXPECT_LT((jacobian(m, q) * qd - tw).norm(), 1e-9 * (1.0 + qd.norm()));
  }
  EXPECT_EQ(checked, 500);
}

TEST(Dls, DampingRisesSmoothlyInsideTheThresholds) {
  const ArmModel m = c3_default_model();
  const DlsSolver dls(m, DlsConfig{});
  const DlsTuning& t = dls.tuning();
  SingularityMeasures s{1.0, 1.0, 1.0, 0.6};
  EXPECT_EQ(dls.damping(s), 0.0);
  double prev = 0.0;
  for (int k = 100; k >= 0; --k) {
    s.wrist = t.m0_wrist * k / 100.0;
    const double l = dls.damping(s);
    EXPECT_GE(l, prev - 1e-15);
    EXPECT_LE(l, t.lambda_max + 1e-15);
    prev = l;
  }
  EXPECT_NEAR(prev, t.lambda_max, 1e-15);
  // The worst of the three measures drives it.
  s = SingularityMeasures{0.5 * t.m0_wrist, 0.1 * t.m0_elbow, 1.0, 0.6};
  EXPECT_NEAR(dls.damping(s), t.lambda_max * std::sqrt(1.0 - 0.01), 1e-15);
}

TEST(Dls, JointRatesStayBoundedOnEverySingularity) {
  const ArmModel m = c3_default_model();
  DlsConfig cfg;
  cfg.scale_to_limits = false;  // show that the damping alone bounds them
  const DlsSolver dls(m, cfg);
  const double slowest = deg2rad(450.0);
  // Find the shoulder-singular q3 for q2 = 30 deg.
  double lo = deg2rad(50.0);
  double hi = deg2rad(58.0);
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (wrist_centre(m, JointArray{0, deg2rad(30.0), mid, 0, 0.5, 0}).x() > 0 ? lo : hi) = mid;
  }
  const JointArray singular[] = {
      {0.3, -0.4, 0.5, 0.6, 0.0, 0.7},            // wrist
      {0.3, -0.4, deg2rad(90.0), 0.6, 0.5, 0.7},  // elbow
      {0.3, deg2rad(30.0), lo, 0.6, 0.5, 0.7},    // shoulder
      {0.0, 0.0, 0.0, 0.0, 0.0, 0.0},             // Epson zero (wrist)
  };
  JointSampler s(m, 23);
  for (const JointArray& q : singular) {
    for (int n = 0; n < 200; ++n) {
      // A design-sized twist: |v| <= 0.5 m/s, |w| <= 1 rad/s, i.e. |W t| <= sqrt(2).
      Vec3 v(s.uniform(-1, 1), s.uniform(-1, 1), s.uniform(-1, 1));
      Vec3 w(s.uniform(-1, 1), s.uniform(-1, 1), s.uniform(-1, 1));
      v = v.normalized() * 0.5 / std::sqrt(2.0);
      w = w.normalized() * 1.0 / std::sqrt(2.0);
      Vec6 tw;
      tw << v, w;
      const auto r = dls.solve(q, tw);
      ASSERT_TRUE(r.ok());
      EXPECT_GT(r.value().lambda, 0.0);
      double norm = 0.0;
      for (double x : r.value().qd) {
        norm += x * x;
      }
      // ||qd|| <= ||W t|| / (2 lambda_max) = slowest joint's limit.
      EXPECT_LE(std::sqrt(norm), slowest * (1.0 + 1e-9));
    }
  }
  // Near (not on) the wrist singularity the undamped J4 rate would be w / |sin q5|: 1e4 rad/s
  // at q5 = 1e-4; the damped one stays far below.
  Vec6 tw;
  tw << 0, 0, 0, 0.3, -0.2, 0.9;
  const auto r = dls.solve(JointArray{0.3, -0.4, 0.5, 0.6, 1e-4, 0.7}, tw);
  ASSERT_TRUE(r.ok());
  EXPECT_LT(std::abs(r.value().qd[3]), deg2rad(553.0));
}

TEST(Dls, ScalesIntoTheSpeedLimitsKeepingDirection) {
  const ArmModel m = c3_default_model();
  DlsConfig scaled;
  DlsConfig raw;
  raw.scale_to_limits = false;
  const JointArray q{0.2, -0.5, 0.6, 0.4, 0.9, -0.3};
  Vec6 tw;
  tw << 3.0, -2.0, 1.0, 5.0, 4.0, -6.0;  // far beyond the design twist
  const auto a = DlsSolver(m, raw).solve(q, tw);
  const auto b = DlsSolver(m, scaled).solve(q, tw);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a.value().scale, 1.0);
  EXPECT_LT(b.value().scale, 1.0);
  double worst = 0.0;
  for (std::size_t i = 0; i < kDof; ++i) {
    EXPECT_NEAR(b.value().qd[i], a.value().qd[i] * b.value().scale, 1e-12);
    worst = std::max(worst, std::abs(b.value().qd[i]) / m.limits.qd_max[i]);
  }
  EXPECT_NEAR(worst, 1.0, 1e-12);
}

TEST(Dls, InvalidInput) {
  const ArmModel m = c3_default_model();
  const DlsSolver dls(m, DlsConfig{});
  Vec6 tw = Vec6::Zero();
  EXPECT_EQ(dls.solve(JointArray{std::nan(""), 0, 0, 0, 0, 0}, tw).error(),
            DlsStatus::kInvalidInput);
  tw[2] = INFINITY;
  EXPECT_EQ(dls.solve(JointArray{}, tw).error(), DlsStatus::kInvalidInput);
  EXPECT_STREQ(to_string(DlsStatus::kSolveFailed), "solve failed");
}

// Operator warnings at the same thresholds as the damping, and near the range ends.
TEST(Warnings, SingularitiesAndRangeEnds) {
  const ArmModel m = c3_default_model();
  const WarningThresholds t = warning_thresholds(m, DlsConfig{}, deg2rad(10.0));
  const DlsTuning tune = dls_tuning(m, DlsConfig{});
  EXPECT_EQ(t.wrist, tune.m0_wrist);
  EXPECT_EQ(t.elbow, tune.m0_elbow);
  EXPECT_EQ(t.shoulder, tune.m0_shoulder);
  JointArray q = default_teleop_home();
  EXPECT_FALSE(arm_warnings(m, q, t).any());
  q[4] = deg2rad(3.0);  // J5 near 0: the wrist singularity
  EXPECT_EQ(arm_warnings(m, q, t).singular, kWarnWrist);
  q[4] = m.limits.q_max[4] - deg2rad(5.0);
  ArmWarnings w = arm_warnings(m, q, t);
  EXPECT_EQ(w.singular, 0);
  EXPECT_EQ(w.near_limit, 1U << 4);
  q[0] = m.limits.q_min[0] + deg2rad(9.9);
  w = arm_warnings(m, q, t);
  EXPECT_EQ(w.near_limit, (1U << 4) | 1U);
  EXPECT_EQ(ArmWarnings::unpack(w.packed()).near_limit, w.near_limit);
  std::array<char, 64> buf{};
  w.singular = kWarnWrist | kWarnCone;
  EXPECT_EQ(format_warnings(w, buf.data(), buf.size()), 16U);
  EXPECT_STREQ(buf.data(), "wrist+cone+j1+j5");
  std::array<char, 8> small{};
  EXPECT_EQ(format_warnings(w, small.data(), small.size()), 7U);
  EXPECT_STREQ(small.data(), "wrist+c");
  EXPECT_EQ(format_warnings(ArmWarnings{}, buf.data(), buf.size()), 0U);
  EXPECT_STREQ(buf.data(), "");
}

// parse_warnings reads format_warnings' names back (telemetry ik.csv, --analyse).
TEST(Warnings, NamesParseBack) {
  ArmWarnings w;
  w.singular = kWarnWrist | kWarnShoulder | kWarnCone;
  w.near_limit = 0b100001;
  std::array<char, 64> buf{};
  (void)format_warnings(w, buf.data(), buf.size());
  ArmWarnings back{};
  ASSERT_TRUE(parse_warnings(buf.data(), back)) << buf.data();
  EXPECT_EQ(back.packed(), w.packed());
  ASSERT_TRUE(parse_warnings("", back));
  EXPECT_EQ(back.packed(), 0U);
  back.singular = kWarnElbow;
  EXPECT_FALSE(parse_warnings("wrist+j7", back));
  EXPECT_FALSE(parse_warnings("wrist+", back));
  EXPECT_EQ(back.singular, kWarnElbow);  // untouched on a bad name
}

}  // namespace
