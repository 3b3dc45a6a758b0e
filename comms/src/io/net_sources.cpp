#include "c3/comms/net_sources.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <thread>

#include "c3/kin/robot.hpp"

namespace c3::comms {

// --- UDP --------------------------------------------------------------------------------

ConfigError UdpReceiverConfig::validate() const {
  in6_addr a6{};
  in_addr a4{};
  if (inet_pton(AF_INET, bind_address.c_str(), &a4) != 1 &&
      inet_pton(AF_INET6, bind_address.c_str(), &a6) != 1) {
    return ConfigError::bad(params::key(kUdpParams, "input.udp.bind_address"),
                            "\"" + bind_address + "\" is not a numeric IPv4/IPv6 address");
  }
  constexpr std::string_view kAllow = params::key(kUdpParams, "input.udp.allow");
  if (allow.empty()) {
    return ConfigError::bad(kAllow, "must list at least one address (nobody could send)");
  }
  AllowList probe;
  std::string err;
  for (const std::string& a : allow) {
    if (!probe.add(a, &err)) {
      return ConfigError::bad(kAllow, err);
    }
  }
  return params::check_ranges(kUdpParams, *this);
}

UdpSource::UdpSource(std::uint16_t port, const UdpReceiverConfig& config,
                     const ValidatorConfig& validation)
    : InputSource("udp:" + std::to_string(port), validation), port_(port), cfg_(config) {}

UdpSource::UdpSource(std::uint16_t port, const UdpKey& key, const UdpReceiverConfig& config,
                     const ValidatorConfig& validation)
    : InputSource("udp:" + std::to_string(port), validation),
      port_(port),
      cfg_(config),
      key_(key) {}

UdpSource::~UdpSource() {
  stop();
  if (fd_ >= 0) {
    ::close(fd_);
  }
}

// The socket, bound to bind_address:port with its options; false with *error set.
bool UdpSource::open_socket(std::string* error) {
  sockaddr_storage ss{};
  socklen_t len = 0;
  int family = AF_INET;
  if (auto* in4 = reinterpret_cast<sockaddr_in*>(&ss);
      inet_pton(AF_INET, cfg_.bind_address.c_str(), &in4->sin_addr) == 1) {
    in4->sin_family = AF_INET;
    in4->sin_port = htons(port_);
    len = sizeof(sockaddr_in);
  } else {
    auto* in6 = reinterpret_cast<sockaddr_in6*>(&ss);
    // Cannot fail: cfg_.validate() above accepted the address as IPv4 or IPv6, and it is
    // not IPv4.
    (void)inet_pton(AF_INET6, cfg_.bind_address.c_str(), &in6->sin6_addr);
    in6->sin6_family = AF_INET6;
    in6->sin6_port = htons(port_);
    len = sizeof(sockaddr_in6);
    family = AF_INET6;
  }
  fd_ = ::socket(family, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    *error = std::string("udp socket: ") + std::strerror(errno);
    return false;
  }
  const auto option_failed = [&](const char* what) {
    *error = std::string("udp setsockopt(") + what + "): " + std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    return false;
  };
  // An IPv6 bind address also hears IPv4 senders (mapped addresses), as the allow list
  // and the docs promise; without it the IPv4 senders would be silently lost.
  if (const int off = 0;
      family == AF_INET6 && setsockopt(fd_, IPPROTO_IPV6, IPV6_V6ONLY, &off, sizeof(off)) != 0) {
    return option_failed("IPV6_V6ONLY");
  }
  // Room for bursts. Best effort, and the result ignored on purpose: the kernel caps the
  // size at net.core.rmem_max without an error, and a smaller buffer only costs datagrams
  // of a burst, never the stream.
  const int rcvbuf = 1 << 20;
  (void)setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
  // A short receive timeout lets the thread notice stop requests and stalls: without it
  // stop() could wait forever for a datagram.
  timeval tv{};
  tv.tv_usec = 20'000;
  if (setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv)) != 0) {
    return option_failed("SO_RCVTIMEO");
  }
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&ss), len) != 0) {
    *error =
        "udp bind " + cfg_.bind_address + ":" + std::to_string(port_) + ": " + std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    return false;
  }
  sockaddr_storage bound{};
  socklen_t blen = sizeof(bound);
  if (getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &blen) == 0) {
    const auto p = bound.ss_family == AF_INET ? reinterpret_cast<sockaddr_in*>(&bound)->sin_port
                                              : reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port;
    bound_port_.store(ntohs(p));
  }
  return true;
}

bool UdpSource::prepare(std::string* error) {
  if (const ConfigError bad = cfg_.validate(); !bad.ok()) {
    *error = bad.message();
    return false;
  }
  if (!key_) {
    if (cfg_.key_file.empty()) {
      *error = "input.udp.key_file: required (a file with the 32-byte pre-shared key)";
      return false;
    }
    UdpKey k;
    if (!load_udp_key(cfg_.key_file, k, error)) {
      *error = "input.udp.key_file: " + *error;
      return false;
    }
    key_ = k;
  }
  if (fd_ >= 0) {  // started again after a stop
    ::close(fd_);
    fd_ = -1;
  }
  AllowList allow;
  for (const std::string& a : cfg_.allow) {
    // Cannot fail: cfg_.validate() above parsed every entry with the same AllowList::add.
    (void)allow.add(a, nullptr);
  }
  receiver_.emplace(*key_, std::move(allow), cfg_.sender_id, cfg_.max_clock_skew_ms * 1000);

  if (!open_socket(error)) {
    return false;
  }
  update([](SourceStatus& s) { ++s.connects; });
  return true;
}

void UdpSource::run(std::stop_token st) {
  set_state(SourceState::kConnecting);
  std::array<std::uint8_t, kUdpMaxDatagramBytes + 1> buf{};
  auto last_ok = std::chrono::steady_clock::now();
  bool stalled = false;
  bool streaming = false;
  while (!st.stop_requested()) {
    sockaddr_storage from{};
    socklen_t from_len = sizeof(from);
    const ssize_t n = ::recvfrom(fd_, buf.data(), buf.size(), MSG_TRUNC,
                                 reinterpret_cast<sockaddr*>(&from), &from_len);
    const auto now = std::chrono::steady_clock::now();
    if (n < 0) {
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
        set_error(std::string("udp recv: ") + std::strerror(errno));
      }
    } else {
      const std::int64_t host_ns = monotonic_now_ns();
      const auto real_len = static_cast<std::size_t>(n);
      const std::size_t have = real_len < buf.size() ? real_len : buf.size();
      FrameCandidate c;
      const DatagramStatus ds = receiver_->process(
          reinterpret_cast<const sockaddr*>(&from), from_len,
          std::span<const std::uint8_t>(buf.data(), have), real_len, unix_now_us(), c);
      update([&](SourceStatus& s) {
        ++s.messages;
        s.datagrams = receiver_->counts();
        s.udp_resyncs = receiver_->resyncs();
      });
      if (ds == DatagramStatus::kReplayed || ds == DatagramStatus::kLate ||
          ds == DatagramStatus::kClockSkew) {
        note_input(host_ns);  // the sender's, authenticated, but refused: see starved
      }
      if (ds == DatagramStatus::kOk) {
        last_ok = now;
        if (stalled || !streaming) {
          stalled = false;
          streaming = true;
          set_state(SourceState::kStreaming);
        }
        if (receiver_->resynced()) {
          stream_reset();  // the sender's sequence restarted: a new stream (ADR 0110)
        }
        if (submit(c, host_ns)) {
          receiver_->commit();  // only a valid frame moves the replay window
        }
      }
    }
    check_starved(monotonic_now_ns(), std::int64_t{cfg_.stall_timeout_ms} * 1'000'000);
    const auto quiet_ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(now - last_ok).count();
    if (streaming && !stalled && quiet_ms > cfg_.stall_timeout_ms) {
      stalled = true;
      update([](SourceStatus& s) {
        ++s.stalls;
        s.state = SourceState::kStalled;
      });
    }
  }
}

// --- shared memory ----------------------------------------------------------------------

ConfigError ShmInputConfig::validate() const {
  return params::check_ranges(kShmParams, *this);
}

ShmSource::ShmSource(std::string name, const ShmInputConfig& config,
                     const ValidatorConfig& validation)
    : InputSource("shm:" + name, validation),
      name_(std::move(name)),
      cfg_(config),
      validation_(validation) {}

ShmSource::~ShmSource() {
  stop();
}

bool ShmSource::prepare(std::string* error) {
  if (const ConfigError bad = cfg_.validate(); !bad.ok()) {
    *error = bad.message();
    return false;
  }
  char obj[208];
  if (!shm_object_name(name_.c_str(), obj, sizeof(obj))) {
    *error = "shm name \"" + name_ + "\": " + to_string(ShmStatus::kBadName);
    return false;
  }
  return true;
}

void ShmSource::run(std::stop_token st) {
  ShmMailboxReader reader(validation_);
  std::uint64_t after = 0;
  auto last_frame = std::chrono::steady_clock::now();
  bool stalled = false;
  while (!st.stop_requested()) {
    if (!reader.is_open()) {
      set_state(SourceState::kConnecting);
      const ShmStatus os = reader.open(name_.c_str());
      if (os != ShmStatus::kOk) {
        set_error("shm " + name_ + ": " + to_string(os));
        set_state(SourceState::kBackoff);
        std::this_thread::sleep_for(std::chrono::milliseconds(cfg_.open_retry_ms));
        continue;
      }
      after = 0;
      stream_reset();
      update([](SourceStatus& s) { ++s.connects; });
      last_frame = std::chrono::steady_clock::now();
      stalled = false;
    }
    HandFrame f;
    const std::uint64_t rejected_before = reader.rejected_frames();
    const WaitStatus ws = reader.wait_next(after, 20'000'000, f);
    const auto now = std::chrono::steady_clock::now();
    if (const std::uint64_t r = reader.rejected_frames() - rejected_before; r != 0) {
      update([&](SourceStatus& s) {
        s.shm_rejected += r;
        s.refused_streak += r;
      });
      note_input(monotonic_now_ns());  // the writer's, refused: see starved (ADR 0110)
    }
    if (ws == WaitStatus::kOk) {
      after = f.sequence;
      last_frame = now;
      if (stalled) {
        stalled = false;
      }
      update([](SourceStatus& s) { ++s.messages; });
      set_state(SourceState::kStreaming);
      FrameCandidate c;
      c.source_timestamp_us = f.source_timestamp_us;
      c.source_frame_id = f.source_frame_id;
      for (std::size_t s = 0; s < kin::kHands; ++s) {
        const HandSample& h = f.hands[s];
        if (!h.present) {
          continue;
        }
        c.hands[c.hand_count++] = candidate_from_sample(h, s);
      }
      // The bridge's receive time is this host's CLOCK_MONOTONIC too, and closer to the
      // tracker than ours.
      submit(c, f.timestamp_ns);
      check_starved(monotonic_now_ns(), std::int64_t{cfg_.stall_timeout_ms} * 1'000'000);
      continue;
    }
    if (ws == WaitStatus::kClosed || ws == WaitStatus::kCorrupt) {
      set_error("shm " + name_ + ": " +
                (ws == WaitStatus::kClosed ? "writer closed or exited" : "region corrupt"));
      update([](SourceStatus& s) { ++s.disconnects; });
      reader.close();
      set_state(SourceState::kBackoff);
      continue;
    }
    check_starved(monotonic_now_ns(), std::int64_t{cfg_.stall_timeout_ms} * 1'000'000);
    const auto quiet_ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(now - last_frame).count();
    if (!stalled && quiet_ms > cfg_.stall_timeout_ms) {
      stalled = true;
      update([](SourceStatus& s) {
        ++s.stalls;
        s.state = SourceState::kStalled;
      });
    }
  }
}

}  // namespace c3::comms
