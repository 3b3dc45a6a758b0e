// The IK step's stages on their own: the clutch (stable-hand confirmation, the capture
// tolerance around the safe box) and the frame timing (clamped interval, median segment).
#include <gtest/gtest.h>

#include "c3/rt/controller.hpp"
#include "c3/rt/ik_step.hpp"

namespace c3::rt {
namespace {

IkStep make_step(const ControllerConfig& c) {
  return IkStep(c.ik, c.safety.model, c.interp.min_segment_s, c.interp.max_segment_s);
}

kin::HandInput hand(double speed_mm_s = 0.0) {
  kin::HandInput in;
  in.palm_position_mm = {80.0, 220.0, 0.0};
  in.palm_velocity_mm_s = {speed_mm_s, 0.0, 0.0};
  in.palm_normal = {0.0, -1.0, 0.0};
  in.direction = {0.0, 0.0, -1.0};
  return in;
}

TEST(IkClutchStage, EngagesAfterConfirmFramesOfAStillHand) {
  const ControllerConfig c = default_controller_config();
  IkStep ik = make_step(c);
  const int n = c.ik.confirm_frames;
  for (int i = 1; i < n; ++i) {
    EXPECT_FALSE(ik.clutch(0, hand(), default_home_q())) << i;
    EXPECT_EQ(ik.arm_status(0), IkArmStatus::kConfirming);
  }
  // A fast hand restarts the confirmation.
  EXPECT_FALSE(ik.clutch(0, hand(c.ik.confirm_max_speed_mm_s + 1.0), default_home_q()));
  for (int i = 1; i < n; ++i) {
    EXPECT_FALSE(ik.clutch(0, hand(), default_home_q())) << i;
  }
  EXPECT_TRUE(ik.clutch(0, hand(), default_home_q()));
  EXPECT_EQ(ik.counters(0).engaged, 1U);
  EXPECT_EQ(ik.counters(1).engaged, 0U);
}

TEST(IkClutchStage, CaptureToleranceAroundTheSafeBox) {
  // The home TCP is at x = 0.350 m in the base frame. A box starting 2 cm beyond it is
  // within the 5 cm tolerance; one starting 15 cm beyond it is not.
  for (const double lo_x : {0.37, 0.50}) {
    ControllerConfig c = default_controller_config();
    c.ik.confirm_frames = 1;
    c.ik.mapping.safe_box[0] =
        kin::Box{kin::Vec3{lo_x, -0.12, 0.57}, kin::Vec3{lo_x + 0.1, 0.12, 0.69}};
    IkStep ik = make_step(c);
    const bool engaged = ik.clutch(0, hand(), default_home_q());
    EXPECT_EQ(engaged, lo_x < 0.4) << lo_x;
    if (!engaged) {
      EXPECT_EQ(ik.arm_status(0), IkArmStatus::kMapFailed);
      EXPECT_EQ(ik.counters(0).map_failures, 1U);
    }
  }
}

TEST(IkTimingStage, IntervalClampedAndSegmentIsTheMedian) {
  ControllerConfig c = default_controller_config();
  c.ik.median_segment = true;
  IkStep ik = make_step(c);
  // First frame: no previous one, the nominal interval.
  IkStep::FrameTiming ft = ik.measure_interval(1'000'000'000);
  EXPECT_DOUBLE_EQ(ft.interval_s, c.ik.nominal_segment_s);
  // 10, 10, 30 ms: the last interval is 30 ms, the segment the median, 10 ms.
  std::int64_t t = 1'000'000'000;
  for (const std::int64_t d : {10'000'000, 10'000'000, 30'000'000}) {
    t += d;
    ft = ik.measure_interval(t);
  }
  EXPECT_NEAR(ft.interval_s, 0.030, 1e-12);
  EXPECT_NEAR(ft.segment_s, 0.010, 1e-12);
  // A timestamp going backwards is clamped to the shortest segment.
  ft = ik.measure_interval(t - 5'000'000);
  EXPECT_DOUBLE_EQ(ft.interval_s, c.interp.min_segment_s);
}

}  // namespace
}  // namespace c3::rt
