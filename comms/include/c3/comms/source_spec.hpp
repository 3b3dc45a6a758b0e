// One way for a program to name and build its hand-frame input:
//   leap            the local Leap service at ws://127.0.0.1:6437/v6.json
//   leap:URL        a Leap service (or c3-leap-replay) at ws://HOST[:PORT][/PATH]
//   replay:FILE     a .v6.jsonl or .v6.jsonl.gz recording
//   shm:NAME        a bridge process's shared-memory mailbox (/dev/shm/NAME)
//   udp:PORT        authenticated datagrams on UDP PORT (udp:ADDR:PORT binds ADDR)
//   dds:TOPIC       ROS 2 PoseStamped on TOPIC/left and TOPIC/right (dds_source.hpp; built
//                   by make_dds_source of target c3_dds, not by make_source)
// parse_source_spec() checks the syntax and returns a clear error for a bad spec;
// make_source() builds the InputSource (not started) with the settings of InputConfig.
//
// Host only (target c3_comms_io).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "c3/comms/input_source.hpp"
#include "c3/comms/leap_client.hpp"
#include "c3/comms/net_sources.hpp"
#include "c3/comms/replay_source.hpp"
#include "c3/comms/validator.hpp"

namespace c3::comms {

enum class SourceKind : std::uint8_t { kLeap, kReplay, kShm, kUdp, kDds };

const char* to_string(SourceKind k) noexcept;  // "leap", "replay", "shm", "udp", "dds"

struct SourceSpec {
  SourceKind kind = SourceKind::kLeap;
  std::string text;          // the spec as given
  std::string url;           // leap
  std::string path;          // replay
  std::string shm_name;      // shm
  std::string bind_address;  // udp (empty: InputConfig::udp.bind_address)
  std::uint16_t port = 0;    // udp
  std::string topic;         // dds: the ROS topic as given (relative or absolute)
};

// Every setting of every source, with defaults; the TOML loader maps [input.*] onto it.
struct InputConfig {
  ValidatorConfig validation{};
  LeapClientConfig leap{};
  ReplayConfig replay{};
  UdpReceiverConfig udp{};
  ShmInputConfig shm{};
  // Every part's validate(), in this order.
  [[nodiscard]] ConfigError validate() const;
};

std::optional<SourceSpec> parse_source_spec(std::string_view spec, std::string* error);

// Builds the source for spec (a leap:URL overrides config.leap.url; udp:ADDR:PORT
// overrides config.udp.bind_address). Returns nullptr with a message if config is invalid,
// and for dds: (make_dds_source builds that one: the DDS library stays out of this target).
std::unique_ptr<InputSource> make_source(const SourceSpec& spec, const InputConfig& config,
                                         std::string* error);

}  // namespace c3::comms
