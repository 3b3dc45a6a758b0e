// c3-leap-bridge: takes hand frames from any input (the Leap service, a recording, UDP),
// validates them, and forwards every accepted frame to
//   shm:NAME        the shared-memory mailbox a controller reads with --input shm:NAME
//                   (the seed's 3.2 process split), or
//   udp:HOST:PORT   authenticated datagrams to a controller's --input udp:PORT (this is
//                   the sender a tracking PC runs).
// --gen-key FILE writes a fresh pre-shared key (mode 0600) and exits.
//
// Prints "c3-leap-bridge: ready ..." on stdout once the output is open and the input runs.
// Exit codes: 0 on SIGINT/SIGTERM or when a non-looping replay ends, 1 bad arguments or
// configuration, 2 the output or the input cannot be opened.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>
#include <string>

#include "c3/comms/shm_mailbox.hpp"
#include "c3/comms/source_spec.hpp"
#include "c3/comms/udp.hpp"

namespace {

using namespace c3::comms;

struct Output {
  ShmMailboxWriter shm;
  UdpSender udp;
  bool to_shm = false;
};

struct Options {
  std::string input;
  std::string output;
  std::string key_file;
  std::string gen_key;
  unsigned sender_id = 1;
  double speed = 1.0;
  bool loop = false;
  bool fast = false;
  double status_interval_s = 0.0;
  std::string udp_allow;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("--input", o.input, "leap[:URL] | replay:FILE | udp:[ADDR:]PORT");
  app.add_option("--output", o.output, "shm:NAME | udp:HOST:PORT");
  app.add_option("--key-file", o.key_file, "pre-shared key for udp input or output (mode 0600)");
  app.add_option("--sender-id", o.sender_id,
                 "sender id in the datagrams (udp output) or the one "
                 "accepted (udp input)")
      ->capture_default_str();
  app.add_option("--allow", o.udp_allow, "udp input: comma-separated allowed sender addresses");
  app.add_option("--speed", o.speed, "replay speed factor")->capture_default_str();
  app.add_flag("--loop", o.loop, "replay: repeat the recording");
  app.add_flag("--fast", o.fast, "replay: as fast as possible");
  app.add_option("--status-interval", o.status_interval_s,
                 "print the input's status every S s (0: never)");
  app.add_option("--gen-key", o.gen_key, "write a new random key to FILE and exit");
}

InputConfig input_config(const Options& o) {
  InputConfig cfg;
  cfg.replay.speed = o.speed;
  cfg.replay.loop = o.loop;
  cfg.replay.fast = o.fast;
  cfg.udp.key_file = o.key_file;
  cfg.udp.sender_id = o.sender_id;
  if (!o.udp_allow.empty()) {
    cfg.udp.allow.clear();
    std::size_t pos = 0;
    while (pos <= o.udp_allow.size()) {
      const auto comma = o.udp_allow.find(',', pos);
      cfg.udp.allow.push_back(o.udp_allow.substr(pos, comma - pos));
      if (comma == std::string::npos) {
        break;
      }
      pos = comma + 1;
    }
  }
  return cfg;
}

// Opens --output; 0, or the exit code (1 a bad spec, 2 it cannot be opened) after
// printing why.
int open_output(const Options& o, Output& out) {
  if (o.output.rfind("shm:", 0) == 0) {
    const std::string name = o.output.substr(4);
    const ShmStatus st = out.shm.create(name.c_str());
    if (st != ShmStatus::kOk) {
      std::cerr << "c3-leap-bridge: shm " << name << ": " << to_string(st) << "\n";
      return 2;
    }
    out.to_shm = true;
    return 0;
  }
  if (o.output.rfind("udp:", 0) == 0) {
    if (o.key_file.empty()) {
      std::cerr << "c3-leap-bridge: udp output needs --key-file\n";
      return 1;
    }
    std::string err;
    UdpKey key;
    if (!load_udp_key(o.key_file, key, &err) ||
        !out.udp.open(o.output.substr(4), key, o.sender_id, &err)) {
      std::cerr << "c3-leap-bridge: " << err << "\n";
      return 2;
    }
    return 0;
  }
  std::cerr << "c3-leap-bridge: output \"" << o.output
            << "\": expected shm:NAME or udp:HOST:PORT\n";
  return 1;
}

// Waits (signals blocked in `sigs`) until SIGINT/SIGTERM or the input ends; prints the
// input's status every --status-interval. The exit code: 0, or 2 when the input failed.
int forward_until_done(InputSource& src, const sigset_t& sigs, double status_interval_s) {
  double since_status = 0.0;
  for (;;) {
    timespec ts{0, 100'000'000};
    const int sig = sigtimedwait(&sigs, nullptr, &ts);
    if (sig == SIGINT || sig == SIGTERM) {
      return 0;
    }
    const SourceStatus st = src.status();
    since_status += 0.1;
    if (status_interval_s > 0.0 && since_status >= status_interval_s) {
      since_status = 0.0;
      std::cerr << format_status(st) << std::flush;
    }
    if (st.state == SourceState::kFinished) {
      return 0;
    }
    if (st.state == SourceState::kFailed) {
      std::cerr << "c3-leap-bridge: input failed: " << st.last_error << "\n";
      return 2;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"c3-leap-bridge: forward validated hand frames to shared memory or UDP"};
  add_options(app, o);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 1;
  }

  std::string err;
  if (!o.gen_key.empty()) {
    if (!generate_udp_key_file(o.gen_key, &err)) {
      std::cerr << "c3-leap-bridge: " << err << "\n";
      return 2;
    }
    std::cout << "c3-leap-bridge: wrote a new key to " << o.gen_key << " (mode 0600)\n";
    return 0;
  }
  if (o.input.empty() || o.output.empty()) {
    std::cerr << "c3-leap-bridge: --input and --output are required (see --help)\n";
    return 1;
  }
  const auto spec = parse_source_spec(o.input, &err);
  if (!spec) {
    std::cerr << "c3-leap-bridge: " << err << "\n";
    return 1;
  }
  const InputConfig cfg = input_config(o);

  // Output first: nothing is read unless it can be delivered.
  Output out;
  if (const int code = open_output(o, out); code != 0) {
    return code;
  }
  std::unique_ptr<InputSource> src = make_source(*spec, cfg, &err);
  if (!src) {
    std::cerr << "c3-leap-bridge: " << err << "\n";
    return 1;
  }
  src->set_observer([&out](const HandFrame& f) {
    if (out.to_shm) {
      out.shm.publish(f);
    } else {
      (void)out.udp.send(f);  // a lost datagram is the receiver's to notice (staleness)
    }
  });

  // Signals go to this thread only (blocked before any other thread starts).
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  if (!src->start(&err)) {
    std::cerr << "c3-leap-bridge: " << err << "\n";
    return 2;
  }
  std::cout << "c3-leap-bridge: ready, " << o.input << " -> " << o.output << std::endl;
  const int code = forward_until_done(*src, sigs, o.status_interval_s);
  src->stop();
  const SourceStatus st = src->status();
  std::cerr << "c3-leap-bridge: stopped; " << st.published << " frames forwarded, "
            << st.validation.frames_rejected << " rejected\n";
  return code;
}
