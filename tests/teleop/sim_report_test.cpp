// The README's main job end to end: the bundled recordings through the whole controller in
// simulated time. Asserts what every run must give (zero limit, zone and distance
// violations found by the independent audit, no Fault, every input frame evaluated), the
// report's schema, and its figures against the report's own goals (kReportGoals): a goal
// the report meets today must stay met; one it does not meet yet is held at today's level
// with a small margin (issue 11 tracks those), so that it cannot get worse unnoticed.
#include "sim_report.hpp"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include <gtest/gtest.h>

#include "teleop_config.hpp"

namespace c3::teleop {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json run(const std::string& recording, const std::string& mode, bool sweep, int* exit_code) {
  auto cfg = std::make_unique<TeleopConfig>();
  app::ConfigSchema schema = build_schema(*cfg);
  std::string text = "[mapping]\nmode = \"" + mode +
                     "\"\n[report]\nsweep = " + (sweep ? "true\nsweep_points = 8\n" : "false\n");
  const auto e = schema.load_string(text);
  EXPECT_FALSE(e.has_value()) << e->to_string();
  EXPECT_TRUE(finalize(*cfg).ok());
  const fs::path dir = fs::temp_directory_path() /
                       ("c3-sim-report-" + recording + "-" + mode + "-" + std::to_string(getpid()));
  fs::remove_all(dir);
  SimReportRequest req;
  req.recording = std::string(C3_DATA_DIR) + "/" + recording + ".v6.jsonl.gz";
  req.report_dir = dir.string();
  req.telemetry_csv = (dir / "telemetry.csv").string();
  const SimReportResult res = run_sim_report(*cfg, req);
  *exit_code = res.exit_code;
  EXPECT_TRUE(fs::exists(dir / "report.md")) << res.message;
  EXPECT_TRUE(fs::exists(dir / "telemetry.csv"));
  EXPECT_TRUE(fs::exists(dir / "telemetry-events.csv"));
  std::ifstream in(dir / "report.json");
  json j = json::parse(in, nullptr, false);
  fs::remove_all(dir);
  return j;
}

void expect_error_block(const json& b, const std::string& what) {
  for (const char* ax : {"x", "y", "z"}) {
    ASSERT_TRUE(b["position_error_mm"].contains(ax)) << what;
    const double mean = b["position_error_mm"][ax]["mean"];
    const double max = b["position_error_mm"][ax]["max"];
    EXPECT_GE(mean, 0.0) << what << " " << ax;
    EXPECT_GE(max, mean) << what << " " << ax;
    // The seed's own figures, with a margin: a floor for the plant, which has no goals.
    EXPECT_LT(mean, 20.0) << what << " " << ax << ": worse than the seed's mean";
  }
  for (const char* an : {"roll", "pitch", "yaw"}) {
    const double mean = b["orientation_error_deg"][an]["mean"];
    EXPECT_GE(b["orientation_error_deg"][an]["max"].get<double>(), mean) << what;
    EXPECT_LT(mean, 16.0) << what << " " << an << ": worse than the seed";
  }
  const json& l = b["latency_ms"];
  EXPECT_GT(l["mean"].get<double>(), 0.0) << what;
  EXPECT_LE(l["mean"].get<double>(), l["p95"].get<double>() + 1e-9) << what;
  EXPECT_LE(l["p95"].get<double>(), l["max"].get<double>() + 1e-9) << what;
  EXPECT_LT(l["mean"].get<double>(), 100.0) << what << ": worse than the seed";
}

// The figures the goals are stated on: the worst axis or angle of the commanded setpoints.
struct GoalFigures {
  double position_mean_mm = 0.0;
  double position_max_mm = 0.0;
  double orientation_mean_deg = 0.0;
  double latency_mean_ms = 0.0;
  double latency_max_ms = 0.0;
};

GoalFigures goal_figures(const json& commanded) {
  GoalFigures f;
  for (const char* ax : {"x", "y", "z"}) {
    f.position_mean_mm =
        std::max(f.position_mean_mm, commanded["position_error_mm"][ax]["mean"].get<double>());
    f.position_max_mm =
        std::max(f.position_max_mm, commanded["position_error_mm"][ax]["max"].get<double>());
  }
  for (const char* an : {"roll", "pitch", "yaw"}) {
    f.orientation_mean_deg = std::max(f.orientation_mean_deg,
                                      commanded["orientation_error_deg"][an]["mean"].get<double>());
  }
  f.latency_mean_ms = commanded["latency_ms"]["mean"].get<double>();
  f.latency_max_ms = commanded["latency_ms"]["max"].get<double>();
  return f;
}

// The report's goals as limits on GoalFigures.
GoalFigures goals() {
  const ReportGoals& g = kReportGoals;
  return {g.position_mean_max_mm, g.position_max_max_mm, g.orientation_mean_max_deg,
          g.latency_mean_max_ms, g.latency_max_max_ms};
}

// Each figure of one arm within `allowed` (the goals, or for a goal not met yet today's
// level), and the report's own goal verdicts consistent with the figures.
void expect_goals(const json& j, const char* arm, const GoalFigures& allowed) {
  // The tracking goals are stated on the frames whose motion fitted the caps.
  const GoalFigures f = goal_figures(j[arm]["within_caps"]["commanded"]);
  const ReportGoals& g = kReportGoals;
  const json& v = j["goals"][arm];
  EXPECT_LE(f.position_mean_mm, allowed.position_mean_mm) << arm;
  EXPECT_LE(f.position_max_mm, allowed.position_max_mm) << arm;
  EXPECT_LE(f.orientation_mean_deg, allowed.orientation_mean_deg) << arm;
  EXPECT_LE(f.latency_mean_ms, allowed.latency_mean_ms) << arm;
  EXPECT_LE(f.latency_max_ms, allowed.latency_max_ms) << arm;
  EXPECT_EQ(v["position_mean_le_2mm"], f.position_mean_mm <= g.position_mean_max_mm) << arm;
  EXPECT_EQ(v["position_max_le_10mm"], f.position_max_mm <= g.position_max_max_mm) << arm;
  EXPECT_EQ(v["orientation_mean_le_2deg"], f.orientation_mean_deg <= g.orientation_mean_max_deg)
      << arm;
  EXPECT_EQ(v["latency_mean_le_10ms"], f.latency_mean_ms <= g.latency_mean_max_ms) << arm;
  EXPECT_EQ(v["latency_max_le_25ms"], f.latency_max_ms <= g.latency_max_max_ms) << arm;
  // The rest: catch-up against its bound, and the overshoot over every frame.
  const json& cu = j[arm]["catch_up"];
  EXPECT_EQ(cu["aim"], "line") << arm << ": the default aim (ADR 0107)";
  EXPECT_EQ(v["catch_up_le_1.2x_bound"],
            cu["total_ratio_to_bound"].get<double>() <= g.catch_up_ratio_max)
      << arm;
  EXPECT_EQ(v["overshoot_le_2mm"],
            j[arm]["commanded"]["overshoot_mm"]["max"].get<double>() <= g.overshoot_max_mm)
      << arm;
  const std::size_t within = j[arm]["within_caps"]["frames"].get<std::size_t>();
  const std::size_t beyond = j[arm]["beyond_caps"]["frames"].get<std::size_t>();
  EXPECT_EQ(within + beyond, j[arm]["frames_evaluated"].get<std::size_t>()) << arm;
  EXPECT_LE(cu["bounded"].get<std::size_t>(), cu["episodes"].get<std::size_t>()) << arm;
}

void expect_safe(const json& j, int exit_code) {
  EXPECT_EQ(exit_code, 0);
  ASSERT_TRUE(j.is_object());
  for (auto it = j["violations"].begin(); it != j["violations"].end(); ++it) {
    EXPECT_EQ(it.value().get<std::uint64_t>(), 0U) << "violation " << it.key();
  }
  EXPECT_GT(j["audit"]["ticks_checked"].get<std::uint64_t>(), 10000U);
  EXPECT_NE(j["final_state"], "Fault");
  ASSERT_TRUE(j.contains("interventions"));
  ASSERT_TRUE(j.contains("rejections"));
}

TEST(SimReport, ThreeClapsMirrorBothArmsSafeWithBandwidth) {
  int rc = -1;
  const json j = run("three-claps", "mirror", true, &rc);
  expect_safe(j, rc);
  for (const char* arm : {"left", "right"}) {
    EXPECT_GT(j[arm]["frames_evaluated"].get<int>(), 300) << arm;
    expect_error_block(j[arm]["commanded"], std::string(arm) + " commanded");
    expect_error_block(j[arm]["plant"], std::string(arm) + " plant");
    EXPECT_TRUE(j["plan_limits"][arm].contains("held_back_by"));
    for (const char* w : {"wrist", "elbow", "shoulder", "cone", "near_limit"}) {
      EXPECT_TRUE(j[arm]["warned_targets"].contains(w)) << arm << " " << w;
    }
  }
  // Every tracking goal is met on the frames whose motion fitted the caps (the latency
  // maximum of the left arm measured 24.1 ms, ADR 0091); the catch-up and overshoot goals
  // are checked for consistency with the figures only (issue 11 tracks them).
  expect_goals(j, "left", goals());
  expect_goals(j, "right", goals());
  ASSERT_TRUE(j.contains("bandwidth_rad_s")) << j.value("bandwidth_error", "");
  // The seed measured 9.8 rad/s.
  EXPECT_GE(j["bandwidth_rad_s"].get<double>(), kReportGoals.bandwidth_min_rad_s);
  EXPECT_EQ(j["goals"]["bandwidth_ge_30rad_s"], true);
  EXPECT_EQ(j["goals"]["no_violations"], true);
  // The plant is the deployed topology, and the report says so (ADR 0086).
  EXPECT_EQ(j["plant"]["exchange_period_ticks"], 25);
  EXPECT_DOUBLE_EQ(j["plant"]["exchange_period_ms"].get<double>(), 2.5);
  EXPECT_EQ(j["plant"]["drive_interpolation"], "linear");
}

TEST(SimReport, RollAndPitchBothModesSafe) {
  for (const char* mode : {"mirror", "direct"}) {
    int rc = -1;
    const json j = run("rollAndPitchWithEntry", mode, false, &rc);
    expect_safe(j, rc);
    EXPECT_EQ(j["mode"], mode);
    // One hand in this recording: exactly one arm is driven, and which one is the mode's.
    const char* driven = std::string(mode) == "mirror" ? "left" : "right";
    EXPECT_GT(j[driven]["frames_evaluated"].get<int>(), 500) << mode;
    expect_error_block(j[driven]["commanded"], std::string(mode) + " commanded");
    // Slow, single-hand motion: every goal is met, in both modes.
    expect_goals(j, driven, goals());
    EXPECT_FALSE(j.contains("bandwidth_rad_s"));
  }
}

// --- generated recordings (issue 15 item 7) ---------------------------------------------

// One right hand held still at the interaction box's centre (y 200 mm), 10 ms frames; the
// clock steps by jump_us after frame 100.
// `frames` frames 10 ms apart of one still hand (id 7) at the device's centre, the clock
// jumping by jump_us after 100 of them; `hand_fields` replaces its type (and may add
// fields).
std::string jumped_recording(std::int64_t jump_us, int frames = 200,
                             const std::string& hand_fields = "\"type\":\"right\",") {
  std::string content;
  std::int64_t ts = 5'000'000'000;
  for (int i = 0; i < frames; ++i) {
    if (i == 100) {
      ts += jump_us;
    } else if (i > 0) {
      ts += 10'000;
    }
    content += "{\"id\":" + std::to_string(1000 + i) + ",\"timestamp\":" + std::to_string(ts) +
               ",\"hands\":[{\"id\":7," + hand_fields +
               "\"palmPosition\":[0,200,0],\"palmNormal\":[0,-1,0],\"direction\":[0,0,-1],"
               "\"confidence\":1}]}\n";
  }
  return content;
}

struct Generated {
  SimReportResult res;
  json report;
};

Generated run_generated(const std::string& name, const std::string& content,
                        const std::string& extra_toml = "") {
  auto cfg = std::make_unique<TeleopConfig>();
  app::ConfigSchema schema = build_schema(*cfg);
  const auto e = schema.load_string("[report]\nsweep = false\n" + extra_toml);
  EXPECT_FALSE(e.has_value()) << e->to_string();
  EXPECT_TRUE(finalize(*cfg).ok());
  const fs::path dir =
      fs::temp_directory_path() / ("c3-sim-gen-" + name + "-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path rec = dir / (name + ".v6.jsonl");
  std::ofstream(rec) << content;
  SimReportRequest req;
  req.recording = rec.string();
  req.report_dir = (dir / "report").string();
  Generated g;
  g.res = run_sim_report(*cfg, req);
  std::ifstream in(dir / "report" / "report.json");
  g.report = json::parse(in, nullptr, false);
  fs::remove_all(dir);
  return g;
}

// A clock that jumps by a day (either way) after 100 frames: the report must neither run
// the simulated clock through the day (on main it reserved a telemetry row per tick for
// it and died of bad_alloc) nor lose the frames after the jump. The jump is a gap: the
// controller sees input loss, then the hand as a new track.
const std::string kRight = "\"type\":\"right\",";
const std::string kStill = "\"palmVelocity\":[0,0,0],";

TEST(SimReport, ClockJumpIsAGapNotADayOfSimulation) {
  constexpr std::int64_t kDayUs = 86'400'000'000;
  for (const std::int64_t jump : {kDayUs, -kDayUs}) {
    SCOPED_TRACE(jump);
    const Generated g = run_generated(jump > 0 ? "day-forward" : "day-back",
                                      jumped_recording(jump, 200, kStill + kRight));
    EXPECT_EQ(g.res.exit_code, 0) << g.res.message;
    ASSERT_TRUE(g.report.is_object()) << g.res.message;
    EXPECT_EQ(g.report["frames"].get<int>(), 198);  // resync_frames - 1 = 2 frames cost
    EXPECT_EQ(g.report["resyncs"].get<int>(), 1);
    // 1.96 s of frames + one 1 s gap (max_jump_us) + start delay + tail + servo-off tail,
    // in 100 us ticks: about 4.8e4; a day would be 8.6e8.
    EXPECT_NEAR(g.report["duration_s"].get<double>(), 2.96, 1e-6);
    EXPECT_LT(g.report["simulated_ticks"].get<double>(), 60'000.0);
    // The hand drove its arm (mirror: the right hand drives the left arm) before and after
    // the jump, with an input loss between.
    EXPECT_GE(g.report["input_losses"].get<int>(), 1);
    EXPECT_GT(g.report["left"]["frames_evaluated"].get<int>(), 100);
    EXPECT_EQ(g.res.violations, 0U);
  }
}

// Simulated time is bounded by report.max_simulated_ms: a recording that needs more is
// refused with a clear error and a non-zero exit (never an abort), before anything is
// simulated.
TEST(SimReport, SimulatedTimeBeyondTheDeclaredMaximumIsRefused) {
  const Generated g = run_generated("long", jumped_recording(10'000, 200, kStill + kRight),
                                    "max_simulated_ms = 2000.0\n");
  EXPECT_EQ(g.res.exit_code, 3);
  EXPECT_NE(g.res.message.find("report.max_simulated_ms"), std::string::npos) << g.res.message;
  EXPECT_FALSE(g.report.is_object());
}

// A recording in the form of Leap protocols v1 to v5 (no hand type): the validator infers
// it (a lone hand at x = 0 is the right one), and the report is the one of the same
// recording with the type, to the last frame.
TEST(SimReport, HandsWithoutATypeAreInferred) {
  const Generated typed = run_generated("typed", jumped_recording(10'000, 200, kStill + kRight));
  const Generated untyped = run_generated("untyped", jumped_recording(10'000, 200, kStill));
  EXPECT_EQ(untyped.res.exit_code, 0) << untyped.res.message;
  ASSERT_TRUE(untyped.report.is_object()) << untyped.res.message;
  ASSERT_TRUE(typed.report.is_object()) << typed.res.message;
  EXPECT_GT(untyped.report["left"]["frames_evaluated"].get<int>(), 100);
  EXPECT_EQ(untyped.report["left"], typed.report["left"]);
  EXPECT_EQ(untyped.report["right"], typed.report["right"]);
}

// No usable hand in any frame (every hand has a type that is neither left nor right): no
// report of nothing; exit 6, and the message says why.
TEST(SimReport, NoUsableFrameIsRefusedWithTheReason) {
  const Generated g =
      run_generated("thumbs", jumped_recording(10'000, 200, kStill + "\"type\":\"thumb\","));
  EXPECT_EQ(g.res.exit_code, 6) << g.res.message;
  EXPECT_NE(g.res.message.find("no usable frame"), std::string::npos) << g.res.message;
  EXPECT_NE(g.res.message.find("unknown_hand_type 200"), std::string::npos) << g.res.message;
  EXPECT_FALSE(g.report.is_object());
}

// Hands that never engage the clutch (the palm reports 1 m/s throughout, above
// ik.confirm_max_speed_mm_s): the report is written, but exit 6 says it measured nothing.
TEST(SimReport, NoEngagedArmIsNotASuccess) {
  const Generated g = run_generated(
      "restless", jumped_recording(10'000, 200, kRight + "\"palmVelocity\":[1000,0,0],"));
  EXPECT_EQ(g.res.exit_code, 6) << g.res.message;
  EXPECT_NE(g.res.message.find("no frame was evaluated"), std::string::npos) << g.res.message;
  ASSERT_TRUE(g.report.is_object());
  EXPECT_EQ(g.report["left"]["frames_evaluated"].get<int>(), 0);
  EXPECT_EQ(g.res.violations, 0U);
}

// The grippers in the report (issue 10 item 3): a right hand that makes a fist for 0.8 s
// closes and opens the left arm's gripper (mirror mode) once each, by hand; the report
// counts them, times the closed span, and the simulated jaws' arrival. Grippers off: the
// report says so and nothing more.
TEST(SimReport, TheGrippersCloseAndOpenWithTheHand) {
  std::string content;
  for (int i = 0; i < 300; ++i) {
    const bool fist = i >= 100 && i < 180;
    content += "{\"id\":" + std::to_string(1000 + i) +
               ",\"timestamp\":" + std::to_string(5'000'000'000 + 10'000 * i) +
               ",\"hands\":[{\"id\":7," + kStill + kRight +
               "\"grabStrength\":" + (fist ? "1" : "0") +
               ",\"palmPosition\":[0,200,0],\"palmNormal\":[0,-1,0],\"direction\":[0,0,-1],"
               "\"confidence\":1}]}\n";
  }
  const Generated g = run_generated(
      "grip", content, "[gripper]\nenabled = true\nleft_valve_bit = -1\nright_valve_bit = -1\n");
  EXPECT_EQ(g.res.exit_code, 0) << g.res.message;
  ASSERT_TRUE(g.report.is_object()) << g.res.message;
  const json& left = g.report["grippers"]["left"];
  EXPECT_EQ(left["closes"].get<int>(), 1);
  EXPECT_EQ(left["opens"].get<int>(), 1);
  EXPECT_EQ(left["by_hand"].get<int>(), 2);
  EXPECT_EQ(left["by_command"].get<int>(), 0);
  // Closed from the fist's dwell to the open hand's: the fist's 0.8 s, each change late by
  // the same dwell (and a frame or tick of rounding).
  EXPECT_NEAR(left["closed_s"].get<double>(), 0.8, 0.02);
  EXPECT_NEAR(left["min_change_interval_s"].get<double>(), 0.8, 0.02);
  // The simulated jaws: the 150 ms stroke, seen at the next SYNC (2.5 ms).
  EXPECT_EQ(left["jaws"]["arrived"].get<int>(), 2);
  EXPECT_GE(left["jaws"]["max_s"].get<double>(), 0.15);
  EXPECT_LE(left["jaws"]["max_s"].get<double>(), 0.15 + 0.0026);
  EXPECT_EQ(g.report["grippers"]["right"]["closes"].get<int>(), 0);
  const Generated off = run_generated("grip-off", content);
  ASSERT_TRUE(off.report.is_object()) << off.res.message;
  EXPECT_EQ(off.report["grippers"], json({{"enabled", false}}));
}

}  // namespace
}  // namespace c3::teleop
