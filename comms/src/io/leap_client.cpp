#include "c3/comms/leap_client.hpp"

#include <algorithm>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <charconv>
#include <chrono>
#include <memory>

namespace c3::comms {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;  // NOLINT(readability-identifier-naming): Asio's own name

ConfigError LeapClientConfig::validate() const {
  std::string err;
  if (!parse_ws_url(url, &err)) {
    return ConfigError::bad(params::key(kLeapParams, "input.leap.url"), err);
  }
  if (ConfigError e = params::check_ranges(kLeapParams, *this); !e.ok()) {
    return e;
  }
  if (!background && !focused) {
    return ConfigError::bad(params::key(kLeapParams, "input.leap.background"),
                            "or input.leap.focused must be true, or no frames are sent");
  }
  if (stall_reconnect_ms != 0 && stall_reconnect_ms < stall_timeout_ms) {
    return ConfigError::bad(params::key(kLeapParams, "input.leap.stall_reconnect_ms"),
                            "must be 0 (never) or >= input.leap.stall_timeout_ms");
  }
  if (backoff_max_ms < backoff_initial_ms) {
    return ConfigError::bad(params::key(kLeapParams, "input.leap.backoff_max_ms"),
                            "must be >= input.leap.backoff_initial_ms");
  }
  if (max_message_bytes < 1024 || max_message_bytes > (64U << 20)) {
    return ConfigError::bad("LeapClientConfig::max_message_bytes", "must be in [1024, 64 MiB]");
  }
  return ConfigError::none();
}

std::optional<WsUrl> parse_ws_url(std::string_view url, std::string* error) {
  auto fail = [&](const char* why) -> std::optional<WsUrl> {
    if (error != nullptr) {
      *error = "\"" + std::string(url) + "\": " + why;
    }
    return std::nullopt;
  };
  constexpr std::string_view kScheme = "ws://";
  if (url.substr(0, kScheme.size()) != kScheme) {
    return fail(url.substr(0, 6) == "wss://" ? "wss is not supported (the Leap service is local)"
                                             : "expected ws://HOST[:PORT][/PATH]");
  }
  std::string_view rest = url.substr(kScheme.size());
  WsUrl u;
  const auto slash = rest.find('/');
  std::string_view hostport = rest.substr(0, slash);
  u.path = slash == std::string_view::npos ? "/" : std::string(rest.substr(slash));
  if (hostport.empty()) {
    return fail("missing host");
  }
  std::string_view port;
  if (hostport.front() == '[') {
    const auto rb = hostport.find(']');
    if (rb == std::string_view::npos) {
      return fail("unterminated [IPv6] host");
    }
    u.host = std::string(hostport.substr(1, rb - 1));
    if (rb + 1 < hostport.size()) {
      if (hostport[rb + 1] != ':') {
        return fail("expected :PORT after ]");
      }
      port = hostport.substr(rb + 2);
    }
  } else {
    const auto colon = hostport.find(':');
    u.host = std::string(hostport.substr(0, colon));
    if (colon != std::string_view::npos) {
      port = hostport.substr(colon + 1);
    }
  }
  if (u.host.empty()) {
    return fail("missing host");
  }
  if (port.empty()) {
    u.port = "80";
  } else {
    unsigned v = 0;
    const auto [p, ec] = std::from_chars(port.data(), port.data() + port.size(), v);
    if (ec != std::errc{} || p != port.data() + port.size() || v == 0 || v > 65535) {
      return fail("port must be 1..65535");
    }
    u.port = std::to_string(v);
  }
  return u;
}

LeapClientSource::LeapClientSource(const LeapClientConfig& config,
                                   const ValidatorConfig& validation)
    : InputSource("leap:" + config.url, validation), cfg_(config) {}

LeapClientSource::~LeapClientSource() {
  stop();
}

bool LeapClientSource::prepare(std::string* error) {
  if (const ConfigError bad = cfg_.validate(); !bad.ok()) {
    *error = bad.message();
    return false;
  }
  url_ = *parse_ws_url(cfg_.url, nullptr);
  return true;
}

// One client's connection state machine on one io_context (single thread: no locks).
class LeapSession {
 public:
  using Clock = std::chrono::steady_clock;

  LeapSession(net::io_context& ioc, LeapClientSource& src, std::stop_token st)
      : ioc_(ioc),
        src_(src),
        st_(std::move(st)),
        resolver_(ioc),
        watchdog_(ioc),
        retry_(ioc),
        backoff_ms_(src.cfg_.backoff_initial_ms) {}

  void start() {
    connect();
    arm_watchdog();
  }

 private:
  struct Conn {
    explicit Conn(net::io_context& ioc) : ws(ioc) {}
    websocket::stream<beast::tcp_stream> ws;
    beast::flat_buffer buffer;
    bool open = false;         // handshake done
    bool got_version = false;  // the service's version message arrived
    bool dead = false;
    std::size_t writes_left = 0;
    std::string out;  // the message being written
  };
  using ConnPtr = std::shared_ptr<Conn>;

  const LeapClientConfig& cfg() const { return src_.cfg_; }

  void connect() {
    if (stopping_) {
      return;
    }
    src_.set_state(SourceState::kConnecting);
    conn_ = std::make_shared<Conn>(ioc_);
    ConnPtr c = conn_;
    resolver_.async_resolve(src_.url_.host, src_.url_.port,
                            [this, c](beast::error_code ec, const tcp::resolver::results_type& r) {
                              on_resolve(c, ec, r);
                            });
  }

  void on_resolve(const ConnPtr& c, beast::error_code ec, const tcp::resolver::results_type& r) {
    if (ec) {
      return fail(c, "resolve " + src_.url_.host + ": " + ec.message());
    }
    beast::get_lowest_layer(c->ws).expires_after(
        std::chrono::milliseconds(cfg().connect_timeout_ms));
    beast::get_lowest_layer(c->ws).async_connect(
        r, [this, c](beast::error_code e, const tcp::endpoint&) { on_connect(c, e); });
  }

  void on_connect(const ConnPtr& c, beast::error_code ec) {
    if (ec) {
      return fail(c, "connect " + src_.url_.host + ":" + src_.url_.port + ": " + ec.message());
    }
    beast::get_lowest_layer(c->ws).expires_never();
    websocket::stream_base::timeout t{};
    t.handshake_timeout = std::chrono::milliseconds(cfg().connect_timeout_ms);
    t.idle_timeout = websocket::stream_base::none();  // stalls are this class's business
    t.keep_alive_pings = false;
    c->ws.set_option(t);
    c->ws.read_message_max(cfg().max_message_bytes);
    c->ws.set_option(websocket::stream_base::decorator([](websocket::request_type& req) {
      req.set(beast::http::field::user_agent, "c3-teleop");
    }));
    const std::string host = src_.url_.host + ":" + src_.url_.port;
    c->ws.async_handshake(host, src_.url_.path,
                          [this, c](beast::error_code e) { on_handshake(c, e); });
  }

  void on_handshake(const ConnPtr& c, beast::error_code ec) {
    if (ec) {
      return fail(c, "websocket handshake: " + ec.message());
    }
    c->open = true;
    connected_at_ = Clock::now();
    last_frame_ = connected_at_;
    stalled_ = false;
    src_.stream_reset();
    src_.update([](SourceStatus& s) { ++s.connects; });
    read(c);
    // Subscription messages, one write at a time.
    pending_writes_.clear();
    if (cfg().background) {
      pending_writes_.emplace_back(R"({"background":true})");
    }
    if (cfg().focused) {
      pending_writes_.emplace_back(R"({"focused":true})");
    }
    write_next(c);
  }

  void write_next(const ConnPtr& c) {
    if (c->dead || pending_writes_.empty()) {
      return;
    }
    c->out = pending_writes_.front();
    pending_writes_.erase(pending_writes_.begin());
    c->ws.text(true);
    c->ws.async_write(net::buffer(c->out), [this, c](beast::error_code e, std::size_t) {
      if (e) {
        return fail(c, "write: " + e.message());
      }
      write_next(c);
    });
  }

  void read(const ConnPtr& c) {
    c->ws.async_read(c->buffer,
                     [this, c](beast::error_code e, std::size_t n) { on_read(c, e, n); });
  }

  void on_read(const ConnPtr& c, beast::error_code ec, std::size_t n) {
    if (ec) {
      return fail(c, ec == websocket::error::closed ? std::string("closed by the service")
                                                    : "read: " + ec.message());
    }
    const std::int64_t now_ns = monotonic_now_ns();
    const std::string text = beast::buffers_to_string(c->buffer.data());
    c->buffer.consume(n);
    src_.update([](SourceStatus& s) { ++s.messages; });
    const ParseStatus ps = parse_leap_message(text, msg_, cfg().max_message_bytes);
    if (ps != ParseStatus::kOk) {
      src_.count_parse_error(ps);
      return read(c);
    }
    if (msg_.kind == MessageKind::kVersion) {
      src_.update([&](SourceStatus& s) {
        s.protocol_version = msg_.version;
        s.service_version = msg_.service_version;
      });
      if (msg_.version != cfg().expected_version) {
        return fail(c, "service speaks protocol version " + std::to_string(msg_.version) +
                           ", expected " + std::to_string(cfg().expected_version));
      }
      c->got_version = true;
      return read(c);
    }
    if (msg_.kind == MessageKind::kFrame) {
      if (!c->got_version) {
        return fail(c, "frame before the service's version message");
      }
      last_frame_ = Clock::now();
      backoff_ms_ = cfg().backoff_initial_ms;
      if (stalled_) {
        stalled_ = false;
      }
      src_.set_state(SourceState::kStreaming);
      src_.submit(msg_.frame, now_ns);
    }
    read(c);
  }

  // Ends connection c (if it is the current one) and schedules a reconnect.
  void fail(const ConnPtr& c, const std::string& why) {
    if (c->dead) {
      return;
    }
    c->dead = true;
    close(c);
    if (stopping_ || c != conn_) {
      return;
    }
    if (!stopping_) {
      src_.set_error(why);
    }
    if (c->open) {
      src_.update([](SourceStatus& s) { ++s.disconnects; });
    }
    conn_.reset();
    src_.set_state(SourceState::kBackoff);
    retry_.expires_after(std::chrono::milliseconds(backoff_ms_));
    retry_.async_wait([this](beast::error_code e) {
      if (!e) {
        connect();
      }
    });
    backoff_ms_ = std::min(backoff_ms_ * 2, cfg().backoff_max_ms);
  }

  static void close(const ConnPtr& c) {
    beast::error_code ignored;
    beast::get_lowest_layer(c->ws).socket().shutdown(tcp::socket::shutdown_both, ignored);
    beast::get_lowest_layer(c->ws).socket().close(ignored);
  }

  void arm_watchdog() {
    watchdog_.expires_after(std::chrono::milliseconds(20));
    watchdog_.async_wait([this](beast::error_code ec) {
      if (ec) {
        return;
      }
      if (st_.stop_requested()) {
        stopping_ = true;
        resolver_.cancel();
        retry_.cancel();
        if (conn_) {
          conn_->dead = true;
          close(conn_);
          conn_.reset();
        }
        return;  // nothing re-arms: io_context::run() returns when the handlers drain
      }
      check_stall();
      arm_watchdog();
    });
  }

  void check_stall() {
    if (!conn_ || !conn_->open) {
      return;
    }
    src_.check_starved(monotonic_now_ns(), cfg().stall_timeout_ms * 1'000'000);
    const auto quiet_ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - last_frame_).count();
    if (!stalled_ && quiet_ms > cfg().stall_timeout_ms) {
      stalled_ = true;
      src_.update([](SourceStatus& s) {
        ++s.stalls;
        s.state = SourceState::kStalled;
      });
    }
    if (stalled_ && cfg().stall_reconnect_ms > 0 && quiet_ms > cfg().stall_reconnect_ms) {
      const ConnPtr c = conn_;  // fail() resets conn_
      fail(c, "no frame for " + std::to_string(quiet_ms) + " ms: reconnecting");
    }
  }

  net::io_context& ioc_;
  LeapClientSource& src_;
  std::stop_token st_;
  tcp::resolver resolver_;
  net::steady_timer watchdog_;
  net::steady_timer retry_;
  ConnPtr conn_;
  std::vector<std::string> pending_writes_;
  ParsedMessage msg_;
  Clock::time_point connected_at_{};
  Clock::time_point last_frame_{};
  std::int64_t backoff_ms_;
  bool stalled_ = false;
  bool stopping_ = false;
};

void LeapClientSource::run(std::stop_token st) {
  net::io_context ioc(1);
  LeapSession session(ioc, *this, st);
  session.start();
  ioc.run();
}

}  // namespace c3::comms
