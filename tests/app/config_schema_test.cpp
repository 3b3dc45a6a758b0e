#include "c3/app/config_schema.hpp"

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
  double box[3] = {0.1, 0.2, 0.3};
  Mode mode = Mode::kMirror;
};

c3::app::ConfigSchema schema_for(Demo& d) {
  c3::app::ConfigSchema s;
  s.number("rt.period_us", &d.period_s, "us", "RT period", 1e-6, 20, 10000)
      .number("limits.margin_deg", &d.margin_rad, "deg", "joint margin", std::numbers::pi / 180, 0,
              30)
      .integer("rt.priority", &d.priority, "", "SCHED_FIFO priority", 1, 99)
      .boolean("rt.enabled", &d.enabled, "use SCHED_FIFO")
      .text("cell.name", &d.name, "cell name")
      .numbers("cell.box_m", d.box, 3, "m", "box size")
      .choice("teleop.mode", &d.mode, {{"mirror", Mode::kMirror}, {"direct", Mode::kDirect}},
              "mapping mode")
      .validator("cell", [&d]() -> std::optional<std::string> {
        if (d.box[0] > d.box[1]) {
          return "box[0] must not exceed box[1]";
        }
        return std::nullopt;
      });
  return s;
}

TEST(ConfigSchema, AppliesValuesInTheirUnits) {
  Demo d;
  auto s = schema_for(d);
  auto err = s.load_string(R"(
[rt]
period_us = 250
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
  auto err = s.load_string("[rt]\nperiod_us = 100\nprioriti = 3\n", "x.toml");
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
  auto e2 = s.load_string("[rt]\nperiod_us = \"fast\"\n");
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
  auto err = s.load_string("[rt]\nperiod_us = = 3\n");
  ASSERT_TRUE(err);
  EXPECT_EQ(err->line, 2);
}

TEST(ConfigSchema, RunsValidators) {
  Demo d;
  auto s = schema_for(d);
  auto err = s.load_string("[cell]\nbox_m = [0.5, 0.2, 0.3]\n");
  ASSERT_TRUE(err);
  EXPECT_EQ(err->key, "cell");
  EXPECT_NE(err->reason.find("must not exceed"), std::string::npos);
}

// Issue 15: a struct-level check that names its key ("KEY: why") gives an error with that
// key and the line where the file set it, not the section and line 0.
TEST(ConfigSchema, ValidatorErrorNamingAKeyCarriesItsKeyAndLine) {
  Demo d;
  auto s = schema_for(d);
  s.validator("rt", [&d]() -> std::optional<std::string> {
    if (d.priority > 80 && !d.enabled) {
      return "rt.priority: above 80 needs enabled = true";
    }
    return std::nullopt;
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
  EXPECT_NE(s.to_markdown().find("`rt.period_us`"), std::string::npos);
}

}  // namespace
