// UDP hand-frame transport from a remote tracking PC: a compact, fixed-layout binary
// datagram authenticated with a pre-shared key (libsodium crypto_auth, HMAC-SHA-512-256),
// with a sender id, a 64-bit sequence number checked against a replay window, the
// sender's wall-clock time checked against ours, and a source-address allow-list.
//
// Datagram layout (little-endian; docs/inputs.md has the byte table):
//   header 44 bytes | hand_count x 68-byte hand records | 32-byte MAC over all before it.
// 0 hands: 76 bytes, 1 hand: 144, 2 hands: 212 (the maximum).
//
// Order of the receiver's checks (each failure is counted by DatagramStatus and never
// produces a frame): source allowed -> size -> header -> MAC -> sender id -> replay window
// -> clock skew -> body. Only a datagram that passed all of them and whose frame the frame
// validator then accepted moves the replay window (DatagramReceiver::commit()), so one
// authenticated datagram with a bogus frame and a huge sequence number cannot lock its
// sender out (docs/adr/0032).
//
// RT safety: encode/decode, ReplayWindow, AllowList::allows and DatagramReceiver::process
// are allocation-free and noexcept; the socket classes and key loading are host code.
#pragma once

#include <netinet/in.h>
#include <sys/socket.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "c3/comms/candidate.hpp"
#include "c3/comms/hand_frame.hpp"

namespace c3::comms {

inline constexpr std::uint32_t kUdpMagic = 0x46483343U;  // bytes "C3HF"
inline constexpr std::uint8_t kUdpVersion = 1;
inline constexpr std::size_t kUdpHeaderBytes = 44;
inline constexpr std::size_t kUdpHandBytes = 68;
inline constexpr std::size_t kUdpMacBytes = 32;
inline constexpr std::size_t kUdpKeyBytes = 32;
inline constexpr std::size_t kUdpMaxHands = 2;
inline constexpr std::size_t kUdpMinDatagramBytes = kUdpHeaderBytes + kUdpMacBytes;
inline constexpr std::size_t kUdpMaxDatagramBytes =
    kUdpHeaderBytes + kUdpMaxHands * kUdpHandBytes + kUdpMacBytes;

constexpr std::size_t udp_datagram_bytes(std::size_t hands) {
  return kUdpHeaderBytes + hands * kUdpHandBytes + kUdpMacBytes;
}

enum class [[nodiscard]] DatagramStatus : std::uint8_t{
    kOk = 0,
    kSourceNotAllowed,  // sender address not in the allow-list
    kTruncated,         // shorter than its header says (or than the smallest datagram)
    kOversize,          // longer than its header says (or than the largest datagram)
    kBadHeader,         // magic, version, hand count or reserved bytes wrong
    kBadMac,            // authentication failed (wrong key or altered)
    kWrongSender,       // authenticated, but another sender id than configured
    kReplayed,          // sequence already seen, or older than the window
    kLate,              // sequence inside the window, unseen, but older than the newest
    kClockSkew,         // sender wall-clock time too far from ours
    kCount};
inline constexpr std::size_t kDatagramStatusCount =
    static_cast<std::size_t>(DatagramStatus::kCount);

const char* to_string(DatagramStatus s) noexcept;

// A 32-byte pre-shared key. Wiped on destruction.
struct UdpKey {
  std::array<std::uint8_t, kUdpKeyBytes> bytes{};
  UdpKey() = default;
  UdpKey(const UdpKey&) = default;
  UdpKey& operator=(const UdpKey&) = default;
  ~UdpKey();
};

// Key file: 64 hex digits (optionally followed by a newline), or exactly 32 raw bytes.
// Refused unless it is a regular file owned by this user with no group/other access.
bool load_udp_key(const std::string& path, UdpKey& key, std::string* error);
// Writes a fresh random key as hex to path with mode 0600 (fails if path exists).
bool generate_udp_key_file(const std::string& path, std::string* error);

struct DatagramHeader {
  std::uint8_t hand_count = 0;
  std::uint32_t sender_id = 0;
  std::uint64_t sequence = 0;
  std::int64_t send_time_unix_us = 0;  // sender's CLOCK_REALTIME
  std::int64_t source_timestamp_us = 0;
  std::int64_t source_frame_id = 0;
};

// Writes the datagram for h and hands[0..h.hand_count) into out; returns its length, or 0
// if out is too small or h.hand_count > kUdpMaxHands. Hand values are sent as float32.
std::size_t encode_datagram(const DatagramHeader& h, const CandidateHand* hands, const UdpKey& key,
                            std::span<std::uint8_t> out) noexcept;

// Size and header checks only (no key needed): kOk and h.hand_count set, or the reason.
DatagramStatus check_datagram_shape(std::span<const std::uint8_t> bytes,
                                    DatagramHeader& h) noexcept;
// Full decode: shape, then MAC, then header fields and hand records into h and out.
DatagramStatus decode_datagram(std::span<const std::uint8_t> bytes, const UdpKey& key,
                               DatagramHeader& h, FrameCandidate& out) noexcept;
// The body parse behind the MAC (exposed for the fuzz target): bytes must have passed
// check_datagram_shape().
void parse_datagram_body(std::span<const std::uint8_t> bytes, DatagramHeader& h,
                         FrameCandidate& out) noexcept;

// Sliding 64-entry replay window over sequence numbers (RFC 4303 style).
class ReplayWindow {
 public:
  static constexpr std::uint64_t kSize = 64;
  // kOk (newer than all seen), kLate (in the window, unseen) or kReplayed.
  [[nodiscard]] DatagramStatus check(std::uint64_t seq) const noexcept;
  // Records seq as seen (call only for authenticated datagrams that passed check()).
  void accept(std::uint64_t seq) noexcept;
  [[nodiscard]] std::uint64_t highest() const noexcept { return highest_; }

 private:
  std::uint64_t highest_ = 0;  // 0: nothing seen (sequence numbers start at 1)
  std::uint64_t seen_ = 0;     // bit i: highest_ - i seen
};

// Source allow-list: IPv4/IPv6 addresses with optional prefix ("10.0.0.0/24", "::1").
// IPv4-mapped IPv6 sources (::ffff:a.b.c.d) match IPv4 entries.
class AllowList {
 public:
  bool add(std::string_view entry, std::string* error);
  [[nodiscard]] bool allows(const sockaddr* addr, socklen_t len) const noexcept;
  [[nodiscard]] std::size_t size() const noexcept { return entries_.size(); }

 private:
  struct Entry {
    int family = AF_INET;
    std::array<std::uint8_t, 16> addr{};
    int prefix = 32;
  };
  std::vector<Entry> entries_;
};

// The receiver's checks on one received datagram, without the socket (tests use it
// directly). received_len is the datagram's real length (recv with MSG_TRUNC), which may
// exceed bytes.size() for an oversize datagram.
class DatagramReceiver {
 public:
  // max_clock_skew_us <= 0 disables the wall-clock check.
  DatagramReceiver(const UdpKey& key, AllowList allow, std::uint32_t sender_id,
                   std::int64_t max_clock_skew_us);

  // kOk: out holds the frame, and its sequence is pending until commit(). Any other status:
  // out is unchanged. A kLate datagram is marked seen (it cannot move the window forward).
  DatagramStatus process(const sockaddr* from, socklen_t from_len,
                         std::span<const std::uint8_t> bytes, std::size_t received_len,
                         std::int64_t now_unix_us, FrameCandidate& out) noexcept;
  // Records the sequence of the last kOk datagram in the replay window: call it once the
  // frame validator accepted that datagram's frame. A datagram that is never committed
  // leaves the window as it was (its copy is judged again). No-op without a pending one.
  void commit() noexcept;

  [[nodiscard]] const std::array<std::uint64_t, kDatagramStatusCount>& counts() const noexcept {
    return counts_;
  }
  [[nodiscard]] std::uint64_t highest_sequence() const noexcept { return window_.highest(); }

  // Re-synchronisation (ADR 0110): a sender whose sequence is below the window (it
  // restarted with its wall clock stepped back, or someone with the key pushed the window
  // far ahead) is followed again after kResyncDatagrams consecutive authenticated datagrams
  // below the window whose sequence and send time both increase, whose send time passes
  // the skew check and is later than that of every datagram accepted so far. A capture
  // of accepted traffic can never qualify (its send times are not later), so a replay
  // still cannot reopen the window. The last of them restarts the window and is kOk with
  // resynced() true (the source marks a stream discontinuity).
  static constexpr int kResyncDatagrams = 3;
  [[nodiscard]] bool resynced() const noexcept { return resynced_; }
  [[nodiscard]] std::uint64_t resyncs() const noexcept { return resyncs_; }

 private:
  // Whether a datagram below the window counts towards a resync (and counts it).
  bool resync_candidate(const DatagramHeader& h, bool skew_ok) noexcept;

  UdpKey key_;
  AllowList allow_;
  std::uint32_t sender_id_;
  std::int64_t max_skew_us_;
  ReplayWindow window_;
  std::uint64_t pending_seq_ = 0;  // sequence of the last kOk datagram, 0: none
  std::int64_t pending_send_us_ = 0;
  // Send time of the newest datagram committed (accepted), INT64_MIN: none yet.
  std::int64_t newest_send_us_ = std::numeric_limits<std::int64_t>::min();
  int resync_run_ = 0;  // consecutive resync candidates
  std::uint64_t resync_seq_ = 0;
  std::int64_t resync_send_us_ = 0;
  bool resynced_ = false;
  std::uint64_t resyncs_ = 0;
  std::array<std::uint64_t, kDatagramStatusCount> counts_{};
};

// CLOCK_REALTIME now, us (the datagram's send time).
std::int64_t unix_now_us() noexcept;

// Sender side (tracker PC, c3-leap-bridge, tests). Sequence numbers start at the wall
// clock in us when opened, so a restarted sender continues above its previous run.
class UdpSender {
 public:
  UdpSender() = default;
  ~UdpSender();
  UdpSender(const UdpSender&) = delete;
  UdpSender& operator=(const UdpSender&) = delete;

  // destination "HOST:PORT" or "[IPV6]:PORT" (numeric or resolvable).
  bool open(const std::string& destination, const UdpKey& key, std::uint32_t sender_id,
            std::string* error);
  void close() noexcept;
  // Sends the present hands of f (left first). False on a send error (errno kept).
  bool send(const HandFrame& f) noexcept;
  // Sends arbitrary bytes (tests: crafted datagrams).
  bool send_bytes(std::span<const std::uint8_t> bytes) noexcept;
  // Encodes without sending, consuming a sequence number.
  std::size_t encode(const HandFrame& f, std::span<std::uint8_t> out) noexcept;

  [[nodiscard]] std::uint64_t next_sequence() const noexcept { return next_seq_; }
  void set_next_sequence(std::uint64_t s) noexcept { next_seq_ = s; }

 private:
  int fd_ = -1;
  sockaddr_storage dest_{};
  socklen_t dest_len_ = 0;
  UdpKey key_{};
  std::uint32_t sender_id_ = 0;
  std::uint64_t next_seq_ = 1;
};

}  // namespace c3::comms
