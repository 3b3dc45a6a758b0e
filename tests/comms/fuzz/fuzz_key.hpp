// The fixed key the UDP fuzz target and its seed-corpus generator share.
#pragma once

#include "c3/comms/udp.hpp"

namespace c3::comms::fuzz {

inline UdpKey fixed_key() {
  UdpKey k;
  for (std::size_t i = 0; i < k.bytes.size(); ++i) {
    k.bytes[i] = static_cast<std::uint8_t>(0xA5 ^ (i * 7));
  }
  return k;
}

// First input byte: 0 = the datagram as is (almost always a bad MAC), 1 = the fuzz target
// signs it first, so mutations also reach everything behind the MAC check.
inline constexpr std::uint8_t kRaw = 0;
inline constexpr std::uint8_t kSign = 1;

}  // namespace c3::comms::fuzz
