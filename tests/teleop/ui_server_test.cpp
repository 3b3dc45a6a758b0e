// The operator page's server ends when asked, whatever its clients are doing and wherever
// its status timer is: a c3-teleop that does not end on SIGTERM is a controller an operator
// cannot stop cleanly. (A stop that had raced the timer re-armed it and never returned.)
#include "ui_server.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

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

}  // namespace
}  // namespace c3::teleop
