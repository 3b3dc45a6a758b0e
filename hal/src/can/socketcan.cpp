#include "c3/hal/can/socketcan.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

namespace c3::hal {

namespace {

std::int64_t to_ns(const timespec& ts) noexcept {
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

CanStatus status_from_errno(int err) noexcept {
  switch (err) {
    case EAFNOSUPPORT:
    case EPROTONOSUPPORT:
    case ENOPROTOOPT: return CanStatus::kUnsupported;
    case ENODEV:
    case ENXIO: return CanStatus::kNoDevice;
    case EPERM:
    case EACCES: return CanStatus::kPermission;
    case ENOBUFS:
    case EAGAIN: return CanStatus::kTxFull;
    case ENETDOWN: return CanStatus::kBusOff;
    case EINVAL:
    case EMSGSIZE: return CanStatus::kInvalidArgument;
    default: return CanStatus::kIoError;
  }
}

void to_kernel(const CanFrame& f, canfd_frame& k) noexcept {
  std::memset(&k, 0, sizeof(k));
  k.can_id = f.id;
  if (f.is_extended()) {
    k.can_id = (f.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
  }
  if (f.is_rtr()) {
    k.can_id |= CAN_RTR_FLAG;
  }
  k.len = f.len;
  if (f.is_fd()) {
    k.flags = static_cast<__u8>(CANFD_FDF | ((f.flags & kCanFlagBrs) != 0 ? CANFD_BRS : 0U));
  }
  std::memcpy(k.data, f.data.data(), std::min<std::size_t>(f.len, CANFD_MAX_DLEN));
}

void from_kernel(const canfd_frame& k, bool fd, CanFrame& f) noexcept {
  f = CanFrame{};
  if ((k.can_id & CAN_ERR_FLAG) != 0) {
    f.flags = kCanFlagError;
    f.id = k.can_id & CAN_ERR_MASK;
  } else if ((k.can_id & CAN_EFF_FLAG) != 0) {
    f.flags = kCanFlagExtended;
    f.id = k.can_id & CAN_EFF_MASK;
  } else {
    f.id = k.can_id & CAN_SFF_MASK;
  }
  if ((k.can_id & CAN_RTR_FLAG) != 0 && !f.is_error()) {
    f.flags |= kCanFlagRtr;
  }
  const std::size_t max = fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN;
  f.len = static_cast<std::uint8_t>(std::min<std::size_t>(k.len, max));
  if (fd) {
    f.flags |= kCanFlagFd;
    if ((k.flags & CANFD_BRS) != 0) {
      f.flags |= kCanFlagBrs;
    }
    if ((k.flags & CANFD_ESI) != 0) {
      f.flags |= kCanFlagEsi;
    }
  }
  std::memcpy(f.data.data(), k.data, f.len);
}

}  // namespace

std::int64_t monotonic_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return to_ns(ts);
}

std::int64_t realtime_minus_monotonic_ns() noexcept {
  timespec m1{};
  timespec r{};
  timespec m2{};
  clock_gettime(CLOCK_MONOTONIC, &m1);
  clock_gettime(CLOCK_REALTIME, &r);
  clock_gettime(CLOCK_MONOTONIC, &m2);
  return to_ns(r) - (to_ns(m1) + to_ns(m2)) / 2;
}

void SocketCanChannel::fail(CanStatus s, const char* what, int err) {
  status_ = s;
  error_ = iface_ + ": " + what + ": " + std::strerror(err);
  if (s == CanStatus::kUnsupported) {
    error_ += " (this kernel has no SocketCAN: modprobe can can-raw)";
  } else if (s == CanStatus::kNoDevice) {
    error_ += " (no such CAN interface: ip link show type can)";
  }
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

// The receive filters: exact 11-bit ids (none: every frame) and the error classes.
bool SocketCanChannel::set_filters() {
  if (!options_.ids.empty()) {
    std::vector<can_filter> filters;
    for (const std::uint32_t id : options_.ids) {
      // Exact 11-bit data frames: the mask also covers the EFF and RTR flag bits.
      filters.push_back(can_filter{id & CAN_SFF_MASK, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG});
    }
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                     static_cast<socklen_t>(filters.size() * sizeof(can_filter))) < 0) {
      fail(status_from_errno(errno), "setsockopt(CAN_RAW_FILTER)", errno);
      return false;
    }
  }
  const can_err_mask_t err_mask =
      options_.receive_errors
          ? (CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_TRX | CAN_ERR_ACK |
             CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED)
          : 0U;
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) < 0) {
    fail(status_from_errno(errno), "setsockopt(CAN_RAW_ERR_FILTER)", errno);
    return false;
  }
  return true;
}

// CAN FD frames, receive timestamps, drop counts, and the buffer sizes if configured.
bool SocketCanChannel::set_socket_options() {
  if (options_.fd) {
    const int on = 1;
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof(on)) < 0) {
      fail(status_from_errno(errno), "setsockopt(CAN_RAW_FD_FRAMES)", errno);
      return false;
    }
    fd_frames_ = true;
  }
  const int on = 1;
  if (::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on)) < 0) {
    fail(status_from_errno(errno), "setsockopt(SO_TIMESTAMPNS)", errno);
    return false;
  }
  if (::setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on)) < 0) {
    fail(status_from_errno(errno), "setsockopt(SO_RXQ_OVFL)", errno);
    return false;
  }
  if (options_.rx_buffer_bytes > 0 &&
      ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &options_.rx_buffer_bytes,
                   sizeof(options_.rx_buffer_bytes)) < 0) {
    fail(status_from_errno(errno), "setsockopt(SO_RCVBUF)", errno);
    return false;
  }
  if (options_.tx_buffer_bytes > 0 &&
      ::setsockopt(fd_, SOL_SOCKET, SO_SNDBUF, &options_.tx_buffer_bytes,
                   sizeof(options_.tx_buffer_bytes)) < 0) {
    fail(status_from_errno(errno), "setsockopt(SO_SNDBUF)", errno);
    return false;
  }
  return true;
}

// recvmmsg/sendmmsg headers point at the fixed frame buffers once, so the RT path only
// fills frames.
void SocketCanChannel::link_message_buffers() noexcept {
  for (std::size_t i = 0; i < rx_msgs_.size(); ++i) {
    rx_iov_[i].iov_base = &rx_frames_[i];
    rx_msgs_[i].msg_hdr.msg_iov = &rx_iov_[i];
    rx_msgs_[i].msg_hdr.msg_iovlen = 1;
  }
  for (std::size_t i = 0; i < tx_msgs_.size(); ++i) {
    tx_iov_[i].iov_base = &tx_frames_[i];
    tx_msgs_[i].msg_hdr.msg_iov = &tx_iov_[i];
    tx_msgs_[i].msg_hdr.msg_iovlen = 1;
  }
}

SocketCanChannel::SocketCanChannel(const std::string& iface, const ChannelOptions& options)
    : iface_(iface), options_(options) {
  if (iface.empty() || iface.size() >= IFNAMSIZ) {
    status_ = CanStatus::kInvalidArgument;
    error_ =
        "interface name '" + iface + "' must be 1.." + std::to_string(IFNAMSIZ - 1) + " characters";
    return;
  }
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) {
    fail(status_from_errno(errno), "socket(PF_CAN, SOCK_RAW, CAN_RAW)", errno);
    return;
  }
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, iface.c_str(), iface.size() + 1);
  if (::ioctl(fd_, SIOCGIFINDEX, &ifr) < 0) {
    const int e = errno;
    fail(e == ENODEV ? CanStatus::kNoDevice : status_from_errno(e), "ioctl(SIOCGIFINDEX)", e);
    return;
  }
  if (!set_filters() || !set_socket_options()) {
    return;
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) < 0) {
    fail(status_from_errno(errno), "bind", errno);
    return;
  }
  link_message_buffers();
  status_ = CanStatus::kOk;
}

SocketCanChannel::~SocketCanChannel() {
  if (fd_ >= 0) {
    ::close(fd_);
  }
}

CanIoResult SocketCanChannel::send(const CanFrame* frames, std::size_t n) noexcept {
  CanIoResult r;
  if (fd_ < 0) {
    r.status = CanStatus::kNotOpen;
    return r;
  }
  while (r.count < n) {
    const std::size_t k = std::min(n - r.count, tx_msgs_.size());
    for (std::size_t i = 0; i < k; ++i) {
      const CanFrame& f = frames[r.count + i];
      if (!is_valid(f) || f.is_error() || (f.is_fd() && !fd_frames_)) {
        r.status = CanStatus::kInvalidArgument;
        return r;
      }
      to_kernel(f, tx_frames_[i]);
      tx_iov_[i].iov_len = f.is_fd() ? CANFD_MTU : CAN_MTU;
    }
    const int sent = ::sendmmsg(fd_, tx_msgs_.data(), static_cast<unsigned>(k), MSG_DONTWAIT);
    if (sent < 0) {
      r.status = status_from_errno(errno);
      return r;
    }
    r.count += static_cast<std::size_t>(sent);
    if (static_cast<std::size_t>(sent) < k) {
      // The next message failed; sending it alone reports why (ENOBUFS, ENETDOWN, ...).
      const ssize_t one =
          ::sendmsg(fd_, &tx_msgs_[static_cast<std::size_t>(sent)].msg_hdr, MSG_DONTWAIT);
      if (one < 0) {
        r.status = status_from_errno(errno);
        return r;
      }
      ++r.count;
    }
  }
  return r;
}

CanIoResult SocketCanChannel::receive(CanRxFrame* out, std::size_t max) noexcept {
  CanIoResult r;
  if (fd_ < 0) {
    r.status = CanStatus::kNotOpen;
    return r;
  }
  const std::size_t k = std::min(max, rx_msgs_.size());
  if (k == 0) {
    return r;
  }
  for (std::size_t i = 0; i < k; ++i) {
    rx_iov_[i].iov_len = sizeof(canfd_frame);
    rx_msgs_[i].msg_hdr.msg_control = rx_control_[i].data();
    rx_msgs_[i].msg_hdr.msg_controllen = rx_control_[i].size();
    rx_msgs_[i].msg_hdr.msg_flags = 0;
    rx_msgs_[i].msg_len = 0;
  }
  const int got = ::recvmmsg(fd_, rx_msgs_.data(), static_cast<unsigned>(k), MSG_DONTWAIT, nullptr);
  if (got < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK) {
      return r;
    }
    r.status = status_from_errno(errno);
    return r;
  }
  const std::int64_t offset = realtime_minus_monotonic_ns();
  for (int i = 0; i < got; ++i) {
    mmsghdr& m = rx_msgs_[static_cast<std::size_t>(i)];
    std::int64_t ts = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&m.msg_hdr); c != nullptr; c = CMSG_NXTHDR(&m.msg_hdr, c)) {
      if (c->cmsg_level != SOL_SOCKET) {
        continue;
      }
      if (c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec t{};
        std::memcpy(&t, CMSG_DATA(c), sizeof(t));
        ts = to_ns(t) - offset;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t drops = 0;
        std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
        rx_dropped_ += static_cast<std::uint32_t>(drops - last_ovfl_);  // wraps at 2^32
        last_ovfl_ = drops;
      }
    }
    const bool is_fd = m.msg_len == CANFD_MTU;
    if (!is_fd && m.msg_len != CAN_MTU) {
      continue;  // not a CAN frame; nothing the master could use
    }
    CanRxFrame& o = out[r.count++];
    from_kernel(rx_frames_[static_cast<std::size_t>(i)], is_fd, o.frame);
    o.timestamp_ns = ts != 0 ? ts : monotonic_now_ns();
  }
  return r;
}

void SocketCanChannel::wait_readable(std::int64_t timeout_ns) noexcept {
  if (fd_ < 0) {
    return;
  }
  pollfd p{fd_, POLLIN, 0};
  const auto ms =
      static_cast<int>(std::clamp<std::int64_t>((timeout_ns + 999'999) / 1'000'000, 0, 60'000));
  // A wake-up is a hint, not a result: a timeout, EINTR or a poll error all lead the caller
  // to its next receive(), which reports any real socket error as a status.
  (void)::poll(&p, 1, ms);
}

SocketCanTransport::SocketCanTransport(std::vector<std::string> interfaces)
    : interfaces_(std::move(interfaces)) {}

CanStatus SocketCanTransport::open_channel(std::size_t bus, const ChannelOptions& options,
                                           std::unique_ptr<CanChannel>& out) {
  if (bus >= interfaces_.size()) {
    error_ = "bus " + std::to_string(bus) + ": no interface configured";
    return CanStatus::kNoDevice;
  }
  auto ch = std::make_unique<SocketCanChannel>(interfaces_[bus], options);
  if (ch->status() != CanStatus::kOk) {
    error_ = ch->error_text();
    return ch->status();
  }
  out = std::move(ch);
  return CanStatus::kOk;
}

std::int64_t SocketCanTransport::now_ns() {
  return monotonic_now_ns();
}

void SocketCanTransport::wait_until(std::int64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

std::int64_t SocketCanTransport::realtime_offset_ns() {
  return realtime_minus_monotonic_ns();
}

}  // namespace c3::hal
