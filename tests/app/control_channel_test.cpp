#include "c3/app/control_channel.hpp"

#include <unistd.h>

#include <gtest/gtest.h>

namespace {

TEST(ControlChannel, RoundTripAndErrors) {
  const std::string path = "/tmp/c3-test-ctl-" + std::to_string(getpid()) + ".sock";
  int calls = 0;
  c3::app::ControlServer server(path, [&](const std::vector<std::string>& w) -> nlohmann::json {
    ++calls;
    if (w[0] == "status") {
      return {{"ok", true}, {"state", "ServoOff"}};
    }
    if (w[0] == "boom") {
      throw std::runtime_error("handler failed");
    }
    return {{"ok", false}, {"error", "unknown command: " + w[0]}};
  });
  ASSERT_FALSE(server.start());
  auto r = c3::app::control_request(path, "status");
  ASSERT_TRUE(r.reply) << r.error;
  EXPECT_EQ((*r.reply)["state"], "ServoOff");
  auto r2 = c3::app::control_request(path, "fly away");
  ASSERT_TRUE(r2.reply);
  EXPECT_FALSE((*r2.reply)["ok"].get<bool>());
  auto r3 = c3::app::control_request(path, "boom");
  ASSERT_TRUE(r3.reply);
  EXPECT_EQ((*r3.reply)["error"], "handler failed");
  auto r4 = c3::app::control_request(path, "   ");
  ASSERT_TRUE(r4.reply);
  EXPECT_EQ((*r4.reply)["error"], "empty command");
  EXPECT_EQ(calls, 3);
  server.stop();
  auto r5 = c3::app::control_request(path, "status");
  EXPECT_FALSE(r5.reply);
  EXPECT_NE(r5.error.find("connect"), std::string::npos);
}

}  // namespace
