// What the page's clients send, judged before the server acts on it: host[:port] entries,
// the Host names a page answers for, the Host and Origin check (ADR 0109), the token in a
// handshake's query string and in a message, the messages themselves; and three.js read
// for the page. Functions of their arguments only; any thread.
#include <sodium.h>

#include <algorithm>
#include <boost/asio/ip/address.hpp>
#include <cctype>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "ui_server.hpp"

namespace c3::teleop {

namespace net = boost::asio;
using nlohmann::json;

namespace {

constexpr std::uintmax_t kMaxThreeJsBytes = 8U << 20;  // three.min.js (r111) is 0.85 MB

std::string lower(std::string_view s) {
  std::string out(s);
  std::ranges::transform(out, out.begin(), [](char c) {
    return static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  });
  return out;
}

}  // namespace

bool valid_host_entry(std::string_view s) {
  std::string_view host = s;
  std::string_view port;
  if (s.starts_with('[')) {
    const std::size_t close = s.find(']');
    if (close == std::string_view::npos) {
      return false;
    }
    boost::system::error_code ec;
    (void)net::ip::make_address_v6(std::string(s.substr(1, close - 1)), ec);
    if (ec) {
      return false;
    }
    host = {};
    const std::string_view rest = s.substr(close + 1);
    if (!rest.empty()) {
      if (!rest.starts_with(':')) {
        return false;
      }
      port = rest.substr(1);
      if (port.empty()) {
        return false;
      }
    }
  } else {
    const std::size_t colon = s.find(':');
    if (colon != std::string_view::npos) {
      host = s.substr(0, colon);
      port = s.substr(colon + 1);
      if (port.empty()) {
        return false;
      }
    }
    if (host.empty() || host.front() == '.' || host.front() == '-' ||
        !std::ranges::all_of(host, [](char c) {
          return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '.' || c == '-';
        })) {
      return false;
    }
  }
  if (!port.empty()) {
    int p = 0;
    const auto r = std::from_chars(port.data(), port.data() + port.size(), p);
    if (r.ec != std::errc() || r.ptr != port.data() + port.size() || p < 1 || p > 65535) {
      return false;
    }
  }
  return true;
}

// The page encodes the token with encodeURIComponent.
std::string query_value(std::string_view query, std::string_view name) {
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    if (pair.size() <= name.size() || !pair.starts_with(name) || pair[name.size()] != '=') {
      continue;
    }
    const std::string_view v = pair.substr(name.size() + 1);
    std::string out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (v[i] != '%') {
        out += v[i] == '+' ? ' ' : v[i];
        continue;
      }
      unsigned byte = 0;
      if (i + 2 >= v.size()) {
        return {};
      }
      const auto r = std::from_chars(v.data() + i + 1, v.data() + i + 3, byte, 16);
      if (r.ec != std::errc() || r.ptr != v.data() + i + 3) {
        return {};
      }
      out += static_cast<char>(byte);
      i += 2;
    }
    return out;
  }
  return {};
}

std::vector<std::string> ui_hosts(const std::vector<std::string>& allowed,
                                  const std::string& address, std::uint16_t port) {
  std::vector<std::string> out;
  out.reserve(allowed.size() + 4);
  for (const std::string& h : allowed) {
    out.push_back(lower(h));
  }
  const std::string p = ":" + std::to_string(port);
  boost::system::error_code ec;
  const net::ip::address a = net::ip::make_address(address, ec);
  if (ec) {
    return out;
  }
  out.push_back(lower(a.is_v6() ? "[" + a.to_string() + "]" + p : a.to_string() + p));
  // Every address includes loopback: its names too (the address itself is no Host a
  // browser sends; the machine's others are ui.allowed_hosts').
  if (a.is_loopback() || a.is_unspecified()) {
    for (const char* name : {"localhost", "127.0.0.1", "[::1]"}) {
      out.push_back(name + p);
    }
  }
  return out;
}

UiOrigin check_host_origin(std::string_view host, const std::string_view* origin,
                           const std::vector<std::string>& hosts) {
  const auto ours = [&hosts](std::string_view h) {
    return std::ranges::find(hosts, lower(h)) != hosts.end();
  };
  if (host.empty() || !ours(host)) {
    return UiOrigin::kBadHost;
  }
  if (origin != nullptr) {
    const std::string o = lower(*origin);
    std::string_view rest;
    if (o.starts_with("http://")) {
      rest = std::string_view(o).substr(7);
    } else if (o.starts_with("https://")) {
      rest = std::string_view(o).substr(8);
    } else {
      return UiOrigin::kBadOrigin;  // "null" (a sandbox, a file), file://, anything else
    }
    if (rest.empty() || !ours(rest)) {
      return UiOrigin::kBadOrigin;
    }
  }
  return UiOrigin::kOk;
}

bool same_token(const std::string& given, const std::string& token) {
  return !token.empty() && given.size() == token.size() &&
         sodium_memcmp(given.data(), token.data(), given.size()) == 0;
}

std::string read_three_js(const std::string& path, std::vector<std::string>& warnings) {
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  std::ifstream in(path, std::ios::binary);
  if (ec || !in || size == 0 || size > kMaxThreeJsBytes) {
    warnings.push_back("ui.three_js_file " + path +
                       ": not readable (apt-get install libjs-three): the page has no 3D view");
    return {};
  }
  std::string text(static_cast<std::size_t>(size), '\0');
  in.read(text.data(), static_cast<std::streamsize>(size));
  if (!in) {
    warnings.push_back("ui.three_js_file " + path + ": read failed: the page has no 3D view");
    return {};
  }
  return text;
}

UiAction parse_ui_message(const std::string& text, const std::string& token) {
  UiAction a;
  const json j = json::parse(text, nullptr, false);
  if (!j.is_object() || !j.contains("cmd") || !j["cmd"].is_string()) {
    a.error = "not a command: a JSON object with \"cmd\" is expected";
    return a;
  }
  const std::string cmd = j["cmd"].get<std::string>();
  const bool with_arm = cmd == "servo-on" || cmd == "servo-off" || cmd == "move-home";
  if (!with_arm && cmd != "estop" && cmd != "reset") {
    a.error = "unknown command '" + cmd.substr(0, 32) +
              "' (estop, servo-on, servo-off, move-home, reset)";
    return a;
  }
  a.words.push_back(cmd);
  if (with_arm && j.contains("arm")) {
    const json& arm = j["arm"];
    if (!arm.is_string() || (arm != "left" && arm != "right" && arm != "both")) {
      a.words.clear();
      a.error = "arm: left, right or both";
      return a;
    }
    a.words.push_back(arm.get<std::string>());
  }
  // The e-stop works without a token, whatever else the message holds.
  if (cmd != "estop") {
    const std::string given =
        j.contains("token") && j["token"].is_string() ? j["token"].get<std::string>() : "";
    if (!same_token(given, token)) {
      a.words.clear();
      a.token_refused = true;
      a.error = "refused: this action needs the token c3-teleop printed at start-up";
    }
  }
  return a;
}

}  // namespace c3::teleop
