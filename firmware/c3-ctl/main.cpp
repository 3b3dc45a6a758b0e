// c3-ctl: talk to a running c3-teleop over its control socket.
//   c3-ctl [--socket PATH] [--timeout-ms N] servo-on|servo-off [left|right|both]
//   c3-ctl [--socket PATH] [--timeout-ms N] move-home [left|right|both]
//   c3-ctl [--socket PATH] [--hold S] jog left|right joint N SPEED
//   (options come before the command: every word from the command on is the command's, so
//   negative speeds need no quoting)
//   c3-ctl [--socket PATH] [--hold S] jog left|right base|tool AXIS SPEED
//   c3-ctl [--socket PATH] [--timeout-ms N] grip open|close [left|right|both]
//   c3-ctl [--socket PATH] estop|reset|status
//   c3-ctl [--socket PATH] sim-io NAME STATE ...   (the simulated safety I/O node, --bus sim)
// jog is hold-to-run: one line moves the arm for jog.timeout_ms; --hold S repeats it every
// 15 ms for S seconds (or until Ctrl-C: the requests stop, and so does the arm).
// Prints the controller's JSON reply. Exit codes:
//   0  done: the RT task accepted the command (status: the controller answered)
//   1  usage
//   2  refused: the controller (the RT task) said no; the reply has "reason" and "error"
//   3  no controller reachable: the command was not sent, nothing happened
//   4  sent, outcome unknown: no reply in time, or the RT task had not decided yet
//      ("pending": true). The controller may still act on it (an e-stop stays requested).
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "c3/app/control_channel.hpp"

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: c3-ctl [--socket PATH] [--timeout-ms N] COMMAND [ARG]\n"
               "commands: servo-on [left|right|both], servo-off [left|right|both],\n"
               "          move-home [left|right|both], grip open|close [left|right|both],\n"
               "          jog left|right joint N SPEED | base|tool x|y|z|rx|ry|rz SPEED\n"
               "              (SPEED in [-1, 1]; --hold S repeats it for S seconds)\n"
               "          estop, reset, status\n"
               "          sim-io estop|enable|door|reset|node STATE ... (--bus sim only)\n"
               "default socket: %s\n",
               c3::app::default_control_socket().c_str());
  return 1;
}

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) {
  g_stop = 1;
}

// One request, retried while the server answers "busy" (it closed this connection unread
// to make room for others: nothing was done) and the timeout lasts.
c3::app::ControlReply request(const std::string& socket, const std::string& line, int timeout_ms) {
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
  return r;
}

bool accepted(const c3::app::ControlReply& r) {
  return r.reply && r.reply->value("ok", false);
}

// jog --hold S: the line every 15 ms until S seconds pass, Ctrl-C, or a refusal. Returns
// the last result; `sent` counts the requests.
c3::app::ControlReply hold(const std::string& socket, const std::string& line, int timeout_ms,
                           double hold_s, int& sent) {
  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  (void)sigaction(SIGINT, &sa, nullptr);
  (void)sigaction(SIGTERM, &sa, nullptr);
  constexpr auto kPeriod = std::chrono::milliseconds(15);  // jog.timeout_ms is 40 by default
  const auto t0 = std::chrono::steady_clock::now();
  const auto t_end = t0 + std::chrono::milliseconds(static_cast<long long>(hold_s * 1000.0));
  auto next = t0;
  c3::app::ControlReply r = request(socket, line, timeout_ms);
  sent = 1;
  while (accepted(r) && g_stop == 0 && std::chrono::steady_clock::now() < t_end) {
    next += kPeriod;
    std::this_thread::sleep_until(next);
    r = request(socket, line, timeout_ms);
    ++sent;
  }
  return r;
}

// A whole word as a number (strtod/strtol accept trailing text and atoi says 0 for none).
bool whole_number(const char* w, double& out) {
  char* end = nullptr;
  errno = 0;
  out = std::strtod(w, &end);
  return end != w && *end == '\0' && errno == 0 && std::isfinite(out);
}

}  // namespace

int main(int argc, char** argv) {
  std::string socket = c3::app::default_control_socket();
  int timeout_ms = 2000;
  double hold_s = 0.0;
  std::string line;
  // Options come before the command; from the command's first word on, every word is the
  // command's, so that a negative speed ("jog left joint 1 -0.2") is an argument and not an
  // option. "--" also ends the options.
  int i = 1;
  for (; i < argc && argv[i][0] == '-'; ++i) {
    const std::string a = argv[i];
    double v = 0.0;
    if (a == "--") {
      ++i;
      break;
    }
    if (a == "--socket" && i + 1 < argc) {
      socket = argv[++i];
    } else if (a == "--timeout-ms" && i + 1 < argc) {
      if (!whole_number(argv[++i], v) || v < 1.0 || v > 600000.0) {
        return usage();
      }
      timeout_ms = static_cast<int>(v);
    } else if (a == "--hold" && i + 1 < argc) {
      if (!whole_number(argv[++i], v) || !(v > 0.0 && v <= 600.0)) {
        return usage();
      }
      hold_s = v;
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else {
      return usage();
    }
  }
  for (; i < argc; ++i) {
    // Appended in two steps: `"" + std::string` trips g++ 12's -Wrestrict at -O3 (a false
    // positive of its std::string inlining; the vm test builds c3-ctl at -O3).
    if (!line.empty()) {
      line += ' ';
    }
    line += argv[i];
  }
  if (line.empty() || timeout_ms <= 0) {
    return usage();
  }
  if (hold_s > 0.0 && line.rfind("jog ", 0) != 0) {
    return usage();  // --hold is for jog only
  }
  int sent = 0;
  auto r = hold_s > 0.0 ? hold(socket, line, timeout_ms, hold_s, sent)
                        : request(socket, line, timeout_ms);
  if (hold_s > 0.0 && r.reply) {
    (*r.reply)["requests"] = sent;  // the last reply, and how many were sent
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
