// c3-teleop's configuration: every default is valid, --print-config's output loads back
// to itself, and a bad file is refused with the key, the line and the reason.
#include "teleop_config.hpp"

#include <cmath>
#include <fstream>
#include <memory>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "c3/hal/sizes.hpp"
#include "c3/kin/warnings.hpp"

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
  EXPECT_TRUE(finalize(*l.cfg).ok());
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
      "[rt]\nperiod_ms = 1.0\n[mapping]\nmode = \"direct\"\n[interp]\nmax_stretch = 2.5\n");
  ASSERT_FALSE(e.has_value()) << e->to_string();
  ASSERT_TRUE(finalize(*l.cfg).ok());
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
      {"[rt]\nperiod_ms = 0.1\nperiodms = 3\n", "rt.periodms", 3, "unknown key"},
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
      // max_jump_ms (default 1 s) must be >= gap_interval_ms: the file set the latter.
      {"[input.validation]\n\ngap_interval_ms = 2000.0\n", "input.validation.max_jump_ms", 3,
       "gap_interval_ms"},
      // Issue 14: the check names the real keys (no struct-level rt.stale_min_s).
      {"[rt]\nstale_min_ms = 500.0\nstale_max_ms = 100.0\n", "rt.stale_max_ms", 3,
       ">= rt.stale_min_ms"},
      // Issue 14: the schema's range is validate()'s (it allowed 100 intervals, validate 50).
      {"[rt]\nstale_intervals = 60.0\n", "rt.stale_intervals", 2, "[1, 50]"},
      {"[rt]\nfeedback_timeout_ms = 5000.0\n", "rt.feedback_timeout_ms", 2, "[0.5, 1000] ms"},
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

// ADR 0103: electric grippers. A bad width, a node id another node has, or a bus without
// the drives refuse to start, naming the key and the line; pneumatic keeps needing the I/O
// node for its valves.
TEST(TeleopConfig, ElectricGrippersAreCheckedAtLoad) {
#define C3_ELECTRIC "[gripper]\nenabled = true\nkind = \"electric\"\n"
  const std::string electric = C3_ELECTRIC;
  const BadCase cases[] = {
      {C3_ELECTRIC "open_width_mm = 50.0\nclosed_width_mm = 60.0\n", "gripper.closed_width_mm", 5,
       "below gripper.open_width_mm"},
      {C3_ELECTRIC "force_percent = 0.0\n", "gripper.force_percent", 4, "outside"},
      {C3_ELECTRIC "[canopen]\ngripper_left_node_id = 3\n", "canopen.gripper_left_node_id", 5,
       "a drive's node id"},
      {C3_ELECTRIC "[canopen]\ngripper_right_node_id = 127\n", "canopen.gripper_right_node_id", 5,
       "master"},
      {"[gripper]\nkind = \"hydraulic\"\n", "gripper.kind", 2, "pneumatic"},
  };
#undef C3_ELECTRIC
  for (const BadCase& c : cases) {
    Loaded l;
    const auto e = l.schema.load_string(c.text, "g.toml");
    ASSERT_TRUE(e.has_value()) << c.text;
    EXPECT_EQ(e->key, c.key) << c.text << " -> " << e->to_string();
    EXPECT_EQ(e->line, c.line) << c.text << " -> " << e->to_string();
    EXPECT_NE(e->to_string().find(c.reason), std::string::npos) << e->to_string();
  }
  {
    // Pneumatic (the default kind): the valves are the I/O node's outputs.
    Loaded l;
    const auto e = l.schema.load_string("[gripper]\nenabled = true\n", "g.toml");
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->key, "gripper.left_valve_bit");
    EXPECT_NE(e->reason.find("safety_io.enabled"), std::string::npos) << e->reason;
  }
  {
    // Electric needs no I/O node; its drives reach the CANopen master and the SimBus.
    Loaded l;
    ASSERT_FALSE(l.schema.load_string(electric + "speed_mm_s = 200.0\n", "g.toml").has_value());
    ASSERT_TRUE(finalize(*l.cfg).ok());
    EXPECT_TRUE(l.cfg->canopen.grippers.enabled);
    EXPECT_NEAR(l.cfg->canopen.grippers.drive.speed_m_s, 0.2, 1e-12);
    EXPECT_EQ(l.cfg->canopen.grippers.left_node_id, 7);
    EXPECT_TRUE(l.cfg->sim.gripper_electric);
    EXPECT_FALSE(check_bus_grippers(*l.cfg, "canopen", l.schema).has_value());
    EXPECT_FALSE(check_bus_grippers(*l.cfg, "sim", l.schema).has_value());
    const auto e = check_bus_grippers(*l.cfg, "mock", l.schema);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->key, "gripper.kind");
    EXPECT_EQ(e->line, 3);
    EXPECT_NE(e->reason.find("--bus canopen"), std::string::npos) << e->reason;
  }
  {
    Loaded l;  // the default: pneumatic, no drive on the bus
    ASSERT_TRUE(finalize(*l.cfg).ok());
    EXPECT_FALSE(l.cfg->canopen.grippers.enabled);
    EXPECT_FALSE(check_bus_grippers(*l.cfg, "mock", l.schema).has_value());
  }
}

// Issue 15: rt.period_ms = 1 alone makes the CANopen SYNC period 25 ms (25 ticks), longer
// than the 20 ms feedback timeout: every servo-on faulted. Refused at load naming the key
// and line; consistent timing passes. Issue 14: one exchange period for every bus, so the
// sim bus is checked against the same bus.exchange_period_ticks (ADR 0071).
TEST(TeleopConfig, InconsistentBusTimingIsRefusedAtLoad) {
  {
    Loaded l;
    ASSERT_FALSE(l.schema.load_string("[rt]\nperiod_ms = 1.0\n", "p.toml").has_value());
    ASSERT_TRUE(finalize(*l.cfg).ok());
    const auto e = check_bus_timing(*l.cfg, "canopen", l.schema);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->key, "rt.period_ms");
    EXPECT_EQ(e->line, 2);
    EXPECT_NE(e->to_string().find("p.toml:2:"), std::string::npos) << e->to_string();
    EXPECT_NE(e->reason.find("bus.exchange_period_ticks"), std::string::npos) << e->reason;
    EXPECT_TRUE(check_bus_timing(*l.cfg, "sim", l.schema).has_value());
    EXPECT_FALSE(check_bus_timing(*l.cfg, "mock", l.schema).has_value());
  }
  {
    Loaded l;
    ASSERT_FALSE(l.schema.load_string("[rt]\nperiod_ms = 1.0\n[bus]\nexchange_period_ticks = 2\n")
                     .has_value());
    ASSERT_TRUE(finalize(*l.cfg).ok());
    EXPECT_FALSE(check_bus_timing(*l.cfg, "canopen", l.schema).has_value());
    EXPECT_EQ(l.cfg->sim.exchange_period_ticks, 2);  // one key, both buses
  }
  {
    Loaded l;  // the SimBus runs the deployed topology by default (ADR 0086)
    ASSERT_TRUE(finalize(*l.cfg).ok());
    EXPECT_EQ(l.cfg->sim.exchange_period_ticks, hal::kBusExchangeTicks);
    EXPECT_EQ(l.cfg->sim.interpolation, hal::DriveInterpolation::kLinear);
  }
  {
    Loaded l;
    ASSERT_FALSE(l.schema.load_string("[sim]\ndrive_interpolation = \"cubic\"\n").has_value());
    EXPECT_EQ(l.cfg->sim.interpolation, hal::DriveInterpolation::kCubic);
    Loaded bad;
    const auto e = bad.schema.load_string("[sim]\ndrive_interpolation = \"spline\"\n", "s.toml");
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->key, "sim.drive_interpolation");
    EXPECT_NE(e->reason.find("spline"), std::string::npos) << e->reason;
  }
  {
    Loaded l;  // the defaults agree with every bus
    ASSERT_TRUE(finalize(*l.cfg).ok());
    for (const char* bus : {"sim", "mock", "canopen"}) {
      EXPECT_FALSE(check_bus_timing(*l.cfg, bus, l.schema).has_value()) << bus;
    }
  }
  {
    Loaded l;
    ASSERT_FALSE(
        l.schema.load_string("[bus]\nexchange_period_ticks = 300\n", "s.toml").has_value());
    ASSERT_TRUE(finalize(*l.cfg).ok());
    const auto e = check_bus_timing(*l.cfg, "sim", l.schema);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->key, "bus.exchange_period_ticks");  // the key the file set
    EXPECT_EQ(e->line, 2);
  }
}

// --- issue 14: one declaration per parameter ----------------------------------------

// Every table the schema is composed of, with where its struct sits in a TeleopConfig.
template <class F>
void for_each_table(F&& f) {
  f(
      rt::kControllerParams, [](TeleopConfig & c) -> auto& { return c.controller; });
  f(
      rt::kExecutiveParams, [](TeleopConfig & c) -> auto& { return c.live.rt; });
  f(
      rt::kLiveParams, [](TeleopConfig & c) -> auto& { return c.live; });
  f(
      rt::kInterpolatorParams, [](TeleopConfig & c) -> auto& { return c.controller.interp; });
  f(
      rt::kSafetyParams, [](TeleopConfig & c) -> auto& { return c.controller.safety; });
  f(
      rt::kIkStepParams, [](TeleopConfig & c) -> auto& { return c.controller.ik; });
  f(
      rt::kSafetyIoParams, [](TeleopConfig & c) -> auto& { return c.controller.io; });
  f(
      rt::kGripperParams, [](TeleopConfig & c) -> auto& { return c.controller.gripper; });
  f(
      hal::kElectricGripperParams,
      [](TeleopConfig & c) -> auto& { return c.controller.gripper.electric; });
  f(
      kin::kMapperParams, [](TeleopConfig & c) -> auto& { return c.controller.ik.mapping; });
  f(
      kin::kSelectorParams, [](TeleopConfig & c) -> auto& { return c.controller.ik.selector; });
  f(
      kin::kDlsParams, [](TeleopConfig & c) -> auto& { return c.controller.ik.dls; });
  f(
      kin::kCellParams, [](TeleopConfig & c) -> auto& { return c.controller.ik.cell; });
  f(
      hal::kSimBusParams, [](TeleopConfig & c) -> auto& { return c.sim; });
  f(
      hal::kCanOpenParams, [](TeleopConfig & c) -> auto& { return c.canopen; });
  f(
      comms::kValidatorParams, [](TeleopConfig & c) -> auto& { return c.input.validation; });
  f(
      comms::kLeapParams, [](TeleopConfig & c) -> auto& { return c.input.leap; });
  f(
      comms::kReplayParams, [](TeleopConfig & c) -> auto& { return c.input.replay; });
  f(
      comms::kUdpParams, [](TeleopConfig & c) -> auto& { return c.input.udp; });
  f(
      comms::kShmParams, [](TeleopConfig & c) -> auto& { return c.input.shm; });
  f(
      comms::kDdsParams, [](TeleopConfig & c) -> auto& { return c.dds; });
  f(
      kTeleopParams, [](TeleopConfig & c) -> auto& { return c; });
  f(
      kReportParams, [](TeleopConfig & c) -> auto& { return c.report; });
  f(
      kUiParams, [](TeleopConfig & c) -> auto& { return c.ui; });
}

// The keys bound by hand (a list of names or polygons, an enumeration), not from a table.
const std::set<std::string> kCustomKeys{"rt.arms",      "safety.zones.left", "safety.zones.right",
                                        "mapping.mode", "gripper.input",     "gripper.kind"};

std::set<std::string> declared_keys() {
  std::set<std::string> keys = kCustomKeys;
  for_each_table([&](const auto& table, auto) {
    for (const auto& p : table) {
      EXPECT_TRUE(keys.insert(std::string(p.key)).second) << "declared twice: " << p.key;
    }
  });
  return keys;
}

TEST(TeleopConfig, TheSchemaIsTheDeclarations) {
  Loaded l;
  const std::vector<std::string> bound = l.schema.keys();
  EXPECT_EQ(std::set<std::string>(bound.begin(), bound.end()), declared_keys());
  EXPECT_EQ(bound.size(), declared_keys().size());  // and no key bound twice
}

// Every key docs/config.md lists comes from a declaration, and every declaration is there.
TEST(TeleopConfig, ConfigReferenceListsExactlyTheDeclaredKeys) {
  std::ifstream in(std::string(C3_SOURCE_DIR) + "/docs/config.md");
  ASSERT_TRUE(in) << "docs/config.md";
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  const std::regex row(R"(^\| `([a-z0-9_.]+)` \|)", std::regex::multiline);
  std::set<std::string> in_docs;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), row); it != std::sregex_iterator();
       ++it) {
    in_docs.insert((*it)[1].str());
  }
  EXPECT_EQ(in_docs, declared_keys());
}

// A value for element 0 of `p` (all elements of an array) in TOML form.
template <class P>
std::string toml_line(const P& p, double v) {
  const std::string key(p.key);
  const std::string leaf = key.substr(key.rfind('.') + 1);
  std::string val =
      p.kind == params::Kind::kInt ? std::to_string(std::llround(v)) : params::format_number(v);
  if (p.kind != params::Kind::kInt && val.find_first_of(".en") == std::string::npos) {
    val += ".0";
  }
  if (p.kind == params::Kind::kFloats) {
    std::string arr = "[";
    for (std::size_t i = 0; i < p.count; ++i) {
      arr += (i ? ", " : "") + val;
    }
    val = arr + "]";
  }
  return "[" + key.substr(0, key.rfind('.')) + "]\n" + leaf + " = " + val + "\n";
}

// True when `e` is a range error of `key`.
bool range_error(const std::optional<ConfigError>& e, std::string_view key) {
  return e && e->key == key && e->reason.find("outside") != std::string::npos;
}

// Issue 14: the range a file is refused with is the range validate() enforces. For every
// finite bound of every numeric declaration: the bound is accepted by the loader and by
// the validators (the modules' validate()), a value just outside it is refused by both,
// naming the key.
TEST(TeleopConfig, EveryDeclaredRangeIsWhatValidateEnforces) {
  int bounds = 0;
  for_each_table([&](const auto& table, auto target) {
    for (const auto& p : table) {
      if (!p.numeric()) {
        continue;
      }
      const std::string key(p.key);
      // One step in the TOML unit: an integer, one unit of an integer field, or a relative
      // 1e-6 (which never rounds back onto the bound).
      for (const bool upper : {false, true}) {
        const double b = upper ? p.range.hi : p.range.lo;
        if (!std::isfinite(b)) {
          continue;
        }
        const bool open = upper ? p.range.hi_open : p.range.lo_open;
        const double step = p.kind == params::Kind::kInt ? 1.0
                            : p.integral                 ? 1.0 / p.scale
                                                         : std::max(std::abs(b), 1e-3) * 1e-6;
        const double outward = upper ? step : -step;
        const double inside = open ? b - outward : b;
        const double outside = open ? b : b + outward;
        ++bounds;
        // The loader.
        {
          Loaded l;
          const auto in_err = l.schema.load_string(toml_line(p, inside), "in.toml");
          EXPECT_FALSE(range_error(in_err, key)) << toml_line(p, inside) << in_err->to_string();
          Loaded m;
          const auto out_err = m.schema.load_string(toml_line(p, outside), "out.toml");
          EXPECT_TRUE(range_error(out_err, key))
              << toml_line(p, outside) << (out_err ? out_err->to_string() : "accepted");
        }
        // The validators, with the field set in code (as a program using the module would).
        for (const auto& [v, refused] : {std::pair{inside, false}, std::pair{outside, true}}) {
          Loaded l;
          auto& s = target(*l.cfg);
          const double f = params::to_field(p, v);
          for (std::size_t i = 0; i < p.count; ++i) {
            p.set(s, i, f);
          }
          if (p.get(s, 0) != f) {
            continue;  // the field's type cannot hold the value: nothing to validate
          }
          const auto e = l.schema.validate();
          EXPECT_EQ(range_error(e, key), refused)
              << key << " = " << v << ": " << (e ? e->to_string() : "accepted");
        }
      }
    }
  });
  EXPECT_GT(bounds, 150);  // the tables were iterated
}

// Issue 14: offline keys (sim.*, report.*) are not in the deployed file and cannot stop a
// live run: they are ignored there, with a warning.
TEST(TeleopConfig, OfflineKeysStayOutOfALiveRun) {
  auto cfg = std::make_unique<TeleopConfig>();
  app::ConfigSchema live = build_schema(*cfg, false);
  const std::string deployed = live.to_toml();
  EXPECT_EQ(deployed.find("[sim]"), std::string::npos) << deployed;
  EXPECT_EQ(deployed.find("[report]"), std::string::npos) << deployed;
  const auto e =
      live.load_string("[sim]\nnatural_freq_hz = 1e9\n[report]\nsweep_points = 1\n", "live.toml");
  EXPECT_FALSE(e.has_value()) << e->to_string();
  EXPECT_EQ(live.warnings().size(), 2U);
  EXPECT_DOUBLE_EQ(cfg->sim.natural_freq_hz, 40.0);
  Loaded sim;  // the simulation reads and checks them
  EXPECT_TRUE(sim.schema.load_string("[sim]\nnatural_freq_hz = 1e9\n").has_value());
}

// Issue 14: one confidence threshold, read by the validator and the IK step.
TEST(TeleopConfig, OneMinConfidenceForValidatorAndIk) {
  Loaded l;
  ASSERT_FALSE(l.schema.load_string("[input.validation]\nmin_confidence = 0.25\n").has_value());
  EXPECT_DOUBLE_EQ(l.cfg->input.validation.min_confidence, 0.25);
  EXPECT_FLOAT_EQ(l.cfg->controller.ik.min_confidence, 0.25F);
  EXPECT_TRUE(l.schema.load_string("[ik]\nmin_confidence = 0.25\n").has_value());  // gone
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

// A source that refuses every frame is visible as such (ADR 0110), and so are the dds:
// assembler's resyncs and refused samples.
TEST(StatusJson, InputStarvationAndDdsResyncs) {
  comms::SourceStatus s;
  s.state = comms::SourceState::kStalled;
  s.refused_streak = 121;
  s.starved = true;
  s.starvations = 1;
  s.dds.refused = 7;
  s.dds.resyncs = 2;
  const nlohmann::json j = input_status_json(s);
  EXPECT_EQ(j["state"], "stalled");
  EXPECT_EQ(j["refused_streak"], 121);
  EXPECT_EQ(j["starved"], true);
  EXPECT_EQ(j["starvations"], 1);
  EXPECT_EQ(j["dds"]["refused"], 7);
  EXPECT_EQ(j["dds"]["resyncs"], 2);
}

// Each arm's warnings in c3-ctl status: the IK task's packed bits as a list of names.
TEST(StatusJson, ArmWarningsAsNames) {
  rt::ControllerStatus s;
  kin::ArmWarnings w;
  w.singular = kin::kWarnWrist | kin::kWarnCone;
  w.near_limit = 1U << 4;
  s.warnings[1] = w.packed();
  const nlohmann::json j = status_json(s);
  EXPECT_EQ(j["arms"]["left"]["warnings"], nlohmann::json::array());
  EXPECT_EQ(j["arms"]["right"]["warnings"], nlohmann::json({"wrist", "cone", "j5"}));
}

}  // namespace
}  // namespace c3::teleop
