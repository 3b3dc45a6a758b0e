// The UDP and shared-memory input sources (InputSource on their own thread).
//
// UdpSource: receives authenticated datagrams (udp.hpp) on a UDP port, runs them through
// DatagramReceiver's checks and the FrameValidator, publishes into the mailbox.
// ShmSource: reads a bridge process's shared-memory mailbox (shm_mailbox.hpp), re-validates
// every frame in this process, and publishes into the in-process mailbox; it re-opens the
// region when its writer restarts.
//
// Host only (target c3_comms_io).
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "c3/comms/input_source.hpp"
#include "c3/comms/shm_mailbox.hpp"
#include "c3/comms/udp.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"

namespace c3::comms {

struct UdpReceiverConfig {
  // Address to bind ("0.0.0.0": all IPv4; "::": IPv6 and IPv4). The allow-list decides who
  // may send.
  std::string bind_address = "0.0.0.0";
  std::string key_file;  // pre-shared key (required unless a key is given directly)
  std::vector<std::string> allow{"127.0.0.1", "::1"};  // addresses/prefixes allowed to send
  std::uint32_t sender_id = 1;                         // the one sender id accepted
  std::int64_t max_clock_skew_ms = 1000;               // |sender wall clock - ours| bound; 0: off
  std::int64_t stall_timeout_ms = 250;  // no accepted datagram for this long: stalled
  // The address, the allow-list and the ranges of kUdpParams. key_file is checked when
  // the source starts (it must exist, mode 0600).
  [[nodiscard]] ConfigError validate() const;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kUdpParams{
    params::text<&UdpReceiverConfig::bind_address>("input.udp.bind_address", "address to bind"),
    params::text<&UdpReceiverConfig::key_file>("input.udp.key_file", "pre-shared key file (mode 0600)"),
    params::texts<&UdpReceiverConfig::allow>("input.udp.allow", "source addresses/prefixes allowed to send"),
    params::integer<&UdpReceiverConfig::sender_id>("input.udp.sender_id", "", params::closed(0, 4294967295.0), "the one sender id accepted"),
    params::integer<&UdpReceiverConfig::max_clock_skew_ms>("input.udp.max_clock_skew_ms", "ms", params::closed(0, 3600000), "|sender clock - ours| bound (0: off)"),
    params::integer<&UdpReceiverConfig::stall_timeout_ms>("input.udp.stall_timeout_ms", "ms", params::closed(10, 600000), "no accepted datagram for this long: stalled"),
};
// clang-format on

class UdpSource final : public InputSource {
 public:
  // port 0 binds an ephemeral port (tests); bound_port() tells which after start().
  UdpSource(std::uint16_t port, const UdpReceiverConfig& config, const ValidatorConfig& validation);
  // With the key given directly (config.key_file is then ignored).
  UdpSource(std::uint16_t port, const UdpKey& key, const UdpReceiverConfig& config,
            const ValidatorConfig& validation);
  ~UdpSource() override;

  [[nodiscard]] std::uint16_t bound_port() const noexcept { return bound_port_.load(); }

 protected:
  bool prepare(std::string* error) override;
  void run(std::stop_token st) override;

 private:
  bool open_socket(std::string* error);

  std::uint16_t port_;
  UdpReceiverConfig cfg_;
  std::optional<UdpKey> key_;
  std::optional<DatagramReceiver> receiver_;
  int fd_ = -1;
  std::atomic<std::uint16_t> bound_port_{0};
};

struct ShmInputConfig {
  std::int64_t open_retry_ms = 200;     // wait between attempts to open the region
  std::int64_t stall_timeout_ms = 250;  // no frame for this long: stalled
  // The ranges of kShmParams.
  [[nodiscard]] ConfigError validate() const;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kShmParams{
    params::integer<&ShmInputConfig::open_retry_ms>("input.shm.open_retry_ms", "ms", params::closed(1, 60000), "wait between attempts to open the region"),
    params::integer<&ShmInputConfig::stall_timeout_ms>("input.shm.stall_timeout_ms", "ms", params::closed(10, 600000), "no frame for this long: stalled"),
};
// clang-format on

class ShmSource final : public InputSource {
 public:
  ShmSource(std::string name, const ShmInputConfig& config, const ValidatorConfig& validation);
  ~ShmSource() override;

 protected:
  bool prepare(std::string* error) override;
  void run(std::stop_token st) override;

 private:
  std::string name_;
  ShmInputConfig cfg_;
  ValidatorConfig validation_;
};

}  // namespace c3::comms
