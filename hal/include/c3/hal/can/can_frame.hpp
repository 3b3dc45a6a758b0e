// CAN frames as the HAL passes them around, and their candump text form.
//
// CanFrame is plain data with the layout of Linux's struct canfd_frame payload (72 bytes):
// one type for classic CAN and CAN FD, so that the transports, the virtual bus and the log
// have a single element type (docs/adr/0020-can-frame-and-transport-seam.md). The id field
// holds the bare identifier; format and error information are in `flags`, never in the id.
//
// Units: timestamps in ns, in the clock of the transport that produced them (the caller's
// clock: CLOCK_MONOTONIC for SocketCAN, simulated time for the virtual bus).
// RT safety: everything here is allocation-free and noexcept; formatting writes into a
// caller buffer.
// Errors: parse functions return a status; malformed text changes nothing.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace c3::hal {

inline constexpr std::size_t kCanMaxData = 8;     // classic CAN payload
inline constexpr std::size_t kCanFdMaxData = 64;  // CAN FD payload
inline constexpr std::uint32_t kCanSffMask = 0x7FFU;
inline constexpr std::uint32_t kCanEffMask = 0x1FFFFFFFU;

enum CanFrameFlag : std::uint8_t {
  kCanFlagFd = 1U << 0,        // CAN FD frame (FDF)
  kCanFlagBrs = 1U << 1,       // CAN FD bit-rate switch for the data phase
  kCanFlagEsi = 1U << 2,       // CAN FD error state indicator (receive only)
  kCanFlagRtr = 1U << 3,       // classic remote request (CANopen does not use it)
  kCanFlagExtended = 1U << 4,  // 29-bit identifier
  kCanFlagError = 1U << 5,     // controller error frame: id holds CAN_ERR_* class bits
};

struct CanFrame {
  std::uint32_t id = 0;    // identifier (11 or 29 bit), or error class bits (kCanFlagError)
  std::uint8_t len = 0;    // payload bytes: 0..8 classic, 0..64 FD (DLC-quantised)
  std::uint8_t flags = 0;  // CanFrameFlag bits
  std::uint8_t reserved0 = 0;
  std::uint8_t reserved1 = 0;
  std::array<std::uint8_t, kCanFdMaxData> data{};

  [[nodiscard]] constexpr bool is_fd() const noexcept { return (flags & kCanFlagFd) != 0; }
  [[nodiscard]] constexpr bool is_error() const noexcept { return (flags & kCanFlagError) != 0; }
  [[nodiscard]] constexpr bool is_extended() const noexcept {
    return (flags & kCanFlagExtended) != 0;
  }
  [[nodiscard]] constexpr bool is_rtr() const noexcept { return (flags & kCanFlagRtr) != 0; }
};
static_assert(std::is_trivially_copyable_v<CanFrame> && std::is_standard_layout_v<CanFrame>);
static_assert(sizeof(CanFrame) == 72);

// A received frame with the time the transport saw it.
struct CanRxFrame {
  CanFrame frame{};
  std::int64_t timestamp_ns = 0;
};
static_assert(std::is_trivially_copyable_v<CanRxFrame>);

// True for a frame a transport may carry: id within 11/29 bits, length valid for its
// format (classic 0..8; FD one of 0..8, 12, 16, 20, 24, 32, 48, 64), no RTR on FD.
[[nodiscard]] bool is_valid(const CanFrame& f) noexcept;

// Smallest CAN FD payload length >= n (n <= 64), e.g. 9 -> 12. Classic lengths are exact.
[[nodiscard]] std::uint8_t can_fd_round_len(std::size_t n) noexcept;

// Byte helpers (CANopen is little-endian).
constexpr void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFFU);
  p[1] = static_cast<std::uint8_t>(v >> 8U);
}
constexpr void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (unsigned i = 0; i < 4; ++i) {
    p[i] = static_cast<std::uint8_t>((v >> (8U * i)) & 0xFFU);
  }
}
constexpr std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8U));
}
constexpr std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8U) |
         (static_cast<std::uint32_t>(p[2]) << 16U) | (static_cast<std::uint32_t>(p[3]) << 24U);
}

// --- Controller error frames (Linux CAN_ERR_* in <linux/can/error.h>) ---------------------
struct CanErrorInfo {
  bool bus_off = false;           // CAN_ERR_BUSOFF
  bool restarted = false;         // CAN_ERR_RESTARTED (after bus-off)
  bool error_passive = false;     // CAN_ERR_CRTL rx/tx passive
  bool error_warning = false;     // CAN_ERR_CRTL rx/tx warning
  bool back_to_active = false;    // CAN_ERR_CRTL_ACTIVE
  bool rx_overflow = false;       // CAN_ERR_CRTL_RX_OVERFLOW (controller lost frames)
  bool tx_overflow = false;       // CAN_ERR_CRTL_TX_OVERFLOW
  bool no_ack = false;            // CAN_ERR_ACK
  bool tx_timeout = false;        // CAN_ERR_TX_TIMEOUT
  bool protocol = false;          // CAN_ERR_PROT (bit, form, stuff errors)
  bool transceiver = false;       // CAN_ERR_TRX (wiring)
  bool bus_error = false;         // CAN_ERR_BUSERROR
  bool lost_arbitration = false;  // CAN_ERR_LOSTARB (normal on a busy bus, not a fault)
};

// Decodes an error frame (is_error()); an ordinary frame gives all false.
[[nodiscard]] CanErrorInfo decode_error_frame(const CanFrame& f) noexcept;

// Builds an error frame as the kernel would deliver it (class bits and controller byte
// data[1]); used by the virtual bus.
[[nodiscard]] CanFrame make_error_frame(std::uint32_t class_bits,
                                        std::uint8_t controller_bits = 0) noexcept;

// --- candump -L text form: "(1436509052.249713) can0 123#11223344" -----------------------
// Classic "123#1122", extended "12345678#..", remote "123#R", FD "123##<flags>1122",
// error frames "20000040#0000000000000000" (the id with CAN_ERR_FLAG), as can-utils writes
// and canplayer reads them.

inline constexpr std::size_t kCandumpLineMax = 16 + 2 + 16 + 1 + 8 + 3 + 2 * kCanFdMaxData + 2;

// Writes one line without the newline into buf; returns the length written (0 if the
// buffer is too small). realtime_ns is the absolute time printed as sec.usec.
std::size_t format_candump(char* buf, std::size_t size, std::int64_t realtime_ns, const char* iface,
                           const CanFrame& f) noexcept;

enum class [[nodiscard]] CandumpStatus : std::uint8_t{
    kOk = 0,
    kBadTimestamp,  // missing or malformed "(sec.usec)"
    kBadInterface,  // missing interface name or longer than 15 characters
    kBadId,         // malformed or out-of-range identifier
    kBadData,       // odd number of hex digits, non-hex, or too long for the format
};
const char* to_string(CandumpStatus s) noexcept;

struct CandumpRecord {
  std::int64_t realtime_ns = 0;
  std::array<char, 16> iface{};
  CanFrame frame{};
};

// Parses one line as written by format_candump() / candump -L (trailing newline allowed).
CandumpStatus parse_candump(const char* line, std::size_t len, CandumpRecord& out) noexcept;

}  // namespace c3::hal
