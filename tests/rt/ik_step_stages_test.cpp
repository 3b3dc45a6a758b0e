// The IK step's stages on their own: the clutch (stable-hand confirmation, the capture
// tolerance around the safe box), the frame timing (clamped interval, median segment) and
// the operator warnings (near a singularity or a range end, the cone).
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "c3/rt/controller.hpp"
#include "c3/rt/ik_step.hpp"
#include "c3/test/alloc_guard.hpp"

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

struct Events final : EventSink {
  void emit(const Event& e) noexcept override {
    if (n < list.size()) {
      list[n++] = e;
    }
  }
  [[nodiscard]] std::size_t count(EventKind k) const {
    std::size_t c = 0;
    for (std::size_t i = 0; i < n; ++i) {
      c += list[i].kind == k ? 1 : 0;
    }
    return c;
  }
  std::array<Event, 64> list{};
  std::size_t n = 0;
};

// The right hand (mirror mode: the left arm), palm pitched forward by pitch_rad.
comms::HandFrame pitched_frame(std::uint64_t k, double pitch_rad) {
  comms::HandFrame f;
  f.sequence = k;
  f.timestamp_ns = 1'000'000'000 + static_cast<std::int64_t>(k) * 10'000'000;
  comms::HandSample& h = f.hand(kin::Hand::kRight);
  h.present = true;
  h.tracking_id = 3;
  h.acquisition = 1;
  h.confidence = 1.0F;
  h.palm_position_mm = {0.0, 220.0, 0.0};
  h.palm_normal = {0.0, -std::cos(pitch_rad), -std::sin(pitch_rad)};
  h.direction = {0.0, std::sin(pitch_rad), -std::cos(pitch_rad)};
  return f;
}

// Warnings: a hand pitching past the cone sets the cone warning on its arm's target (and
// counts it), without an event; with a range margin wider than J5's distance from its end
// at home (90 deg of 135), J5 is near its limit: one near_limit event when it starts, not
// one per frame. Allocation-free like the rest of process().
TEST(IkWarnStage, ConeAndNearLimitInTelemetryWithOneEventEach) {
  ControllerConfig c = default_controller_config();
  c.ik.confirm_frames = 1;
  c.ik.warn_limit_margin = 50.0 * std::numbers::pi / 180.0;
  IkStep ik = make_step(c);
  RtPublished rt;
  rt.state = State::kStandby;
  rt.epoch = 1;
  rt.arm_active = {true, true};
  rt.q_cmd = {default_home_q(), default_home_q()};
  Events ev;
  JointTarget out;
  IkTelemetry tel;
  std::vector<std::uint16_t> warnings;
  for (std::uint64_t k = 1; k <= 8; ++k) {
    const double pitch = k <= 3 ? 0.0 : 0.9;  // 52 deg: beyond the 30 deg cone
    const comms::HandFrame f = pitched_frame(k, pitch);
    {
      test::NoAllocGuard g;
      ik.process(f, rt, f.timestamp_ns, out, tel, &ev);
    }
    ASSERT_TRUE(out.arm[0].valid) << k;
    warnings.push_back(tel.warnings[0]);
    EXPECT_EQ(tel.warnings[1], 0) << "the right arm has no hand";
  }
  const kin::ArmWarnings first = kin::ArmWarnings::unpack(warnings.front());
  EXPECT_EQ(first.singular & kin::kWarnCone, 0);
  EXPECT_NE(first.near_limit & (1U << 4), 0U) << "J5 within 50 deg of +135";
  const kin::ArmWarnings last = kin::ArmWarnings::unpack(warnings.back());
  EXPECT_NE(last.singular & kin::kWarnCone, 0);
  EXPECT_EQ(ik.counters(0).tilt_limited, 5U);
  EXPECT_EQ(ev.count(EventKind::kNearSingularity), 0U);
  std::size_t j5 = 0;
  for (std::size_t i = 0; i < ev.n; ++i) {
    if (ev.list[i].kind == EventKind::kNearLimit && ev.list[i].joint == 4) {
      ++j5;
      EXPECT_NEAR(ev.list[i].limit, c.safety.model.limits.q_max[4], 1e-12);
      EXPECT_EQ(ev.list[i].arm, 0);
    }
  }
  EXPECT_EQ(j5, 1U);
  std::array<char, 64> names{};
  (void)kin::format_warnings(first, names.data(), names.size());
  EXPECT_NE(std::string(names.data()).find("j5"), std::string::npos) << names.data();
  (void)kin::format_warnings(last, names.data(), names.size());
  EXPECT_NE(std::string(names.data()).find("cone"), std::string::npos) << names.data();
}

}  // namespace
}  // namespace c3::rt
