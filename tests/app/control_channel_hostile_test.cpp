// The control channel against hostile local clients (issue 15 item 1): a client that
// dribbles one byte every 0.9 s, 40 clients that connect and say nothing. An `estop` sent
// meanwhile must get its reply and reach the handler (the controller's command API in
// c3-teleop) within c3-ctl's usual timeout. Uses only the API the old one-connection-at-
// a-time server had, so it can be run against it (it fails there: the e-stop times out).
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "c3/app/control_channel.hpp"

#include "unix_socket.hpp"

namespace {

using Clock = std::chrono::steady_clock;

using c3::test::connect_raw;

TEST(ControlChannelHostile, EstopAnsweredWhileSlowSilentAndManyClientsConnected) {
  const std::string path = "/tmp/c3-test-hostile-" + std::to_string(getpid()) + ".sock";
  std::atomic<int> estops{0};
  std::atomic<int> others{0};
  c3::app::ControlServer server(path, [&](const std::vector<std::string>& w) -> nlohmann::json {
    if (w[0] == "estop") {
      estops.fetch_add(1);  // stands for Controller::submit(kEstop)
      return {{"ok", true}, {"accepted", "estop"}};
    }
    others.fetch_add(1);
    return {{"ok", false}, {"error", "unknown"}};
  });
  ASSERT_FALSE(server.start());

  // The slow client first, so that a one-at-a-time server is busy with it.
  std::atomic<bool> stop_slow{false};
  std::thread slow([&] {
    const int fd = connect_raw(path);
    if (fd < 0) {
      return;
    }
    // "status" one byte every 0.9 s, never the newline: up to 5 s.
    const char* dribble = "statusstatus";
    for (int i = 0; i < 6 && !stop_slow; ++i) {
      (void)::send(fd, dribble + i, 1, MSG_NOSIGNAL);
      for (int k = 0; k < 9 && !stop_slow; ++k) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    }
    ::close(fd);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  // 40 silent clients: connected, nothing sent.
  std::vector<int> silent;
  for (int i = 0; i < 40; ++i) {
    const int fd = connect_raw(path);
    if (fd >= 0) {
      silent.push_back(fd);
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));

  // The e-stop: c3-ctl's default timeout (2 s) plus margin for a loaded machine. A server
  // that serves one connection at a time with 1 s reads needs > 40 s here.
  const auto t0 = Clock::now();
  const auto r = c3::app::control_request(path, "estop", 3000);
  const double waited_s = std::chrono::duration<double>(Clock::now() - t0).count();
  ASSERT_TRUE(r.reply) << r.error << " after " << waited_s << " s";
  EXPECT_TRUE((*r.reply)["ok"].get<bool>());
  EXPECT_EQ(estops.load(), 1);
  // And a second one while the hostile clients are still there.
  const auto r2 = c3::app::control_request(path, "estop", 3000);
  ASSERT_TRUE(r2.reply) << r2.error;
  EXPECT_EQ(estops.load(), 2);
  EXPECT_EQ(others.load(), 0);  // nothing the slow client sent counted as a command

  stop_slow = true;
  slow.join();
  for (int fd : silent) {
    ::close(fd);
  }
  server.stop();
}

}  // namespace
