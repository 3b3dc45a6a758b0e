// c3-ctl: talk to a running c3-teleop over its control socket.
//   c3-ctl [--socket PATH] [--timeout-ms N] servo-on|servo-off [left|right|both]
//   c3-ctl [--socket PATH] estop|reset|status
// Prints the controller's JSON reply. Exit codes: 0 ok, 1 usage, 2 the controller refused
// the command, 3 no controller reachable.
#include <cstdio>
#include <cstring>
#include <string>

#include "c3/app/control_channel.hpp"

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: c3-ctl [--socket PATH] [--timeout-ms N] COMMAND [ARG]\n"
               "commands: servo-on [left|right|both], servo-off [left|right|both], estop,\n"
               "          reset, status\n"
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
  const auto r = c3::app::control_request(socket, line, timeout_ms);
  if (!r.reply) {
    std::fprintf(stderr, "c3-ctl: %s\n", r.error.c_str());
    return 3;
  }
  std::printf("%s\n", r.reply->dump(2).c_str());
  const auto ok = r.reply->find("ok");
  return (ok != r.reply->end() && ok->is_boolean() && ok->get<bool>()) ? 0 : 2;
}
