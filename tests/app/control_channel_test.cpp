#include "c3/app/control_channel.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <fstream>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "unix_socket.hpp"

namespace {

using Clock = std::chrono::steady_clock;

std::string tmp_path(const char* what) {
  return "/tmp/c3-test-" + std::string(what) + "-" + std::to_string(getpid()) + ".sock";
}

using c3::test::connect_raw;

// Reads one line (or until EOF / timeout); "" when nothing came.
std::string read_line(int fd, int timeout_ms) {
  std::string in;
  char buf[512];
  const auto end = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (in.find('\n') == std::string::npos) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count();
    pollfd p{fd, POLLIN, 0};
    if (left <= 0 || ::poll(&p, 1, static_cast<int>(left)) <= 0) {
      break;
    }
    const ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n <= 0) {
      break;
    }
    in.append(buf, static_cast<std::size_t>(n));
  }
  return in;
}

bool exists(const std::string& p) {
  struct stat st {};
  return ::lstat(p.c_str(), &st) == 0;
}

nlohmann::json status_handler_reply() {
  return {{"ok", true}, {"state", "ServoOff"}};
}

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
  // A handler's exception is the controller's business: the reply says so in its own words
  // and the text goes to the log (issue 30 item 8).
  EXPECT_EQ((*r3.reply)["reason"], "internal_error");
  EXPECT_EQ(r3.reply->at("error").get<std::string>().find("handler failed"), std::string::npos);
  EXPECT_NE(r3.reply->at("error").get<std::string>().find("'boom'"), std::string::npos);
  auto r4 = c3::app::control_request(path, "   ");
  ASSERT_TRUE(r4.reply);
  EXPECT_EQ((*r4.reply)["error"], "empty command");
  EXPECT_EQ(calls, 3);
  server.stop();
  auto r5 = c3::app::control_request(path, "status");
  EXPECT_FALSE(r5.reply);
  EXPECT_NE(r5.error.find("connect"), std::string::npos);
}

// A client's bytes echoed in a reply that are not UTF-8 made nlohmann's dump() throw, and
// its type_error text ("[json.exception.type_error.316] ...") was the reply (issue 30 item 8).
TEST(ControlChannel, RepliesNeverCarryTheJsonLibrarysText) {
  const std::string path = tmp_path("utf8");
  c3::app::ControlServer server(path, [](const std::vector<std::string>& w) -> nlohmann::json {
    return {{"ok", false}, {"error", "unknown command '" + w[0] + "'"}};
  });
  ASSERT_FALSE(server.start());
  const auto r = c3::app::control_request(path, "\xff\xfe\xc3 x");
  ASSERT_TRUE(r.reply) << r.error;
  const std::string e = r.reply->at("error").get<std::string>();
  EXPECT_EQ(e.find("json.exception"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown command '\xef\xbf\xbd"), std::string::npos) << e;  // U+FFFD
  server.stop();
}

}  // namespace

namespace {

TEST(ControlChannel, SilentClientTimedOutLongLineRefusedOldestIdleEvicted) {
  const std::string path = tmp_path("limits");
  c3::app::ControlLimits lim;
  lim.max_clients = 4;
  lim.client_timeout_ms = 300;
  lim.max_line = 64;
  c3::app::ControlServer server(
      path,
      [](const std::vector<std::string>&) -> nlohmann::json { return status_handler_reply(); },
      lim);
  ASSERT_FALSE(server.start());
  // A silent client is answered with an error and closed at its deadline (generous wait).
  const int silent = connect_raw(path);
  ASSERT_GE(silent, 0);
  const std::string got = read_line(silent, 10000);
  EXPECT_NE(got.find("no complete command line"), std::string::npos) << got;
  ::close(silent);
  EXPECT_GE(server.connections_timed_out(), 1U);
  // An overlong line is refused.
  const int longc = connect_raw(path);
  const std::string junk(100, 'x');
  ASSERT_EQ(::send(longc, junk.data(), junk.size(), MSG_NOSIGNAL), 100);
  EXPECT_NE(read_line(longc, 10000).find("too long"), std::string::npos);
  ::close(longc);
  // max_clients idle connections, then one more that talks: the oldest idle one makes room.
  std::vector<int> idle;
  for (std::size_t i = 0; i < lim.max_clients; ++i) {
    idle.push_back(connect_raw(path));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const auto r = c3::app::control_request(path, "status", 5000);
  ASSERT_TRUE(r.reply) << r.error;
  EXPECT_TRUE((*r.reply)["ok"].get<bool>());
  const std::string evicted = read_line(idle[0], 5000);
  EXPECT_NE(evicted.find("too many connections"), std::string::npos) << evicted;
  EXPECT_NE(evicted.find("\"busy\":true"), std::string::npos) << evicted;
  EXPECT_GE(server.connections_evicted(), 1U);
  for (int fd : idle) {
    ::close(fd);
  }
}

TEST(ControlChannel, DeferredReplyDoesNotBlockOtherClients) {
  const std::string path = tmp_path("deferred");
  std::atomic<bool> verdict{false};
  int expired_calls = 0;
  c3::app::ControlServer server(path, [&](const std::vector<std::string>& w) {
    if (w[0] == "slow") {  // like a command waiting for the RT task's verdict
      return c3::app::ControlResponse::deferred(
          [&](bool) -> std::optional<nlohmann::json> {
            if (!verdict.load()) {
              return std::nullopt;
            }
            return nlohmann::json{{"ok", true}, {"verdict", "accepted"}};
          },
          60000);
    }
    if (w[0] == "never") {
      return c3::app::ControlResponse::deferred(
          [&](bool expired) -> std::optional<nlohmann::json> {
            if (!expired) {
              return std::nullopt;
            }
            ++expired_calls;
            return nlohmann::json{{"ok", false}, {"pending", true}};
          },
          50);
    }
    return c3::app::ControlResponse(status_handler_reply());
  });
  ASSERT_FALSE(server.start());
  std::optional<c3::app::ControlReply> slow;
  std::thread t([&] { slow = c3::app::control_request(path, "slow", 30000); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  // While "slow" waits, others are served.
  for (int i = 0; i < 5; ++i) {
    const auto r = c3::app::control_request(path, "status", 5000);
    ASSERT_TRUE(r.reply) << r.error;
  }
  const auto nv = c3::app::control_request(path, "never", 5000);
  ASSERT_TRUE(nv.reply) << nv.error;
  EXPECT_TRUE((*nv.reply)["pending"].get<bool>());
  EXPECT_EQ(expired_calls, 1);
  EXPECT_FALSE(slow.has_value());
  verdict = true;
  t.join();
  ASSERT_TRUE(slow && slow->reply) << (slow ? slow->error : "");
  EXPECT_EQ((*slow->reply)["verdict"], "accepted");
}

// ADR 0050's order within one pass of the loop: e-stop lines of connections already open,
// then new connections (accepted and read), again e-stops first, then every other line.
// A handler that holds the loop makes all of them arrive for the same pass.
TEST(ControlChannel, EstopLinesDispatchedFirstWithinOnePass) {
  const std::string path = tmp_path("order");
  std::atomic<bool> holding{false};
  std::atomic<bool> release{false};
  std::mutex m;
  std::vector<std::string> order;
  c3::app::ControlServer server(path, [&](const std::vector<std::string>& w) -> nlohmann::json {
    std::string line;
    for (const auto& x : w) {
      line += (line.empty() ? "" : " ") + x;
    }
    {
      std::lock_guard<std::mutex> lk(m);
      order.push_back(line);
    }
    if (w[0] == "hold") {
      holding = true;
      for (int i = 0; i < 1000 && !release.load(); ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    }
    return status_handler_reply();
  });
  ASSERT_FALSE(server.start());
  // Open (and, being older than "hold", accepted) before the loop is held.
  const int old_status = connect_raw(path);
  const int old_estop = connect_raw(path);
  const int hold = connect_raw(path);
  ASSERT_GE(old_status, 0);
  ASSERT_GE(old_estop, 0);
  ASSERT_GE(hold, 0);
  ASSERT_EQ(::send(hold, "hold\n", 5, MSG_NOSIGNAL), 5);
  for (int i = 0; i < 1000 && !holding.load(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(holding.load());
  // While the loop is held: a status line first (list order would serve it first), then
  // e-stops on an open connection and on a new one.
  ASSERT_EQ(::send(old_status, "status old\n", 11, MSG_NOSIGNAL), 11);
  ASSERT_EQ(::send(old_estop, "estop old\n", 10, MSG_NOSIGNAL), 10);
  const int new_estop = connect_raw(path);
  ASSERT_GE(new_estop, 0);
  ASSERT_EQ(::send(new_estop, "estop new\n", 10, MSG_NOSIGNAL), 10);
  release = true;
  for (const int fd : {hold, old_status, old_estop, new_estop}) {
    EXPECT_NE(read_line(fd, 10000).find("\"ok\":true"), std::string::npos);
    ::close(fd);
  }
  std::lock_guard<std::mutex> lk(m);
  EXPECT_EQ(order, (std::vector<std::string>{"hold", "estop old", "estop new", "status old"}));
}

// stop() closes the connections it was serving: a client waiting for its line's reply
// sees the end of the stream, not its own timeout.
TEST(ControlChannel, StopClosesOpenConnections) {
  const std::string path = tmp_path("stopclose");
  c3::app::ControlServer server(path, [](const std::vector<std::string>&) -> nlohmann::json {
    return status_handler_reply();
  });
  ASSERT_FALSE(server.start());
  const int waiting = connect_raw(path);
  ASSERT_GE(waiting, 0);
  ASSERT_EQ(::send(waiting, "sta", 3, MSG_NOSIGNAL), 3);  // no newline: still reading
  // Answered after `waiting` was accepted (accept order), so the loop holds it open now.
  const auto r = c3::app::control_request(path, "status", 5000);
  ASSERT_TRUE(r.reply) << r.error;
  // Let the loop finish that pass and sleep in poll(), where stop() wakes it.
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  server.stop();
  pollfd p{waiting, POLLIN, 0};
  ASSERT_EQ(::poll(&p, 1, 10000), 1) << "the connection was left open by stop()";
  char c = 0;
  EXPECT_EQ(::recv(waiting, &c, 1, MSG_DONTWAIT), 0);  // end of stream, no reply
  ::close(waiting);
}

// --- One controller per socket path (issue 15 item 3) --------------------------------

TEST(ControlSocketClaim, SecondServerRefusedAndFirstKeepsItsSocket) {
  const std::string path = tmp_path("claim");
  c3::app::ControlServer a(path, [](const std::vector<std::string>&) -> nlohmann::json {
    return status_handler_reply();
  });
  ASSERT_FALSE(a.start());
  EXPECT_TRUE(exists(a.lock_path()));
  c3::app::ControlServer b(path, [](const std::vector<std::string>&) -> nlohmann::json {
    return {{"ok", false}};
  });
  const auto e = b.claim();
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("another controller"), std::string::npos) << *e;
  b.stop();  // must not remove A's socket or lock
  const auto r = c3::app::control_request(path, "status");
  ASSERT_TRUE(r.reply) << r.error;
  EXPECT_TRUE((*r.reply)["ok"].get<bool>());
  a.stop();
  EXPECT_FALSE(exists(path));
  EXPECT_FALSE(exists(a.lock_path()));
}

TEST(ControlSocketClaim, RegularFileIsNeverDeleted) {
  const std::string path = tmp_path("file");
  { std::ofstream(path) << "precious\n"; }
  c3::app::ControlServer s(path, [](const std::vector<std::string>&) -> nlohmann::json {
    return status_handler_reply();
  });
  const auto e = s.start();
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("not a socket"), std::string::npos) << *e;
  s.stop();
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "precious");
  EXPECT_FALSE(exists(s.lock_path()));
  ::unlink(path.c_str());
}

TEST(ControlSocketClaim, StaleSocketReplacedLiveForeignListenerRefused) {
  const std::string path = tmp_path("stale");
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
  // A listener that takes no lock (e.g. an older controller): refused.
  const int foreign = ::socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_EQ(::bind(foreign, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  ASSERT_EQ(::listen(foreign, 4), 0);
  {
    c3::app::ControlServer s(path, [](const std::vector<std::string>&) -> nlohmann::json {
      return status_handler_reply();
    });
    const auto e = s.claim();
    ASSERT_TRUE(e);
    EXPECT_NE(e->find("listening"), std::string::npos) << *e;
  }
  EXPECT_TRUE(exists(path));
  // The same socket file with nobody listening (a crashed controller): stale, replaced.
  ::close(foreign);
  ASSERT_TRUE(exists(path));
  c3::app::ControlServer s(path, [](const std::vector<std::string>&) -> nlohmann::json {
    return status_handler_reply();
  });
  ASSERT_FALSE(s.start());
  const auto r = c3::app::control_request(path, "status");
  ASSERT_TRUE(r.reply) << r.error;
  s.stop();
  EXPECT_FALSE(exists(path));
}

}  // namespace
