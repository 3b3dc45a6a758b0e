// The operator page (issue 12): an HTTP + WebSocket endpoint on its own normal-priority
// thread (Boost.Beast, one io_context). It serves the page at "/", the status as JSON at
// "/status", the cell's model at "/model" (the page's files, compiled in from ui/, and
// three.js from ui.three_js_file at their names), and at "/ws" a WebSocket that sends the
// model once, then pushes {"status", "scene", "server"} at ui.rate_hz and takes actions as
// JSON messages (the JSON: docs/operator.md, "The page's data"):
//   {"id": N, "cmd": "estop"}                                       no token needed
//   {"id": N, "cmd": "servo-on"|"servo-off"|"move-home", "arm": "left"|"right"|"both",
//    "token": T}
//   {"id": N, "cmd": "reset", "token": T}
// answered with {"reply": {...the c3-ctl reply...}, "id": N}. The actions go through the
// same handler as the control socket (c3-ctl), so their verdicts are the RT task's.
//
// It reads only the controller's published status (a seqlock snapshot) and the handler's
// replies: nothing here can delay the RT task. Bad input is refused or dropped and never
// blocks: a request larger than the limits, garbage, a message that is not one of the
// above (an error reply), a slow reader (status frames it cannot take are dropped, and
// after ui.slow_reader_ms behind it is closed).
//
// Whoever connects (issue 30, ADR 0109): every request, the WebSocket's handshake too, must
// name one of the page's hosts in Host (ui.allowed_hosts and the bound address's names,
// ui_hosts()) and, if it carries an Origin, come from http(s)://<one of them>; else 403, never
// upgraded, counted (refused_host, refused_origin). So no other web page the operator opens,
// and no DNS-rebound name, can watch the cell, send its e-stop or take the page's slots.
// Limits, none of which can starve the operator:
//  - ui.max_clients pages (WebSockets) without the token, one more answered 503; a page that
//    presents the token (/ws?token=T) has kTokenPages more places kept for it;
//  - 4 HTTP connections per page in all, half of them per source address; a connection
//    beyond either closes the idlest one (waiting for a request, the longest), of the source
//    holding the most: a flood of idle or trickling connections evicts its own, never the
//    request that just arrived (counted: evicted);
//  - a request must be read within 3 s of the accept (kHeaderDeadline: a trickling or
//    half-open client is closed), the next one on a keep-alive connection within 5 s of the
//    last answer (kIdleDeadline).
//
// The token: ui.token_file's first line, else 32 random hex digits made at start-up and
// printed. Actions other than the e-stop need it; compared in constant time. The page takes
// it from its field, or from its address's fragment (http://HOST:PORT/#token=T, never sent
// to the server), and presents it in the WebSocket's handshake for the kept places.
//
// Host code (allocates, sockets); never on the RT path. Errors: start() returns the text.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "c3/app/control_channel.hpp"
#include "c3/core/params.hpp"

namespace c3::teleop {

struct UiConfig {
  bool enabled = true;
  std::string listen = "127.0.0.1:8080";  // address:port (port 0: any free port, printed)
  std::string token_file;                 // empty: a token made at start-up, printed
  std::string three_js_file = "/usr/share/javascript/three/three.min.js";  // libjs-three
  std::int32_t max_clients = 8;
  double rate_hz = 30.0;
  std::int32_t max_message_bytes = 4096;
  double slow_reader_s = 5.0;
  // host[:port] as a browser writes it in Host (no port: the scheme's default), accepted
  // besides the bound address's names (ui_hosts()): a reverse proxy's or an ssh tunnel's.
  std::vector<std::string> allowed_hosts;
  [[nodiscard]] ConfigError validate() const;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kUiParams{
    params::flag<&UiConfig::enabled>("ui.enabled", "serve the operator page (HTTP + WebSocket; docs/operator.md)"),
    params::text<&UiConfig::listen>("ui.listen", "address:port of the page; anything but loopback needs care (the token guards actions, not the view)"),
    params::text<&UiConfig::token_file>("ui.token_file", "file whose first line is the action token (empty: a random token printed at start-up)"),
    params::text<&UiConfig::three_js_file>("ui.three_js_file", "three.js (UMD build, global THREE) for the page's 3D view; Debian's libjs-three. Unreadable: the page runs without the 3D view, said at start-up"),
    params::integer<&UiConfig::max_clients>("ui.max_clients", "", params::closed(1, 64), "pages (WebSockets) served at once; one more is refused (HTTP 503), but 2 more are kept for pages with the token. HTTP connections: 4 per page, half of them per source address; one more closes the idlest"),
    params::number<&UiConfig::rate_hz>("ui.rate_hz", "Hz", params::closed(1.0, 60.0), "status pushed to each page"),
    params::integer<&UiConfig::max_message_bytes>("ui.max_message_bytes", "B", params::closed(256, 65536), "largest request or message taken from a page; larger: refused and closed"),
    params::number<&UiConfig::slow_reader_s>("ui.slow_reader_ms", "ms", params::closed(100.0, 60000.0), "a page that takes no status for this long is closed").scaled(params::kMs),
    params::texts<&UiConfig::allowed_hosts>("ui.allowed_hosts", "host[:port] names (as in the browser's address bar) the page also answers for, beside its bound address (and localhost, 127.0.0.1, [::1] on loopback): an ssh tunnel's or a reverse proxy's. Other Host or Origin: 403"),
};
// clang-format on

struct UiCounters {
  std::uint64_t connections = 0;     // accepted (HTTP or WebSocket)
  std::uint64_t refused_full = 0;    // refused: max_clients pages (or nothing left to evict)
  std::uint64_t refused_host = 0;    // 403: a Host that is not one of the page's
  std::uint64_t refused_origin = 0;  // 403: an Origin that is not the page's own
  std::uint64_t evicted = 0;         // idle HTTP connections closed for a newer one
  std::uint64_t bad_requests = 0;    // malformed, oversized or unknown requests
  std::uint64_t messages = 0;        // WebSocket messages taken
  std::uint64_t bad_messages = 0;    // not JSON, unknown command, missing fields
  std::uint64_t refused_token = 0;   // actions without the right token
  std::uint64_t frames_dropped = 0;  // status frames a slow reader could not take
  std::uint64_t slow_closed = 0;     // slow readers closed
  std::uint64_t actions = 0;         // actions handed to the handler
};

class UiServer {
 public:
  using Handler = app::ControlServer::Handler;  // the control socket's: words -> reply
  using StatusFn = std::function<nlohmann::json()>;
  // What the page shows: the status (as c3-ctl status), the scene (ui_scene.hpp), called on
  // the server's thread at every push; the model, once.
  struct Sources {
    StatusFn status;
    StatusFn scene;  // empty: no "scene" in the frames
    nlohmann::json model = nlohmann::json::object();
  };

  UiServer(UiConfig cfg, Handler handler, Sources sources);
  ~UiServer();
  UiServer(const UiServer&) = delete;
  UiServer& operator=(const UiServer&) = delete;

  // Reads or makes the token, binds, listens and starts the thread. The error text names
  // the address or the file.
  [[nodiscard]] std::optional<std::string> start();
  // Set by start(): what the page lacks but can run without (three.js not readable).
  [[nodiscard]] const std::vector<std::string>& warnings() const { return warnings_; }
  void stop();

  [[nodiscard]] std::string url() const;  // "http://ADDRESS:PORT/" (the port bound)
  [[nodiscard]] const std::string& token() const { return token_; }
  [[nodiscard]] bool loopback() const { return loopback_; }
  [[nodiscard]] UiCounters counters() const;

  class Impl;

 private:
  UiConfig cfg_;
  Handler handler_;
  Sources sources_;
  std::string three_js_;
  std::vector<std::string> warnings_;
  std::string token_;
  bool loopback_ = true;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
};

// ui.three_js_file's text, or empty with the reason in `warnings` (the page then says that
// its 3D view is missing; the rest of it works). The server's and report.html's.
std::string read_three_js(const std::string& path, std::vector<std::string>& warnings);

// The action a page's message asks for, as the control socket's words, or the reason it is
// refused ("unknown command", "token"): the page protocol's rules, testable alone.
struct UiAction {
  std::vector<std::string> words;
  std::string error;  // non-empty: refused
  bool token_refused = false;
};
UiAction parse_ui_message(const std::string& text, const std::string& token);

// Places kept for pages that present the token, beyond ui.max_clients: the operator's page
// and its reload while the old one is still closing.
inline constexpr std::size_t kTokenPages = 2;

// The Host values the page answers for, lower case: `allowed` (ui.allowed_hosts), then the
// bound address with its port ("127.0.0.1:8080", "[::1]:8080"), and when that is loopback
// or every address, localhost, 127.0.0.1 and [::1] with the port.
std::vector<std::string> ui_hosts(const std::vector<std::string>& allowed,
                                  const std::string& address, std::uint16_t port);

// Whether a request may be served for its Host and Origin headers: Host must be one of
// `hosts` (ui_hosts(), case-insensitive); an Origin, if given, must be "http://" or
// "https://" and one of them ("null", file://, another host or port: refused). A request
// without an Origin is not a browser's cross-origin one (browsers send it on every
// WebSocket handshake and cross-origin request): it is taken. No state; any thread.
enum class UiOrigin : std::uint8_t { kOk, kBadHost, kBadOrigin };
UiOrigin check_host_origin(std::string_view host, const std::string_view* origin,
                           const std::vector<std::string>& hosts);

// "host[:port]" as a browser writes it in Host: a name or IPv4 address, or an [IPv6] one, a
// port 1-65535 if any; no scheme, path or wildcard (ui.allowed_hosts' entries).
bool valid_host_entry(std::string_view s);

// Whether `given` is the token (constant time; an empty token matches nothing).
bool same_token(const std::string& given, const std::string& token);

// The value of `name` in a query string ("a=1&token=T"), percent-decoded; empty if absent or
// badly encoded.
std::string query_value(std::string_view query, std::string_view name);

}  // namespace c3::teleop
