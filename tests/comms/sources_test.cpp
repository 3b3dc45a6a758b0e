// The threaded sources end to end: source spec strings; the replay source (all frames in
// order, loops continuous); the Leap client against c3-leap-replay over a localhost
// WebSocket (all frames in order, protocol version check, stall detection, reconnect after
// the server restarts); shm and UDP inputs fed by c3-leap-bridge in another process.
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "c3/comms/recording.hpp"
#include "c3/comms/source_spec.hpp"
#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

#include "eventually.hpp"
#include "process.hpp"

namespace c3::comms {
namespace {

using test::Child;

const std::string kClaps = std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz";

using test::eventually;

// Frames seen by an observer, in order.
struct Tap {
  std::mutex mu;
  std::vector<HandFrame> frames;
  InputSource::FrameObserver observer() {
    return [this](const HandFrame& f) {
      std::lock_guard<std::mutex> l(mu);
      frames.push_back(f);
    };
  }
  std::size_t size() {
    std::lock_guard<std::mutex> l(mu);
    return frames.size();
  }
  std::vector<HandFrame> copy() {
    std::lock_guard<std::mutex> l(mu);
    return frames;
  }
};

std::vector<std::int64_t> recorded_ids(const std::string& path) {
  auto r = load_recording(path);
  EXPECT_TRUE(r.ok());
  std::vector<std::int64_t> ids;
  for (const HandFrame& f : r.value().frames) {
    ids.push_back(f.source_frame_id);
  }
  return ids;
}

// --- spec strings -----------------------------------------------------------------------

TEST(SourceSpec, ParsesEveryKind) {
  std::string err;
  auto s = parse_source_spec("leap", &err);
  ASSERT_TRUE(s) << err;
  EXPECT_EQ(s->kind, SourceKind::kLeap);
  EXPECT_EQ(s->url, "ws://127.0.0.1:6437/v6.json");
  s = parse_source_spec("leap:ws://10.0.0.2:7000/v6.json", &err);
  ASSERT_TRUE(s) << err;
  EXPECT_EQ(s->url, "ws://10.0.0.2:7000/v6.json");
  s = parse_source_spec("replay:data/three-claps.v6.jsonl.gz", &err);
  ASSERT_TRUE(s) << err;
  EXPECT_EQ(s->kind, SourceKind::kReplay);
  EXPECT_EQ(s->path, "data/three-claps.v6.jsonl.gz");
  s = parse_source_spec("shm:c3-hands", &err);
  ASSERT_TRUE(s) << err;
  EXPECT_EQ(s->shm_name, "c3-hands");
  s = parse_source_spec("udp:7100", &err);
  ASSERT_TRUE(s) << err;
  EXPECT_EQ(s->port, 7100);
  EXPECT_TRUE(s->bind_address.empty());
  s = parse_source_spec("udp:192.168.0.5:7100", &err);
  ASSERT_TRUE(s) << err;
  EXPECT_EQ(s->bind_address, "192.168.0.5");
  s = parse_source_spec("udp:[::]:7100", &err);
  ASSERT_TRUE(s) << err;
  EXPECT_EQ(s->bind_address, "::");
  EXPECT_STREQ(to_string(SourceKind::kShm), "shm");
}

TEST(SourceSpec, BadSpecsSayWhy) {
  struct Bad {
    const char* spec;
    const char* says;
  };
  for (const Bad& b :
       {Bad{"", "expected leap"}, Bad{"camera:0", "expected leap"}, Bad{"replay", "expected leap"},
        Bad{"replay:", "replay needs a file"}, Bad{"shm:", "shm name"}, Bad{"shm:a/b", "shm name"},
        Bad{"udp:", "udp port"}, Bad{"udp:70000", "udp port"}, Bad{"udp:0", "udp port"},
        Bad{"udp:x", "udp port"}, Bad{"leap:http://x", "expected ws://"},
        Bad{"leap:wss://x", "wss"}, Bad{"leap:ws://:80", "missing host"},
        Bad{"leap:ws://h:0/", "port"}}) {
    std::string err;
    EXPECT_FALSE(parse_source_spec(b.spec, &err)) << b.spec;
    EXPECT_NE(err.find(b.says), std::string::npos) << b.spec << " -> " << err;
    EXPECT_NE(err.find(std::string("\"") + b.spec + "\""), std::string::npos) << err;
  }
}

TEST(SourceSpec, MakeSourceRefusesABadConfigNamingTheKey) {
  InputConfig cfg;
  cfg.validation.min_interval_us = 0;
  std::string err;
  EXPECT_EQ(make_source(*parse_source_spec("replay:x", nullptr), cfg, &err), nullptr);
  EXPECT_NE(err.find("input.validation.min_interval_ms"), std::string::npos) << err;
  cfg = InputConfig{};
  cfg.leap.stall_timeout_ms = 1;
  EXPECT_EQ(make_source(*parse_source_spec("leap", nullptr), cfg, &err), nullptr);
  EXPECT_NE(err.find("input.leap.stall_timeout_ms"), std::string::npos) << err;
  cfg = InputConfig{};
  cfg.replay.speed = -2.0;
  EXPECT_EQ(make_source(*parse_source_spec("replay:x", nullptr), cfg, &err), nullptr);
  EXPECT_NE(err.find("input.replay.speed"), std::string::npos) << err;
  EXPECT_TRUE(InputConfig{}.validate().ok());
}

// --- replay -----------------------------------------------------------------------------

TEST(ReplaySource, FastReplayPublishesEveryFrameInOrderThenCloses) {
  InputConfig cfg;
  cfg.replay.fast = true;
  std::string err;
  auto src = make_source(*parse_source_spec("replay:" + kClaps, nullptr), cfg, &err);
  ASSERT_NE(src, nullptr) << err;
  Tap tap;
  src->set_observer(tap.observer());
  ASSERT_TRUE(src->start(&err)) << err;
  // The IK task's side: wait until the source closes the mailbox at the end.
  HandFrame f;
  std::uint64_t last = 0;
  for (;;) {
    WaitStatus s;
    {
      c3::test::NoAllocGuard g;
      s = src->frames().wait_next(last, 60'000'000'000, f);  // hang guard
    }
    if (s != WaitStatus::kOk) {
      EXPECT_EQ(s, WaitStatus::kClosed);
      break;
    }
    EXPECT_GT(f.sequence, last);
    last = f.sequence;
  }
  EXPECT_EQ(last, 403U);
  const auto frames = tap.copy();
  const auto ids = recorded_ids(kClaps);
  ASSERT_EQ(frames.size(), ids.size());
  for (std::size_t i = 0; i < ids.size(); ++i) {
    ASSERT_EQ(frames[i].source_frame_id, ids[i]) << i;
  }
  const SourceStatus st = src->status();
  EXPECT_EQ(st.state, SourceState::kFinished);
  EXPECT_EQ(st.published, 403U);
  EXPECT_EQ(st.validation.frames_rejected, 0U);
  src->stop();
}

TEST(ReplaySource, LoopsContinueTheClockAndStartNewTracks) {
  InputConfig cfg;
  cfg.replay.loop = true;
  cfg.replay.speed = 25.0;
  std::string err;
  auto src = make_source(*parse_source_spec("replay:" + kClaps, nullptr), cfg, &err);
  ASSERT_NE(src, nullptr) << err;
  Tap tap;
  src->set_observer(tap.observer());
  ASSERT_TRUE(src->start(&err)) << err;
  // Wait for three whole loops: the loop counter moves after a loop's last frame, before
  // the next loop publishes anything, so "two loops done" says nothing about the third.
  ASSERT_TRUE(eventually([&] { return src->status().loops >= 3; }));
  src->stop();
  const SourceStatus st = src->status();
  EXPECT_EQ(st.validation.frames_rejected, 0U) << format_status(st);
  EXPECT_EQ(st.validation.hands_rejected, 0U) << format_status(st);
  EXPECT_GE(st.validation.acquisitions, 6U);  // 2 hands x 3 loops
  const auto frames = tap.copy();
  ASSERT_GE(frames.size(), 3U * 403U);
  EXPECT_EQ(frames[806].hand(kin::Hand::kLeft).tracking_id, 23 + 2000);
  EXPECT_EQ(frames[806].hand(kin::Hand::kLeft).acquisition, 3U);
  EXPECT_EQ(frames[403].hand(kin::Hand::kLeft).tracking_id, 23 + 1000);
  EXPECT_EQ(frames[403].hand(kin::Hand::kLeft).acquisition, 2U);
  EXPECT_GT(frames[403].source_timestamp_us, frames[402].source_timestamp_us);
  EXPECT_EQ(st.state, SourceState::kStopped);
}

TEST(ReplaySource, MissingFileFailsToStart) {
  std::string err;
  auto src = make_source(*parse_source_spec("replay:/nonexistent.v6.jsonl", nullptr), {}, &err);
  ASSERT_NE(src, nullptr);
  EXPECT_FALSE(src->start(&err));
  EXPECT_NE(err.find("/nonexistent.v6.jsonl"), std::string::npos) << err;
  EXPECT_EQ(src->status().state, SourceState::kFailed);
}

// --- Leap client against c3-leap-replay --------------------------------------------------

// Starts c3-leap-replay on port (0: any) with extra arguments; returns its port.
int start_server(Child& c, int port, std::vector<std::string> extra) {
  std::vector<std::string> argv{C3_LEAP_REPLAY, kClaps, "--port", std::to_string(port), "--quiet"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  if (!c.start(argv)) {
    return -1;
  }
  const std::string line = c.read_line();
  const auto at = line.rfind(':');
  if (line.find("serving") == std::string::npos || at == std::string::npos) {
    ADD_FAILURE() << "c3-leap-replay said: " << line;
    return -1;
  }
  return std::atoi(line.c_str() + at + 1);
}

std::unique_ptr<InputSource> leap_source(int port, InputConfig cfg = {}) {
  std::string err;
  auto spec = parse_source_spec("leap:ws://127.0.0.1:" + std::to_string(port) + "/v6.json", &err);
  EXPECT_TRUE(spec) << err;
  cfg.leap.backoff_initial_ms = 20;
  cfg.leap.backoff_max_ms = 200;
  auto src = make_source(*spec, cfg, &err);
  EXPECT_NE(src, nullptr) << err;
  return src;
}

// One frame of a recording from someone else stamped 10^6 s ahead: c3-leap-replay paced by
// the stamps and waited for it as long, and the client got nothing after it. The frame is
// now sent at once, refused by the client's validator as a jump, and the frames after it
// keep their pace (issue 30, ADR 0110).
TEST(LeapClient, AFarFutureStampInTheFileDoesNotHoldTheServerUp) {
  std::vector<std::string> lines;
  ASSERT_EQ(read_lines(kClaps, lines), LoadStatus::kOk);
  const std::string key = "\"timestamp\":";
  std::size_t framed = 0;
  for (std::string& line : lines) {
    const std::size_t at = line.find(key);
    if (at == std::string::npos || ++framed != 50) {
      continue;
    }
    const std::size_t b = at + key.size();
    const std::size_t e = line.find_first_not_of("0123456789", b);
    const long long t = std::stoll(line.substr(b, e - b));
    line.replace(b, e - b, std::to_string(t + 1'000'000'000'000LL));
  }
  ASSERT_GE(framed, 400U);
  const std::string path = "/tmp/c3-test-far-future-" + std::to_string(getpid()) + ".v6.jsonl";
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    for (const std::string& line : lines) {
      std::fprintf(f, "%s\n", line.c_str());
    }
    std::fclose(f);
  }
  Child server;
  ASSERT_TRUE(server.start({C3_LEAP_REPLAY, path, "--port", "0", "--quiet", "--speed", "3"}));
  const std::string line = server.read_line();
  const auto colon = line.rfind(':');
  ASSERT_NE(colon, std::string::npos) << line;
  InputConfig cfg;
  cfg.validation.source_time_scale = 3.0;
  auto src = leap_source(std::atoi(line.c_str() + colon + 1), cfg);
  Tap tap;
  src->set_observer(tap.observer());
  std::string err;
  ASSERT_TRUE(src->start(&err)) << err;
  // Every frame but the far one arrives (a guard of a minute; the file plays in 1.2 s).
  EXPECT_TRUE(eventually([&] { return tap.size() >= 400; })) << format_status(src->status());
  src->stop();
  server.kill(SIGTERM);
  server.wait();
  ::unlink(path.c_str());
}

TEST(LeapClient, ReceivesEveryFrameInOrderAndReconnectsAfterServerRestart) {
  Child server;
  const int port = start_server(server, 0, {"--loop", "--speed", "3"});
  ASSERT_GT(port, 0);
  InputConfig cfg;
  cfg.validation.source_time_scale = 3.0;  // the server plays at 3x (else: source_clock_fast)
  auto src = leap_source(port, cfg);
  Tap tap;
  src->set_observer(tap.observer());
  std::string err;
  ASSERT_TRUE(src->start(&err)) << err;
  ASSERT_TRUE(eventually([&] { return tap.size() >= 403; })) << format_status(src->status());
  const auto frames = tap.copy();
  const auto ids = recorded_ids(kClaps);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    ASSERT_EQ(frames[i].source_frame_id, ids[i]) << i;
    ASSERT_EQ(frames[i].sequence, i + 1);
  }
  EXPECT_TRUE(frames[0].hand(kin::Hand::kLeft).present);
  EXPECT_EQ(frames[0].hand(kin::Hand::kLeft).tracking_id, 23);
  EXPECT_DOUBLE_EQ(frames[0].hand(kin::Hand::kLeft).palm_position_mm[0], -70.9099);
  SourceStatus st = src->status();
  EXPECT_EQ(st.protocol_version, 6);
  EXPECT_EQ(st.service_version, "2.0.0");
  EXPECT_EQ(st.connects, 1U);
  EXPECT_EQ(st.validation.frames_rejected, 0U);

  // The service goes away: the client notices and retries with backoff.
  server.kill(SIGTERM);
  EXPECT_EQ(server.wait(), 0);
  ASSERT_TRUE(eventually([&] { return src->status().disconnects >= 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // a few failed attempts
  st = src->status();
  EXPECT_TRUE(st.state == SourceState::kBackoff || st.state == SourceState::kConnecting)
      << to_string(st.state);
  EXPECT_FALSE(st.last_error.empty());
  const std::size_t before = tap.size();

  // It comes back on the same port: the client reconnects and frames flow again.
  Child again;
  ASSERT_EQ(start_server(again, port, {"--loop", "--speed", "3"}), port);
  ASSERT_TRUE(eventually([&] { return tap.size() >= before + 100; }))
      << format_status(src->status());
  st = src->status();
  EXPECT_EQ(st.connects, 2U);
  // The restarted service's clock began again; the reconnect marked a new stream, so
  // nothing was rejected and the hands were re-acquired.
  EXPECT_EQ(st.validation.frames_rejected, 0U) << format_status(st);
  const auto after = tap.copy();
  EXPECT_EQ(after[before].source_frame_id, ids[0]);
  EXPECT_GT(after[before].hand(kin::Hand::kLeft).acquisition,
            after[before - 1].hand(kin::Hand::kLeft).acquisition);
  src->stop();
  again.kill(SIGTERM);
  EXPECT_EQ(again.wait(), 0);
}

TEST(LeapClient, NoticesAStalledStreamAndReconnects) {
  Child server;
  const int port = start_server(server, 0, {"--pause-after", "20", "--pause-ms", "4000"});
  ASSERT_GT(port, 0);
  InputConfig cfg;
  cfg.leap.stall_timeout_ms = 200;
  cfg.leap.stall_reconnect_ms = 800;
  auto src = leap_source(port, cfg);
  std::string err;
  ASSERT_TRUE(src->start(&err)) << err;
  // Noticed while the server pauses after its 20th frame (a loaded machine may add an
  // early stall; the pause must be seen all the same).
  ASSERT_TRUE(eventually([&] {
    const SourceStatus s = src->status();
    return s.stalls >= 1 && s.published == 20 && s.state == SourceState::kStalled;
  })) << format_status(src->status());
  SourceStatus st = src->status();
  // Still stalled and connected until stall_reconnect_ms; then a new connection.
  ASSERT_TRUE(eventually([&] { return src->status().connects >= 2; }))
      << format_status(src->status());
  ASSERT_TRUE(eventually([&] { return src->status().published > 20; }));
  st = src->status();
  EXPECT_GE(st.disconnects, 1U);
  EXPECT_NE(st.last_error.find("no frame for"), std::string::npos) << st.last_error;
  src->stop();
  server.kill(SIGTERM);
  EXPECT_EQ(server.wait(), 0);
}

TEST(LeapClient, RefusesAnotherProtocolVersion) {
  Child server;
  const int port = start_server(server, 0, {"--protocol-version", "7", "--no-wait-focus"});
  ASSERT_GT(port, 0);
  auto src = leap_source(port);
  std::string err;
  ASSERT_TRUE(src->start(&err)) << err;
  ASSERT_TRUE(eventually([&] { return src->status().connects >= 2; }));  // retried
  const SourceStatus st = src->status();
  EXPECT_EQ(st.published, 0U);
  EXPECT_EQ(st.protocol_version, 7);
  EXPECT_NE(st.last_error.find("protocol version 7"), std::string::npos) << st.last_error;
  src->stop();
}

TEST(LeapClient, ServiceWithoutFocusSendsNothing) {
  // The client asks for frames with {"background":true} (default); without it and without
  // {"focused":true} the server (like the service) would send none, so both off is refused.
  InputConfig cfg;
  cfg.leap.background = false;
  cfg.leap.focused = false;
  std::string err;
  EXPECT_EQ(make_source(*parse_source_spec("leap", nullptr), cfg, &err), nullptr);
  EXPECT_NE(err.find("input.leap.background"), std::string::npos);
}

// --- shm and UDP through c3-leap-bridge -------------------------------------------------

TEST(ShmSource, ReadsABridgeProcessAndReopensWhenItRestarts) {
  const std::string name = "c3-test-bridge-" + std::to_string(getpid());
  InputConfig cfg;
  cfg.shm.open_retry_ms = 20;
  // The bridge replays at 4x: its source clock runs four times as fast as real time, which
  // the controller's validator refuses unless told (source_time_scale).
  cfg.validation.source_time_scale = 4.0;
  std::string err;
  auto src = make_source(*parse_source_spec("shm:" + name, nullptr), cfg, &err);
  ASSERT_NE(src, nullptr) << err;
  Tap tap;
  src->set_observer(tap.observer());
  ASSERT_TRUE(src->start(&err)) << err;  // before the bridge: it retries
  {
    Child bridge;
    ASSERT_TRUE(bridge.start({C3_LEAP_BRIDGE, "--input", "replay:" + kClaps, "--speed", "4",
                              "--output", "shm:" + name}));
    ASSERT_NE(bridge.read_line().find("ready"), std::string::npos);
    ASSERT_TRUE(eventually([&] { return tap.size() >= 50; })) << format_status(src->status());
    bridge.kill(SIGTERM);
    EXPECT_EQ(bridge.wait(), 0);
  }
  ASSERT_TRUE(eventually([&] { return src->status().disconnects >= 1; }));
  const std::size_t first_run = tap.size();
  {
    Child bridge;
    ASSERT_TRUE(bridge.start({C3_LEAP_BRIDGE, "--input", "replay:" + kClaps, "--speed", "4",
                              "--output", "shm:" + name}));
    ASSERT_NE(bridge.read_line().find("ready"), std::string::npos);
    ASSERT_TRUE(eventually([&] { return tap.size() >= first_run + 50; }))
        << format_status(src->status());
    bridge.kill(SIGTERM);
    EXPECT_EQ(bridge.wait(), 0);
  }
  const SourceStatus st = src->status();
  EXPECT_EQ(st.connects, 2U) << format_status(st);  // one per bridge run, no stale reopen
  EXPECT_EQ(st.validation.frames_rejected, 0U) << format_status(st);
  const auto frames = tap.copy();
  // The same frames as the recording, as far as they were read (the mailbox keeps the
  // newest only, so a slow reader may skip some: ids only increase within one run).
  for (std::size_t i = 1; i < first_run; ++i) {
    EXPECT_GT(frames[i].source_frame_id, frames[i - 1].source_frame_id);
  }
  EXPECT_EQ(frames[0].hand(kin::Hand::kRight).tracking_id, 10);
  src->stop();
}

TEST(UdpSource, ReceivesFromABridgeProcess) {
  char tmpl[] = "/tmp/c3-bridge-key-XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::string key = std::string(tmpl) + "/key";
  std::string err;
  ASSERT_TRUE(generate_udp_key_file(key, &err)) << err;
  UdpKey k;
  ASSERT_TRUE(load_udp_key(key, k, &err)) << err;
  UdpReceiverConfig ucfg;
  ucfg.bind_address = "127.0.0.1";
  // The bridge replays as fast as it can: the receiver's source-clock check (which would
  // rightly refuse that fast-forward) is off, since this test is about the transport.
  ValidatorConfig vcfg;
  vcfg.max_source_lead_us = 0;
  UdpSource src(0, k, ucfg, vcfg);
  Tap tap;
  src.set_observer(tap.observer());
  ASSERT_TRUE(src.start(&err)) << err;
  Child bridge;
  ASSERT_TRUE(
      bridge.start({C3_LEAP_BRIDGE, "--input", "replay:" + kClaps, "--fast", "--output",
                    "udp:127.0.0.1:" + std::to_string(src.bound_port()), "--key-file", key}));
  EXPECT_EQ(bridge.wait(), 0);  // a non-looping replay ends by itself
  // Localhost UDP may still drop a datagram on a loaded machine: a few may be missing.
  ASSERT_TRUE(eventually([&] { return tap.size() >= 380; }, 30'000)) << format_status(src.status());
  const SourceStatus st = src.status();
  EXPECT_EQ(st.datagrams[static_cast<std::size_t>(DatagramStatus::kBadMac)], 0U);
  EXPECT_EQ(st.validation.frames_rejected, 0U) << format_status(st);
  const auto frames = tap.copy();
  EXPECT_EQ(frames[0].hand(kin::Hand::kLeft).tracking_id, 23);
  EXPECT_NEAR(frames[0].hand(kin::Hand::kLeft).palm_position_mm[0], -70.9099, 1e-4);  // float32
  src.stop();
  unlink(key.c_str());
  rmdir(tmpl);
}

}  // namespace
}  // namespace c3::comms
