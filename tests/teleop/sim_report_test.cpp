// The README's main job end to end: the bundled recordings through the whole controller in
// simulated time. Asserts what the issue asks of every run (zero limit, zone and distance
// violations found by the independent audit, no Fault, every input frame evaluated) and
// the report's schema; the figures themselves are measured, not asserted, apart from
// bounds the controller must always keep (the seed's own figures, with a wide margin).
#include "sim_report.hpp"

#include <unistd.h>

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
  EXPECT_FALSE(finalize(*cfg).has_value());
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
  }
  ASSERT_TRUE(j.contains("bandwidth_rad_s")) << j.value("bandwidth_error", "");
  // The seed measured 9.8 rad/s; the goal is 30.
  EXPECT_GE(j["bandwidth_rad_s"].get<double>(), 30.0);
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
    EXPECT_FALSE(j.contains("bandwidth_rad_s"));
  }
}

}  // namespace
}  // namespace c3::teleop
