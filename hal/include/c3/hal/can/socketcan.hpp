// SocketCAN transport: CAN_RAW sockets on Linux CAN interfaces (can0, vcan0, ...).
//
// Each channel is one raw socket, opened non-blocking, with
//  - exact-id CAN_RAW_FILTER entries (ChannelOptions::ids), or none to receive everything;
//  - CAN_RAW_ERR_FILTER for bus-off, restarted, controller (passive, warning, overflow),
//    protocol, transceiver, ACK and TX-timeout errors when receive_errors is set;
//  - CAN_RAW_FD_FRAMES when fd is set;
//  - SO_TIMESTAMPNS receive timestamps (kernel CLOCK_REALTIME, converted to
//    CLOCK_MONOTONIC with an offset sampled at each receive call);
//  - SO_RXQ_OVFL: the kernel's count of frames dropped because the socket's receive
//    queue was full, read from every received message's control data.
// send() batches with sendmmsg(), receive() with recvmmsg(); both are MSG_DONTWAIT and use
// buffers preallocated in the channel. ENOBUFS/EAGAIN map to kTxFull, ENETDOWN to kBusOff.
//
// On a kernel without AF_CAN (such as this build machine) open_channel() fails with
// kUnsupported and error_text() "socket(PF_CAN, SOCK_RAW, CAN_RAW): Address family not
// supported by protocol (this kernel has no SocketCAN: modprobe can can-raw)".
//
// RT safety: as CanChannel. Construction and open_channel() are non-RT.
// Threading: one thread per channel for send/receive (the RT task); open/close elsewhere
// while no RT call is in progress.
#pragma once

#include <linux/can.h>
#include <sys/socket.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "c3/core/config.hpp"
#include "c3/hal/can/can_channel.hpp"
#include "c3/hal/sizes.hpp"

namespace c3::hal {

class SocketCanChannel final : public CanChannel {
 public:
  // Non-RT. Opens the socket on iface. On failure, status() says why and error_text() has
  // the failing call and errno text.
  SocketCanChannel(const std::string& iface, const ChannelOptions& options);
  ~SocketCanChannel() override;

  [[nodiscard]] CanStatus status() const noexcept { return status_; }
  [[nodiscard]] const std::string& error_text() const noexcept { return error_; }
  [[nodiscard]] int fd() const noexcept { return fd_; }

  CanIoResult send(const CanFrame* frames, std::size_t n) noexcept override;
  CanIoResult receive(CanRxFrame* out, std::size_t max) noexcept override;
  [[nodiscard]] std::uint64_t rx_dropped() const noexcept override { return rx_dropped_; }
  void wait_readable(std::int64_t timeout_ns) noexcept override;
  [[nodiscard]] const char* name() const noexcept override { return iface_.c_str(); }

 private:
  // Room for SCM_TIMESTAMPNS (struct timespec) and SO_RXQ_OVFL (u32) control messages.
  static constexpr std::size_t kControlBytes = 64;

  void fail(CanStatus s, const char* what, int err);
  // Constructor stages: false after fail() set the status.
  bool set_filters();
  bool set_socket_options();
  void link_message_buffers() noexcept;

  std::string iface_;
  ChannelOptions options_;
  int fd_ = -1;
  CanStatus status_ = CanStatus::kNotOpen;
  std::string error_;
  bool fd_frames_ = false;
  std::uint32_t last_ovfl_ = 0;  // the kernel's counter wraps at 2^32
  std::uint64_t rx_dropped_ = 0;

  // Preallocated batch buffers (the RT path never allocates).
  std::array<canfd_frame, hal::kCanRxBatch> rx_frames_{};
  std::array<iovec, hal::kCanRxBatch> rx_iov_{};
  std::array<mmsghdr, hal::kCanRxBatch> rx_msgs_{};
  std::array<std::array<unsigned char, kControlBytes>, hal::kCanRxBatch> rx_control_{};
  std::array<canfd_frame, hal::kCanTxBatch> tx_frames_{};
  std::array<iovec, hal::kCanTxBatch> tx_iov_{};
  std::array<mmsghdr, hal::kCanTxBatch> tx_msgs_{};
};

class SocketCanTransport final : public CanTransport {
 public:
  // interfaces[i] is bus i ("can0", "vcan0", ...).
  explicit SocketCanTransport(std::vector<std::string> interfaces);

  CanStatus open_channel(std::size_t bus, const ChannelOptions& options,
                         std::unique_ptr<CanChannel>& out) override;
  std::int64_t now_ns() override;  // CLOCK_MONOTONIC
  void wait_until(std::int64_t t_ns) override;
  std::int64_t realtime_offset_ns() override;
  [[nodiscard]] const char* error_text() const noexcept override { return error_.c_str(); }

 private:
  std::vector<std::string> interfaces_;
  std::string error_;
};

// CLOCK_MONOTONIC in ns (vDSO: RT-safe).
std::int64_t monotonic_now_ns() noexcept;
// CLOCK_REALTIME - CLOCK_MONOTONIC in ns, sampled now (RT-safe).
std::int64_t realtime_minus_monotonic_ns() noexcept;

}  // namespace c3::hal
