#include "c3/hal/can/can_frame.hpp"

#include <linux/can.h>
#include <linux/can/error.h>

#include <cstring>

namespace c3::hal {

namespace {

constexpr std::array<std::uint8_t, 16> kFdLens{0, 1,  2,  3,  4,  5,  6,  7,
                                               8, 12, 16, 20, 24, 32, 48, 64};
constexpr char kHex[] = "0123456789ABCDEF";

int hex_value(char c) noexcept {
  if (c >= '0' && c <= '9') {
    return c - '0';
  }
  if (c >= 'a' && c <= 'f') {
    return c - 'a' + 10;
  }
  if (c >= 'A' && c <= 'F') {
    return c - 'A' + 10;
  }
  return -1;
}

// Appends to a bounded buffer; the writer remembers overflow instead of checking each call.
struct Writer {
  char* buf;
  std::size_t size;
  std::size_t pos = 0;
  bool overflow = false;

  void put(char c) noexcept {
    if (pos + 1 < size) {
      buf[pos++] = c;
    } else {
      overflow = true;
    }
  }
  void put_str(const char* s) noexcept {
    for (; *s != '\0'; ++s) {
      put(*s);
    }
  }
  void put_hex(std::uint32_t v, int digits) noexcept {
    for (int i = digits - 1; i >= 0; --i) {
      put(kHex[(v >> (4U * static_cast<unsigned>(i))) & 0xFU]);
    }
  }
  void put_dec(std::uint64_t v, int min_digits) noexcept {
    char tmp[24];
    int n = 0;
    do {
      tmp[n++] = static_cast<char>('0' + static_cast<int>(v % 10U));
      v /= 10U;
    } while (v != 0 && n < 24);
    while (n < min_digits && n < 24) {
      tmp[n++] = '0';
    }
    while (n > 0) {
      put(tmp[--n]);
    }
  }
};

}  // namespace

bool is_valid(const CanFrame& f) noexcept {
  if (f.is_error()) {
    return f.len <= kCanMaxData;
  }
  const std::uint32_t mask = f.is_extended() ? kCanEffMask : kCanSffMask;
  if ((f.id & ~mask) != 0) {
    return false;
  }
  if (!f.is_fd()) {
    return f.len <= kCanMaxData && (f.flags & (kCanFlagBrs | kCanFlagEsi)) == 0;
  }
  if (f.is_rtr()) {
    return false;
  }
  for (const std::uint8_t l : kFdLens) {
    if (l == f.len) {
      return true;
    }
  }
  return false;
}

std::uint8_t can_fd_round_len(std::size_t n) noexcept {
  for (const std::uint8_t l : kFdLens) {
    if (l >= n) {
      return l;
    }
  }
  return static_cast<std::uint8_t>(kCanFdMaxData);
}

CanErrorInfo decode_error_frame(const CanFrame& f) noexcept {
  CanErrorInfo e;
  if (!f.is_error()) {
    return e;
  }
  const std::uint32_t c = f.id;
  const std::uint8_t ctrl = f.len > 1 ? f.data[1] : 0;
  e.bus_off = (c & CAN_ERR_BUSOFF) != 0;
  e.restarted = (c & CAN_ERR_RESTARTED) != 0;
  e.no_ack = (c & CAN_ERR_ACK) != 0;
  e.tx_timeout = (c & CAN_ERR_TX_TIMEOUT) != 0;
  e.protocol = (c & CAN_ERR_PROT) != 0;
  e.transceiver = (c & CAN_ERR_TRX) != 0;
  e.bus_error = (c & CAN_ERR_BUSERROR) != 0;
  e.lost_arbitration = (c & CAN_ERR_LOSTARB) != 0;
  if ((c & CAN_ERR_CRTL) != 0) {
    e.error_passive = (ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0;
    e.error_warning = (ctrl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0;
    e.back_to_active = (ctrl & CAN_ERR_CRTL_ACTIVE) != 0;
    e.rx_overflow = (ctrl & CAN_ERR_CRTL_RX_OVERFLOW) != 0;
    e.tx_overflow = (ctrl & CAN_ERR_CRTL_TX_OVERFLOW) != 0;
  }
  return e;
}

CanFrame make_error_frame(std::uint32_t class_bits, std::uint8_t controller_bits) noexcept {
  CanFrame f;
  f.id = class_bits & CAN_ERR_MASK;
  f.flags = kCanFlagError;
  f.len = CAN_ERR_DLC;
  f.data[1] = controller_bits;
  if (controller_bits != 0) {
    f.id |= CAN_ERR_CRTL;
  }
  return f;
}

std::size_t format_candump(char* buf, std::size_t size, std::int64_t realtime_ns, const char* iface,
                           const CanFrame& f) noexcept {
  if (buf == nullptr || size == 0) {
    return 0;
  }
  Writer w{buf, size};
  const std::uint64_t t = realtime_ns < 0 ? 0U : static_cast<std::uint64_t>(realtime_ns);
  w.put('(');
  w.put_dec(t / 1'000'000'000U, 10);
  w.put('.');
  w.put_dec((t % 1'000'000'000U) / 1000U, 6);
  w.put_str(") ");
  w.put_str(iface);
  w.put(' ');
  const std::size_t len = f.len > kCanFdMaxData ? kCanFdMaxData : f.len;
  if (f.is_error()) {
    w.put_hex((f.id & CAN_ERR_MASK) | CAN_ERR_FLAG, 8);
  } else if (f.is_extended()) {
    w.put_hex(f.id & kCanEffMask, 8);
  } else {
    w.put_hex(f.id & kCanSffMask, 3);
  }
  w.put('#');
  if (f.is_fd() && !f.is_error()) {
    w.put('#');
    std::uint32_t fl = CANFD_FDF;
    if ((f.flags & kCanFlagBrs) != 0) {
      fl |= CANFD_BRS;
    }
    if ((f.flags & kCanFlagEsi) != 0) {
      fl |= CANFD_ESI;
    }
    w.put_hex(fl, 1);
  } else if (f.is_rtr()) {
    w.put('R');
    if (len != 0) {
      w.put_hex(static_cast<std::uint32_t>(len), 1);
    }
  }
  if (!f.is_rtr()) {
    for (std::size_t i = 0; i < len; ++i) {
      w.put_hex(f.data[i], 2);
    }
  }
  if (w.overflow) {
    buf[0] = '\0';
    return 0;
  }
  buf[w.pos] = '\0';
  return w.pos;
}

const char* to_string(CandumpStatus s) noexcept {
  switch (s) {
    case CandumpStatus::kOk: return "ok";
    case CandumpStatus::kBadTimestamp: return "bad_timestamp";
    case CandumpStatus::kBadInterface: return "bad_interface";
    case CandumpStatus::kBadId: return "bad_id";
    case CandumpStatus::kBadData: return "bad_data";
  }
  return "unknown";
}

namespace {

// A read position in one candump line (without its line end).
struct Cursor {
  const char* line;
  std::size_t len;
  std::size_t p = 0;
  [[nodiscard]] bool at_end() const noexcept { return p >= len; }
  [[nodiscard]] bool at(char c) const noexcept { return !at_end() && line[p] == c; }
  [[nodiscard]] bool at_digit() const noexcept {
    return !at_end() && line[p] >= '0' && line[p] <= '9';
  }
};

// "(sec.usec) ": seconds up to 12 digits, exactly 6 digits of microseconds.
CandumpStatus parse_timestamp(Cursor& c, std::int64_t& realtime_ns) noexcept {
  if (!c.at('(')) {
    return CandumpStatus::kBadTimestamp;
  }
  ++c.p;
  std::uint64_t sec = 0;
  std::size_t digits = 0;
  while (c.at_digit() && digits < 12) {
    sec = sec * 10U + static_cast<std::uint64_t>(c.line[c.p] - '0');
    ++c.p;
    ++digits;
  }
  if (digits == 0 || !c.at('.')) {
    return CandumpStatus::kBadTimestamp;
  }
  ++c.p;
  std::uint64_t usec = 0;
  digits = 0;
  while (c.at_digit()) {
    if (digits >= 6) {
      return CandumpStatus::kBadTimestamp;
    }
    usec = usec * 10U + static_cast<std::uint64_t>(c.line[c.p] - '0');
    ++c.p;
    ++digits;
  }
  if (digits != 6 || !c.at(')')) {
    return CandumpStatus::kBadTimestamp;
  }
  ++c.p;
  if (!c.at(' ')) {
    return CandumpStatus::kBadTimestamp;
  }
  ++c.p;
  realtime_ns = static_cast<std::int64_t>(sec * 1'000'000'000U + usec * 1000U);
  return CandumpStatus::kOk;
}

// "<iface> ": up to the record's buffer size less the terminating zero.
CandumpStatus parse_interface(Cursor& c, CandumpRecord& rec) noexcept {
  std::size_t n = 0;
  while (!c.at_end() && c.line[c.p] != ' ') {
    if (n + 1 >= rec.iface.size()) {
      return CandumpStatus::kBadInterface;
    }
    rec.iface[n++] = c.line[c.p++];
  }
  if (n == 0 || c.at_end()) {
    return CandumpStatus::kBadInterface;
  }
  ++c.p;
  return CandumpStatus::kOk;
}

// "<id>#": 3 hex digits (standard) or 8 (extended, or an error frame with CAN_ERR_FLAG).
CandumpStatus parse_id(Cursor& c, CanFrame& f) noexcept {
  std::uint32_t id = 0;
  std::size_t id_digits = 0;
  while (!c.at_end() && c.line[c.p] != '#') {
    const int v = hex_value(c.line[c.p]);
    if (v < 0 || id_digits >= 8) {
      return CandumpStatus::kBadId;
    }
    id = (id << 4U) | static_cast<std::uint32_t>(v);
    ++c.p;
    ++id_digits;
  }
  if (c.at_end() || (id_digits != 3 && id_digits != 8)) {
    return CandumpStatus::kBadId;
  }
  ++c.p;  // '#'
  if (id_digits == 3) {
    if (id > kCanSffMask) {
      return CandumpStatus::kBadId;
    }
    f.id = id;
  } else if ((id & CAN_ERR_FLAG) != 0) {
    f.flags |= kCanFlagError;
    f.id = id & CAN_ERR_MASK;
  } else {
    if ((id & ~kCanEffMask) != 0) {
      return CandumpStatus::kBadId;
    }
    f.flags |= kCanFlagExtended;
    f.id = id;
  }
  return CandumpStatus::kOk;
}

// "#<flags>" after the id's '#' (CAN FD): one hex digit of CANFD_BRS | CANFD_ESI.
CandumpStatus parse_fd_flags(Cursor& c, CanFrame& f) noexcept {
  if (f.is_error()) {
    return CandumpStatus::kBadData;
  }
  ++c.p;
  const int fl = c.at_end() ? -1 : hex_value(c.line[c.p]);
  if (fl < 0) {
    return CandumpStatus::kBadData;
  }
  ++c.p;
  f.flags |= kCanFlagFd;
  if ((static_cast<unsigned>(fl) & CANFD_BRS) != 0) {
    f.flags |= kCanFlagBrs;
  }
  if ((static_cast<unsigned>(fl) & CANFD_ESI) != 0) {
    f.flags |= kCanFlagEsi;
  }
  return CandumpStatus::kOk;
}

// "R[len]": a remote frame, optionally with its length code, ending the line.
CandumpStatus parse_rtr(Cursor& c, CanFrame& f) noexcept {
  ++c.p;
  f.flags |= kCanFlagRtr;
  if (!c.at_end()) {
    const int l = hex_value(c.line[c.p]);
    if (l < 0 || l > 8 || c.p + 1 != c.len) {
      return CandumpStatus::kBadData;
    }
    f.len = static_cast<std::uint8_t>(l);
  }
  return CandumpStatus::kOk;
}

// The data bytes, two hex digits each, '.' separators allowed (as can-utils writes them).
CandumpStatus parse_data(Cursor& c, CanFrame& f, std::size_t max_data) noexcept {
  std::size_t nbytes = 0;
  while (!c.at_end()) {
    if (c.line[c.p] == '.') {
      ++c.p;
      continue;
    }
    if (c.p + 1 >= c.len) {
      return CandumpStatus::kBadData;
    }
    const int hi = hex_value(c.line[c.p]);
    const int lo = hex_value(c.line[c.p + 1]);
    if (hi < 0 || lo < 0 || nbytes >= max_data) {
      return CandumpStatus::kBadData;
    }
    f.data[nbytes++] = static_cast<std::uint8_t>((hi << 4) | lo);
    c.p += 2;
  }
  f.len = static_cast<std::uint8_t>(nbytes);
  if (f.is_fd() && can_fd_round_len(nbytes) != nbytes) {
    return CandumpStatus::kBadData;
  }
  return CandumpStatus::kOk;
}

}  // namespace

CandumpStatus parse_candump(const char* line, std::size_t len, CandumpRecord& out) noexcept {
  while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) {
    --len;
  }
  Cursor c{line, len};
  CandumpRecord rec;
  CandumpStatus st = parse_timestamp(c, rec.realtime_ns);
  if (st == CandumpStatus::kOk) {
    st = parse_interface(c, rec);
  }
  if (st == CandumpStatus::kOk) {
    st = parse_id(c, rec.frame);
  }
  if (st != CandumpStatus::kOk) {
    return st;
  }
  std::size_t max_data = kCanMaxData;
  if (c.at('#')) {
    st = parse_fd_flags(c, rec.frame);
    max_data = kCanFdMaxData;
  } else if (c.at('R') || c.at('r')) {
    st = parse_rtr(c, rec.frame);
    if (st == CandumpStatus::kOk) {
      out = rec;
    }
    return st;
  }
  if (st == CandumpStatus::kOk) {
    st = parse_data(c, rec.frame, max_data);
  }
  if (st == CandumpStatus::kOk) {
    out = rec;
  }
  return st;
}

}  // namespace c3::hal
