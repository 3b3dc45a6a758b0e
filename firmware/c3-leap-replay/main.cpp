// c3-leap-replay: a server that speaks the Leap Motion service's WebSocket protocol (v6)
// and serves a recording, so the controller (or any Leap v6 client) can run without a
// device, and the client is tested end to end over a real socket.
//
// Per client: WebSocket accept (any path; the service uses /v6.json), the handshake line
// {"serviceVersion":"...","version":6}, then the recording's frames at their recorded
// timing (divided by --speed), from the moment the client has said {"focused":true} or
// {"background":true} (at once with --no-wait-focus). Like the service, frames that fall
// due while the client is neither focused nor in background mode are dropped. --loop repeats the
// recording with the clock, frame ids and hand ids continued (ids + 1000 per loop, as if the hands
// re-entered).
// --pause-after/--pause-ms stop sending for a while, keeping the connection (stall tests).
//
// Exit codes: 0 after SIGINT/SIGTERM, 1 bad arguments or recording, 2 cannot listen.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cstdio>
#include <deque>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "c3/comms/leap_json.hpp"
#include "c3/comms/recording.hpp"

namespace {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;  // NOLINT(readability-identifier-naming): Asio's own name
using Clock = std::chrono::steady_clock;

struct Options {
  std::string file;
  std::string bind = "127.0.0.1";
  unsigned port = 6437;
  bool loop = false;
  double speed = 1.0;
  bool no_wait_focus = false;
  std::string service_version = "2.0.0";
  int protocol_version = 6;
  long pause_after = 0;  // frames per connection before the pause (0: never)
  long pause_ms = 0;
  bool quiet = false;
};

struct Frame {
  std::string text;  // the line as recorded
  std::int64_t timestamp_us = 0;
  std::int64_t pace_us = 0;  // when it is sent, from the first frame (before --speed)
};

// A step between two stamps longer than this (or backwards) is not waited for: the frame
// after it is sent at once, and the pacing goes on from there. One stamp far ahead in a file
// from someone else would otherwise hold the replay for as long (issue 30, ADR 0110).
constexpr std::int64_t kMaxPaceStepUs = 1'000'000;

struct Recording {
  std::vector<Frame> frames;
  std::int64_t span_us = 0;       // last - first timestamp
  std::int64_t gap_us = 0;        // one typical interval, between loops
  std::int64_t pace_span_us = 0;  // the last frame's pace_us
  std::int64_t id_span = 0;
};

// The frame text for loop k: clock, frame id and hand ids continued (k > 0 only).
std::string frame_text(const Recording& rec, std::size_t i, std::uint64_t loop) {
  if (loop == 0) {
    return rec.frames[i].text;
  }
  nlohmann::json j = nlohmann::json::parse(rec.frames[i].text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    return rec.frames[i].text;
  }
  const auto k = static_cast<std::int64_t>(loop);
  if (j.contains("timestamp") && j["timestamp"].is_number()) {
    j["timestamp"] = j["timestamp"].get<std::int64_t>() + k * (rec.span_us + rec.gap_us);
  }
  if (j.contains("id") && j["id"].is_number()) {
    j["id"] = j["id"].get<std::int64_t>() + k * (rec.id_span + 1);
  }
  const std::int64_t hand_offset = (k % 1'000'000) * 1000;
  if (j.contains("hands") && j["hands"].is_array()) {
    for (auto& h : j["hands"]) {
      if (h.is_object() && h.contains("id") && h["id"].is_number()) {
        h["id"] = (h["id"].get<std::int64_t>() + hand_offset) % 2'000'000'000;
      }
    }
  }
  if (j.contains("pointables") && j["pointables"].is_array()) {
    for (auto& p : j["pointables"]) {
      if (p.is_object() && p.contains("handId") && p["handId"].is_number()) {
        p["handId"] = (p["handId"].get<std::int64_t>() + hand_offset) % 2'000'000'000;
      }
    }
  }
  return j.dump();
}

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, const Recording& rec, const Options& opt, int id)
      : ws_(std::move(socket)), timer_(ws_.get_executor()), rec_(rec), opt_(opt), id_(id) {}

  void start() {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& res) {
      res.set(beast::http::field::server, "c3-leap-replay");
    }));
    ws_.async_accept([self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) {
      return log("accept: " + ec.message());
    }
    log("client connected");
    read();
    nlohmann::json hello{{"serviceVersion", opt_.service_version},
                         {"version", opt_.protocol_version}};
    out_ = hello.dump();
    ws_.text(true);
    ws_.async_write(net::buffer(out_),
                    [self = shared_from_this()](beast::error_code e, std::size_t) {
                      if (e) {
                        return self->end("write: " + e.message());
                      }
                      self->version_sent_ = true;
                      self->maybe_start();
                    });
  }

  // The recording starts when the handshake line is out and the client has subscribed
  // (or at once with --no-wait-focus), so a client gets it from its first frame.
  void maybe_start() {
    if (started_ || !version_sent_ || !(opt_.no_wait_focus || focused_ || background_)) {
      return;
    }
    started_ = true;
    t0_ = Clock::now();
    schedule();
  }

  void read() {
    ws_.async_read(in_, [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      self->on_read(ec, n);
    });
  }

  void on_read(beast::error_code ec, std::size_t n) {
    if (ec) {
      return end(ec == websocket::error::closed ? "closed by client" : "read: " + ec.message());
    }
    const std::string text = beast::buffers_to_string(in_.data());
    in_.consume(n);
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_object()) {
      if (j.contains("focused") && j["focused"].is_boolean()) {
        focused_ = j["focused"].get<bool>();
      }
      if (j.contains("background") && j["background"].is_boolean()) {
        background_ = j["background"].get<bool>();
      }
    }
    maybe_start();
    read();
  }

  // Due time of frame index_ in loop loop_.
  Clock::time_point due() const {
    const std::int64_t loop_us = std::clamp<std::int64_t>(rec_.gap_us, 0, kMaxPaceStepUs);
    const std::int64_t rel = rec_.frames[index_].pace_us +
                             static_cast<std::int64_t>(loop_) * (rec_.pace_span_us + loop_us);
    const auto us = static_cast<std::int64_t>(static_cast<double>(rel) / opt_.speed);
    return t0_ + std::chrono::microseconds(us) + paused_total_;
  }

  void schedule() {
    if (done_) {
      return;
    }
    timer_.expires_at(due());
    timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (!ec) {
        self->on_due();
      }
    });
  }

  void on_due() {
    if (opt_.pause_after > 0 && sent_ == static_cast<std::uint64_t>(opt_.pause_after) &&
        !paused_once_) {
      paused_once_ = true;
      paused_total_ += std::chrono::milliseconds(opt_.pause_ms);
      log("pausing " + std::to_string(opt_.pause_ms) + " ms");
      return schedule();
    }
    const bool wanted = opt_.no_wait_focus || focused_ || background_;
    if (!wanted) {
      ++dropped_;
      return advance();
    }
    out_ = frame_text(rec_, index_, loop_);
    ws_.async_write(net::buffer(out_),
                    [self = shared_from_this()](beast::error_code e, std::size_t) {
                      if (e) {
                        return self->end("write: " + e.message());
                      }
                      ++self->sent_;
                      self->advance();
                    });
  }

  void advance() {
    if (++index_ < rec_.frames.size()) {
      return schedule();
    }
    index_ = 0;
    ++loop_;
    if (opt_.loop) {
      return schedule();
    }
    done_ = true;
    log("recording finished");
    ws_.async_close(websocket::close_code::normal,
                    [self = shared_from_this()](beast::error_code) {});
  }

  void end(const std::string& why) {
    if (done_ && why.rfind("read", 0) == 0) {
      return;  // the close handshake ending the read is expected
    }
    done_ = true;
    timer_.cancel();
    log("client gone (" + why + "), " + std::to_string(sent_) + " frames sent, " +
        std::to_string(dropped_) + " dropped while unfocused");
  }

  void log(const std::string& s) const {
    if (!opt_.quiet) {
      std::cerr << "c3-leap-replay: client " << id_ << ": " << s << "\n";
    }
  }

  websocket::stream<beast::tcp_stream> ws_;
  net::steady_timer timer_;
  const Recording& rec_;
  const Options& opt_;
  int id_;
  beast::flat_buffer in_;
  std::string out_;
  Clock::time_point t0_{};
  Clock::duration paused_total_{};
  std::size_t index_ = 0;
  std::uint64_t loop_ = 0;
  std::uint64_t sent_ = 0;
  std::uint64_t dropped_ = 0;
  bool focused_ = false;
  bool background_ = false;
  bool paused_once_ = false;
  bool version_sent_ = false;
  bool started_ = false;
  bool done_ = false;
};

class Server {
 public:
  Server(tcp::acceptor& acc, const Recording& rec, const Options& opt)
      : acc_(acc), rec_(rec), opt_(opt) {}
  void accept() {
    acc_.async_accept([this](beast::error_code ec, tcp::socket s) {
      if (!ec) {
        std::make_shared<Session>(std::move(s), rec_, opt_, ++clients_)->start();
      }
      accept();
    });
  }

 private:
  tcp::acceptor& acc_;
  const Recording& rec_;
  const Options& opt_;
  int clients_ = 0;
};

bool load(const std::string& path, Recording& rec, std::string& err) {
  std::vector<std::string> lines;
  if (c3::comms::read_lines(path, lines, &err) != c3::comms::LoadStatus::kOk) {
    return false;
  }
  c3::comms::ParsedMessage msg;
  std::int64_t first_id = 0;
  std::int64_t last_id = 0;
  for (std::string& line : lines) {
    if (c3::comms::parse_leap_message(line, msg) != c3::comms::ParseStatus::kOk ||
        msg.kind != c3::comms::MessageKind::kFrame) {
      continue;  // handshake lines, events and bad lines are not replayed
    }
    if (rec.frames.empty()) {
      first_id = msg.frame.source_frame_id;
    }
    last_id = msg.frame.source_frame_id;
    const std::int64_t t = msg.frame.source_timestamp_us;
    std::int64_t pace = 0;
    if (!rec.frames.empty()) {
      const std::int64_t step = t - rec.frames.back().timestamp_us;
      pace = rec.frames.back().pace_us + (step >= 0 && step <= kMaxPaceStepUs ? step : 0);
    }
    rec.frames.push_back(Frame{std::move(line), t, pace});
  }
  if (rec.frames.empty()) {
    err = path + ": no frames";
    return false;
  }
  rec.span_us = rec.frames.back().timestamp_us - rec.frames.front().timestamp_us;
  rec.gap_us = rec.frames.size() > 1
                   ? rec.span_us / static_cast<std::int64_t>(rec.frames.size() - 1)
                   : 10'000;
  rec.id_span = last_id - first_id;
  rec.pace_span_us = rec.frames.back().pace_us;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  CLI::App app{
      "c3-leap-replay: serve a Leap v6 recording over the Leap service's WebSocket protocol"};
  app.add_option("file", opt.file, "recording (.v6.jsonl or .v6.jsonl.gz)")->required();
  app.add_option("--bind", opt.bind, "address to listen on")->capture_default_str();
  app.add_option("--port", opt.port, "TCP port (0: any free port, printed on stdout)")
      ->capture_default_str()
      ->check(CLI::Range(0U, 65535U));
  app.add_flag("--loop", opt.loop, "repeat the recording forever");
  app.add_option("--speed", opt.speed, "playback speed factor")
      ->capture_default_str()
      ->check(CLI::Range(0.001, 1000.0));
  app.add_flag("--no-wait-focus", opt.no_wait_focus,
               "stream without waiting for {\"focused\":true} or {\"background\":true}");
  app.add_option("--service-version", opt.service_version, "serviceVersion in the handshake")
      ->capture_default_str();
  app.add_option("--protocol-version", opt.protocol_version, "version in the handshake")
      ->capture_default_str();
  app.add_option("--pause-after", opt.pause_after, "pause once after this many frames (0: never)");
  app.add_option("--pause-ms", opt.pause_ms, "length of that pause, ms");
  app.add_flag("--quiet", opt.quiet, "no per-client log on stderr");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 1;
  }

  Recording rec;
  std::string err;
  if (!load(opt.file, rec, err)) {
    std::cerr << "c3-leap-replay: " << err << "\n";
    return 1;
  }
  try {
    net::io_context ioc(1);
    const tcp::endpoint ep(net::ip::make_address(opt.bind), static_cast<unsigned short>(opt.port));
    tcp::acceptor acc(ioc);
    acc.open(ep.protocol());
    acc.set_option(net::socket_base::reuse_address(true));
    acc.bind(ep);
    acc.listen(net::socket_base::max_listen_connections);
    const auto port = acc.local_endpoint().port();
    std::cout << "c3-leap-replay: serving " << opt.file << " (" << rec.frames.size() << " frames, "
              << static_cast<double>(rec.span_us) * 1e-6 << " s) on ws://" << opt.bind << ":"
              << port << "/v6.json" << std::endl;
    Server server(acc, rec, opt);
    server.accept();
    net::signal_set signals(ioc, SIGINT, SIGTERM);
    signals.async_wait([&](beast::error_code, int) { ioc.stop(); });
    ioc.run();
  } catch (const std::exception& e) {
    std::cerr << "c3-leap-replay: cannot listen on " << opt.bind << ":" << opt.port << ": "
              << e.what() << "\n";
    return 2;
  }
  return 0;
}
