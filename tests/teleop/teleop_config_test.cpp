// c3-teleop's configuration: every default is valid, --print-config's output loads back
// to itself, and a bad file is refused with the key, the line and the reason.
#include "teleop_config.hpp"

#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "status_json.hpp"

namespace c3::teleop {
namespace {

struct Loaded {
  std::unique_ptr<TeleopConfig> cfg = std::make_unique<TeleopConfig>();
  app::ConfigSchema schema = build_schema(*cfg);
};

TEST(TeleopConfig, DefaultsAreValidAndFinalize) {
  Loaded l;
  EXPECT_FALSE(l.schema.validate().has_value());
  EXPECT_FALSE(finalize(*l.cfg).has_value());
  EXPECT_EQ(l.cfg->controller.period_ns, 100'000);
}

TEST(TeleopConfig, PrintedConfigLoadsBackToItself) {
  Loaded a;
  const std::string text = a.schema.to_toml();
  Loaded b;
  const auto e = b.schema.load_string(text, "printed");
  ASSERT_FALSE(e.has_value()) << e->to_string();
  EXPECT_EQ(b.schema.to_toml(), text);
}

TEST(TeleopConfig, ChangedValuesArrive) {
  Loaded l;
  const auto e = l.schema.load_string(
      "[rt]\nperiod_us = 1000\n[mapping]\nmode = \"direct\"\n[interp]\nmax_stretch = 2.5\n");
  ASSERT_FALSE(e.has_value()) << e->to_string();
  ASSERT_FALSE(finalize(*l.cfg).has_value());
  EXPECT_EQ(l.cfg->controller.period_ns, 1'000'000);
  EXPECT_EQ(l.cfg->controller.ik.mapping.mode, kin::MapMode::kDirect);
  EXPECT_DOUBLE_EQ(l.cfg->controller.interp.max_stretch, 2.5);
}

struct BadCase {
  const char* text;
  const char* key;
  int line;
  const char* reason;  // a fragment of the message
};

TEST(TeleopConfig, BadFilesAreRefusedWithKeyLineAndReason) {
  const BadCase cases[] = {
      {"[rt]\nperiod_us = 100\nperiodus = 3\n", "rt.periodus", 3, "unknown key"},
      {"[safety]\n\ntcp_speed_max_m_s = -1.0\n", "safety.tcp_speed_max_m_s", 3, "outside"},
      {"[rt]\npriority = \"high\"\n", "rt.priority", 2, "integer"},
      {"[mapping]\nmode = \"sideways\"\n", "mapping.mode", 2, "mirror"},
      {"[safety]\nvelocity_fraction = [0.5, 0.5]\n", "safety.velocity_fraction", 2, "6"},
      {"[interp]\nmax_stretch = 0.5\n", "interp.max_stretch", 2, "outside"},
  };
  for (const BadCase& c : cases) {
    Loaded l;
    const auto e = l.schema.load_string(c.text, "bad.toml");
    ASSERT_TRUE(e.has_value()) << c.text;
    EXPECT_EQ(e->key, c.key) << c.text;
    EXPECT_EQ(e->line, c.line) << c.text;
    const std::string msg = e->to_string();
    EXPECT_NE(msg.find("bad.toml:" + std::to_string(c.line)), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.reason), std::string::npos) << msg;
  }
}

// Issue 15: checks that involve several keys (or a struct-level name) name the real TOML
// key and the line of the file that set it, like single-key errors.
TEST(TeleopConfig, CrossFieldErrorsNameTheRealKeyAndLine) {
  const BadCase cases[] = {
      // max_jump_us (default 1 s) must be >= gap_interval_us: the file set the latter.
      {"[input.validation]\n\ngap_interval_us = 2000000\n", "input.validation.max_jump_us", 3,
       "gap_interval_us"},
      // The controller's check speaks of rt.stale_min_s/stale_max_s (seconds).
      {"[rt]\nstale_min_ms = 500.0\nstale_max_ms = 100.0\n", "rt.stale_min_ms", 2, "min <= max"},
      {"[rt]\npriority = 50\nik_priority = 60\n", "rt.ik_priority", 3, "below"},
      {"[rt]\narms = [\"left\", \"left\"]\n", "rt.arms", 2, "twice"},
      {"[rt]\narms = []\n", "rt.arms", 2, "at least one"},
      {"[safety.zones]\nleft = []\n", "safety.zones.left", 2, "at least one zone"},
  };
  for (const BadCase& c : cases) {
    Loaded l;
    const auto e = l.schema.load_string(c.text, "bad.toml");
    ASSERT_TRUE(e.has_value()) << c.text;
    EXPECT_EQ(e->key, c.key) << c.text << " -> " << e->to_string();
    EXPECT_EQ(e->line, c.line) << c.text << " -> " << e->to_string();
    const std::string msg = e->to_string();
    EXPECT_NE(msg.find("bad.toml:" + std::to_string(c.line) + ":"), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.reason), std::string::npos) << msg;
  }
}

// Issue 15: rt.period_us = 1000 alone makes the CANopen SYNC period 25 ms (25 ticks), longer
// than the 20 ms feedback timeout: every servo-on faulted. Refused at load for --bus canopen,
// naming the key and line; consistent timing passes; the sim bus (1-tick exchange) is fine.
TEST(TeleopConfig, InconsistentBusTimingIsRefusedAtLoad) {
  {
    Loaded l;
    ASSERT_FALSE(l.schema.load_string("[rt]\nperiod_us = 1000\n", "p.toml").has_value());
    ASSERT_FALSE(finalize(*l.cfg).has_value());
    const auto e = check_bus_timing(*l.cfg, "canopen", l.schema);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->key, "rt.period_us");
    EXPECT_EQ(e->line, 2);
    EXPECT_NE(e->to_string().find("p.toml:2:"), std::string::npos) << e->to_string();
    EXPECT_NE(e->reason.find("canopen.sync_period_ticks"), std::string::npos) << e->reason;
    EXPECT_FALSE(check_bus_timing(*l.cfg, "sim", l.schema).has_value());
    EXPECT_FALSE(check_bus_timing(*l.cfg, "mock", l.schema).has_value());
  }
  {
    Loaded l;
    ASSERT_FALSE(l.schema.load_string("[rt]\nperiod_us = 1000\n[canopen]\nsync_period_ticks = 2\n")
                     .has_value());
    ASSERT_FALSE(finalize(*l.cfg).has_value());
    EXPECT_FALSE(check_bus_timing(*l.cfg, "canopen", l.schema).has_value());
  }
  {
    Loaded l;  // the defaults agree with every bus
    ASSERT_FALSE(finalize(*l.cfg).has_value());
    for (const char* bus : {"sim", "mock", "canopen"}) {
      EXPECT_FALSE(check_bus_timing(*l.cfg, bus, l.schema).has_value()) << bus;
    }
  }
  {
    Loaded l;
    ASSERT_FALSE(
        l.schema.load_string("[sim]\nexchange_period_ticks = 300\n", "s.toml").has_value());
    ASSERT_FALSE(finalize(*l.cfg).has_value());
    const auto e = check_bus_timing(*l.cfg, "sim", l.schema);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->key, "rt.period_us");
    EXPECT_EQ(e->line, 2);  // the line of sim.exchange_period_ticks, the key the file set
  }
}

TEST(TeleopConfig, SyntaxErrorNamesTheLine) {
  Loaded l;
  const auto e = l.schema.load_string("[rt]\npriority = = 3\n", "broken.toml");
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->line, 2);
}

// Issue 15: `c3-ctl status` shows every counter the input sources keep: the UDP receiver's
// per-status datagram counts, the parser's per-reason errors, and the validator's totals.
TEST(StatusJson, InputStatusCarriesUdpParserAndValidatorCounters) {
  comms::SourceStatus s;
  s.spec = "udp:7100";
  s.datagrams[static_cast<std::size_t>(comms::DatagramStatus::kOk)] = 40;
  s.datagrams[static_cast<std::size_t>(comms::DatagramStatus::kBadMac)] = 3;
  s.datagrams[static_cast<std::size_t>(comms::DatagramStatus::kReplayed)] = 2;
  s.parse_errors[static_cast<std::size_t>(comms::ParseStatus::kNotJson)] = 5;
  s.shm_rejected = 4;
  s.validation.frames_in = 40;
  s.validation.frames_accepted = 38;
  s.validation.resyncs = 1;
  const nlohmann::json j = input_status_json(s);
  ASSERT_TRUE(j.contains("udp")) << j.dump();
  EXPECT_EQ(j["udp"]["ok"], 40);
  EXPECT_EQ(j["udp"]["bad_mac"], 3);
  EXPECT_EQ(j["udp"]["replayed"], 2);
  EXPECT_EQ(j["udp"]["clock_skew"], 0);  // every status is listed, zero or not
  ASSERT_TRUE(j.contains("parse_errors")) << j.dump();
  EXPECT_EQ(j["parse_errors"]["not_json"], 5);
  EXPECT_EQ(j["parse_errors"]["too_large"], 0);
  EXPECT_EQ(j["shm_rejected"], 4);
  ASSERT_TRUE(j.contains("validation")) << j.dump();
  EXPECT_EQ(j["validation"]["frames_accepted"], 38);
  EXPECT_EQ(j["validation"]["resyncs"], 1);
}

}  // namespace
}  // namespace c3::teleop
