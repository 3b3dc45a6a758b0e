// The control channel of a running controller: a Unix stream socket (mode 0600) on which
// each connection sends one command line and receives one JSON line, then closes.
//
//   servo-on [left|right|both]   servo-off [left|right|both]   move-home [left|right|both]
//   jog left|right joint N SPEED | base|tool AXIS SPEED | base|tool VX VY VZ WX WY WZ
//   estop   reset   status
//
// Replies are JSON objects with at least {"ok": bool}; on failure {"ok": false,
// "error": "..."}. `c3-ctl` is the client for people and scripts.
//
// Host code (not RT): the server is one normal-priority thread running a non-blocking
// poll() event loop over all connections at once (ADR 0050). No client can hold it: each
// connection has a deadline for its line and its reply (ControlLimits::client_timeout_ms)
// and a size bound (max_line); beyond max_clients connections the longest-idle one is
// closed to make room (its reply says "busy": true, and c3-ctl retries); an `estop` line is handed
// to the handler as soon as it is read, ahead of every other line read in the same pass. The
// handler runs on that thread and must not block: a reply that depends on the RT task is returned
// as a deferred reply (ControlResponse::deferred) that the loop polls while it keeps serving
// everyone else.
//
// One controller per socket path (ADR 0052): claim() takes an exclusive flock() on
// "<path>.lock", refuses a path where something answers a connect() or that is not a
// socket, and unlinks only a stale socket (S_ISSOCK, nobody listening). stop() closes the
// connections still open (their clients see the end of the stream) and removes the socket
// only if it is still the one this server bound.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

struct sockaddr_un;  // <sys/un.h>

namespace c3::app {

// The default socket path: $C3_CONTROL_SOCKET, else /run/c3-teleop.sock for root, else
// $XDG_RUNTIME_DIR/c3-teleop.sock, else /tmp/c3-teleop-<uid>.sock.
std::string default_control_socket();

struct ControlLimits {
  std::size_t max_clients = 64;  // connections served at once; more: the longest-idle closes
  int client_timeout_ms = 2000;  // from accept: the whole line must arrive, and the reply
                                 // be taken, within this; else the connection is closed
  std::size_t max_line = 4096;   // bytes up to the newline; longer: refused and closed
};

// What a handler returns: a reply now (implicitly from JSON), or a deferred reply whose
// poll function the server's loop calls about every millisecond until it returns the
// reply; once wait_ms have passed it is called with expired = true and must return one.
struct ControlResponse {
  using Poll = std::function<std::optional<nlohmann::json>(bool expired)>;
  ControlResponse(nlohmann::json r) : reply(std::move(r)) {}  // NOLINT: implicit by design
  static ControlResponse deferred(Poll poll, int wait_ms) {
    ControlResponse c(nlohmann::json{});
    c.poll = std::move(poll);
    c.wait_ms = wait_ms;
    return c;
  }
  nlohmann::json reply;
  Poll poll;  // set: deferred
  int wait_ms = 0;
};

class ControlServer {
 public:
  using Handler = std::function<ControlResponse(const std::vector<std::string>& words)>;

  explicit ControlServer(std::string path, Handler handler = {}, ControlLimits limits = {});
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Takes the path for this process: the lock file, the live/stale check, bind (mode
  // 0600) and listen. Call it before opening the bus, so that a second controller refuses
  // to start before it touches anything. An error text on failure (nothing was changed:
  // a live controller's socket and a non-socket file are left alone).
  [[nodiscard]] std::optional<std::string> claim();
  // claim() if not done yet, then starts the loop thread (with `handler` if given).
  [[nodiscard]] std::optional<std::string> start(Handler handler = {});
  void stop();
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::string lock_path() const { return path_ + ".lock"; }

  // Counters (any thread).
  [[nodiscard]] std::uint64_t connections_evicted() const { return evicted_.load(); }
  [[nodiscard]] std::uint64_t connections_timed_out() const { return timed_out_.load(); }

 private:
  class EventLoop;  // run()'s poll() loop, one member function per stage
  // claim()'s stages, in order; each returns an error text and leaves the rest to release().
  [[nodiscard]] std::optional<std::string> take_lock();
  [[nodiscard]] std::optional<std::string> clear_path(const sockaddr_un& addr) const;
  [[nodiscard]] std::optional<std::string> bind_and_listen(const sockaddr_un& addr);
  void run();
  void release();

  std::string path_;
  Handler handler_;
  ControlLimits limits_;
  int listen_fd_ = -1;
  int lock_fd_ = -1;
  dev_t sock_dev_ = 0;
  ino_t sock_ino_ = 0;
  int wake_fd_[2] = {-1, -1};
  std::atomic<bool> running_{false};
  std::atomic<std::uint64_t> evicted_{0};
  std::atomic<std::uint64_t> timed_out_{0};
  std::thread thread_;
};

// Client side: sends `line`, returns the parsed reply or an error text. `sent` tells a
// failure before the command left (no controller: nothing happened) from one after it
// (no or a malformed reply: the controller may have acted on it).
struct ControlReply {
  std::optional<nlohmann::json> reply;
  std::string error;
  bool sent = false;
};
ControlReply control_request(const std::string& path, const std::string& line,
                             int timeout_ms = 2000);

// Splits a command line into words (whitespace-separated).
std::vector<std::string> split_words(const std::string& line);

}  // namespace c3::app
