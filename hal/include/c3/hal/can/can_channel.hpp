// The CAN transport seam: a CanChannel is one endpoint on one CAN bus (a raw socket on a
// SocketCAN interface, or a port on the in-process virtual bus); a CanTransport opens
// channels by bus index and provides the non-RT clock the boot sequence runs on.
//
// Implementations: SocketCanTransport (socketcan.hpp), VirtualCanWorld (virtual_can.hpp).
//
// RT safety: send(), receive() and rx_dropped() are RT-safe: non-blocking, no allocation,
// no locks. wait_readable() and the transport's functions are non-RT (they may block or
// allocate).
// Units: ns. Timestamps are in the transport's clock (CLOCK_MONOTONIC for SocketCAN, the
// simulated clock for the virtual bus): the clock the caller passes to the ServoBus.
// Errors: CanStatus; a failed send stops at the first frame not queued.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "c3/core/fixed_vector.hpp"
#include "c3/hal/can/can_frame.hpp"

namespace c3::hal {

enum class [[nodiscard]] CanStatus : std::uint8_t{
    kOk = 0,
    kUnsupported,      // the kernel has no AF_CAN / CAN_RAW (EAFNOSUPPORT, EPROTONOSUPPORT)
    kNoDevice,         // no such interface (ENODEV) or bus index out of range
    kPermission,       // EPERM / EACCES
    kInvalidArgument,  // bad options or an invalid frame
    kTxFull,           // transmit queue full (ENOBUFS / EAGAIN): frame not queued
    kBusOff,           // controller bus-off or interface down (ENETDOWN): not queued
    kIoError,          // any other socket error
    kNotOpen,          // channel not open
};
const char* to_string(CanStatus s) noexcept;

struct CanIoResult {
  std::size_t count = 0;  // frames sent / received
  CanStatus status = CanStatus::kOk;
};

inline constexpr std::size_t kMaxChannelFilters = 64;

// What a channel receives. Exact identifiers only (11-bit data frames), as the cyclic path
// wants precisely its TPDO, EMCY and heartbeat ids and nothing else.
struct ChannelOptions {
  c3::FixedVector<std::uint32_t, kMaxChannelFilters> ids;  // empty: receive every frame
  bool receive_errors = false;  // deliver controller error frames (bus-off, passive, ...)
  bool fd = false;              // allow CAN FD frames (CAN_RAW_FD_FRAMES)
  int rx_buffer_bytes = 0;      // SO_RCVBUF; 0 keeps the kernel default (~555 frames)
  int tx_buffer_bytes = 0;      // SO_SNDBUF; 0 keeps the kernel default
};

class CanChannel {
 public:
  CanChannel() = default;
  CanChannel(const CanChannel&) = delete;
  CanChannel& operator=(const CanChannel&) = delete;
  virtual ~CanChannel() = default;

  // RT-safe, non-blocking. Queues frames[0..n) in order and returns how many were queued;
  // status says why it stopped early (kTxFull, kBusOff, kInvalidArgument, kIoError).
  virtual CanIoResult send(const CanFrame* frames, std::size_t n) noexcept = 0;

  // RT-safe, non-blocking. Moves up to max received frames (oldest first) into out;
  // count 0 with kOk means nothing was waiting.
  virtual CanIoResult receive(CanRxFrame* out, std::size_t max) noexcept = 0;

  // RT-safe. Frames the receive queue dropped since the channel was opened (SO_RXQ_OVFL on
  // SocketCAN, the port queue on the virtual bus). Monotonic.
  [[nodiscard]] virtual std::uint64_t rx_dropped() const noexcept = 0;

  // Non-RT. Waits until a frame may be readable or timeout_ns elapsed (may return early).
  virtual void wait_readable(std::int64_t timeout_ns) noexcept = 0;

  // Interface name for logs ("can0", "vbus0").
  [[nodiscard]] virtual const char* name() const noexcept = 0;
};

// Opens channels on numbered buses and provides the boot sequence's clock.
class CanTransport {
 public:
  CanTransport() = default;
  CanTransport(const CanTransport&) = delete;
  CanTransport& operator=(const CanTransport&) = delete;
  virtual ~CanTransport() = default;

  // Non-RT. Opens a new channel on bus `bus`. On failure returns the status and leaves out
  // empty; error_text() then says what failed (e.g. "socket(PF_CAN): Address family not
  // supported by protocol").
  virtual CanStatus open_channel(std::size_t bus, const ChannelOptions& options,
                                 std::unique_ptr<CanChannel>& out) = 0;

  // Non-RT. The transport's clock (ns); the cyclic caller must use the same clock.
  virtual std::int64_t now_ns() = 0;

  // Non-RT. Returns when now_ns() >= t_ns (sleeps on SocketCAN, advances the simulated
  // world on the virtual bus).
  virtual void wait_until(std::int64_t t_ns) = 0;

  // Offset from now_ns() to wall-clock time (CLOCK_REALTIME - now_ns()), for log stamps.
  virtual std::int64_t realtime_offset_ns() = 0;

  // Text of the last open_channel() failure (static or owned by the transport).
  [[nodiscard]] virtual const char* error_text() const noexcept = 0;
};

}  // namespace c3::hal
