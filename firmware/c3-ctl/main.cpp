// c3-ctl: talk to a running c3-teleop over its control socket.
//   c3-ctl [--socket PATH] [--timeout-ms N] servo-on|servo-off [left|right|both]
//   c3-ctl [--socket PATH] [--timeout-ms N] move-home [left|right|both]
//   c3-ctl [--socket PATH] estop|reset|status
// Prints the controller's JSON reply. Exit codes:
//   0  done: the RT task accepted the command (status: the controller answered)
//   1  usage
//   2  refused: the controller (the RT task) said no; the reply has "reason" and "error"
//   3  no controller reachable: the command was not sent, nothing happened
//   4  sent, outcome unknown: no reply in time, or the RT task had not decided yet
//      ("pending": true). The controller may still act on it (an e-stop stays requested).
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "c3/app/control_channel.hpp"

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: c3-ctl [--socket PATH] [--timeout-ms N] COMMAND [ARG]\n"
               "commands: servo-on [left|right|both], servo-off [left|right|both],\n"
               "          move-home [left|right|both],\n"
               "          estop, reset, status\n"
               "default socket: %s\n",
               c3::app::default_control_socket().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string socket = c3::app::default_control_socket();
  int timeout_ms = 2000;
  std::string line;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--socket" && i + 1 < argc) {
      socket = argv[++i];
    } else if (a == "--timeout-ms" && i + 1 < argc) {
      timeout_ms = std::atoi(argv[++i]);
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      return usage();
    } else {
      line += (line.empty() ? "" : " ") + a;
    }
  }
  if (line.empty() || timeout_ms <= 0) {
    return usage();
  }
  // A reply with "busy": the server closed this connection unread to make room for
  // others (nothing was done): try again while the timeout lasts.
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  auto r = c3::app::control_request(socket, line, timeout_ms);
  while (r.reply && r.reply->value("busy", false)) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          t_end - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0) {
      break;
    }
    r = c3::app::control_request(socket, line, static_cast<int>(left));
  }
  if (!r.reply) {
    if (r.sent) {
      std::fprintf(stderr,
                   "c3-ctl: %s: the command was sent and the controller may have acted on "
                   "it; check `c3-ctl status`\n",
                   r.error.c_str());
      return 4;
    }
    std::fprintf(stderr, "c3-ctl: %s\n", r.error.c_str());
    return 3;
  }
  std::printf("%s\n", r.reply->dump(2).c_str());
  const auto ok = r.reply->find("ok");
  if (ok != r.reply->end() && ok->is_boolean() && ok->get<bool>()) {
    return 0;
  }
  const auto pending = r.reply->find("pending");
  if (pending != r.reply->end() && pending->is_boolean() && pending->get<bool>()) {
    return 4;
  }
  return 2;
}
