// What the operator page draws is what the controller computed: the supervisor's link
// points, the hand target against the commanded TCP, the pipeline latency, the closest
// pair of the two arms (ui_scene.hpp).
#include "ui_scene.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "c3/kin/fk.hpp"
#include "c3/kin/orientation.hpp"
#include "c3/rt/geometry.hpp"

namespace c3::teleop {
namespace {

const rt::JointVec kLeft{0.1, -0.3, 0.4, 0.2, 0.6, -0.1};
const rt::JointVec kRight{-0.2, -0.1, 0.3, -0.4, 0.5, 0.3};

rt::RtTelemetry row(std::int64_t tick, std::uint64_t target_seq, rt::State state) {
  rt::RtTelemetry r;
  r.tick = tick;
  r.t_ns = tick * 100'000;
  r.state = state;
  r.q_cmd = {kLeft, kRight};
  r.q_act = {kLeft, kRight};
  r.target_seq = target_seq;
  return r;
}

// An IK row whose left target is the commanded left TCP (base frame), taken as target 7.
rt::IkTelemetry target_at_left_tcp(const TeleopConfig& cfg) {
  const kin::CellModel cell = kin::make_cell(cfg.controller.ik.cell, cfg.controller.safety.model);
  kin::JointArray q{};
  std::copy(kLeft.begin(), kLeft.end(), q.begin());
  const kin::Pose tcp = kin::fk_tcp(cell.arm[0], q);
  const kin::Vec3 rpy = kin::euler_xyz_from_rotation(tcp.R);
  rt::IkTelemetry k;
  k.frame_time_ns = 1'000'000;  // 1 ms
  k.target_seq = 7;
  k.segment_s = 0.010;
  k.valid = {true, false};
  k.pos_des[0] = {tcp.t.x(), tcp.t.y(), tcp.t.z()};
  k.rpy_des[0] = {rpy.x(), rpy.y(), rpy.z()};
  return k;
}

TEST(UiScene, NothingBeforeTheFirstRow) {
  const TeleopConfig cfg;
  SceneTracker t(cfg);
  EXPECT_TRUE(t.scene().is_null());
}

TEST(UiScene, TheArmsAreTheSupervisorsLinkPoints) {
  const TeleopConfig cfg;
  SceneTracker t(cfg);
  const rt::LoggerTap tap = t.tap({});
  tap.rt(tap.ctx, row(10, 0, rt::State::kStandby));
  const nlohmann::json s = t.scene();
  const rt::SafetyConfig& sc = cfg.controller.safety;
  for (std::size_t a = 0; a < 2; ++a) {
    rt::LinkPoints p{};
    rt::link_points(sc.model, sc.mount[a], sc.tool_length, a == 0 ? kLeft : kRight, p);
    const nlohmann::json& pts = s["arms"][a == 0 ? "left" : "right"]["cmd_points"];
    ASSERT_EQ(pts.size(), p.size());
    for (std::size_t i = 0; i < p.size(); ++i) {
      EXPECT_NEAR(pts[i][0].get<double>(), p[i].x, 1e-12);
      EXPECT_NEAR(pts[i][1].get<double>(), p[i].y, 1e-12);
      EXPECT_NEAR(pts[i][2].get<double>(), p[i].z, 1e-12);
    }
  }
  // The closest pair: at least the brute-force distance over every capsule pair, and its
  // points that far apart (axes) less the two radii.
  rt::LinkPoints l{};
  rt::LinkPoints r{};
  rt::link_points(sc.model, sc.mount[0], sc.tool_length, kLeft, l);
  rt::link_points(sc.model, sc.mount[1], sc.tool_length, kRight, r);
  double best = 1e9;
  for (std::size_t i = 0; i < rt::kCapsuleCount; ++i) {
    for (std::size_t j = 0; j < rt::kCapsuleCount; ++j) {
      best = std::min(best, rt::capsule_distance({l[i], l[i + 1], sc.capsule_radius[i]},
                                                 {r[j], r[j + 1], sc.capsule_radius[j]}));
    }
  }
  EXPECT_NEAR(s["closest"]["distance_m"].get<double>(), best, 1e-9);
  EXPECT_TRUE(s["arms"]["left"]["target"].is_null());
  EXPECT_TRUE(s["arms"]["left"]["latency_ms"].is_null());
  EXPECT_NEAR(s["t_s"].get<double>(), 10 * 1e-4, 1e-12);
}

TEST(UiScene, TargetErrorsAndLatencyOfATakenTarget) {
  const TeleopConfig cfg;
  SceneTracker t(cfg);
  const rt::LoggerTap tap = t.tap({});
  tap.rt(tap.ctx, row(10, 6, rt::State::kTeleop));
  tap.ik(tap.ctx, target_at_left_tcp(cfg));
  tap.rt(tap.ctx, row(40, 7, rt::State::kTeleop));  // target 7 taken at 4 ms
  nlohmann::json s = t.scene();
  const nlohmann::json& left = s["arms"]["left"];
  ASSERT_FALSE(left["target"].is_null());
  EXPECT_NEAR(left["pos_error_mm"].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(left["ori_error_deg"].get<double>(), 0.0, 1e-3);
  // Taken 3 ms after the frame, reached 10 ms (its segment) later.
  EXPECT_NEAR(left["latency_ms"].get<double>(), 13.0, 1e-9);
  EXPECT_TRUE(s["arms"]["right"]["target"].is_null());
  EXPECT_TRUE(s["arms"]["right"]["latency_ms"].is_null());
  // Out of Teleop nothing is followed: no latency.
  tap.rt(tap.ctx, row(50, 7, rt::State::kStopping));
  s = t.scene();
  EXPECT_TRUE(s["arms"]["left"]["latency_ms"].is_null());
}

// The logger drains a batch's RT rows before its IK rows: the take waits for its row.
TEST(UiScene, ATakeDrainedBeforeItsIkRowIsTimedWhenTheRowComes) {
  const TeleopConfig cfg;
  SceneTracker t(cfg);
  const rt::LoggerTap tap = t.tap({});
  tap.rt(tap.ctx, row(10, 6, rt::State::kTeleop));
  tap.rt(tap.ctx, row(40, 7, rt::State::kTeleop));
  tap.rt(tap.ctx, row(41, 7, rt::State::kTeleop));
  EXPECT_TRUE(t.scene()["arms"]["left"]["latency_ms"].is_null());
  tap.ik(tap.ctx, target_at_left_tcp(cfg));
  EXPECT_NEAR(t.scene()["arms"]["left"]["latency_ms"].get<double>(), 13.0, 1e-9);
}

TEST(UiScene, RecordsGoOnToTheNextTap) {
  const TeleopConfig cfg;
  SceneTracker t(cfg);
  struct Count {
    int rt = 0;
    int ik = 0;
  } n;
  rt::LoggerTap next{&n, [](void* c, const rt::RtTelemetry&) { ++static_cast<Count*>(c)->rt; },
                     [](void* c, const rt::IkTelemetry&) { ++static_cast<Count*>(c)->ik; },
                     nullptr};
  const rt::LoggerTap tap = t.tap(next);
  tap.rt(tap.ctx, row(1, 0, rt::State::kServoOff));
  tap.ik(tap.ctx, rt::IkTelemetry{});
  tap.event(tap.ctx, rt::Event{}, false);  // no next event hook: nothing to call
  EXPECT_EQ(n.rt, 1);
  EXPECT_EQ(n.ik, 1);
}

TEST(UiScene, TheModelHoldsBothArmsAndTheCell) {
  const TeleopConfig cfg;
  const nlohmann::json m = scene_model(cfg);
  for (const char* arm : {"left", "right"}) {
    EXPECT_EQ(m["arms"][arm]["capsule_radius_m"].size(), 6U);
    EXPECT_EQ(m["arms"][arm]["q_min_deg"].size(), 6U);
    EXPECT_FALSE(m["arms"][arm]["zones"].empty());
    const auto& box = m["arms"][arm]["safe_box_world"];
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT(box["lo"][i].get<double>(), box["hi"][i].get<double>());
    }
  }
  EXPECT_NEAR(m["cell_box_world"]["hi"][2].get<double>(), cfg.controller.safety.box_max.z, 1e-12);
}

}  // namespace
}  // namespace c3::teleop
