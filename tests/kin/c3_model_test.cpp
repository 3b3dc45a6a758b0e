#include "c3/kin/c3_model.hpp"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "c3/test/alloc_guard.hpp"

namespace {

using namespace c3::kin;

TEST(C3Model, MappingMatchesTheSeedConvention) {
  // C3.md: theta = (q1, -q2 - 90 deg, -q3, -q4, -q5, -q6)
  const JointMapping m{};
  const JointArray q{0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
  const JointArray th = dh_from_epson(m, q);
  EXPECT_DOUBLE_EQ(th[0], 0.1);
  EXPECT_DOUBLE_EQ(th[1], -0.2 - std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(th[2], -0.3);
  EXPECT_DOUBLE_EQ(th[3], -0.4);
  EXPECT_DOUBLE_EQ(th[4], -0.5);
  EXPECT_DOUBLE_EQ(th[5], -0.6);
  const JointArray back = epson_from_dh(m, th);
  for (std::size_t i = 0; i < kDof; ++i) {
    EXPECT_DOUBLE_EQ(back[i], q[i]);
  }
}

TEST(C3Model, EpsonRangesAndSpeeds) {
  c3::test::NoAllocGuard g;
  const ArmModel arm = c3_default_model();
  EXPECT_NEAR(rad2deg(arm.limits.q_max[0]), 170.0, 1e-12);  // Epson's J1, not the seed's 180
  EXPECT_NEAR(rad2deg(arm.limits.q_min[2]), -51.0, 1e-12);
  EXPECT_NEAR(rad2deg(arm.limits.qd_max[5]), 720.0, 1e-12);
  EXPECT_TRUE(within_limits(arm.limits, JointArray{}));
  EXPECT_FALSE(within_limits(arm.limits, JointArray{0, 0, deg2rad(-60.0), 0, 0, 0}));
  EXPECT_FALSE(within_limits(arm.limits, JointArray{std::nan(""), 0, 0, 0, 0, 0}));
}

}  // namespace

namespace {

using namespace c3::kin;

TEST(C3Model, ValidateNamesTheBadKey) {
  ArmModel m = c3_default_model();
  EXPECT_TRUE(m.validate().ok());
  m.dim.a2 = 0.0;
  EXPECT_EQ(m.validate().key, "arm.dim.a2");
  m = c3_default_model();
  m.mapping.sign[3] = 0.5;
  EXPECT_EQ(m.validate().key, "arm.mapping.sign");
  m = c3_default_model();
  m.limits.q_min[2] = m.limits.q_max[2];
  EXPECT_EQ(m.validate().key, "arm.limits.q_min");
  m = c3_default_model();
  m.limits.q_max[0] = deg2rad(200.0);  // J1 over 360 deg
  EXPECT_EQ(m.validate().key, "arm.limits.q_max");
  m = c3_default_model();
  m.limits.q_max[3] = deg2rad(520.0);  // J4 over 720 deg
  EXPECT_EQ(m.validate().key, "arm.limits.q_max");
  m = c3_default_model();
  m.limits.qd_max[5] = -1.0;
  EXPECT_EQ(m.validate().key, "arm.limits.qd_max");
  m = c3_default_model();
  m.tool.R(0, 0) = 2.0;
  EXPECT_EQ(m.validate().key, "arm.tool");
  EXPECT_FALSE(m.validate().reason.empty());
}

TEST(C3Model, DhTableIsTheSeedsTable42) {
  const auto t = dh_table(C3Dimensions{});
  constexpr double h = std::numbers::pi / 2;
  const double expect[6][3] = {{0.100, -h, 0.320}, {0.250, 0, 0}, {0, -h, 0},
                               {0, h, 0.250},      {0, -h, 0},    {0, 0, 0.065}};
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(t[i].a, expect[i][0]);
    EXPECT_EQ(t[i].alpha, expect[i][1]);
    EXPECT_EQ(t[i].d, expect[i][2]);
  }
}

TEST(C3Model, WrapAndViolations) {
  constexpr double pi = std::numbers::pi;
  EXPECT_NEAR(wrap_pi(3 * pi), pi, 1e-12);
  EXPECT_NEAR(wrap_pi(-pi), pi, 1e-12);  // (-pi, pi]
  EXPECT_NEAR(wrap_pi(0.5 - 4 * pi), 0.5, 1e-12);
  const JointLimits lim = c3_default_limits();
  EXPECT_EQ(limit_violations(lim, JointArray{}), 0);
  EXPECT_EQ(limit_violations(lim, JointArray{3.0, 0, 0, 0, 0, 0}), 0b000001);
  EXPECT_EQ(limit_violations(lim, JointArray{0, 0, -1.0, 0, 2.4, 0}), 0b010100);
  EXPECT_EQ(limit_violations(lim, JointArray{0, 0, 0, 0, 0, std::nan("")}), 0b100000);
}

}  // namespace
