// Hostile publishers through the real sources (issue 30 item 7, ADR 0110), for the inputs
// beside DDS (tests/dds/dds_source_test.cpp): UDP over loopback with authenticated
// datagrams, shm from a writer process, the Leap client against a WebSocket server in this
// process, and replay files. Every input gets the same script: good samples at 100 Hz, then
// one hostile sample at a time (NaN, a stamp 10^6 s ahead, a stamp 1000 s back, a 600 mm
// teleport), each followed by good samples; a 10 kHz flood (500 samples at once); a writer
// whose frame id froze until the source reports `starved`; a writer killed mid-motion and
// a new one whose clock restarted; two writers where the input has a notion of one.
// Each test prints what was sent against the source's counters and checks that every
// refused sample is counted by reason, none is published, and the input recovers.
//
// Timing: samples are paced with sleeps and the script waits until the source has taken
// each one, so counts are exact; no assertion is about wall time (every wait is a hang
// guard of 20 s).
#include <sys/stat.h>
#include <unistd.h>

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "c3/comms/net_sources.hpp"
#include "c3/comms/source_spec.hpp"

#include "eventually.hpp"
#include "process.hpp"

namespace c3::comms {
namespace {

constexpr std::int64_t kStamp0Us = 1'000'000'000;  // 1000 s of the tracker's clock
constexpr int kStallMs = 100;                      // every source's stall timeout here
constexpr int kFlood = 500;                        // 10 kHz: stamps 0.1 ms apart, sent at once
constexpr int kGood = 10;                          // good samples after each hostile one

using test::eventually;

// One sample of the right hand: source stamp, frame id, palm x (y 200 mm, z 0).
struct Sample {
  std::int64_t ts_us = 0;
  std::int64_t id = 0;
  double x_mm = 0.0;
};

// Every published frame, to check that no refused sample got through.
struct Tap {
  std::mutex mu;
  std::vector<HandFrame> frames;
  InputSource::FrameObserver observer() {
    return [this](const HandFrame& f) {
      std::lock_guard<std::mutex> l(mu);
      frames.push_back(f);
    };
  }
  std::vector<HandFrame> copy() {
    std::lock_guard<std::mutex> l(mu);
    return frames;
  }
};

// What the script sent, and what the source said after each phase.
struct Sent {
  int good = 0;
  int nan = 0;
  int future = 0;
  int past = 0;
  int teleport = 0;
  int flood = 0;
  int frozen = 0;  // frame id frozen, sent until the source said `starved`
  int restarted = 0;
  std::uint64_t messages = 0;  // messages the source took (a flood may be coalesced)
  bool starved_seen = false;
  bool starved_cleared = false;
  std::vector<std::string> not_recovered;  // phases after which the good samples were refused
};

// The transport under test.
struct Input {
  // Sends one sample (NaN x: the input's NaN); returns the messages that took.
  std::function<std::uint64_t(const Sample&)> send;
  std::function<std::uint64_t()> taken;  // messages the source has taken so far
  std::function<SourceStatus()> status;  // the source's status
  // The writer dies mid-motion and a new one starts (two writers, where the input has
  // them, before that); returns the messages that took.
  std::function<std::uint64_t()> kill_and_restart;
  bool paced = true;  // false: a file (no waits, nothing to poll)
};
class Script {
 public:
  // already: messages the source took before the script (a handshake).
  explicit Script(Input in, std::uint64_t already = 0) : in_(std::move(in)), expect_(already) {}

  Sent run() {
    good(20, "start");
    ts_ += 10'000;
    hostile({ts_, ++id_, std::nan("")}, sent_.nan);
    good(kGood, "NaN");
    hostile({ts_ + 1'000'000'000'000, ++id_, x_}, sent_.future);  // 10^6 s ahead
    good(kGood, "far future");
    hostile({ts_ - 1'000'000'000, ++id_, x_}, sent_.past);  // 1000 s back
    good(kGood, "far past");
    ts_ += 10'000;
    hostile({ts_, ++id_, x_ + 600.0}, sent_.teleport);  // 600 mm in 10 ms
    good(kGood, "teleport");
    for (int k = 1; k <= kFlood; ++k) {
      send({ts_ + k * 100, id_ + k, x_}, false);
      ++sent_.flood;
    }
    ts_ += kFlood * 100;
    id_ += kFlood;
    settle_flood();
    good(20, "flood");
    // A writer whose frame id froze: every frame refused (no resync), until starved.
    const std::int64_t frozen_id = id_;
    for (int k = 0; k < 2000; ++k) {
      ts_ += 10'000;
      send({ts_, frozen_id, x_});
      ++sent_.frozen;
      if (!in_.paced ? sent_.frozen * 10 > 4 * kStallMs : in_.status().starved) {
        break;
      }
    }
    sent_.starved_seen = !in_.paced || in_.status().starved;
    good(kGood, "frozen frame id");
    sent_.starved_cleared = !in_.paced || !in_.status().starved;
    // The writer dies mid-motion; the next one's clock restarted 100 s earlier.
    expect_ += in_.kill_and_restart();
    ts_ -= 100'000'000;
    sent_.restarted = kGood;
    good(kGood, "writer killed", false);
    sent_.messages = expect_;
    return sent_;
  }

 private:
  void send(const Sample& s, bool wait = true) {
    expect_ += in_.send(s);
    if (wait) {
      settle();
    }
    if (in_.paced && wait) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  void settle() {
    if (in_.paced) {
      EXPECT_TRUE(eventually([&] { return in_.taken() >= expect_; }))
          << expect_ << " sent, " << in_.taken() << " taken";
    }
  }
  // A flood may be coalesced (shm) or partly dropped (UDP): wait until the source has
  // taken all of it or nothing more for 200 ms, and go on from what it took.
  void settle_flood() {
    if (!in_.paced) {
      return;
    }
    std::uint64_t last = in_.taken();
    auto since = std::chrono::steady_clock::now();
    EXPECT_TRUE(eventually([&] {
      const std::uint64_t now = in_.taken();
      if (now != last) {
        last = now;
        since = std::chrono::steady_clock::now();
      }
      return now >= expect_ ||
             std::chrono::steady_clock::now() - since > std::chrono::milliseconds(200);
    }));
    expect_ = in_.taken();
  }
  void hostile(const Sample& s, int& n) {
    send(s);
    ++n;
  }
  // n good samples 10 ms apart, moving 1 mm each (100 mm/s); the last must be accepted.
  void good(int n, const char* after, bool counted = true) {
    for (int i = 0; i < n; ++i) {
      ts_ += 10'000;
      x_ += 1.0;
      send({ts_, ++id_, x_});
    }
    if (counted) {
      sent_.good += n;
    }
    if (in_.paced && in_.status().refused_streak != 0) {
      sent_.not_recovered.emplace_back(after);
    }
  }

  Input in_;
  Sent sent_;
  std::uint64_t expect_;  // messages the source should have taken
  std::int64_t ts_ = kStamp0Us;
  std::int64_t id_ = 1;
  double x_ = 0.0;
};

// The flood: most are closer than min_interval (2 ms); some pass at 2 ms.
void expect_flood_refused(const Sent& s, const SourceStatus& st) {
  const std::uint64_t n = st.validation.rejected(RejectReason::kIntervalTooShort);
  EXPECT_GE(n, 1U);
  EXPECT_LE(n, static_cast<std::uint64_t>(s.flood));
}

void report(const char* input, const Sent& s, const SourceStatus& st) {
  std::printf(
      "[%s] sent: good %d (+%d after the restart), NaN %d, far-future %d, far-past %d, teleport "
      "%d, flood %d, frozen id %d (starved seen %d, cleared %d)\n%s",
      input, s.good, s.restarted, s.nan, s.future, s.past, s.teleport, s.flood, s.frozen,
      s.starved_seen ? 1 : 0, s.starved_cleared ? 1 : 0, format_status(st).c_str());
}

// What every input must show: the hostile samples refused by reason, the rest accepted,
// nothing refused published, starved set and cleared.
void expect_common(const Sent& s, const SourceStatus& st, const std::vector<HandFrame>& published) {
  const ValidatorCounters& v = st.validation;
  EXPECT_EQ(v.rejected(RejectReason::kTimestampJump), 1U);
  EXPECT_EQ(v.rejected(RejectReason::kPositionJump), 1U);
  EXPECT_EQ(v.rejected(RejectReason::kFrameIdNotIncreasing), static_cast<std::uint64_t>(s.frozen));
  EXPECT_EQ(v.rejected(RejectReason::kTimestampRepeated), 0U);
  // The good sample after each refused one is judged against the last accepted sample.
  EXPECT_EQ(v.rejected(RejectReason::kVelocityOutOfRange), 0U);
  EXPECT_TRUE(s.not_recovered.empty()) << "refused after: " << s.not_recovered.front();
  EXPECT_TRUE(s.starved_seen);
  EXPECT_TRUE(s.starved_cleared);
  EXPECT_EQ(st.starvations, 1U);
  EXPECT_FALSE(st.starved);
  EXPECT_EQ(st.refused_streak, 0U);
  // Every good sample made a frame with the hand (the flood's accepted frames on top).
  EXPECT_GE(v.hands_accepted, static_cast<std::uint64_t>(s.good + s.restarted - 2));
  EXPECT_EQ(v.frames_accepted, st.published);
  // Nothing refused reached the mailbox: no far stamp, no teleport, no NaN.
  for (const HandFrame& f : published) {
    EXPECT_GT(f.source_timestamp_us, kStamp0Us - 200'000'000);
    EXPECT_LT(f.source_timestamp_us, kStamp0Us + 100'000'000);
    const HandSample& h = f.hand(kin::Hand::kRight);
    if (h.present) {
      EXPECT_TRUE(std::isfinite(h.palm_position_mm[0]));
      EXPECT_LT(h.palm_position_mm[0], 300.0);
    }
  }
}

HandFrame frame_of(const Sample& s) {
  HandFrame f;
  f.source_timestamp_us = s.ts_us;
  f.source_frame_id = s.id;
  HandSample& h = f.hands[kin::index(kin::Hand::kRight)];
  h.present = true;
  h.tracking_id = 7;
  h.palm_position_mm = {s.x_mm, 200.0, 0.0};
  h.confidence = 1.0F;
  h.extended_fingers = 5;
  return f;
}

std::uint64_t datagrams(const SourceStatus& s, DatagramStatus d) {
  return s.datagrams[static_cast<std::size_t>(d)];
}

// --- UDP --------------------------------------------------------------------------------

TEST(HostileUdp, EveryRefusedDatagramIsCountedAndTheSenderRecovers) {
  UdpKey key;
  for (std::size_t i = 0; i < key.bytes.size(); ++i) {
    key.bytes[i] = static_cast<std::uint8_t>(i * 7 + 3);
  }
  UdpReceiverConfig cfg;
  cfg.bind_address = "127.0.0.1";
  cfg.stall_timeout_ms = kStallMs;
  UdpSource src(0, key, cfg, ValidatorConfig{});
  Tap tap;
  src.set_observer(tap.observer());
  std::string err;
  ASSERT_TRUE(src.start(&err)) << err;
  const std::string dest = "127.0.0.1:" + std::to_string(src.bound_port());
  auto tx = std::make_unique<UdpSender>();
  ASSERT_TRUE(tx->open(dest, key, 1, &err)) << err;
  UdpSender other;  // a second sender with the key and another sender id
  ASSERT_TRUE(other.open(dest, key, 2, &err)) << err;

  Input in;
  in.send = [&](const Sample& s) {
    EXPECT_TRUE(tx->send(frame_of(s)));
    return std::uint64_t{1};
  };
  in.taken = [&] { return src.status().messages; };
  in.status = [&] { return src.status(); };
  in.kill_and_restart = [&] {
    // Two writers: five datagrams of sender 2 while sender 1 is alive.
    for (int i = 0; i < 5; ++i) {
      EXPECT_TRUE(other.send(frame_of({kStamp0Us + i, 1, 0.0})));
    }
    tx.reset();  // killed: no more datagrams
    EXPECT_TRUE(eventually([&] { return src.status().stalls >= 1; }));
    tx = std::make_unique<UdpSender>();
    EXPECT_TRUE(tx->open(dest, key, 1, &err)) << err;
    return std::uint64_t{5};
  };
  Script script(in);
  const Sent s = script.run();
  const SourceStatus st = src.status();
  report("udp", s, st);
  expect_common(s, st, tap.copy());
  expect_flood_refused(s, st);
  const ValidatorCounters& v = st.validation;
  EXPECT_EQ(v.rejected(RejectReason::kNonFinite), 1U);
  // The far-past sample, and the restarted clock's first two samples (then a resync).
  EXPECT_EQ(v.rejected(RejectReason::kTimestampBackwards), 3U);
  EXPECT_EQ(v.resyncs, 1U);
  EXPECT_EQ(datagrams(st, DatagramStatus::kWrongSender), 5U);
  EXPECT_EQ(datagrams(st, DatagramStatus::kReplayed), 0U);
  EXPECT_EQ(datagrams(st, DatagramStatus::kBadMac), 0U);
  // Loopback may drop some of the flood; nothing else (the script waited for each).
  const auto sent_total =
      static_cast<std::uint64_t>(s.good + s.restarted + 4 + s.flood + s.frozen + 5);
  EXPECT_EQ(st.messages, s.messages);
  EXPECT_LE(st.messages, sent_total);
  EXPECT_GE(st.messages, sent_total - s.flood);
  EXPECT_GE(st.stalls, 1U);  // the killed sender
  EXPECT_EQ(st.state, SourceState::kStreaming);
  src.stop();
}

// --- shm --------------------------------------------------------------------------------

TEST(HostileShm, EveryRefusedFrameIsCountedAndTheReaderRecovers) {
  const std::string name = "c3-test-hostile-" + std::to_string(getpid());
  InputConfig cfg;
  cfg.shm.open_retry_ms = 20;
  cfg.shm.stall_timeout_ms = kStallMs;
  std::string err;
  auto src = make_source(*parse_source_spec("shm:" + name, nullptr), cfg, &err);
  ASSERT_NE(src, nullptr) << err;
  Tap tap;
  src->set_observer(tap.observer());
  auto writer = std::make_unique<test::Child>();
  ASSERT_TRUE(writer->start({C3_SHM_WRITER, name, "script"}));
  ASSERT_EQ(writer->read_line(), "ready");
  ASSERT_TRUE(src->start(&err)) << err;
  ASSERT_TRUE(eventually([&] { return src->status().connects == 1; }));
  // Two writers: a second one cannot take the name while the first is alive.
  {
    ShmMailboxWriter second;
    EXPECT_EQ(second.create(name.c_str()), ShmStatus::kInUse);
  }
  auto line = [](const Sample& s) {
    std::ostringstream o;
    o << s.ts_us << " " << s.id << " "
      << (std::isnan(s.x_mm) ? std::string("nan") : std::to_string(s.x_mm));
    return o.str();
  };
  Input in;
  in.send = [&](const Sample& s) {
    EXPECT_TRUE(writer->write_line(line(s)));
    return std::uint64_t{1};
  };
  // The mailbox keeps the newest frame: a frame is taken once it was read (published to
  // the validator, or refused by the reader's field check).
  in.taken = [&] {
    const SourceStatus s = src->status();
    return s.messages + s.shm_rejected;
  };
  in.status = [&] { return src->status(); };
  std::uint64_t taken_before_kill = 0;
  in.kill_and_restart = [&] {
    taken_before_kill = in.taken();
    writer->kill(SIGKILL);  // mid-motion, without closing the region
    writer->wait();
    EXPECT_TRUE(eventually([&] { return src->status().disconnects == 1; }));
    writer = std::make_unique<test::Child>();
    EXPECT_TRUE(writer->start({C3_SHM_WRITER, name, "script"}));
    EXPECT_EQ(writer->read_line(), "ready");
    EXPECT_TRUE(eventually([&] { return src->status().connects == 2; }));
    return std::uint64_t{0};
  };
  Script script(in);
  const Sent s = script.run();
  const SourceStatus st = src->status();
  report("shm", s, st);
  expect_common(s, st, tap.copy());
  const ValidatorCounters& v = st.validation;
  EXPECT_EQ(st.shm_rejected, 1U);  // the NaN: refused by the reader's field check
  EXPECT_EQ(v.rejected(RejectReason::kNonFinite), 0U);
  // The far-past sample only: the new writer is a new stream (reconnect).
  EXPECT_EQ(v.rejected(RejectReason::kTimestampBackwards), 1U);
  EXPECT_EQ(v.resyncs, 0U);
  EXPECT_EQ(st.connects, 2U);
  // The mailbox keeps the newest frame: a flood is coalesced, nothing else is (the script
  // waited for each frame).
  const auto others = static_cast<std::uint64_t>(s.good + 4 + s.frozen);
  EXPECT_LE(taken_before_kill, others + s.flood);
  EXPECT_GE(taken_before_kill, others + 1);
  EXPECT_EQ(in.taken(), s.messages);
  EXPECT_EQ(st.state, SourceState::kStreaming);
  src->stop();
  writer->close_stdin();
  EXPECT_EQ(writer->wait(), 0);
}

// --- Leap WebSocket ---------------------------------------------------------------------

namespace net = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;  // NOLINT(readability-identifier-naming): Asio's own name

// A Leap v6 service on loopback that sends exactly what the test gives it, to one client.
class LeapServer {
 public:
  LeapServer() : acceptor_(ioc_, tcp::endpoint(net::ip::address_v4::loopback(), 0)) {}
  [[nodiscard]] int port() const { return acceptor_.local_endpoint().port(); }
  // Waits for a client (blocking) and sends the handshake line.
  void accept() {
    ws_ = std::make_unique<websocket::stream<tcp::socket>>(acceptor_.accept());
    ws_->accept();
    send(R"({"serviceVersion":"2.0.0","version":6})");
  }
  void send(const std::string& text) {
    ws_->text(true);
    ws_->write(net::buffer(text));
  }
  // The service dies: the connection ends without a close handshake.
  void drop() {
    beast::error_code ignored;
    ws_->next_layer().shutdown(tcp::socket::shutdown_both, ignored);
    ws_->next_layer().close(ignored);
    ws_.reset();
  }

 private:
  net::io_context ioc_;
  tcp::acceptor acceptor_;
  std::unique_ptr<websocket::stream<tcp::socket>> ws_;
};

// A v6 frame with the right hand; NaN x is written as JSON has no NaN: the literal NaN
// (not JSON) once, so the tests see how a service that prints it is counted.
std::string leap_frame(const Sample& s, bool nan_literal) {
  std::ostringstream o;
  o.precision(17);
  o << R"({"id":)" << s.id << R"(,"timestamp":)" << s.ts_us
    << R"(,"hands":[{"id":7,"type":"right","palmPosition":[)";
  if (std::isnan(s.x_mm)) {
    o << (nan_literal ? "NaN" : "1e999");
  } else {
    o << s.x_mm;
  }
  o << R"(,200,0],"palmVelocity":[0,0,0],"palmNormal":[0,-1,0],"direction":[0,0,-1],)"
    << R"("confidence":1,"grabStrength":0,"pinchStrength":0}],"pointables":[]})";
  return o.str();
}

TEST(HostileLeap, EveryRefusedMessageIsCountedAndTheClientRecovers) {
  LeapServer server;
  InputConfig cfg;
  cfg.leap.url = "ws://127.0.0.1:" + std::to_string(server.port()) + "/v6.json";
  cfg.leap.stall_timeout_ms = kStallMs;
  cfg.leap.stall_reconnect_ms = 0;
  cfg.leap.backoff_initial_ms = 20;
  cfg.leap.backoff_max_ms = 100;
  std::string err;
  const auto spec = parse_source_spec("leap:" + cfg.leap.url, &err);
  ASSERT_TRUE(spec) << err;
  auto src = make_source(*spec, cfg, &err);
  ASSERT_NE(src, nullptr) << err;
  Tap tap;
  src->set_observer(tap.observer());
  ASSERT_TRUE(src->start(&err)) << err;
  server.accept();
  ASSERT_TRUE(eventually([&] { return src->status().messages == 1; }));
  Input in;
  in.send = [&](const Sample& s) {
    server.send(leap_frame(s, true));
    if (!std::isnan(s.x_mm)) {
      return std::uint64_t{1};
    }
    server.send(leap_frame(s, false));  // and as an overflowing number, which JSON allows
    return std::uint64_t{2};
  };
  in.taken = [&] { return src->status().messages; };
  in.status = [&] { return src->status(); };
  in.kill_and_restart = [&] {
    server.drop();
    EXPECT_TRUE(eventually([&] { return src->status().disconnects == 1; }));
    server.accept();  // the service came back: its handshake
    return std::uint64_t{1};
  };
  Script script(in, 1);
  const Sent s = script.run();
  const SourceStatus st = src->status();
  report("leap", s, st);
  expect_common(s, st, tap.copy());
  expect_flood_refused(s, st);
  const ValidatorCounters& v = st.validation;
  // JSON cannot carry a NaN: NaN and 1e999 are both not JSON.
  EXPECT_EQ(st.parse_errors[static_cast<std::size_t>(ParseStatus::kNotJson)], 2U);
  EXPECT_EQ(v.rejected(RejectReason::kNonFinite), 0U);
  EXPECT_EQ(v.rejected(RejectReason::kTimestampBackwards), 1U);  // reconnect: a new stream
  EXPECT_EQ(v.resyncs, 0U);
  EXPECT_EQ(st.messages, s.messages);  // TCP: nothing lost, a flood included
  EXPECT_EQ(s.messages,
            static_cast<std::uint64_t>(2 + s.good + s.restarted + 1 + 4 + s.flood + s.frozen));
  EXPECT_EQ(st.connects, 2U);
  EXPECT_EQ(st.state, SourceState::kStreaming);
  src->stop();
}

// --- replay files -----------------------------------------------------------------------

TEST(HostileReplay, AHostileFileIsCountedAndTheReplayRunsToItsEnd) {
  char dir[] = "/tmp/c3-hostile-replay-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string path = std::string(dir) + "/hostile.v6.jsonl";
  std::vector<std::string> lines{R"({"serviceVersion":"2.0.0","version":6})"};
  Input in;
  in.paced = false;
  in.send = [&](const Sample& s) {
    lines.push_back(leap_frame(s, true));
    if (std::isnan(s.x_mm)) {
      lines.push_back(leap_frame(s, false));
    }
    return std::uint64_t{0};
  };
  in.taken = [] { return std::uint64_t{0}; };
  in.status = [] { return SourceStatus{}; };
  in.kill_and_restart = [&] {  // a line cut off, then a clock that restarted
    lines.emplace_back(R"({"id":1,"timestamp":)");
    return std::uint64_t{0};
  };
  Script script(in);
  const Sent s = script.run();
  {
    std::ofstream f(path);
    for (const std::string& l : lines) {
      f << l << "\n";
    }
  }
  InputConfig cfg;  // at recorded speed: the source-clock check is on
  std::string err;
  auto src = make_source(*parse_source_spec("replay:" + path, nullptr), cfg, &err);
  ASSERT_NE(src, nullptr) << err;
  Tap tap;
  src->set_observer(tap.observer());
  ASSERT_TRUE(src->start(&err)) << err;
  // The recording spans ~1.8 s of good stamps: a far-future stamp must not hold it up.
  bool starved_seen = false;
  const bool finished = eventually([&] {
    const SourceStatus t = src->status();
    starved_seen = starved_seen || t.starved;
    return t.state == SourceState::kFinished;
  });
  const SourceStatus st = src->status();
  report("replay", s, st);
  ASSERT_TRUE(finished) << "the replay did not reach its end";
  Sent seen = s;
  seen.starved_seen = starved_seen;
  expect_common(seen, st, tap.copy());
  expect_flood_refused(s, st);
  const ValidatorCounters& v = st.validation;
  // NaN, 1e999 (JSON cannot carry a NaN) and the cut line.
  EXPECT_EQ(st.parse_errors[static_cast<std::size_t>(ParseStatus::kNotJson)], 3U);
  EXPECT_EQ(v.rejected(RejectReason::kNonFinite), 0U);
  // The far-past line, and the restarted clock's first two lines (then a resync).
  EXPECT_EQ(v.rejected(RejectReason::kTimestampBackwards), 3U);
  EXPECT_EQ(v.resyncs, 1U);
  EXPECT_EQ(st.messages, lines.size());
  EXPECT_EQ(st.frames_in, lines.size() - 4);  // the handshake, NaN, 1e999, the cut line
  src->stop();
  unlink(path.c_str());
  rmdir(dir);
}

}  // namespace
}  // namespace c3::comms
