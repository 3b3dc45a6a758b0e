// The control channel of a running controller: a Unix stream socket (mode 0600) on which
// each connection sends one command line and receives one JSON line, then closes.
//
//   servo-on [left|right|both]   servo-off [left|right|both]   estop   reset   status
//
// Replies are JSON objects with at least {"ok": bool}; on failure {"ok": false,
// "error": "..."}. `c3-ctl` is the client for people and scripts.
//
// Host code (not RT): the server runs on its own normal-priority thread and calls the
// handler there; the handler talks to the RT core only through its lock-free control API.
#pragma once

#include <atomic>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace c3::app {

// The default socket path: $C3_CONTROL_SOCKET, else /run/c3-teleop.sock for root, else
// $XDG_RUNTIME_DIR/c3-teleop.sock, else /tmp/c3-teleop-<uid>.sock.
std::string default_control_socket();

class ControlServer {
 public:
  using Handler = std::function<nlohmann::json(const std::vector<std::string>& words)>;

  ControlServer(std::string path, Handler handler);
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Binds (replacing a stale socket file), listens and starts the thread. Returns an error
  // text on failure.
  [[nodiscard]] std::optional<std::string> start();
  void stop();
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  void run();
  void serve(int fd);

  std::string path_;
  Handler handler_;
  int listen_fd_ = -1;
  int wake_fd_[2] = {-1, -1};
  std::atomic<bool> running_{false};
  std::thread thread_;
};

// Client side: sends `line`, returns the parsed reply or an error text.
struct ControlReply {
  std::optional<nlohmann::json> reply;
  std::string error;
};
ControlReply control_request(const std::string& path, const std::string& line,
                             int timeout_ms = 2000);

// Splits a command line into words (whitespace-separated).
std::vector<std::string> split_words(const std::string& line);

}  // namespace c3::app
