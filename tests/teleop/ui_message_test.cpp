// The operator page's protocol rules (ui_server.hpp): which messages become which c3-ctl
// words, the token that every action but the e-stop needs, and ui.* refusals.
#include <gtest/gtest.h>

#include "teleop_config.hpp"
#include "ui_server.hpp"

namespace c3::teleop {
namespace {

const std::string kToken = "0123456789abcdef0123456789abcdef";

TEST(UiMessage, ActionsBecomeTheControlSocketsWords) {
  UiAction a = parse_ui_message(
      R"({"id":1,"cmd":"servo-on","arm":"left","token":")" + kToken + "\"}", kToken);
  EXPECT_EQ(a.error, "");
  EXPECT_EQ(a.words, (std::vector<std::string>{"servo-on", "left"}));
  a = parse_ui_message(R"({"cmd":"move-home","token":")" + kToken + "\"}", kToken);
  EXPECT_EQ(a.words, (std::vector<std::string>{"move-home"}));
  a = parse_ui_message(R"({"cmd":"reset","arm":"left","token":")" + kToken + "\"}", kToken);
  EXPECT_EQ(a.words, (std::vector<std::string>{"reset"}));  // reset takes no arm
}

TEST(UiMessage, TheEstopNeedsNoTokenEverythingElseDoes) {
  EXPECT_EQ(parse_ui_message(R"({"cmd":"estop"})", kToken).words,
            (std::vector<std::string>{"estop"}));
  EXPECT_EQ(parse_ui_message(R"({"cmd":"estop","token":"wrong"})", kToken).words,
            (std::vector<std::string>{"estop"}));
  for (const char* m : {R"({"cmd":"servo-on"})", R"({"cmd":"reset","token":"0123"})",
                        R"({"cmd":"servo-off","token":"0123456789abcdef0123456789abcdeF"})",
                        R"({"cmd":"move-home","token":7})"}) {
    const UiAction a = parse_ui_message(m, kToken);
    EXPECT_TRUE(a.words.empty()) << m;
    EXPECT_TRUE(a.token_refused) << m;
  }
  // No token configured (empty) accepts no action, not even an empty token.
  EXPECT_TRUE(parse_ui_message(R"({"cmd":"reset","token":""})", "").token_refused);
}

TEST(UiMessage, AnythingElseIsRefusedWithTheReason) {
  for (const char* m :
       {"", "garbage", "[]", R"({"id":1})", R"({"cmd":5})", R"({"cmd":"inject-fault","token":"x"})",
        R"({"cmd":"status"})", R"({"cmd":"sim-io","token":"x"})"}) {
    const UiAction a = parse_ui_message(m, kToken);
    EXPECT_TRUE(a.words.empty()) << m;
    EXPECT_FALSE(a.error.empty()) << m;
    EXPECT_FALSE(a.token_refused) << m;
  }
  const UiAction a =
      parse_ui_message(R"({"cmd":"servo-on","arm":"middle","token":")" + kToken + "\"}", kToken);
  EXPECT_TRUE(a.words.empty());
  EXPECT_EQ(a.error, "arm: left, right or both");
}

TEST(UiConfig, ABadListenAddressIsRefusedByKey) {
  for (const char* listen :
       {"localhost:8080", "127.0.0.1", "127.0.0.1:", "127.0.0.1:70000", "127.0.0.1:80x", ":8080"}) {
    auto cfg = std::make_unique<TeleopConfig>();
    app::ConfigSchema schema = build_schema(*cfg);
    const auto e = schema.load_string(std::string("[ui]\nlisten = \"") + listen + "\"\n");
    ASSERT_TRUE(e.has_value()) << listen;
    EXPECT_NE(e->to_string().find("ui.listen"), std::string::npos) << e->to_string();
  }
  for (const char* listen : {"127.0.0.1:0", "0.0.0.0:8080", "[::1]:8080"}) {
    auto cfg = std::make_unique<TeleopConfig>();
    app::ConfigSchema schema = build_schema(*cfg);
    const auto e = schema.load_string(std::string("[ui]\nlisten = \"") + listen + "\"\n");
    EXPECT_FALSE(e.has_value()) << listen << ": " << e->to_string();
  }
}

}  // namespace
}  // namespace c3::teleop
