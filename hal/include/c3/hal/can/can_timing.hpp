// Length of CAN frames on the wire, for the bus-load calculator and the virtual bus.
//
// Classic CAN, 11-bit id, n data bytes: 47 + 8n bits, plus up to floor((33 + 8n) / 4)
// stuff bits (29-bit id: 67 + 8n, plus floor((53 + 8n) / 4)). This counts the 3-bit
// interframe space, as the usual bus-load arithmetic does.
// CAN FD (ISO 11898-1:2015) is split into the bits sent at the nominal (arbitration) rate
// and, with BRS, the bits sent at the data rate:
//   nominal: SOF, id, RRS, IDE, FDF, res, BRS (17 for 11-bit ids, 36 for 29-bit ids) and
//            CRC delimiter, ACK, ACK delimiter, EOF, IFS (13), plus dynamic stuff bits
//            of the arbitration field (worst case floor((k - 1) / 4));
//   data:    ESI, DLC (5), 8n data bits, stuff count (4), CRC (17 up to 16 bytes, else
//            21), the fixed stuff bits of the CRC field (always present), plus dynamic
//            stuff bits of ESI..data (worst case floor((5 + 8n - 1) / 4)).
// The split of the stuff bits at the bit-rate switch is an approximation (a stuff run can
// straddle it); it errs on the long side by at most one bit.
//
// RT safety: pure functions, constexpr-able, no allocation.
#pragma once

#include <cstddef>
#include <cstdint>

#include "c3/hal/can/can_frame.hpp"

namespace c3::hal {

struct CanFrameBits {
  std::uint32_t nominal_bits = 0;  // bits at the nominal (arbitration) bit rate
  std::uint32_t data_bits = 0;     // bits at the data bit rate (CAN FD with BRS), else 0
};

enum class Stuffing : std::uint8_t {
  kNone = 0,   // no dynamic stuff bits (best case; FD fixed stuff bits still count)
  kWorstCase,  // the maximum number of stuff bits for this length
};

// Bits of one frame with `len` payload bytes.
constexpr CanFrameBits can_frame_bits(std::size_t len, bool fd, bool brs, bool extended,
                                      Stuffing stuffing) noexcept {
  const auto n = static_cast<std::uint32_t>(len);
  const bool worst = stuffing == Stuffing::kWorstCase;
  CanFrameBits b;
  if (!fd) {
    const std::uint32_t base = (extended ? 67U : 47U) + 8U * n;
    const std::uint32_t stuff = worst ? ((extended ? 53U : 33U) + 8U * n) / 4U : 0U;
    b.nominal_bits = base + stuff;
    return b;
  }
  const std::uint32_t arb = extended ? 36U : 17U;
  const std::uint32_t arb_stuff = worst ? (arb - 1U) / 4U : 0U;
  const std::uint32_t tail = 13U;
  const std::uint32_t crc = n <= 16U ? 17U : 21U;
  const std::uint32_t fixed_stuff = 1U + (4U + crc) / 4U;
  const std::uint32_t data = 5U + 8U * n + 4U + crc + fixed_stuff;
  const std::uint32_t data_stuff = worst ? (5U + 8U * n - 1U) / 4U : 0U;
  if (brs) {
    b.nominal_bits = arb + arb_stuff + tail;
    b.data_bits = data + data_stuff;
  } else {
    b.nominal_bits = arb + arb_stuff + tail + data + data_stuff;
  }
  return b;
}

// Time on the wire in ns; data_bitrate is used only for data_bits (0: nominal rate).
constexpr std::int64_t can_frame_time_ns(CanFrameBits b, std::uint32_t bitrate,
                                         std::uint32_t data_bitrate) noexcept {
  if (bitrate == 0) {
    return 0;
  }
  const std::uint32_t dr = data_bitrate == 0 ? bitrate : data_bitrate;
  // ceil so that a frame never takes zero time
  const auto ns = [](std::uint32_t bits, std::uint32_t rate) {
    return (static_cast<std::int64_t>(bits) * 1'000'000'000 + rate - 1) / rate;
  };
  return ns(b.nominal_bits, bitrate) + (b.data_bits == 0 ? 0 : ns(b.data_bits, dr));
}

constexpr CanFrameBits can_frame_bits(const CanFrame& f, Stuffing stuffing) noexcept {
  return can_frame_bits(f.len, f.is_fd(), (f.flags & kCanFlagBrs) != 0, f.is_extended(), stuffing);
}

}  // namespace c3::hal
