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
