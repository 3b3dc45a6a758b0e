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

}  // namespace

int main(int argc, char** argv) {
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

  CLI::App app{"c3-leap-bridge: forward validated hand frames to shared memory or UDP"};
  app.add_option("--input", input, "leap[:URL] | replay:FILE | udp:[ADDR:]PORT");
  app.add_option("--output", output, "shm:NAME | udp:HOST:PORT");
  app.add_option("--key-file", key_file, "pre-shared key for udp input or output (mode 0600)");
  app.add_option("--sender-id", sender_id,
                 "sender id in the datagrams (udp output) or the one "
                 "accepted (udp input)")
      ->capture_default_str();
  app.add_option("--allow", udp_allow, "udp input: comma-separated allowed sender addresses");
  app.add_option("--speed", speed, "replay speed factor")->capture_default_str();
  app.add_flag("--loop", loop, "replay: repeat the recording");
  app.add_flag("--fast", fast, "replay: as fast as possible");
  app.add_option("--status-interval", status_interval_s,
                 "print the input's status every S s (0: never)");
  app.add_option("--gen-key", gen_key, "write a new random key to FILE and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 1;
  }

  if (!gen_key.empty()) {
    std::string err;
    if (!generate_udp_key_file(gen_key, &err)) {
      std::cerr << "c3-leap-bridge: " << err << "\n";
      return 2;
    }
    std::cout << "c3-leap-bridge: wrote a new key to " << gen_key << " (mode 0600)\n";
    return 0;
  }
  if (input.empty() || output.empty()) {
    std::cerr << "c3-leap-bridge: --input and --output are required (see --help)\n";
    return 1;
  }

  std::string err;
  const auto spec = parse_source_spec(input, &err);
  if (!spec) {
    std::cerr << "c3-leap-bridge: " << err << "\n";
    return 1;
  }
  InputConfig cfg;
  cfg.replay.speed = speed;
  cfg.replay.loop = loop;
  cfg.replay.fast = fast;
  cfg.udp.key_file = key_file;
  cfg.udp.sender_id = sender_id;
  if (!udp_allow.empty()) {
    cfg.udp.allow.clear();
    std::size_t pos = 0;
    while (pos <= udp_allow.size()) {
      const auto comma = udp_allow.find(',', pos);
      cfg.udp.allow.push_back(udp_allow.substr(pos, comma - pos));
      if (comma == std::string::npos) {
        break;
      }
      pos = comma + 1;
    }
  }

  // Output first: nothing is read unless it can be delivered.
  Output out;
  if (output.rfind("shm:", 0) == 0) {
    const std::string name = output.substr(4);
    const ShmStatus st = out.shm.create(name.c_str());
    if (st != ShmStatus::kOk) {
      std::cerr << "c3-leap-bridge: shm " << name << ": " << to_string(st) << "\n";
      return 2;
    }
    out.to_shm = true;
  } else if (output.rfind("udp:", 0) == 0) {
    if (key_file.empty()) {
      std::cerr << "c3-leap-bridge: udp output needs --key-file\n";
      return 1;
    }
    UdpKey key;
    if (!load_udp_key(key_file, key, &err) ||
        !out.udp.open(output.substr(4), key, sender_id, &err)) {
      std::cerr << "c3-leap-bridge: " << err << "\n";
      return 2;
    }
  } else {
    std::cerr << "c3-leap-bridge: output \"" << output
              << "\": expected shm:NAME or udp:HOST:PORT\n";
    return 1;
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
  std::cout << "c3-leap-bridge: ready, " << input << " -> " << output << std::endl;

  double since_status = 0.0;
  int code = 0;
  for (;;) {
    timespec ts{0, 100'000'000};
    const int sig = sigtimedwait(&sigs, nullptr, &ts);
    if (sig == SIGINT || sig == SIGTERM) {
      break;
    }
    const SourceStatus st = src->status();
    since_status += 0.1;
    if (status_interval_s > 0.0 && since_status >= status_interval_s) {
      since_status = 0.0;
      std::cerr << format_status(st) << std::flush;
    }
    if (st.state == SourceState::kFinished) {
      break;
    }
    if (st.state == SourceState::kFailed) {
      std::cerr << "c3-leap-bridge: input failed: " << st.last_error << "\n";
      code = 2;
      break;
    }
  }
  src->stop();
  const SourceStatus st = src->status();
  std::cerr << "c3-leap-bridge: stopped; " << st.published << " frames forwarded, "
            << st.validation.frames_rejected << " rejected\n";
  return code;
}
