// c3-teleop's configuration: every default is valid, --print-config's output loads back
// to itself, and a bad file is refused with the key, the line and the reason.
#include "teleop_config.hpp"

#include <memory>
#include <string>

#include <gtest/gtest.h>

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

TEST(TeleopConfig, SyntaxErrorNamesTheLine) {
  Loaded l;
  const auto e = l.schema.load_string("[rt]\npriority = = 3\n", "broken.toml");
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->line, 2);
}

}  // namespace
}  // namespace c3::teleop
