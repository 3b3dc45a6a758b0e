#include "c3/comms/udp.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <limits>
#include <utility>

#include "c3/kin/robot.hpp"

namespace c3::comms {

static_assert(kUdpMacBytes == crypto_auth_BYTES, "MAC size is crypto_auth's");
static_assert(kUdpKeyBytes == crypto_auth_KEYBYTES, "key size is crypto_auth's");

namespace {

// --- little-endian byte access ---------------------------------------------------------
void put_u8(std::uint8_t* p, std::uint8_t v) noexcept {
  p[0] = v;
}
void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) {
    p[i] = static_cast<std::uint8_t>(v >> (8 * i));
  }
}
void put_u64(std::uint8_t* p, std::uint64_t v) noexcept {
  for (int i = 0; i < 8; ++i) {
    p[i] = static_cast<std::uint8_t>(v >> (8 * i));
  }
}
void put_f32(std::uint8_t* p, double v) noexcept {
  float f = 0.0F;
  if (std::isnan(v)) {
    f = std::numeric_limits<float>::quiet_NaN();
  } else if (v > static_cast<double>(std::numeric_limits<float>::max())) {
    f = std::numeric_limits<float>::infinity();
  } else if (v < -static_cast<double>(std::numeric_limits<float>::max())) {
    f = -std::numeric_limits<float>::infinity();
  } else {
    f = static_cast<float>(v);
  }
  put_u32(p, std::bit_cast<std::uint32_t>(f));
}
std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) {
    v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  }
  return v;
}
std::uint64_t get_u64(const std::uint8_t* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) {
    v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  }
  return v;
}
double get_f32(const std::uint8_t* p) noexcept {
  return static_cast<double>(std::bit_cast<float>(get_u32(p)));
}

void ensure_sodium() noexcept {
  // Idempotent and thread-safe; -1 only if the system has no usable entropy source.
  if (sodium_init() < 0) {
    std::abort();  // no entropy source: keys could not be generated safely
  }
}

}  // namespace

const char* to_string(DatagramStatus s) noexcept {
  switch (s) {
    case DatagramStatus::kOk: return "ok";
    case DatagramStatus::kSourceNotAllowed: return "source_not_allowed";
    case DatagramStatus::kTruncated: return "truncated";
    case DatagramStatus::kOversize: return "oversize";
    case DatagramStatus::kBadHeader: return "bad_header";
    case DatagramStatus::kBadMac: return "bad_mac";
    case DatagramStatus::kWrongSender: return "wrong_sender";
    case DatagramStatus::kReplayed: return "replayed";
    case DatagramStatus::kLate: return "late";
    case DatagramStatus::kClockSkew: return "clock_skew";
    case DatagramStatus::kCount: break;
  }
  return "unknown";
}

UdpKey::~UdpKey() {
  sodium_memzero(bytes.data(), bytes.size());
}

// --- keys -------------------------------------------------------------------------------

bool load_udp_key(const std::string& path, UdpKey& key, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error != nullptr) {
      *error = "key file " + path + ": " + why;
    }
    return false;
  };
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) {
    return fail(std::strerror(errno));
  }
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return fail("not a regular file");
  }
  if (st.st_uid != geteuid()) {
    ::close(fd);
    return fail("owned by another user");
  }
  if ((st.st_mode & 0077) != 0) {
    ::close(fd);
    return fail("readable or writable by group/other (chmod 600)");
  }
  std::array<char, 256> buf{};
  const ssize_t n = ::read(fd, buf.data(), buf.size());
  ::close(fd);
  if (n < 0) {
    return fail(std::strerror(errno));
  }
  const auto len = static_cast<std::size_t>(n);
  std::size_t hex_len = len;
  while (hex_len > 0 && (buf[hex_len - 1] == '\n' || buf[hex_len - 1] == '\r' ||
                         buf[hex_len - 1] == ' ' || buf[hex_len - 1] == '\t')) {
    --hex_len;
  }
  ensure_sodium();
  if (hex_len == 2 * kUdpKeyBytes) {
    std::size_t bin_len = 0;
    if (sodium_hex2bin(key.bytes.data(), key.bytes.size(), buf.data(), hex_len, nullptr, &bin_len,
                       nullptr) == 0 &&
        bin_len == kUdpKeyBytes) {
      sodium_memzero(buf.data(), buf.size());
      return true;
    }
  }
  if (len == kUdpKeyBytes) {
    std::memcpy(key.bytes.data(), buf.data(), kUdpKeyBytes);
    sodium_memzero(buf.data(), buf.size());
    return true;
  }
  sodium_memzero(buf.data(), buf.size());
  return fail("must hold 64 hex digits or 32 raw bytes");
}

bool generate_udp_key_file(const std::string& path, std::string* error) {
  ensure_sodium();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0) {
    if (error != nullptr) {
      *error = "key file " + path + ": " + std::strerror(errno);
    }
    return false;
  }
  UdpKey key;
  randombytes_buf(key.bytes.data(), key.bytes.size());
  std::array<char, 2 * kUdpKeyBytes + 1> hex{};
  sodium_bin2hex(hex.data(), hex.size(), key.bytes.data(), key.bytes.size());
  hex[2 * kUdpKeyBytes] = '\n';
  const ssize_t w = ::write(fd, hex.data(), hex.size());
  const bool ok = w == static_cast<ssize_t>(hex.size()) && fchmod(fd, 0600) == 0;
  sodium_memzero(hex.data(), hex.size());
  ::close(fd);
  if (!ok && error != nullptr) {
    *error = "key file " + path + ": write failed";
  }
  return ok;
}

// --- codec ------------------------------------------------------------------------------

std::size_t encode_datagram(const DatagramHeader& h, const CandidateHand* hands, const UdpKey& key,
                            std::span<std::uint8_t> out) noexcept {
  if (h.hand_count > kUdpMaxHands) {
    return 0;
  }
  const std::size_t len = udp_datagram_bytes(h.hand_count);
  if (out.size() < len) {
    return 0;
  }
  std::uint8_t* p = out.data();
  std::memset(p, 0, len);
  put_u32(p + 0, kUdpMagic);
  put_u8(p + 4, kUdpVersion);
  put_u8(p + 5, h.hand_count);
  put_u16(p + 6, 0);
  put_u32(p + 8, h.sender_id);
  put_u64(p + 12, h.sequence);
  put_u64(p + 20, static_cast<std::uint64_t>(h.send_time_unix_us));
  put_u64(p + 28, static_cast<std::uint64_t>(h.source_timestamp_us));
  put_u64(p + 36, static_cast<std::uint64_t>(h.source_frame_id));
  for (std::size_t i = 0; i < h.hand_count; ++i) {
    const CandidateHand& c = hands[i];
    std::uint8_t* q = p + kUdpHeaderBytes + i * kUdpHandBytes;
    put_u8(q + 0, c.type == HandType::kLeft ? 0 : (c.type == HandType::kRight ? 1 : 255));
    put_u8(q + 1, c.extended_fingers < 0 || c.extended_fingers > 254
                      ? 255
                      : static_cast<std::uint8_t>(c.extended_fingers));
    put_u16(q + 2, 0);
    put_u32(q + 4, static_cast<std::uint32_t>(c.tracking_id));
    for (std::size_t k = 0; k < 3; ++k) {
      put_f32(q + 8 + 4 * k, c.palm_position_mm[k]);
      put_f32(q + 20 + 4 * k, c.palm_velocity_mm_s[k]);
      put_f32(q + 32 + 4 * k, c.palm_normal[k]);
      put_f32(q + 44 + 4 * k, c.direction[k]);
    }
    put_f32(q + 56, c.grab_strength);
    put_f32(q + 60, c.pinch_strength);
    put_f32(q + 64, c.confidence);
  }
  const std::size_t body = len - kUdpMacBytes;
  crypto_auth(p + body, p, body, key.bytes.data());
  return len;
}

DatagramStatus check_datagram_shape(std::span<const std::uint8_t> bytes,
                                    DatagramHeader& h) noexcept {
  if (bytes.size() < kUdpMinDatagramBytes) {
    return DatagramStatus::kTruncated;
  }
  if (bytes.size() > kUdpMaxDatagramBytes) {
    return DatagramStatus::kOversize;
  }
  const std::uint8_t* p = bytes.data();
  if (get_u32(p) != kUdpMagic || p[4] != kUdpVersion || p[5] > kUdpMaxHands ||
      get_u16(p + 6) != 0) {
    return DatagramStatus::kBadHeader;
  }
  h.hand_count = p[5];
  const std::size_t want = udp_datagram_bytes(h.hand_count);
  if (bytes.size() < want) {
    return DatagramStatus::kTruncated;
  }
  if (bytes.size() > want) {
    return DatagramStatus::kOversize;
  }
  return DatagramStatus::kOk;
}

void parse_datagram_body(std::span<const std::uint8_t> bytes, DatagramHeader& h,
                         FrameCandidate& out) noexcept {
  out = FrameCandidate{};
  if (bytes.size() < kUdpHeaderBytes) {
    h = DatagramHeader{};
    return;
  }
  const std::uint8_t* p = bytes.data();
  h.hand_count = p[5] <= kUdpMaxHands ? p[5] : 0;
  h.sender_id = get_u32(p + 8);
  h.sequence = get_u64(p + 12);
  h.send_time_unix_us = static_cast<std::int64_t>(get_u64(p + 20));
  h.source_timestamp_us = static_cast<std::int64_t>(get_u64(p + 28));
  h.source_frame_id = static_cast<std::int64_t>(get_u64(p + 36));
  out.source_timestamp_us = h.source_timestamp_us;
  out.source_frame_id = h.source_frame_id;
  const std::size_t n = bytes.size() >= udp_datagram_bytes(h.hand_count) ? h.hand_count : 0;
  out.hand_count = static_cast<std::uint8_t>(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* q = p + kUdpHeaderBytes + i * kUdpHandBytes;
    CandidateHand& c = out.hands[i];
    c.type = q[0] == 0 ? HandType::kLeft : (q[0] == 1 ? HandType::kRight : HandType::kUnknown);
    c.extended_fingers = q[1] == 255 ? -1 : q[1];
    c.tracking_id = static_cast<std::int32_t>(get_u32(q + 4));
    for (std::size_t k = 0; k < 3; ++k) {
      c.palm_position_mm[k] = get_f32(q + 8 + 4 * k);
      c.palm_velocity_mm_s[k] = get_f32(q + 20 + 4 * k);
      c.palm_normal[k] = get_f32(q + 32 + 4 * k);
      c.direction[k] = get_f32(q + 44 + 4 * k);
    }
    c.grab_strength = get_f32(q + 56);
    c.pinch_strength = get_f32(q + 60);
    c.confidence = get_f32(q + 64);
    // Reserved bytes of an authenticated record must be zero; otherwise the hand is
    // unusable (marked unknown, so the validator drops it and counts it).
    if (get_u16(q + 2) != 0) {
      c.type = HandType::kUnknown;
    }
  }
}

DatagramStatus decode_datagram(std::span<const std::uint8_t> bytes, const UdpKey& key,
                               DatagramHeader& h, FrameCandidate& out) noexcept {
  const DatagramStatus s = check_datagram_shape(bytes, h);
  if (s != DatagramStatus::kOk) {
    return s;
  }
  const std::size_t body = bytes.size() - kUdpMacBytes;
  if (crypto_auth_verify(bytes.data() + body, bytes.data(), body, key.bytes.data()) != 0) {
    return DatagramStatus::kBadMac;
  }
  parse_datagram_body(bytes, h, out);
  return DatagramStatus::kOk;
}

// --- replay window ----------------------------------------------------------------------

DatagramStatus ReplayWindow::check(std::uint64_t seq) const noexcept {
  if (seq == 0) {
    return DatagramStatus::kReplayed;  // 0 is never sent
  }
  if (seq > highest_) {
    return DatagramStatus::kOk;
  }
  const std::uint64_t age = highest_ - seq;
  if (age >= kSize) {
    return DatagramStatus::kReplayed;
  }
  return (seen_ >> age) & 1U ? DatagramStatus::kReplayed : DatagramStatus::kLate;
}

void ReplayWindow::accept(std::uint64_t seq) noexcept {
  if (seq > highest_) {
    const std::uint64_t shift = seq - highest_;
    seen_ = shift >= kSize ? 0 : seen_ << shift;
    seen_ |= 1U;
    highest_ = seq;
  } else if (highest_ - seq < kSize) {
    seen_ |= std::uint64_t{1} << (highest_ - seq);
  }
}

// --- allow-list -------------------------------------------------------------------------

bool AllowList::add(std::string_view entry, std::string* error) {
  auto fail = [&](const char* why) {
    if (error != nullptr) {
      *error = "input.udp.allow: \"" + std::string(entry) + "\": " + why;
    }
    return false;
  };
  std::string addr(entry);
  int prefix = -1;
  if (const auto slash = addr.find('/'); slash != std::string::npos) {
    const std::string ps = addr.substr(slash + 1);
    addr.resize(slash);
    int v = 0;
    const auto [ptr, ec] = std::from_chars(ps.data(), ps.data() + ps.size(), v);
    if (ec != std::errc{} || ptr != ps.data() + ps.size() || ps.empty()) {
      return fail("bad prefix length");
    }
    prefix = v;
  }
  Entry e;
  if (inet_pton(AF_INET, addr.c_str(), e.addr.data()) == 1) {
    e.family = AF_INET;
    e.prefix = prefix < 0 ? 32 : prefix;
    if (e.prefix > 32) {
      return fail("IPv4 prefix must be 0..32");
    }
  } else if (inet_pton(AF_INET6, addr.c_str(), e.addr.data()) == 1) {
    e.family = AF_INET6;
    e.prefix = prefix < 0 ? 128 : prefix;
    if (e.prefix > 128) {
      return fail("IPv6 prefix must be 0..128");
    }
  } else {
    return fail("not a numeric IPv4 or IPv6 address");
  }
  entries_.push_back(e);
  return true;
}

namespace {
bool prefix_match(const std::uint8_t* a, const std::uint8_t* b, int prefix) noexcept {
  const int full = prefix / 8;
  for (int i = 0; i < full; ++i) {
    if (a[i] != b[i]) {
      return false;
    }
  }
  const int rest = prefix % 8;
  if (rest == 0) {
    return true;
  }
  const auto mask = static_cast<std::uint8_t>(0xFFU << (8 - rest));
  return (a[full] & mask) == (b[full] & mask);
}
}  // namespace

bool AllowList::allows(const sockaddr* addr, socklen_t len) const noexcept {
  if (addr == nullptr) {
    return false;
  }
  std::array<std::uint8_t, 16> a{};
  int family = addr->sa_family;
  if (family == AF_INET && len >= static_cast<socklen_t>(sizeof(sockaddr_in))) {
    const auto* in = reinterpret_cast<const sockaddr_in*>(addr);
    std::memcpy(a.data(), &in->sin_addr, 4);
  } else if (family == AF_INET6 && len >= static_cast<socklen_t>(sizeof(sockaddr_in6))) {
    const auto* in6 = reinterpret_cast<const sockaddr_in6*>(addr);
    std::memcpy(a.data(), &in6->sin6_addr, 16);
    static constexpr std::array<std::uint8_t, 12> kMapped{0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xFF, 0xFF};
    if (std::memcmp(a.data(), kMapped.data(), kMapped.size()) == 0) {
      family = AF_INET;
      std::memmove(a.data(), a.data() + 12, 4);
    }
  } else {
    return false;
  }
  for (const Entry& e : entries_) {
    if (e.family == family && prefix_match(a.data(), e.addr.data(), e.prefix)) {
      return true;
    }
  }
  return false;
}

// --- receiver ---------------------------------------------------------------------------

DatagramReceiver::DatagramReceiver(const UdpKey& key, AllowList allow, std::uint32_t sender_id,
                                   std::int64_t max_clock_skew_us)
    : key_(key), allow_(std::move(allow)), sender_id_(sender_id), max_skew_us_(max_clock_skew_us) {
  ensure_sodium();
}

DatagramStatus DatagramReceiver::process(const sockaddr* from, socklen_t from_len,
                                         std::span<const std::uint8_t> bytes,
                                         std::size_t received_len, std::int64_t now_unix_us,
                                         FrameCandidate& out) noexcept {
  auto done = [&](DatagramStatus s) {
    ++counts_[static_cast<std::size_t>(s)];
    return s;
  };
  if (!allow_.allows(from, from_len)) {
    return done(DatagramStatus::kSourceNotAllowed);
  }
  if (received_len > bytes.size() || received_len > kUdpMaxDatagramBytes) {
    return done(DatagramStatus::kOversize);
  }
  pending_seq_ = 0;
  resynced_ = false;
  DatagramHeader h;
  FrameCandidate c;
  const DatagramStatus s = decode_datagram(bytes.first(received_len), key_, h, c);
  if (s != DatagramStatus::kOk) {
    return done(s);
  }
  if (h.sender_id != sender_id_) {
    return done(DatagramStatus::kWrongSender);
  }
  // |send - now| > max, computed without overflow for any (authenticated but arbitrary)
  // send time and any clock value.
  bool skew_ok = true;
  if (max_skew_us_ > 0) {
    std::int64_t diff = 0;
    skew_ok = !__builtin_sub_overflow(h.send_time_unix_us, now_unix_us, &diff) &&
              diff <= max_skew_us_ && diff >= -max_skew_us_;
  }
  DatagramStatus w = window_.check(h.sequence);
  if (w != DatagramStatus::kOk && resync_candidate(h, skew_ok)) {
    window_ = ReplayWindow{};  // follow the sender from here
    resynced_ = true;
    ++resyncs_;
    w = DatagramStatus::kOk;
  }
  if (w == DatagramStatus::kReplayed) {
    return done(w);
  }
  if (!skew_ok) {
    return done(DatagramStatus::kClockSkew);
  }
  if (w == DatagramStatus::kLate) {
    window_.accept(h.sequence);  // so that its copy counts as replayed; highest stays
    return done(w);
  }
  // The window moves only in commit(), once the validator accepted the frame: an
  // authenticated datagram with a refused frame must not push it (issue 15).
  pending_seq_ = h.sequence;
  pending_send_us_ = h.send_time_unix_us;
  out = c;
  return done(DatagramStatus::kOk);
}

bool DatagramReceiver::resync_candidate(const DatagramHeader& h, bool skew_ok) noexcept {
  const bool newer = h.send_time_unix_us > newest_send_us_;
  const bool follows =
      resync_run_ == 0 || (h.sequence > resync_seq_ && h.send_time_unix_us > resync_send_us_);
  if (!skew_ok || !newer || newest_send_us_ == std::numeric_limits<std::int64_t>::min()) {
    resync_run_ = 0;
    return false;
  }
  resync_run_ = follows ? resync_run_ + 1 : 1;
  resync_seq_ = h.sequence;
  resync_send_us_ = h.send_time_unix_us;
  if (resync_run_ < kResyncDatagrams) {
    return false;
  }
  resync_run_ = 0;
  return true;
}

void DatagramReceiver::commit() noexcept {
  if (pending_seq_ != 0) {
    window_.accept(pending_seq_);
    newest_send_us_ = std::max(newest_send_us_, pending_send_us_);
    pending_seq_ = 0;
    resync_run_ = 0;
  }
}

std::int64_t unix_now_us() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000 +
         static_cast<std::int64_t>(ts.tv_nsec) / 1000;
}

// --- sender -----------------------------------------------------------------------------

UdpSender::~UdpSender() {
  close();
}

void UdpSender::close() noexcept {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

bool UdpSender::open(const std::string& destination, const UdpKey& key, std::uint32_t sender_id,
                     std::string* error) {
  close();
  auto fail = [&](const std::string& why) {
    if (error != nullptr) {
      *error = "udp destination \"" + destination + "\": " + why;
    }
    return false;
  };
  std::string host;
  std::string port;
  if (!destination.empty() && destination[0] == '[') {
    const auto rb = destination.find(']');
    if (rb == std::string::npos || rb + 1 >= destination.size() || destination[rb + 1] != ':') {
      return fail("expected [IPV6]:PORT");
    }
    host = destination.substr(1, rb - 1);
    port = destination.substr(rb + 2);
  } else {
    const auto colon = destination.rfind(':');
    if (colon == std::string::npos || colon == 0) {
      return fail("expected HOST:PORT");
    }
    host = destination.substr(0, colon);
    port = destination.substr(colon + 1);
  }
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  hints.ai_flags = AI_NUMERICSERV;
  addrinfo* res = nullptr;
  if (const int rc = getaddrinfo(host.c_str(), port.c_str(), &hints, &res); rc != 0) {
    return fail(gai_strerror(rc));
  }
  fd_ = ::socket(res->ai_family, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    freeaddrinfo(res);
    return fail(std::strerror(errno));
  }
  std::memcpy(&dest_, res->ai_addr, res->ai_addrlen);
  dest_len_ = res->ai_addrlen;
  freeaddrinfo(res);
  key_ = key;
  sender_id_ = sender_id;
  const std::int64_t now = unix_now_us();
  next_seq_ = now > 0 ? static_cast<std::uint64_t>(now) : 1;
  ensure_sodium();
  return true;
}

std::size_t UdpSender::encode(const HandFrame& f, std::span<std::uint8_t> out) noexcept {
  DatagramHeader h;
  std::array<CandidateHand, kUdpMaxHands> hands{};
  std::size_t n = 0;
  for (std::size_t s = 0; s < kin::kHands && n < kUdpMaxHands; ++s) {
    const HandSample& hs = f.hands[s];
    if (!hs.present) {
      continue;
    }
    hands[n++] = candidate_from_sample(hs, s);
  }
  h.hand_count = static_cast<std::uint8_t>(n);
  h.sender_id = sender_id_;
  h.sequence = next_seq_++;
  h.send_time_unix_us = unix_now_us();
  h.source_timestamp_us = f.source_timestamp_us;
  h.source_frame_id = f.source_frame_id;
  return encode_datagram(h, hands.data(), key_, out);
}

bool UdpSender::send_bytes(std::span<const std::uint8_t> bytes) noexcept {
  if (fd_ < 0) {
    return false;
  }
  const ssize_t n = ::sendto(fd_, bytes.data(), bytes.size(), 0,
                             reinterpret_cast<const sockaddr*>(&dest_), dest_len_);
  return n == static_cast<ssize_t>(bytes.size());
}

bool UdpSender::send(const HandFrame& f) noexcept {
  std::array<std::uint8_t, kUdpMaxDatagramBytes> buf{};
  const std::size_t n = encode(f, buf);
  return n != 0 && send_bytes(std::span<const std::uint8_t>(buf.data(), n));
}

}  // namespace c3::comms
