// The operator page's server ends when asked, whatever its clients are doing and wherever
// its status timer is: a c3-teleop that does not end on SIGTERM is a controller an operator
// cannot stop cleanly. (A stop that had raced the timer re-armed it and never returned.)
// And it serves only its own origin and host names, and keeps serving the operator under
// hostile clients (issue 30; ADR 0109): bounded counts, timeouts only as hang guards.
#include "ui_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace c3::teleop {
namespace {

app::ControlResponse ok_handler(const std::vector<std::string>& /*words*/) {
  return app::ControlResponse(nlohmann::json{{"ok", true}});
}

// The port of "http://127.0.0.1:PORT/".
int port_of(const std::string& url) {
  const std::size_t colon = url.rfind(':');
  return std::stoi(url.substr(colon + 1));
}

// A client socket connected to the server, sending `text` (may be empty), never reading.
int connect_and_send(int port, const std::string& text) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  if (!text.empty()) {
    (void)::send(fd, text.data(), text.size(), MSG_NOSIGNAL);
  }
  return fd;
}

// What a client can be doing when the server stops: nothing, half a request, a page in its
// handshake or open, a keep-alive connection after its answer.
const char* const kClients[] = {
    nullptr,
    "",
    "GET /sta",
    "GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
    "GET /status HTTP/1.1\r\nHost: x\r\n\r\n",
};

TEST(UiServer, StopsWhateverItsClientsAreDoingAndWhereverItsTimerIs) {
  UiConfig cfg;
  cfg.listen = "127.0.0.1:0";
  cfg.rate_hz = 60.0;  // the timer fires as often as it can: the race is hit if it is there
  int stopped = 0;
  for (int i = 0; i < 150; ++i) {
    UiServer ui(cfg, ok_handler,
                UiServer::Sources{[] {
                                    return nlohmann::json{{"state", "ServoOff"}};
                                  },
                                  {},
                                  {}});
    ASSERT_EQ(ui.start(), std::nullopt);
    const char* client = kClients[i % std::size(kClients)];
    const int fd = client != nullptr ? connect_and_send(port_of(ui.url()), client) : -1;
    // Stop at every phase of the 16.7 ms tick, not always at the same one.
    std::this_thread::sleep_for(std::chrono::microseconds(300 * (i % 60)));
    ui.stop();  // returns (a hang here is the defect: ctest's timeout ends it)
    ++stopped;
    if (fd >= 0) {
      ::close(fd);
    }
  }
  EXPECT_EQ(stopped, 150);
}

TEST(UiServer, AStoppedServerRefusesConnections) {
  UiConfig cfg;
  cfg.listen = "127.0.0.1:0";
  UiServer ui(cfg, ok_handler, UiServer::Sources{[] { return nlohmann::json::object(); }, {}, {}});
  ASSERT_EQ(ui.start(), std::nullopt);
  const int port = port_of(ui.url());
  const int before = connect_and_send(port, "");
  EXPECT_GE(before, 0);
  ::close(before);
  ui.stop();
  EXPECT_EQ(connect_and_send(port, ""), -1);
}

// --- whoever connects (issue 30 items 3 and 5) -----------------------------------------

// A blocking client socket to 127.0.0.1:port with a receive timeout (a guard against a hang,
// never asserted), or -1.
int dial(int port) {
  const int fd = connect_and_send(port, "");
  if (fd >= 0) {
    timeval tv{};
    tv.tv_sec = 10;
    (void)::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  return fd;
}

// What the server answers on `fd` up to the end of its headers (and its body, if it says how
// long), or what it sent before it closed.
std::string read_answer(int fd) {
  std::string out;
  std::array<char, 4096> buf{};
  for (;;) {
    const std::size_t head_end = out.find("\r\n\r\n");
    if (head_end != std::string::npos) {
      const std::size_t cl = out.find("Content-Length: ");
      if (cl == std::string::npos || cl > head_end) {
        return out;  // a 101 (no body) or no length: the headers are the answer
      }
      const std::size_t len = std::stoul(out.substr(cl + 16));
      if (out.size() >= head_end + 4 + len) {
        return out;
      }
    }
    const ssize_t n = ::recv(fd, buf.data(), buf.size(), 0);
    if (n <= 0) {
      return out;
    }
    out.append(buf.data(), static_cast<std::size_t>(n));
  }
}

// The status code of an answer ("HTTP/1.1 403 ..." -> 403), 0 if there is none.
int status_of(const std::string& answer) {
  return answer.size() > 12 && answer.starts_with("HTTP/1.1 ") ? std::stoi(answer.substr(9, 3)) : 0;
}

std::string own_host(int port) {
  return "127.0.0.1:" + std::to_string(port);
}

std::string get_request(const std::string& target, const std::string& host) {
  return "GET " + target + " HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n";
}

std::string ws_request(const std::string& host, const std::string& origin,
                       const std::string& target = "/ws") {
  return "GET " + target + " HTTP/1.1\r\nHost: " + host +
         "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
         "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n" +
         (origin.empty() ? "" : "Origin: " + origin + "\r\n") + "\r\n";
}

// One request on a new connection: the status of its answer (0: none, closed or timed out).
int ask(int port, const std::string& request, std::string* answer = nullptr) {
  const int fd = dial(port);
  if (fd < 0) {
    return 0;
  }
  (void)::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  std::string a = read_answer(fd);
  ::close(fd);
  if (answer != nullptr) {
    *answer = a;
  }
  return status_of(a);
}

// A masked text frame, as a client must send it (RFC 6455 5.3; payload < 126 bytes).
std::string ws_frame(const std::string& text) {
  std::string f;
  f += static_cast<char>(0x81);
  f += static_cast<char>(0x80 | text.size());
  const std::array<unsigned char, 4> mask{0x12, 0x34, 0x56, 0x78};
  for (unsigned char m : mask) {
    f += static_cast<char>(m);
  }
  for (std::size_t i = 0; i < text.size(); ++i) {
    f += static_cast<char>(static_cast<unsigned char>(text[i]) ^ mask[i % 4]);
  }
  return f;
}

// The next text message on an upgraded connection (server frames are not masked), empty if
// it closed.
std::string ws_read(int fd, std::string& pending) {
  const auto take = [&](std::size_t n) {
    std::array<char, 65536> buf{};
    while (pending.size() < n) {
      const ssize_t got = ::recv(fd, buf.data(), buf.size(), 0);
      if (got <= 0) {
        return false;
      }
      pending.append(buf.data(), static_cast<std::size_t>(got));
    }
    return true;
  };
  if (!take(2)) {
    return {};
  }
  std::size_t len = static_cast<unsigned char>(pending[1]) & 0x7FU;
  std::size_t head = 2;
  if (len == 126 || len == 127) {
    head = len == 126 ? 4 : 10;
    if (!take(head)) {
      return {};
    }
    len = 0;
    for (std::size_t i = 2; i < head; ++i) {
      len = (len << 8U) | static_cast<unsigned char>(pending[i]);
    }
  }
  if (!take(head + len)) {
    return {};
  }
  std::string msg = pending.substr(head, len);
  pending.erase(0, head + len);
  return msg;
}

// A server on a free loopback port whose handler counts the e-stops it is handed.
struct Served {
  std::atomic<int> estops{0};
  UiServer ui;
  explicit Served(UiConfig cfg)
      : ui(
            std::move(cfg),
            [this](const std::vector<std::string>& words) {
              if (!words.empty() && words[0] == "estop") {
                ++estops;
              }
              return app::ControlResponse(nlohmann::json{{"ok", true}});
            },
            UiServer::Sources{[] {
                                return nlohmann::json{{"state", "ServoOff"}};
                              },
                              {},
                              {}}) {}
  int start() {
    EXPECT_EQ(ui.start(), std::nullopt);
    return port_of(ui.url());
  }
};

UiConfig loopback_config() {
  UiConfig cfg;
  cfg.listen = "127.0.0.1:0";
  return cfg;
}

// Finding 3: a page of any other origin is refused its WebSocket (403, never 101), and an
// e-stop it sends anyway on that connection is not taken.
TEST(UiServerOrigin, RefusesAWebSocketFromAnotherOrigin) {
  Served s(loopback_config());
  const int port = s.start();
  for (const char* origin :
       {"http://evil.example", "null", "file://", "http://127.0.0.1.evil.example"}) {
    const int fd = dial(port);
    ASSERT_GE(fd, 0);
    const std::string req = ws_request(own_host(port), origin);
    (void)::send(fd, req.data(), req.size(), MSG_NOSIGNAL);
    const std::string answer = read_answer(fd);
    EXPECT_EQ(status_of(answer), 403) << origin << ": " << answer.substr(0, 40);
    const std::string estop = ws_frame(R"({"id":1,"cmd":"estop"})");
    (void)::send(fd, estop.data(), estop.size(), MSG_NOSIGNAL);
    ::close(fd);
  }
  // The page's own origin, by each of its names, is upgraded.
  for (const std::string& origin :
       {"http://" + own_host(port), "http://localhost:" + std::to_string(port)}) {
    EXPECT_EQ(ask(port, ws_request(own_host(port), origin)), 101) << origin;
  }
  s.ui.stop();
  EXPECT_EQ(s.estops.load(), 0);
}

// Finding 3, DNS rebinding: a name that is not the page's, on the page, its status and its
// WebSocket, is refused; the page's own names are served.
TEST(UiServerOrigin, RefusesAHostThatIsNotThePages) {
  Served s(loopback_config());
  const int port = s.start();
  EXPECT_EQ(ask(port, get_request("/status", "evil.example")), 403);
  EXPECT_EQ(ask(port, get_request("/", "evil.example")), 403);
  EXPECT_EQ(ask(port, get_request("/status", "evil.example:" + std::to_string(port))), 403);
  EXPECT_EQ(ask(port, ws_request("evil.example", "")), 403);
  EXPECT_EQ(ask(port, "GET /status HTTP/1.1\r\nConnection: close\r\n\r\n"), 403);  // no Host
  for (const std::string& host :
       {own_host(port), "localhost:" + std::to_string(port), "LOCALHOST:" + std::to_string(port)}) {
    EXPECT_EQ(ask(port, get_request("/status", host)), 200) << host;
    EXPECT_EQ(ask(port, get_request("/", host)), 200) << host;
  }
}

// ui.allowed_hosts: a reverse proxy's name and an ssh tunnel's port are served, their origins
// upgraded; the refusals are counted apart.
TEST(UiServerOrigin, ServesTheConfiguredHostsAndCountsTheRefusals) {
  UiConfig cfg = loopback_config();
  cfg.allowed_hosts = {"cell.example", "localhost:9000"};
  ASSERT_TRUE(cfg.validate().ok());
  Served s(cfg);
  const int port = s.start();
  EXPECT_EQ(ask(port, get_request("/status", "cell.example")), 200);
  EXPECT_EQ(ask(port, get_request("/status", "localhost:9000")), 200);
  EXPECT_EQ(ask(port, ws_request("cell.example", "https://cell.example")), 101);
  EXPECT_EQ(ask(port, ws_request("localhost:9000", "http://localhost:9000")), 101);
  EXPECT_EQ(ask(port, ws_request("cell.example", "http://cell.example:8443")), 403);
  EXPECT_EQ(ask(port, get_request("/status", "cell.example:8080")), 403);
  const UiCounters c = s.ui.counters();
  EXPECT_EQ(c.refused_origin, 1U);
  EXPECT_EQ(c.refused_host, 1U);
}

TEST(UiServerOrigin, TheHostsAPageAnswersFor) {
  EXPECT_EQ(ui_hosts({}, "127.0.0.1", 8080),
            (std::vector<std::string>{"127.0.0.1:8080", "localhost:8080", "127.0.0.1:8080",
                                      "[::1]:8080"}));
  EXPECT_EQ(ui_hosts({"Cell.Example"}, "192.168.1.5", 80),
            (std::vector<std::string>{"cell.example", "192.168.1.5:80"}));
  EXPECT_EQ(ui_hosts({}, "::1", 8080).front(), "[::1]:8080");
  const std::vector<std::string> hosts = ui_hosts({}, "127.0.0.1", 8080);
  const std::string_view file = "file://";
  EXPECT_EQ(check_host_origin("127.0.0.1:8080", nullptr, hosts), UiOrigin::kOk);
  EXPECT_EQ(check_host_origin("127.0.0.1:8081", nullptr, hosts), UiOrigin::kBadHost);
  EXPECT_EQ(check_host_origin("127.0.0.1:8080", &file, hosts), UiOrigin::kBadOrigin);
  for (const char* bad : {"http://cell.example/", "cell example", "*.example", "[::1", "a:0",
                          "a:99999", "a:", ".a", ""}) {
    UiConfig cfg;
    cfg.allowed_hosts = {bad};
    EXPECT_EQ(cfg.validate().key, "ui.allowed_hosts") << bad;
  }
  UiConfig good;
  good.allowed_hosts = {"cell.example", "localhost:9000", "[::1]:9000", "10.0.0.2:8080"};
  EXPECT_TRUE(good.validate().ok());
}

// Hostile clients kept connected from a thread: each either sends nothing or trickles a
// request's headers (a byte every 200 ms, never the end); one the server closes is opened
// again at once, so that the pressure lasts. Bounded by stop() (and the destructor).
class Hostile {
 public:
  Hostile(int port, int count, bool trickle) : port_(port), trickle_(trickle) {
    fds_.assign(static_cast<std::size_t>(count), -1);
    for (int& fd : fds_) {
      fd = open_one();
    }
    thread_ = std::thread([this] { run(); });
  }
  ~Hostile() { stop(); }
  Hostile(const Hostile&) = delete;
  Hostile& operator=(const Hostile&) = delete;
  void stop() {
    done_ = true;
    if (thread_.joinable()) {
      thread_.join();
    }
    for (int& fd : fds_) {
      if (fd >= 0) {
        ::close(fd);
      }
      fd = -1;
    }
  }
  [[nodiscard]] int connected() const {
    return static_cast<int>(std::ranges::count_if(fds_, [](int fd) { return fd >= 0; }));
  }

 private:
  int open_one() const {
    const int fd = connect_and_send(port_, "");
    if (fd >= 0) {
      (void)::fcntl(fd, F_SETFL, O_NONBLOCK);
    }
    return fd;
  }
  void run() {
    const std::string dribble = "GET /status HTTP/1.1\r\nHost: " + own_host(port_) + "\r\nX-A: ";
    std::vector<std::size_t> sent(fds_.size(), 0);
    std::array<char, 512> buf{};
    auto next = std::chrono::steady_clock::now();
    while (!done_) {
      std::vector<pollfd> p;
      for (int fd : fds_) {
        p.push_back({fd, POLLIN, 0});
      }
      (void)::poll(p.data(), p.size(), 20);
      for (std::size_t i = 0; i < fds_.size(); ++i) {
        if (fds_[i] < 0 || (p[i].revents & (POLLIN | POLLHUP | POLLERR)) != 0) {
          if (fds_[i] >= 0) {
            (void)::recv(fds_[i], buf.data(), buf.size(), 0);  // its 400, or nothing
            ::close(fds_[i]);
          }
          fds_[i] = done_ ? -1 : open_one();
          sent[i] = 0;
        }
      }
      if (trickle_ && std::chrono::steady_clock::now() >= next) {
        next += std::chrono::milliseconds(200);
        for (std::size_t i = 0; i < fds_.size(); ++i) {
          if (fds_[i] >= 0) {
            const char c = sent[i] < dribble.size() ? dribble[sent[i]] : 'a';
            (void)::send(fds_[i], &c, 1, MSG_NOSIGNAL);
            ++sent[i];
          }
        }
      }
    }
  }

  int port_;
  bool trickle_;
  std::vector<int> fds_;
  std::atomic<bool> done_{false};
  std::thread thread_;
};

// The operator's GETs (one connection each, one after the other) answered 200, of `n`.
int legit_gets_served(int port, int n) {
  int served = 0;
  for (int i = 0; i < n; ++i) {
    served += ask(port, get_request("/status", own_host(port))) == 200 ? 1 : 0;
  }
  return served;
}

// Finding 5: 60 clients trickling their headers do not keep the operator's GETs from being
// answered (today's main: 2 of 26).
TEST(UiServerLoad, TricklingClientsLeaveTheOperatorServed) {
  Served s(loopback_config());
  const int port = s.start();
  Hostile h(port, 60, true);
  EXPECT_GE(h.connected(), 32);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // they hold what they can
  EXPECT_EQ(legit_gets_served(port, 26), 26);
  h.stop();
}

// Finding 5: 1000 idle connections, reopened as soon as they are closed (today's main: none
// of the operator's GETs answered).
TEST(UiServerLoad, AThousandIdleConnectionsLeaveTheOperatorServed) {
  Served s(loopback_config());
  const int port = s.start();
  Hostile h(port, 1000, false);
  EXPECT_GE(h.connected(), 32);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(legit_gets_served(port, 26), 26);
  h.stop();
  EXPECT_GT(s.ui.counters().evicted, 0U);
}

// Finding 5: strangers holding all ui.max_clients pages; the operator, with the token, still
// gets its page, its WebSocket and its e-stop. One more stranger, or a wrong token: 503.
TEST(UiServerLoad, StrangersHoldingEveryPageLeaveTheOperatorsPlace) {
  Served s(loopback_config());
  const int port = s.start();
  std::vector<int> strangers;
  for (int i = 0; i < 8; ++i) {  // ui.max_clients' default
    const int fd = dial(port);
    const std::string req = ws_request(own_host(port), "");
    (void)::send(fd, req.data(), req.size(), MSG_NOSIGNAL);
    EXPECT_EQ(status_of(read_answer(fd)), 101);
    strangers.push_back(fd);
  }
  EXPECT_EQ(ask(port, ws_request(own_host(port), "")), 503);
  EXPECT_EQ(ask(port, ws_request(own_host(port), "", "/ws?token=" + std::string(32, '0'))), 503);
  EXPECT_EQ(ask(port, get_request("/", own_host(port))), 200);
  const int op = dial(port);
  const std::string req =
      ws_request(own_host(port), "http://" + own_host(port), "/ws?token=" + s.ui.token());
  (void)::send(op, req.data(), req.size(), MSG_NOSIGNAL);
  EXPECT_EQ(status_of(read_answer(op)), 101);
  std::string pending;
  EXPECT_NE(ws_read(op, pending).find("\"model\""), std::string::npos);
  const std::string estop = ws_frame(R"({"id":7,"cmd":"estop"})");
  (void)::send(op, estop.data(), estop.size(), MSG_NOSIGNAL);
  std::string reply;
  for (int i = 0; i < 200 && reply.find("\"reply\"") == std::string::npos; ++i) {
    reply = ws_read(op, pending);  // status frames until the e-stop's reply
    if (reply.empty()) {
      break;
    }
  }
  EXPECT_NE(reply.find("\"ok\":true"), std::string::npos) << reply;
  EXPECT_EQ(s.estops.load(), 1);
  ::close(op);
  for (int fd : strangers) {
    ::close(fd);
  }
}

}  // namespace
}  // namespace c3::teleop
