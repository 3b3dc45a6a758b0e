// Reading a run's telemetry back (firmware/c3-teleop/telemetry_reader.hpp) and putting a
// live session's RT rows on the tick grid (session_analysis.hpp): the rows the logger wrote
// come back as they were (to the precision it prints), a file it did not write is refused
// with its line and column, holes in the rows are counted and held, and the report made
// from a simulated run's files is that run's report.
#include "session_analysis.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "c3/comms/recording.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/rt/sim_driver.hpp"
#include "c3/rt/telemetry.hpp"

#include "sim_report.hpp"
#include "telemetry_reader.hpp"
#include "teleop_config.hpp"

namespace c3::teleop {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Tapped {
  TelemetryFiles rows;
  static void rt(void* c, const rt::RtTelemetry& r) {
    static_cast<Tapped*>(c)->rows.rt.push_back(r);
  }
  static void ik(void* c, const rt::IkTelemetry& r) {
    static_cast<Tapped*>(c)->rows.ik.push_back(r);
  }
  static void ev(void* c, const rt::Event& e, bool) {
    static_cast<Tapped*>(c)->rows.events.push_back(e);
  }
};

class TelemetryFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("c3-tel-reader-" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const char* name) const { return (dir_ / name).string(); }

  // The bundled recording through the controller on SimBus, with the grippers on: the
  // logger's files and, through its tap, the rows it wrote.
  Tapped simulate() {
    auto cfg = std::make_unique<TeleopConfig>();
    app::ConfigSchema schema = build_schema(*cfg);
    EXPECT_FALSE(schema
                     .load_string("[gripper]\nenabled = true\nleft_valve_bit = -1\n"
                                  "right_valve_bit = -1\n")
                     .has_value());
    EXPECT_TRUE(finalize(*cfg).ok());
    std::string err;
    auto loaded = comms::load_recording(std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz",
                                        comms::LoadOptions{}, &err);
    EXPECT_TRUE(loaded.ok()) << err;
    const comms::Recording& rec = loaded.value();
    hal::SimBus bus(cfg->sim);
    EXPECT_EQ(bus.open(), hal::BusStatus::kOk);
    auto ctl = std::make_unique<rt::Controller>(cfg->controller, bus);
    rt::TelemetryLogger logger;
    EXPECT_TRUE(logger.open_files(path("telemetry.csv").c_str(), path("telemetry-ik.csv").c_str(),
                                  path("telemetry-events.csv").c_str(), rt::LoggerOptions{}));
    Tapped tap;
    logger.set_tap({&tap, &Tapped::rt, &Tapped::ik, &Tapped::ev});
    rt::SimDriver sim(*ctl, 0);
    (void)ctl->servo_on();
    std::size_t next = 0;
    const std::int64_t t_end = rec.frames.back().timestamp_ns + 300'000'000;
    (void)sim.run(rec.frames.data(), rec.frames.size(), next, t_end, &rt::TelemetryLogger::sim_hook,
                  &logger, 1000);
    (void)ctl->servo_off();
    (void)sim.run(rec.frames.data(), rec.frames.size(), next, t_end + 200'000'000,
                  &rt::TelemetryLogger::sim_hook, &logger, 1000);
    logger.drain(*ctl);
    logger.close();
    return tap;
  }

  void write(const char* name, const std::string& text) const {
    std::ofstream(dir_ / name) << text;
  }

  fs::path dir_;
};

TEST_F(TelemetryFilesTest, TheRowsComeBackAsTheLoggerWroteThem) {
  const Tapped tap = simulate();
  TelemetryFiles back;
  const auto err = read_telemetry(path("telemetry.csv"), path("telemetry-ik.csv"),
                                  path("telemetry-events.csv"), back);
  ASSERT_FALSE(err.has_value()) << *err;
  ASSERT_EQ(back.rt.size(), tap.rows.rt.size());
  ASSERT_EQ(back.ik.size(), tap.rows.ik.size());
  ASSERT_EQ(back.events.size(), tap.rows.events.size());
  ASSERT_GT(back.rt.size(), 30000U);
  bool phases = false;
  for (std::size_t i = 0; i < back.rt.size(); ++i) {
    const rt::RtTelemetry& a = tap.rows.rt[i];
    const rt::RtTelemetry& b = back.rt[i];
    ASSERT_EQ(b.tick, a.tick) << i;
    ASSERT_EQ(b.t_ns, a.t_ns) << i;  // 100 us ticks: exact at the 100 ns the file keeps
    ASSERT_EQ(b.state, a.state) << i;
    ASSERT_EQ(b.sup_flags, a.sup_flags) << i;
    ASSERT_EQ(b.target_seq, a.target_seq) << i;
    ASSERT_EQ(b.interp_phase, a.interp_phase) << i;
    ASSERT_EQ(b.grip_closed, a.grip_closed) << i;
    for (std::size_t arm = 0; arm < 2; ++arm) {
      ASSERT_NEAR(b.grip_measured[arm], a.grip_measured[arm], 5e-4) << i;
      for (std::size_t j = 0; j < 6; ++j) {
        ASSERT_NEAR(b.q_cmd[arm][j], a.q_cmd[arm][j], 1e-8 * (1.0 + std::abs(a.q_cmd[arm][j])));
        ASSERT_NEAR(b.q_act[arm][j], a.q_act[arm][j], 1e-8 * (1.0 + std::abs(a.q_act[arm][j])));
        ASSERT_NEAR(b.q_want[arm][j], a.q_want[arm][j], 1e-8 * (1.0 + std::abs(a.q_want[arm][j])));
        ASSERT_NEAR(b.qd_cmd[arm][j], a.qd_cmd[arm][j], 1e-8 * (1.0 + std::abs(a.qd_cmd[arm][j])));
      }
    }
    phases = phases || a.interp_phase[0] == static_cast<std::uint8_t>(rt::SegmentPhase::kCatchUp);
  }
  EXPECT_TRUE(phases) << "the recording's fast claps put an arm in catch-up";
  for (std::size_t k = 0; k < back.ik.size(); ++k) {
    const rt::IkTelemetry& a = tap.rows.ik[k];
    const rt::IkTelemetry& b = back.ik[k];
    ASSERT_EQ(b.frame_time_ns / 100, a.frame_time_ns / 100) << k;
    ASSERT_EQ(b.frame_seq, a.frame_seq);
    ASSERT_EQ(b.target_seq, a.target_seq);
    ASSERT_EQ(b.valid, a.valid);
    ASSERT_EQ(b.status, a.status);
    ASSERT_EQ(b.warnings, a.warnings);
    ASSERT_NEAR(b.segment_s, a.segment_s, 1e-9);
    for (std::size_t arm = 0; arm < 2; ++arm) {
      for (std::size_t d = 0; d < 3; ++d) {
        ASSERT_NEAR(b.pos_des[arm][d], a.pos_des[arm][d],
                    6e-7);  // %.6f: half a micrometre and a rounding
        ASSERT_NEAR(b.rpy_des[arm][d], a.rpy_des[arm][d],
                    6e-7);  // %.6f: half a micrometre and a rounding
      }
    }
  }
  for (std::size_t e = 0; e < back.events.size(); ++e) {
    const rt::Event& a = tap.rows.events[e];
    const rt::Event& b = back.events[e];
    ASSERT_EQ(b.kind, a.kind) << e;
    ASSERT_EQ(b.tick, a.tick) << e;
    ASSERT_EQ(b.arm, a.arm) << e;
    ASSERT_EQ(b.joint, a.joint) << e;
    ASSERT_NEAR(b.value, a.value, 1e-8 * (1.0 + std::abs(a.value))) << rt::to_string(a.kind);
    ASSERT_NEAR(b.limit, a.limit, 1e-8 * (1.0 + std::abs(a.limit))) << rt::to_string(a.kind);
  }
}

TEST_F(TelemetryFilesTest, AFileTheLoggerDidNotWriteIsRefusedWithItsLineAndColumn) {
  (void)simulate();
  TelemetryFiles back;
  // A column missing from the header (a file older than the phase columns).
  std::ifstream in(path("telemetry.csv"));
  std::string header;
  std::string row1;
  std::getline(in, header);
  std::getline(in, row1);
  const std::string cut = header.substr(0, header.rfind(",left_phase"));
  write("old.csv", cut + "\n");
  auto err =
      read_telemetry(path("old.csv"), path("telemetry-ik.csv"), path("telemetry-events.csv"), back);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->find("old.csv:1: column left_phase: missing"), std::string::npos) << *err;
  // A value that is not a number, on line 3.
  std::string bad = row1;
  bad.replace(0, bad.find(','), "0.0001x");
  write("bad.csv", header + "\n" + row1 + "\n" + bad + "\n");
  err =
      read_telemetry(path("bad.csv"), path("telemetry-ik.csv"), path("telemetry-events.csv"), back);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->find("bad.csv:3: column t_s: not a number: '0.0001x'"), std::string::npos) << *err;
  // A short row, an unknown state name.
  write("short.csv", header + "\n" + row1.substr(0, row1.size() / 2) + "\n");
  err = read_telemetry(path("short.csv"), path("telemetry-ik.csv"), path("telemetry-events.csv"),
                       back);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->find("short.csv:2: short row"), std::string::npos) << *err;
  std::string state = row1;
  const std::size_t c2 = state.find(',', state.find(',') + 1);
  state.replace(c2 + 1, state.find(',', c2 + 1) - c2 - 1, "Flying");
  write("state.csv", header + "\n" + state + "\n");
  err = read_telemetry(path("state.csv"), path("telemetry-ik.csv"), path("telemetry-events.csv"),
                       back);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->find("state.csv:2: column state: not a known name: 'Flying'"), std::string::npos)
      << *err;
  // A file that is not there.
  err = read_telemetry(path("none.csv"), path("telemetry-ik.csv"), path("telemetry-events.csv"),
                       back);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->find("cannot read"), std::string::npos);
}

rt::RtTelemetry row(std::int64_t tick, std::int64_t t_ns, double q) {
  rt::RtTelemetry r;
  r.tick = tick;
  r.t_ns = t_ns;
  r.q_cmd[0][0] = q;
  return r;
}

TEST(OnTickGrid, LostRowsAndSkippedReleasesAreHeldAndCounted) {
  constexpr std::int64_t kP = 100'000;
  // Ticks 10..12 every period; 13, 14 lost by the logger; 15 at its time; a release
  // skipped before tick 16 (it runs two periods later); 17 next.
  const std::vector<rt::RtTelemetry> rows = {row(10, 5 * kP, 0.0),  row(11, 6 * kP, 1.0),
                                             row(12, 7 * kP, 2.0),  row(15, 10 * kP, 5.0),
                                             row(16, 12 * kP, 6.0), row(17, 13 * kP, 7.0)};
  GridHoles holes;
  const std::vector<rt::RtTelemetry> g = on_tick_grid(rows, kP, holes);
  EXPECT_EQ(holes.ticks_lost, 2U);
  EXPECT_EQ(holes.releases_skipped, 1U);
  ASSERT_EQ(g.size(), 9U);
  const double want[] = {0.0, 1.0, 2.0, 2.0, 2.0, 5.0, 5.0, 6.0, 7.0};
  for (std::size_t i = 0; i < g.size(); ++i) {
    EXPECT_EQ(g[i].t_ns, 5 * kP + static_cast<std::int64_t>(i) * kP) << i;
    EXPECT_EQ(g[i].q_cmd[0][0], want[i]) << i;
  }
  EXPECT_TRUE(on_tick_grid({}, kP, holes).empty());
}

// c3-teleop --analyse (issue 10 item 4) reads a run back from its telemetry files: given
// the files of a simulated run, as a session directory, it must give that run's figures
// (to the precision the files keep: 1 um for the desired pose, a tick for latency), the
// same audit and the same grippers.
// A session folder from someone else (issue 30 item 4): a wrong-typed field is an error
// naming the file and the field, never nlohmann's type_error; a path is never followed out.
TEST(SessionAnalysis, AMalformedSessionJsonIsAnErrorNamingTheField) {
  const fs::path dir = fs::temp_directory_path() / ("c3-bad-session-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::vector<std::pair<json, std::string>> cases = {
      {{{"telemetry", 5}}, "field telemetry: a string"},
      {{{"finished", "yes"}}, "field finished: true or false"},
      {{{"finished", true}, {"status", 5}}, "field status: an object"},
      {{{"finished", true}, {"plan_limits", {{"left", 3}}}}, "field plan_limits.left"},
      {{{"finished", true}, {"plan_limits", {{"right", {{"accel_limited", {1, 2}}}}}}},
       "field plan_limits.right.accel_limited: a list of 6 counts"},
      {{{"finished", true}, {"status", {{"counters", {{"stale_events", -3}}}}}},
       "field status.counters.stale_events"},
      {{{"input", {{"spec", 7}}}}, "field input.spec"},
      {{{"telemetry", "../../../etc/passwd"}}, "not a plain file name"},
      {{{"frames_file", "/etc/passwd"}}, "not a plain file name"},
  };
  for (const auto& [j, want] : cases) {
    SCOPED_TRACE(j.dump());
    fs::remove(dir / "session.json");
    std::ofstream(dir / "session.json") << j.dump();
    RecordedSession ses;
    const auto e = load_session(dir.string(), ses);
    ASSERT_TRUE(e.has_value());
    EXPECT_NE(e->find("session.json: field"), std::string::npos) << *e;
    EXPECT_NE(e->find(want), std::string::npos) << *e;
  }
  fs::remove_all(dir);
}

// Times the grid cannot hold in proportion to the rows are refused, never allocated.
TEST(OnTickGrid, ASpanOutOfProportionToTheRowsIsRefused) {
  constexpr std::int64_t kP = 100'000;
  std::vector<rt::RtTelemetry> rows(3);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    rows[i].tick = static_cast<std::int64_t>(i);
    rows[i].t_ns = static_cast<std::int64_t>(i) * kP;
  }
  EXPECT_FALSE(check_tick_grid(rows, kP).has_value());
  rows.back().t_ns = 9'000'000LL * 1'000'000'000LL;  // 9e6 s later
  const auto e = check_tick_grid(rows, kP);
  ASSERT_TRUE(e.has_value());
  EXPECT_NE(e->find("periods"), std::string::npos) << *e;
  GridHoles holes;
  EXPECT_TRUE(on_tick_grid(rows, kP, holes).empty());
}

TEST_F(TelemetryFilesTest, TimesMustBeFiniteAndInOrder) {
  (void)simulate();
  std::ifstream in(path("telemetry.csv"));
  std::string header;
  std::string r1;
  std::string r2;
  std::getline(in, header);
  std::getline(in, r1);
  std::getline(in, r2);
  in.close();
  const auto with_t = [](const std::string& row, const std::string& t) {
    return t + row.substr(row.find(','));
  };
  TelemetryFiles back;
  for (const auto& [rows, want] : std::vector<std::pair<std::string, std::string>>{
           {with_t(r1, "-1e300") + "\n" + r2, "telemetry.csv:2: column t_s: not a time"},
           {with_t(r1, "inf") + "\n" + r2, "telemetry.csv:2: column t_s: not a time"},
           {r2 + "\n" + r1, "telemetry.csv:3: column tick: not after the row before"},
           {r1 + "\n" + with_t(r2, "-1"), "telemetry.csv:3: column t_s: goes back"}}) {
    fs::remove(path("telemetry.csv"));
    write("telemetry.csv", header + "\n" + rows + "\n");
    const auto e = read_telemetry(path("telemetry.csv"), path("telemetry-ik.csv"),
                                  path("telemetry-events.csv"), back);
    ASSERT_TRUE(e.has_value()) << want;
    EXPECT_NE(e->find(want), std::string::npos) << *e;
  }
}

TEST(SessionAnalysis, TheTelemetryOfASimulatedRunGivesItsFigures) {
  auto cfg = std::make_unique<TeleopConfig>();
  app::ConfigSchema schema = build_schema(*cfg);
  ASSERT_FALSE(schema.load_string("[report]\nsweep = false\n").has_value());
  ASSERT_TRUE(finalize(*cfg).ok());
  const fs::path dir = fs::temp_directory_path() / ("c3-analyse-" + std::to_string(getpid()));
  fs::remove_all(dir);
  SimReportRequest req;
  req.recording = std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz";
  req.report_dir = (dir / "sim").string();
  req.telemetry_csv = (dir / "session" / "telemetry.csv").string();
  fs::create_directories(dir / "session");
  const SimReportResult sim = run_sim_report(*cfg, req);
  ASSERT_EQ(sim.exit_code, 0) << sim.message;
  // The session directory --record would have left (its files are read only from there).
  fs::copy_file(req.recording, dir / "session" / "frames.v6.jsonl.gz");
  std::ofstream(dir / "session" / "session.json") << json({{"bus", "sim"},
                                                           {"input", "replay:" + req.recording},
                                                           {"frames_file", "frames.v6.jsonl.gz"},
                                                           {"telemetry", "telemetry.csv"},
                                                           {"finished", false}})
                                                         .dump();
  const SimReportResult an =
      run_session_analysis(*cfg, AnalyseRequest{(dir / "session").string(), "", ""});
  ASSERT_EQ(an.exit_code, 0) << an.message;
  std::ifstream si(dir / "sim" / "report.json");
  std::ifstream ai(dir / "session" / "report.json");
  const json a = json::parse(si, nullptr, false);
  const json b = json::parse(ai, nullptr, false);
  fs::remove_all(dir);
  ASSERT_TRUE(a.is_object());
  ASSERT_TRUE(b.is_object());
  EXPECT_EQ(b["source"], "live session");
  EXPECT_EQ(b["session"]["ticks_lost"], 0);
  EXPECT_EQ(b["violations"], a["violations"]);
  EXPECT_EQ(b["audit"]["ticks_checked"], a["audit"]["ticks_checked"]);
  EXPECT_NEAR(b["audit"]["min_arm_distance_m"].get<double>(),
              a["audit"]["min_arm_distance_m"].get<double>(), 1e-6);
  EXPECT_EQ(b["grippers"], a["grippers"]);
  for (const char* arm : {"left", "right"}) {
    SCOPED_TRACE(arm);
    EXPECT_EQ(b[arm]["frames_evaluated"], a[arm]["frames_evaluated"]);
    EXPECT_GT(a[arm]["frames_evaluated"].get<int>(), 300);
    EXPECT_EQ(b[arm]["within_caps"]["frames"], a[arm]["within_caps"]["frames"]);
    EXPECT_EQ(b[arm]["catch_up"]["episodes"], a[arm]["catch_up"]["episodes"]);
    for (const char* part : {"commanded", "plant"}) {
      const json& x = a[arm][part];
      const json& y = b[arm][part];
      for (const char* ax : {"x", "y", "z"}) {
        for (const char* st : {"mean", "max"}) {
          EXPECT_NEAR(y["position_error_mm"][ax][st].get<double>(),
                      x["position_error_mm"][ax][st].get<double>(), 2e-3)
              << part << " " << ax << " " << st;
        }
      }
      for (const char* an_ : {"roll", "pitch", "yaw"}) {
        EXPECT_NEAR(y["orientation_error_deg"][an_]["mean"].get<double>(),
                    x["orientation_error_deg"][an_]["mean"].get<double>(), 1e-3)
            << part << " " << an_;
      }
      EXPECT_NEAR(y["latency_ms"]["mean"].get<double>(), x["latency_ms"]["mean"].get<double>(), 0.1)
          << part;
      EXPECT_NEAR(y["latency_ms"]["max"].get<double>(), x["latency_ms"]["max"].get<double>(), 0.2)
          << part;
    }
  }
}

}  // namespace
}  // namespace c3::teleop
