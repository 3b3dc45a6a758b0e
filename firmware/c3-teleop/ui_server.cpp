#include "ui_server.hpp"

#include <sodium.h>

#include <algorithm>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <cctype>
#include <charconv>
#include <chrono>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "ui_assets.hpp"

namespace c3::teleop {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;  // NOLINT(readability-identifier-naming): Asio's own name
using nlohmann::json;

namespace {

// A request must be read in this from the accept (a browser sends it at once: a client still
// writing its headers after it trickles, or is half-open), the next one on a keep-alive
// connection in kIdleDeadline from the last answer, and an answer taken in kWriteDeadline.
constexpr auto kHeaderDeadline = std::chrono::seconds(3);
constexpr auto kIdleDeadline = std::chrono::seconds(5);
constexpr auto kWriteDeadline = std::chrono::seconds(5);
constexpr std::size_t kMaxQueuedReplies = 16;  // replies a client has not taken: then closed
constexpr auto kAcceptRetry = std::chrono::milliseconds(50);  // after an accept error
// HTTP connections per page allowed at once: a browser loads the page's files over up to
// six, so two browsers must not fill the server before their WebSockets open. A source
// address may hold half of them, so that one source cannot take them all from the others.
constexpr std::size_t kHttpPerPage = 4;

const char* content_type(std::string_view file) {
  if (file.ends_with(".html")) {
    return "text/html; charset=utf-8";
  }
  if (file.ends_with(".css")) {
    return "text/css";
  }
  return "text/javascript";
}

// "ADDRESS:PORT" (IPv6 as [ADDRESS]:PORT) into an endpoint; false if it is not one.
bool parse_listen(const std::string& s, tcp::endpoint& out) {
  const std::size_t colon = s.rfind(':');
  if (colon == std::string::npos || colon + 1 >= s.size()) {
    return false;
  }
  std::string host = s.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  boost::system::error_code ec;
  const net::ip::address addr = net::ip::make_address(host, ec);
  if (ec) {
    return false;
  }
  int port = -1;
  const char* first = s.data() + colon + 1;
  const char* last = s.data() + s.size();
  const auto r = std::from_chars(first, last, port);
  if (r.ec != std::errc() || r.ptr != last || port < 0 || port > 65535) {
    return false;
  }
  out = tcp::endpoint(addr, static_cast<std::uint16_t>(port));
  return true;
}

}  // namespace

ConfigError UiConfig::validate() const {
  if (ConfigError e = params::check_ranges(kUiParams, *this); !e.ok()) {
    return e;
  }
  tcp::endpoint ep;
  if (!parse_listen(listen, ep)) {
    return ConfigError::bad(params::key(kUiParams, "ui.listen"),
                            "'" + listen + "' is not ADDRESS:PORT (an IP address, port 0-65535)");
  }
  for (const std::string& h : allowed_hosts) {
    if (!valid_host_entry(h)) {
      return ConfigError::bad(params::key(kUiParams, "ui.allowed_hosts"),
                              "'" + h +
                                  "' is not host[:port] (a name, an IPv4 address or an [IPv6] "
                                  "one, a port 1-65535; no scheme, path or wildcard)");
    }
  }
  return ConfigError::none();
}

// --- the server ----------------------------------------------------------------------

class UiServer::Impl {
 public:
  struct Counters {
    std::atomic<std::uint64_t> connections{0}, refused_full{0}, refused_host{0}, refused_origin{0},
        evicted{0}, bad_requests{0}, messages{0}, bad_messages{0}, refused_token{0},
        frames_dropped{0}, slow_closed{0}, actions{0};
  };

  Impl(const UiConfig& c, const Handler& h, const Sources& src, const std::string& three,
       const std::string& t)
      : cfg(c),
        handler(h),
        status(src.status),
        scene(src.scene),
        model_frame(std::make_shared<const std::string>(json{{"model", src.model}}.dump())),
        model_body(src.model.dump() + "\n"),
        three_js(three),
        token(t),
        acceptor(io),
        tick(io),
        retry(io) {}

  void accept();
  // Takes `socket` if there is room for it, closing the idlest connection if that makes room.
  void admit(tcp::socket socket);
  void broadcast();
  // The server's own counters, in every status frame (the page shows them; tests read them).
  [[nodiscard]] json counters_json() const {
    return {{"connections", n.connections.load()},
            {"refused_full", n.refused_full.load()},
            {"refused_host", n.refused_host.load()},
            {"refused_origin", n.refused_origin.load()},
            {"evicted", n.evicted.load()},
            {"bad_requests", n.bad_requests.load()},
            {"messages", n.messages.load()},
            {"bad_messages", n.bad_messages.load()},
            {"refused_token", n.refused_token.load()},
            {"frames_dropped", n.frames_dropped.load()},
            {"slow_closed", n.slow_closed.load()},
            {"actions", n.actions.load()},
            {"pages", pages.size()}};
  }

  const UiConfig& cfg;
  const Handler& handler;
  const StatusFn& status;
  const StatusFn& scene;
  const std::shared_ptr<const std::string> model_frame;  // {"model": ...}: first on every page
  const std::string model_body;
  const std::string& three_js;  // empty: not readable (the page runs without its 3D view)
  const std::string& token;
  net::io_context io;
  tcp::acceptor acceptor;
  net::steady_timer tick;
  net::steady_timer retry;         // the next accept after an error (no spinning on EMFILE)
  bool stopping = false;           // set by stop(): no handler starts anything new after it
  std::vector<std::string> hosts;  // ui_hosts(), set by start() once bound
  std::set<std::shared_ptr<class WsSession>> pages;
  // The HTTP connections that count (each HttpSession while it lives and is not evicted) and
  // how many of them each source address holds. io thread only.
  std::set<class HttpSession*> requests;
  std::map<net::ip::address, std::size_t> per_source;
  Counters n;
};

using Impl = UiServer::Impl;

// One WebSocket page: status frames out (dropped while it is still writing one), action
// messages in, their replies queued (bounded).
class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(beast::tcp_stream stream, Impl& s) : ws_(std::move(stream)), s_(s), poll_(s.io) {}

  void start(http::request<http::string_body> req) {
    beast::get_lowest_layer(ws_).expires_never();
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(static_cast<std::size_t>(s_.cfg.max_message_bytes));
    // In the set from the start, so that stop() closes a page still in its handshake too;
    // status frames wait for the handshake to end.
    s_.pages.insert(shared_from_this());
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
      if (ec || self->closed_) {
        return self->close();
      }
      self->accepted_ = true;
      self->last_taken_ = std::chrono::steady_clock::now();
      self->write(self->s_.model_frame);  // the cell's model first: the page draws from it
      self->read();
    });
  }

  // A status frame, unless the previous write is still going (a slow reader).
  void offer_status(const std::shared_ptr<const std::string>& frame) {
    if (!accepted_ || closed_) {
      return;
    }
    if (writing_) {
      ++s_.n.frames_dropped;
      const auto behind = std::chrono::steady_clock::now() - last_taken_;
      if (behind > std::chrono::duration<double>(s_.cfg.slow_reader_s)) {
        ++s_.n.slow_closed;
        close();
      }
      return;
    }
    write(frame);
  }

  void close() {
    if (closed_) {
      return;
    }
    closed_ = true;
    s_.pages.erase(shared_from_this());
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().close(ec);
  }

  ~WsSession() = default;

 private:
  void read() {
    ws_.async_read(
        in_, [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

  void on_read(beast::error_code ec) {
    if (ec) {
      if (ec == websocket::error::message_too_big) {
        ++s_.n.bad_messages;
      }
      return close();
    }
    ++s_.n.messages;
    const std::string text = beast::buffers_to_string(in_.data());
    in_.consume(in_.size());
    const json j = json::parse(text, nullptr, false);
    const json id = j.is_object() && j.contains("id") ? j["id"] : json();
    const UiAction a = parse_ui_message(text, s_.token);
    if (!a.error.empty()) {
      ++(a.token_refused ? s_.n.refused_token : s_.n.bad_messages);
      reply(id, {{"ok", false}, {"error", a.error}});
      return read();
    }
    ++s_.n.actions;
    app::ControlResponse r = s_.handler(a.words);
    if (r.poll) {
      await(id, std::move(r.poll),
            std::chrono::steady_clock::now() + std::chrono::milliseconds(r.wait_ms));
    } else {
      reply(id, r.reply);
    }
    read();
  }

  // A deferred verdict: polled every 2 ms on the server's thread until it is there.
  void await(json id, app::ControlResponse::Poll poll, std::chrono::steady_clock::time_point end) {
    const bool expired = std::chrono::steady_clock::now() >= end;
    if (std::optional<json> done = poll(expired)) {
      return reply(id, *done);
    }
    poll_.expires_after(std::chrono::milliseconds(2));
    poll_.async_wait(
        [self = shared_from_this(), id, poll = std::move(poll), end](beast::error_code ec) mutable {
          if (!ec && !self->closed_) {
            self->await(id, std::move(poll), end);
          }
        });
  }

  void reply(const json& id, const json& body) {
    if (replies_.size() >= kMaxQueuedReplies) {
      return close();  // it sends actions and never reads their replies
    }
    replies_.push_back(
        std::make_shared<const std::string>(json{{"id", id}, {"reply", body}}.dump()));
    if (!writing_) {
      write_next_reply();
    }
  }

  void write_next_reply() {
    if (replies_.empty()) {
      return;
    }
    std::shared_ptr<const std::string> r = replies_.front();
    replies_.pop_front();
    write(r);
  }

  void write(const std::shared_ptr<const std::string>& text) {
    writing_ = true;
    ws_.text(true);
    ws_.async_write(net::buffer(*text),
                    [self = shared_from_this(), text](beast::error_code ec, std::size_t) {
                      self->writing_ = false;
                      if (ec) {
                        return self->close();
                      }
                      self->last_taken_ = std::chrono::steady_clock::now();
                      self->write_next_reply();
                    });
  }

  websocket::stream<beast::tcp_stream> ws_;
  Impl& s_;
  net::steady_timer poll_;
  beast::flat_buffer in_;
  std::deque<std::shared_ptr<const std::string>> replies_;
  std::chrono::steady_clock::time_point last_taken_{};
  bool accepted_ = false;
  bool writing_ = false;
  bool closed_ = false;
};

// One HTTP connection: a request within the limits and the deadlines, answered, or upgraded
// to a page's WebSocket at /ws.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, net::ip::address source, Impl& s)
      : stream_(std::move(socket)), source_(std::move(source)), s_(s) {
    s_.requests.insert(this);
    ++s_.per_source[source_];
  }
  ~HttpSession() { detach(); }
  HttpSession(const HttpSession&) = delete;
  HttpSession& operator=(const HttpSession&) = delete;

  void close() {
    if (!upgraded_) {
      stream_.close();
    }
  }

  // Closed to make room for a newer connection: it no longer counts from now on.
  void evict() {
    detach();
    close();
  }

  [[nodiscard]] const net::ip::address& source() const { return source_; }
  // The idlest first: waiting for a request before answering one, then the longest.
  [[nodiscard]] bool idler_than(const HttpSession& o) const {
    return writing_ != o.writing_ ? !writing_ : since_ < o.since_;
  }

  void start() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(s_.cfg.max_message_bytes));
    parser_->body_limit(static_cast<std::uint64_t>(s_.cfg.max_message_bytes));
    // From the accept for the first request (a deadline for the whole of it, not per read:
    // a byte now and then does not extend it), from the last answer for the next.
    stream_.expires_after(answered_ ? kIdleDeadline : kHeaderDeadline);
    writing_ = false;
    since_ = std::chrono::steady_clock::now();
    http::async_read(
        stream_, buf_, *parser_,
        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_request(ec); });
  }

 private:
  void detach() {
    if (!attached_) {
      return;
    }
    attached_ = false;
    s_.requests.erase(this);
    const auto it = s_.per_source.find(source_);
    if (it != s_.per_source.end() && --it->second == 0) {
      s_.per_source.erase(it);
    }
  }

  void on_request(beast::error_code ec) {
    if (ec) {
      if (ec == beast::error::timeout) {
        // Half a request in time: a bad one. Nothing at all: a browser's idle keep-alive
        // connection, closed without counting.
        if (parser_->got_some() || buf_.size() > 0) {
          ++s_.n.bad_requests;
        }
      } else if (ec != http::error::end_of_stream && ec != net::error::operation_aborted &&
                 attached_) {
        ++s_.n.bad_requests;  // malformed or over the limits
        respond(http::status::bad_request, "text/plain", "bad request\n", false);
      }
      return;
    }
    http::request<http::string_body> req = parser_->release();
    // Whose request: a page of another origin, or a name rebound to this address, is
    // refused before anything is served or upgraded.
    const auto header = [&req](http::field f) {
      const auto v = req[f];
      return std::string_view(v.data(), v.size());
    };
    const std::string_view origin = header(http::field::origin);
    const bool has_origin = req.count(http::field::origin) > 0;
    const UiOrigin who = req.count(http::field::host) != 1 || req.count(http::field::origin) > 1
                             ? UiOrigin::kBadHost
                             : check_host_origin(header(http::field::host),
                                                 has_origin ? &origin : nullptr, s_.hosts);
    if (who != UiOrigin::kOk) {
      const bool bad_host = who == UiOrigin::kBadHost;
      ++(bad_host ? s_.n.refused_host : s_.n.refused_origin);
      return respond(http::status::forbidden, "text/plain",
                     bad_host ? "not a host of this page (ui.allowed_hosts)\n"
                              : "not this page's origin (ui.allowed_hosts)\n",
                     false);
    }
    const std::string_view target(req.target().data(), req.target().size());
    const std::size_t q = target.find('?');
    if (websocket::is_upgrade(req) && target.substr(0, q) == "/ws") {
      // The token in the handshake keeps the operator a place that strangers cannot take.
      const bool with_token = q != std::string_view::npos &&
                              same_token(query_value(target.substr(q + 1), "token"), s_.token);
      const std::size_t places =
          static_cast<std::size_t>(s_.cfg.max_clients) + (with_token ? kTokenPages : 0);
      if (s_.pages.size() >= places) {
        ++s_.n.refused_full;  // the pages already open keep their place
        return respond(http::status::service_unavailable, "text/plain",
                       "too many pages open (ui.max_clients)\n", false);
      }
      upgraded_ = true;
      std::make_shared<WsSession>(std::move(stream_), s_)->start(std::move(req));
      return;
    }
    if (req.method() != http::verb::get) {
      ++s_.n.bad_requests;
      return respond(http::status::method_not_allowed, "text/plain", "GET only\n", false);
    }
    if (req.target() == "/model") {
      return respond(http::status::ok, "application/json", s_.model_body, req.keep_alive());
    }
    if (req.target() == "/three.min.js" && !s_.three_js.empty()) {
      return respond(http::status::ok, "text/javascript", s_.three_js, req.keep_alive());
    }
    const std::string_view name = target == "/" ? "index.html" : target.substr(1);
    for (const auto& [file, text] : kUiAssets) {
      if (file == name) {
        return respond(http::status::ok, content_type(file), std::string(text), req.keep_alive());
      }
    }
    if (req.target() == "/status") {
      return respond(http::status::ok, "application/json", s_.status().dump() + "\n",
                     req.keep_alive());
    }
    ++s_.n.bad_requests;
    respond(http::status::not_found, "text/plain", "not found\n", req.keep_alive());
  }

  void respond(http::status st, const char* type, std::string body, bool keep_alive) {
    auto res = std::make_shared<http::response<http::string_body>>(st, 11);
    res->set(http::field::server, "c3-teleop");
    res->set(http::field::content_type, type);
    res->set(http::field::cache_control, "no-store");
    res->keep_alive(keep_alive);
    res->body() = std::move(body);
    res->prepare_payload();
    stream_.expires_after(kWriteDeadline);
    writing_ = true;
    since_ = std::chrono::steady_clock::now();
    http::async_write(stream_, *res,
                      [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
                        self->answered_ = true;
                        if (!ec && res->keep_alive() && !self->s_.stopping && self->attached_) {
                          self->start();
                        } else {
                          beast::error_code ignored;
                          self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
                        }
                      });
  }

  beast::tcp_stream stream_;
  const net::ip::address source_;
  Impl& s_;
  beast::flat_buffer buf_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::chrono::steady_clock::time_point since_{};  // the current wait or answer began
  bool writing_ = false;                           // answering (else waiting for a request)
  bool answered_ = false;  // a request answered: the next one has kIdleDeadline
  bool attached_ = true;   // counts in s_.requests and s_.per_source
  bool upgraded_ = false;
};

void UiServer::Impl::admit(tcp::socket socket) {
  beast::error_code ec;
  const tcp::endpoint peer = socket.remote_endpoint(ec);
  if (ec) {
    return;  // reset before it was taken: closed with `socket`
  }
  const std::size_t total = kHttpPerPage * static_cast<std::size_t>(cfg.max_clients);
  const std::size_t per_one = std::max<std::size_t>(1, total / 2);
  const auto held = [this](const net::ip::address& a) {
    const auto it = per_source.find(a);
    return it == per_source.end() ? std::size_t{0} : it->second;
  };
  // Room is made from the source that is over its share, else from the one that holds the
  // most: a flood from one address evicts its own connections, and the newest (a request
  // that has just come) is the last to go.
  std::optional<net::ip::address> from;
  if (held(peer.address()) >= per_one) {
    from = peer.address();
  } else if (requests.size() >= total) {
    from = std::ranges::max_element(per_source, {}, [](const auto& e) { return e.second; })->first;
  }
  if (from) {
    HttpSession* idlest = nullptr;
    for (HttpSession* r : requests) {
      if (r->source() == *from && (idlest == nullptr || r->idler_than(*idlest))) {
        idlest = r;
      }
    }
    if (idlest == nullptr) {
      ++n.refused_full;  // cannot happen while the counts hold; refuse rather than exceed
      socket.close(ec);
      return;
    }
    ++n.evicted;
    idlest->evict();
  }
  std::make_shared<HttpSession>(std::move(socket), peer.address(), *this)->start();
}

void UiServer::Impl::accept() {
  acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
    if (stopping) {
      return;  // the socket, if any, closes with it
    }
    if (ec) {
      // Out of descriptors, a connection reset before it was taken: try again shortly,
      // without spinning on an error that lasts.
      retry.expires_after(kAcceptRetry);
      retry.async_wait([this](beast::error_code e) {
        if (!e && !stopping) {
          accept();
        }
      });
      return;
    }
    ++n.connections;
    admit(std::move(socket));
    accept();
  });
}

void UiServer::Impl::broadcast() {
  if (stopping) {
    return;  // a tick that had already fired when stop() cancelled the timer
  }
  if (!pages.empty()) {
    const auto frame = std::make_shared<const std::string>(
        scene ? json{{"status", status()}, {"scene", scene()}, {"server", counters_json()}}.dump()
              : json{{"status", status()}, {"server", counters_json()}}.dump());
    // A copy: a page closed for being slow leaves the set meanwhile.
    const std::set<std::shared_ptr<WsSession>> now = pages;
    for (const auto& p : now) {
      p->offer_status(frame);
    }
  }
  // On a fixed grid (the last deadline plus a period), so that the time spent making the
  // frames does not lower the rate; a grid that fell behind (a stalled host) starts again
  // from now rather than bursting to catch up.
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / cfg.rate_hz));
  const auto now = std::chrono::steady_clock::now();
  const auto next = tick.expiry() + period;
  tick.expires_at(next > now ? next : now + period);
  tick.async_wait([this](beast::error_code ec) {
    if (!ec) {
      broadcast();
    }
  });
}

UiServer::UiServer(UiConfig cfg, Handler handler, Sources sources)
    : cfg_(std::move(cfg)), handler_(std::move(handler)), sources_(std::move(sources)) {}

UiServer::~UiServer() {
  stop();
}

std::optional<std::string> UiServer::start() {
  if (!cfg_.token_file.empty()) {
    std::ifstream in(cfg_.token_file);
    if (!in || !std::getline(in, token_) || token_.size() < 16) {
      return "ui.token_file " + cfg_.token_file + ": cannot read a token of 16 characters or more";
    }
  } else {
    if (sodium_init() < 0) {
      return "libsodium did not initialise: no random token";
    }
    std::array<unsigned char, 16> raw{};
    randombytes_buf(raw.data(), raw.size());
    std::array<char, 2 * 16 + 1> hex{};
    sodium_bin2hex(hex.data(), hex.size(), raw.data(), raw.size());
    token_ = hex.data();
  }
  tcp::endpoint ep;
  (void)parse_listen(cfg_.listen, ep);  // validated with the config
  loopback_ = ep.address().is_loopback();
  three_js_ = read_three_js(cfg_.three_js_file, warnings_);
  impl_ = std::make_unique<Impl>(cfg_, handler_, sources_, three_js_, token_);
  beast::error_code ec;
  impl_->acceptor.open(ep.protocol(), ec);
  if (!ec) {
    impl_->acceptor.set_option(net::socket_base::reuse_address(true), ec);
  }
  if (!ec) {
    impl_->acceptor.bind(ep, ec);
  }
  if (!ec) {
    impl_->acceptor.listen(net::socket_base::max_listen_connections, ec);
  }
  if (ec) {
    impl_.reset();
    return "ui.listen " + cfg_.listen + ": " + ec.message();
  }
  const tcp::endpoint bound = impl_->acceptor.local_endpoint(ec);
  impl_->hosts = ui_hosts(cfg_.allowed_hosts, bound.address().to_string(), bound.port());
  impl_->accept();
  impl_->broadcast();
  thread_ = std::thread([this] { impl_->io.run(); });
  return std::nullopt;
}

void UiServer::stop() {
  if (!impl_) {
    return;
  }
  // Everything closed on the server's thread; run() then returns once the handlers of the
  // closed connections have run, and nothing is left that could touch what goes next.
  net::post(impl_->io, [this] {
    impl_->stopping = true;
    beast::error_code ec;
    impl_->acceptor.close(ec);
    impl_->tick.cancel();
    impl_->retry.cancel();
    const auto pages = impl_->pages;
    for (const auto& p : pages) {
      p->close();
    }
    const auto requests = impl_->requests;
    for (HttpSession* r : requests) {
      r->close();
    }
  });
  if (thread_.joinable()) {
    thread_.join();
  }
  impl_.reset();
}

std::string UiServer::url() const {
  if (!impl_) {
    return {};
  }
  beast::error_code ec;
  const tcp::endpoint ep = impl_->acceptor.local_endpoint(ec);
  const std::string host =
      ep.address().is_v6() ? "[" + ep.address().to_string() + "]" : ep.address().to_string();
  return "http://" + host + ":" + std::to_string(ep.port()) + "/";
}

UiCounters UiServer::counters() const {
  UiCounters c;
  if (!impl_) {
    return c;
  }
  const Impl::Counters& n = impl_->n;
  c.connections = n.connections;
  c.refused_full = n.refused_full;
  c.refused_host = n.refused_host;
  c.refused_origin = n.refused_origin;
  c.evicted = n.evicted;
  c.bad_requests = n.bad_requests;
  c.messages = n.messages;
  c.bad_messages = n.bad_messages;
  c.refused_token = n.refused_token;
  c.frames_dropped = n.frames_dropped;
  c.slow_closed = n.slow_closed;
  c.actions = n.actions;
  return c;
}

}  // namespace c3::teleop
