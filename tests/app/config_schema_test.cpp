#include "c3/app/config_schema.hpp"

#include <array>
#include <numbers>

#include <gtest/gtest.h>

namespace {

enum class Mode { kMirror, kDirect };

struct Demo {
  double period_s = 100e-6;
  double margin_rad = 0.1;
  int priority = 90;
  bool enabled = true;
  std::string name = "c3";
  std::array<double, 3> box{0.1, 0.2, 0.3};
  Mode mode = Mode::kMirror;
  double gain = 1.0;  // an offline key
};

namespace params = c3::params;
constexpr std::array kDemoParams{
    params::number<&Demo::period_s>("rt.period_ms", "ms", params::closed(0.02, 10.0), "RT period")
        .scaled(1e-3),
    params::number<&Demo::margin_rad>("limits.margin_deg", "deg", params::closed(0.0, 30.0),
                                      "joint margin")
        .scaled(std::numbers::pi / 180),
    params::integer<&Demo::priority>("rt.priority", "", params::closed(1, 99),
                                     "SCHED_FIFO priority"),
    params::flag<&Demo::enabled>("rt.enabled", "use SCHED_FIFO"),
    params::text<&Demo::name>("cell.name", "cell name"),
    params::numbers<&Demo::box>("cell.box_m", "m", params::any(), "box size"),
    params::number<&Demo::gain>("sim.gain", "", params::closed(0.0, 2.0), "plant gain").offline(),
};

c3::app::ConfigSchema schema_for(Demo& d, bool offline = true) {
  c3::app::ConfigSchema s;
  s.offline(offline);
  s.bind(kDemoParams, d)
      .choice("teleop.mode", &d.mode, {{"mirror", Mode::kMirror}, {"direct", Mode::kDirect}},
              "mapping mode")
      .validator([&d]() -> c3::ConfigError {
        if (d.box[0] > d.box[1]) {
          return c3::ConfigError::bad("cell.box_m", "box[0] must not exceed box[1]");
        }
        return c3::ConfigError::none();
      })
      .validator(
          [&d]() -> c3::ConfigError {
            return c3::params::check_ranges(kDemoParams, d);  // offline: gain
          },
          params::Scope::kOffline);
  return s;
}

TEST(ConfigSchema, AppliesValuesInTheirUnits) {
  Demo d;
  auto s = schema_for(d);
  auto err = s.load_string(R"(
[rt]
period_ms = 0.25
priority = 70
[limits]
margin_deg = 2.5
[teleop]
mode = "direct"
)");
  ASSERT_FALSE(err) << err->to_string();
  EXPECT_DOUBLE_EQ(d.period_s, 250e-6);
  EXPECT_EQ(d.priority, 70);
  EXPECT_NEAR(d.margin_rad, 2.5 * std::numbers::pi / 180, 1e-15);
  EXPECT_EQ(d.mode, Mode::kDirect);
  EXPECT_TRUE(d.enabled);  // untouched default
}

TEST(ConfigSchema, RejectsUnknownKeyWithLine) {
  Demo d;
  auto s = schema_for(d);
  auto err = s.load_string("[rt]\nperiod_ms = 0.1\nprioriti = 3\n", "x.toml");
  ASSERT_TRUE(err);
  EXPECT_EQ(err->key, "rt.prioriti");
  EXPECT_EQ(err->line, 3);
  EXPECT_EQ(err->reason, "unknown key");
  EXPECT_EQ(err->to_string(), "x.toml:3: key 'rt.prioriti': unknown key");
}

TEST(ConfigSchema, RejectsOutOfRangeWrongTypeAndBadChoice) {
  Demo d;
  auto s = schema_for(d);
  auto e1 = s.load_string("[rt]\npriority = 120\n");
  ASSERT_TRUE(e1);
  EXPECT_EQ(e1->key, "rt.priority");
  EXPECT_NE(e1->reason.find("outside"), std::string::npos);
  auto e2 = s.load_string("[rt]\nperiod_ms = \"fast\"\n");
  ASSERT_TRUE(e2);
  EXPECT_EQ(e2->reason, "expected a number");
  auto e3 = s.load_string("[teleop]\nmode = \"sideways\"\n");
  ASSERT_TRUE(e3);
  EXPECT_NE(e3->reason.find("mirror"), std::string::npos);
  auto e4 = s.load_string("[cell]\nbox_m = [1.0, 2.0]\n");
  ASSERT_TRUE(e4);
  EXPECT_NE(e4->reason.find("array of 3"), std::string::npos);
  EXPECT_DOUBLE_EQ(d.box[0], 0.1);  // an array is applied all or nothing
}

TEST(ConfigSchema, SyntaxErrorHasLine) {
  Demo d;
  auto s = schema_for(d);
  auto err = s.load_string("[rt]\nperiod_ms = = 3\n");
  ASSERT_TRUE(err);
  EXPECT_EQ(err->line, 2);
}

TEST(ConfigSchema, RunsValidators) {
  Demo d;
  auto s = schema_for(d);
  auto err = s.load_string("[cell]\nbox_m = [0.5, 0.2, 0.3]\n");
  ASSERT_TRUE(err);
  EXPECT_EQ(err->key, "cell.box_m");
  EXPECT_EQ(err->line, 2);
  EXPECT_NE(err->reason.find("must not exceed"), std::string::npos);
}

// Issue 15: a struct-level check that names its key ("KEY: why") gives an error with that
// key and the line where the file set it, not the section and line 0.
TEST(ConfigSchema, ValidatorErrorNamingAKeyCarriesItsKeyAndLine) {
  Demo d;
  auto s = schema_for(d);
  s.validator([&d]() -> c3::ConfigError {
    if (d.priority > 80 && !d.enabled) {
      return c3::ConfigError::bad("rt.priority", "above 80 needs enabled = true");
    }
    return c3::ConfigError::none();
  });
  auto err = s.load_string("[rt]\nenabled = false\n\npriority = 90\n", "x.toml");
  ASSERT_TRUE(err);
  EXPECT_EQ(err->key, "rt.priority");
  EXPECT_EQ(err->line, 4);
  EXPECT_EQ(err->to_string(), "x.toml:4: key 'rt.priority': above 80 needs enabled = true");
  // The named key kept its default (90): the line of the key the reason mentions.
  auto err2 = s.load_string("[rt]\n\nenabled = false\n", "y.toml");
  ASSERT_TRUE(err2);
  EXPECT_EQ(err2->key, "rt.priority");
  EXPECT_EQ(err2->line, 3);
  EXPECT_NE(err2->to_string().find("y.toml:3:"), std::string::npos) << err2->to_string();
}

TEST(ConfigSchema, MissingFileIsAConfigErrorWithTheCause) {
  Demo d;
  auto s = schema_for(d);
  auto err = s.load_file("/nonexistent/c3.toml");
  ASSERT_TRUE(err);
  EXPECT_EQ(err->source, "/nonexistent/c3.toml");
  EXPECT_NE(err->reason.find("No such file"), std::string::npos) << err->reason;
}

TEST(ConfigSchema, PrintedDefaultsLoadBackUnchanged) {
  Demo d;
  auto s = schema_for(d);
  const std::string text = s.to_toml();
  Demo d2;
  d2.priority = 1;
  d2.mode = Mode::kDirect;
  d2.margin_rad = 0.0;
  auto s2 = schema_for(d2);
  auto err = s2.load_string(text);
  ASSERT_FALSE(err) << err->to_string() << "\n" << text;
  EXPECT_EQ(d2.priority, 90);
  EXPECT_EQ(d2.mode, Mode::kMirror);
  EXPECT_NEAR(d2.margin_rad, 0.1, 1e-12);
  EXPECT_NE(s.to_markdown().find("`rt.period_ms`"), std::string::npos);
}

// The binder refuses exactly what the declaration's range refuses: the bound is accepted,
// a value just outside it is not, with the range in the message.
TEST(ConfigSchema, RangeIsTheDeclaredRange) {
  Demo d;
  auto s = schema_for(d);
  EXPECT_FALSE(s.load_string("[rt]\nperiod_ms = 0.02\n"));
  auto e = s.load_string("[rt]\nperiod_ms = 0.0199\n");
  ASSERT_TRUE(e);
  EXPECT_NE(e->reason.find("[0.02, 10] ms"), std::string::npos) << e->reason;
}

// ADR 0072: with offline keys off, an offline key is neither applied nor validated, and a
// warning names it; with them on it is applied and range-checked.
TEST(ConfigSchema, OfflineKeysAreIgnoredWithAWarningWhenOff) {
  Demo d;
  auto live = schema_for(d, false);
  auto e = live.load_string("[sim]\ngain = 5.0\n", "live.toml");
  ASSERT_FALSE(e) << e->to_string();
  EXPECT_DOUBLE_EQ(d.gain, 1.0);
  ASSERT_EQ(live.warnings().size(), 1U);
  EXPECT_NE(live.warnings()[0].find("live.toml:2: key 'sim.gain'"), std::string::npos)
      << live.warnings()[0];
  EXPECT_EQ(live.to_toml().find("gain"), std::string::npos);  // not in the deployed file
  Demo d2;
  auto sim = schema_for(d2, true);
  EXPECT_TRUE(sim.load_string("[sim]\ngain = 5.0\n"));
  EXPECT_FALSE(sim.load_string("[sim]\ngain = 1.5\n"));
  EXPECT_DOUBLE_EQ(d2.gain, 1.5);
  EXPECT_TRUE(sim.warnings().empty());
}

}  // namespace
