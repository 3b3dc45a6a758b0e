// LeapClientSource: a client for the Leap Motion service's WebSocket protocol (v6:
// ws://127.0.0.1:6437/v6.json), built on Boost.Beast.
//
// Per connection: WebSocket handshake; the service's first message must be
// {"serviceVersion": "...", "version": 6} (another version is refused); the client sends
// {"background": true} and/or {"focused": true} (config) so the service streams frames;
// every frame goes through parse_leap_message() and the FrameValidator. A new connection
// marks a stream discontinuity (the clutch re-captures). When the stream goes quiet for
// stall_timeout_ms the state becomes kStalled and `stalls` counts it; after
// stall_reconnect_ms the client reconnects. Disconnects are retried with exponential
// backoff (backoff_initial_ms doubling to backoff_max_ms, reset by a received frame).
//
// Host only (target c3_comms_io). One io_context on the source's own thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "c3/comms/input_source.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"

namespace c3::comms {

inline constexpr const char* kDefaultLeapUrl = "ws://127.0.0.1:6437/v6.json";

struct LeapClientConfig {
  std::string url = kDefaultLeapUrl;
  bool background =
      true;  // ask for frames while the app is not focused (a controller is not a window)
  bool focused = true;  // tell the service this client is focused
  std::int64_t expected_version = 6;
  std::int64_t connect_timeout_ms = 2000;  // TCP connect + WebSocket handshake
  std::int64_t stall_timeout_ms = 250;     // no frame for this long: stalled
  std::int64_t stall_reconnect_ms = 3000;  // stalled this long: reconnect (0: never)
  std::int64_t backoff_initial_ms = 100;
  std::int64_t backoff_max_ms = 5000;
  std::size_t max_message_bytes = 1U << 20;
  // The URL, the ranges of kLeapParams, then what spans fields.
  [[nodiscard]] ConfigError validate() const;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kLeapParams{
    params::text<&LeapClientConfig::url>("input.leap.url", "Leap service WebSocket URL (leap:URL overrides it)"),
    params::flag<&LeapClientConfig::background>("input.leap.background", "ask for frames while not focused"),
    params::flag<&LeapClientConfig::focused>("input.leap.focused", "tell the service this client is focused"),
    params::integer<&LeapClientConfig::connect_timeout_ms>("input.leap.connect_timeout_ms", "ms", params::closed(10, 600000), "TCP connect + WebSocket handshake"),
    params::integer<&LeapClientConfig::stall_timeout_ms>("input.leap.stall_timeout_ms", "ms", params::closed(10, 600000), "no frame for this long: stalled"),
    params::integer<&LeapClientConfig::stall_reconnect_ms>("input.leap.stall_reconnect_ms", "ms", params::closed(0, 600000), "stalled this long: reconnect (0: never)"),
    params::integer<&LeapClientConfig::backoff_initial_ms>("input.leap.backoff_initial_ms", "ms", params::closed(1, 600000), "first reconnect delay"),
    params::integer<&LeapClientConfig::backoff_max_ms>("input.leap.backoff_max_ms", "ms", params::closed(1, 600000), "longest reconnect delay"),
};
// clang-format on

struct WsUrl {
  std::string host;
  std::string port;  // "80" when the URL gives none
  std::string path;  // "/" when the URL gives none
};

// ws://HOST[:PORT][/PATH] (wss is not supported: the service is local).
std::optional<WsUrl> parse_ws_url(std::string_view url, std::string* error);

class LeapClientSource final : public InputSource {
 public:
  LeapClientSource(const LeapClientConfig& config, const ValidatorConfig& validation);
  ~LeapClientSource() override;

 protected:
  bool prepare(std::string* error) override;
  void run(std::stop_token st) override;

 private:
  friend class LeapSession;
  LeapClientConfig cfg_;
  WsUrl url_{};
};

}  // namespace c3::comms
