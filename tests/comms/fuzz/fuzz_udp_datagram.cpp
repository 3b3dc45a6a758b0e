// libFuzzer target: the UDP datagram receiver (size, header, MAC, sender, replay window,
// clock skew, body) and the validator behind it. The first byte selects raw input or
// input the target signs with the fixed key (fuzz_key.hpp), so mutations reach the body
// parser too. Invariants (a violation traps): a signed, well-shaped datagram never fails
// authentication; a raw one that passes authentication must carry the fixed key's MAC; an
// accepted datagram is never accepted twice; published hands pass the field check.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sodium.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "c3/comms/udp.hpp"
#include "c3/comms/validator.hpp"

#include "fuzz_key.hpp"

using namespace c3::comms;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) {
    return 0;
  }
  static const UdpKey key = fuzz::fixed_key();
  std::array<std::uint8_t, 1024> buf{};
  const std::size_t len = size - 1 < buf.size() ? size - 1 : buf.size();
  std::memcpy(buf.data(), data + 1, len);
  const bool sign = data[0] == fuzz::kSign;
  if (sign && len >= kUdpMacBytes) {
    crypto_auth(buf.data() + len - kUdpMacBytes, buf.data(), len - kUdpMacBytes, key.bytes.data());
  }

  // The body parser on its own, on anything of header size.
  DatagramHeader hh;
  FrameCandidate body;
  parse_datagram_body(std::span<const std::uint8_t>(buf.data(), len), hh, body);
  if (body.hand_count > kUdpMaxHands) {
    __builtin_trap();
  }

  AllowList allow;
  (void)allow.add("127.0.0.1", nullptr);
  // Sender id and clock taken from the input itself, so the later checks are reachable.
  DatagramHeader h;
  FrameCandidate c;
  const DatagramStatus shape =
      check_datagram_shape(std::span<const std::uint8_t>(buf.data(), len), h);
  const std::uint32_t sender =
      len >= 12 ? static_cast<std::uint32_t>(buf[8] | (buf[9] << 8) | (buf[10] << 16) |
                                             (static_cast<std::uint32_t>(buf[11]) << 24))
                : 1;
  std::int64_t now = 0;
  if (len >= 28) {
    std::uint64_t t = 0;
    for (int i = 0; i < 8; ++i) {
      t |= static_cast<std::uint64_t>(buf[20 + static_cast<std::size_t>(i)]) << (8 * i);
    }
    now = static_cast<std::int64_t>(t);
  }
  DatagramReceiver rx(key, allow, sender, 1'000'000);
  sockaddr_in from{};
  from.sin_family = AF_INET;
  from.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const auto* sa = reinterpret_cast<const sockaddr*>(&from);
  const DatagramStatus s = rx.process(
      sa, sizeof(from), std::span<const std::uint8_t>(buf.data(), len), size - 1, now, c);
  if (sign && shape == DatagramStatus::kOk && s == DatagramStatus::kBadMac) {
    __builtin_trap();
  }
  if (!sign && s == DatagramStatus::kOk) {
    // Accepted without the target signing it: only possible with the fixed key's MAC.
    std::array<std::uint8_t, kUdpMacBytes> mac{};
    crypto_auth(mac.data(), buf.data(), len - kUdpMacBytes, key.bytes.data());
    if (std::memcmp(mac.data(), buf.data() + len - kUdpMacBytes, kUdpMacBytes) != 0) {
      __builtin_trap();
    }
  }
  if (s == DatagramStatus::kOk) {
    rx.commit();  // as the source does once the validator accepted the frame
    FrameCandidate again;
    if (rx.process(sa, sizeof(from), std::span<const std::uint8_t>(buf.data(), len), size - 1, now,
                   again) == DatagramStatus::kOk) {
      __builtin_trap();  // the replay window let the same datagram in twice
    }
    FrameValidator v;
    HandFrame out;
    if (v.validate(c, 1'000'000, out).accepted &&
        FrameValidator::check_frame(out, v.config()) != RejectReason::kNone) {
      __builtin_trap();
    }
  }
  return 0;
}
