#include "c3/hal/canopen/protocol.hpp"

namespace c3::hal::co {

namespace {

CanFrame frame(std::uint32_t id, std::uint8_t len) noexcept {
  CanFrame f;
  f.id = id;
  f.len = len;
  return f;
}

bool known_nmt_state(std::uint8_t v) noexcept {
  return v == 0x00 || v == 0x04 || v == 0x05 || v == 0x7F;
}

bool known_nmt_command(std::uint8_t v) noexcept {
  return v == 0x01 || v == 0x02 || v == 0x80 || v == 0x81 || v == 0x82;
}

std::uint8_t size_bits(std::uint8_t size) noexcept {
  // n = number of bytes in data[4..7] that do not contain data
  return static_cast<std::uint8_t>(((4U - size) & 0x3U) << 2U);
}

}  // namespace

const char* to_string(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp: return "boot-up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre-operational";
  }
  return "unknown";
}

const char* to_string(FrameStatus s) noexcept {
  switch (s) {
    case FrameStatus::kOk: return "ok";
    case FrameStatus::kWrongId: return "wrong_id";
    case FrameStatus::kBadLength: return "bad_length";
    case FrameStatus::kBadCommand: return "bad_command";
  }
  return "unknown";
}

CanFrame make_nmt(NmtCommand cmd, std::uint8_t node) noexcept {
  CanFrame f = frame(kCobNmt, 2);
  f.data[0] = static_cast<std::uint8_t>(cmd);
  f.data[1] = node;
  return f;
}

Result<NmtMessage, FrameStatus> decode_nmt(const CanFrame& f) noexcept {
  if (f.id != kCobNmt || f.is_extended() || f.is_error() || f.is_rtr()) {
    return FrameStatus::kWrongId;
  }
  if (f.len != 2) {
    return FrameStatus::kBadLength;
  }
  if (!known_nmt_command(f.data[0]) || f.data[1] > kMaxNodeId) {
    return FrameStatus::kBadCommand;
  }
  return NmtMessage{static_cast<NmtCommand>(f.data[0]), f.data[1]};
}

CanFrame make_heartbeat(std::uint8_t node, NmtState state) noexcept {
  CanFrame f = frame(kCobHeartbeat + node, 1);
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

Result<NmtState, FrameStatus> decode_heartbeat(const CanFrame& f) noexcept {
  if (f.is_extended() || f.is_error() || f.is_rtr() || f.id <= kCobHeartbeat ||
      f.id > kCobHeartbeat + kMaxNodeId) {
    return FrameStatus::kWrongId;
  }
  if (f.len != 1) {
    return FrameStatus::kBadLength;
  }
  // Bit 7 is the toggle bit of node guarding; heartbeat keeps it 0.
  if (!known_nmt_state(f.data[0])) {
    return FrameStatus::kBadCommand;
  }
  return static_cast<NmtState>(f.data[0]);
}

CanFrame make_sync(bool with_counter, std::uint8_t counter) noexcept {
  CanFrame f = frame(kCobSync, with_counter ? 1 : 0);
  f.data[0] = counter;
  return f;
}

CanFrame make_emcy(std::uint8_t node, const Emergency& e) noexcept {
  CanFrame f = frame(kCobEmcy + node, 8);
  put_u16(&f.data[0], e.error_code);
  f.data[2] = e.error_register;
  for (unsigned i = 0; i < 5; ++i) {
    f.data[3 + i] = e.vendor[i];
  }
  return f;
}

Result<Emergency, FrameStatus> decode_emcy(const CanFrame& f) noexcept {
  if (f.is_extended() || f.is_error() || f.is_rtr() || f.id <= kCobEmcy ||
      f.id > kCobEmcy + kMaxNodeId) {
    return FrameStatus::kWrongId;
  }
  if (f.len != 8) {
    return FrameStatus::kBadLength;
  }
  Emergency e;
  e.error_code = get_u16(&f.data[0]);
  e.error_register = f.data[2];
  for (unsigned i = 0; i < 5; ++i) {
    e.vendor[i] = f.data[3 + i];
  }
  return e;
}

CanFrame make_sdo_upload_request(std::uint8_t node, std::uint16_t index,
                                 std::uint8_t sub) noexcept {
  CanFrame f = frame(kCobSdoRx + node, 8);
  f.data[0] = 0x40;
  put_u16(&f.data[1], index);
  f.data[3] = sub;
  return f;
}

CanFrame make_sdo_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                   std::uint32_t value, std::uint8_t size) noexcept {
  CanFrame f = frame(kCobSdoRx + node, 8);
  const std::uint8_t s = size >= 1 && size <= 4 ? size : 4;
  f.data[0] = static_cast<std::uint8_t>(0x23U | size_bits(s));
  put_u16(&f.data[1], index);
  f.data[3] = sub;
  const std::uint32_t mask = s == 4 ? 0xFFFFFFFFU : ((1U << (8U * s)) - 1U);
  put_u32(&f.data[4], value & mask);
  return f;
}

CanFrame make_sdo_upload_response(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                  std::uint32_t value, std::uint8_t size) noexcept {
  CanFrame f = frame(kCobSdoTx + node, 8);
  const std::uint8_t s = size >= 1 && size <= 4 ? size : 4;
  f.data[0] = static_cast<std::uint8_t>(0x43U | size_bits(s));
  put_u16(&f.data[1], index);
  f.data[3] = sub;
  const std::uint32_t mask = s == 4 ? 0xFFFFFFFFU : ((1U << (8U * s)) - 1U);
  put_u32(&f.data[4], value & mask);
  return f;
}

CanFrame make_sdo_download_response(std::uint8_t node, std::uint16_t index,
                                    std::uint8_t sub) noexcept {
  CanFrame f = frame(kCobSdoTx + node, 8);
  f.data[0] = 0x60;
  put_u16(&f.data[1], index);
  f.data[3] = sub;
  return f;
}

CanFrame make_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                        std::uint32_t code, bool from_server) noexcept {
  CanFrame f = frame((from_server ? kCobSdoTx : kCobSdoRx) + node, 8);
  f.data[0] = 0x80;
  put_u16(&f.data[1], index);
  f.data[3] = sub;
  put_u32(&f.data[4], code);
  return f;
}

Result<SdoMessage, FrameStatus> decode_sdo(const CanFrame& f, bool from_server) noexcept {
  const std::uint32_t base = from_server ? kCobSdoTx : kCobSdoRx;
  if (f.is_extended() || f.is_error() || f.is_rtr() || f.id <= base || f.id > base + kMaxNodeId) {
    return FrameStatus::kWrongId;
  }
  if (f.len != 8) {
    return FrameStatus::kBadLength;
  }
  SdoMessage m;
  const std::uint8_t cmd = f.data[0];
  m.index = get_u16(&f.data[1]);
  m.sub = f.data[3];
  const unsigned cs = cmd >> 5U;
  const bool expedited = (cmd & 0x02U) != 0;
  const bool size_indicated = (cmd & 0x01U) != 0;
  const auto data_size = [&]() -> std::uint8_t {
    return size_indicated ? static_cast<std::uint8_t>(4U - ((cmd >> 2U) & 0x3U)) : 0;
  };
  if (cs == 4U) {
    m.kind = SdoKind::kAbort;
    m.abort_code = get_u32(&f.data[4]);
    return m;
  }
  if (from_server) {
    if (cs == 2U) {  // initiate upload response
      if (!expedited) {
        m.kind = SdoKind::kSegmented;
        return m;
      }
      m.kind = SdoKind::kUploadResponse;
      m.size = data_size();
      m.value = get_u32(&f.data[4]);
      if (m.size != 0 && m.size < 4) {
        m.value &= (1U << (8U * m.size)) - 1U;
      }
      return m;
    }
    if (cs == 3U) {
      m.kind = SdoKind::kDownloadResponse;
      return m;
    }
    return FrameStatus::kBadCommand;
  }
  if (cs == 1U) {  // initiate download request
    if (!expedited) {
      m.kind = SdoKind::kSegmented;
      return m;
    }
    m.kind = SdoKind::kDownloadRequest;
    m.size = data_size();
    m.value = get_u32(&f.data[4]);
    if (m.size != 0 && m.size < 4) {
      m.value &= (1U << (8U * m.size)) - 1U;
    }
    return m;
  }
  if (cs == 2U) {
    m.kind = SdoKind::kUploadRequest;
    return m;
  }
  return FrameStatus::kBadCommand;
}

const char* sdo_abort_text(std::uint32_t code) noexcept {
  switch (code) {
    case kSdoAbortToggle: return "toggle bit not alternated";
    case kSdoAbortTimeout: return "SDO protocol timed out";
    case kSdoAbortCommand: return "command specifier not valid or unknown";
    case kSdoAbortUnsupportedAccess: return "unsupported access to an object";
    case kSdoAbortWriteOnly: return "attempt to read a write only object";
    case kSdoAbortReadOnly: return "attempt to write a read only object";
    case kSdoAbortNoObject: return "object does not exist in the object dictionary";
    case kSdoAbortNotMappable: return "object cannot be mapped to the PDO";
    case kSdoAbortMappingLength: return "mapped objects would exceed PDO length";
    case kSdoAbortLength: return "data type does not match, length of service parameter";
    case kSdoAbortNoSubindex: return "sub-index does not exist";
    case kSdoAbortValueRange: return "invalid value for parameter";
    case kSdoAbortGeneral: return "general error";
    case kSdoAbortDeviceState: return "data cannot be transferred in the present device state";
    default: return "abort";
  }
}

const char* to_string(Cia402State s) noexcept {
  switch (s) {
    case Cia402State::kNotReadyToSwitchOn: return "not_ready_to_switch_on";
    case Cia402State::kSwitchOnDisabled: return "switch_on_disabled";
    case Cia402State::kReadyToSwitchOn: return "ready_to_switch_on";
    case Cia402State::kSwitchedOn: return "switched_on";
    case Cia402State::kOperationEnabled: return "operation_enabled";
    case Cia402State::kQuickStopActive: return "quick_stop_active";
    case Cia402State::kFaultReactionActive: return "fault_reaction_active";
    case Cia402State::kFault: return "fault";
    case Cia402State::kUnknown: return "unknown";
  }
  return "unknown";
}

Cia402State decode_statusword(std::uint16_t sw) noexcept {
  const unsigned a = sw & 0x4FU;
  const unsigned b = sw & 0x6FU;
  if (a == 0x00U) {
    return Cia402State::kNotReadyToSwitchOn;
  }
  if (a == 0x40U) {
    return Cia402State::kSwitchOnDisabled;
  }
  if (b == 0x21U) {
    return Cia402State::kReadyToSwitchOn;
  }
  if (b == 0x23U) {
    return Cia402State::kSwitchedOn;
  }
  if (b == 0x27U) {
    return Cia402State::kOperationEnabled;
  }
  if (b == 0x07U) {
    return Cia402State::kQuickStopActive;
  }
  if (a == 0x0FU) {
    return Cia402State::kFaultReactionActive;
  }
  if (a == 0x08U) {
    return Cia402State::kFault;
  }
  return Cia402State::kUnknown;
}

std::uint16_t statusword_for(Cia402State s) noexcept {
  switch (s) {
    case Cia402State::kNotReadyToSwitchOn: return 0x0000;
    case Cia402State::kSwitchOnDisabled: return 0x0040;
    case Cia402State::kReadyToSwitchOn: return 0x0031;
    case Cia402State::kSwitchedOn: return 0x0033;
    case Cia402State::kOperationEnabled: return 0x0037;
    case Cia402State::kQuickStopActive: return 0x0017;
    case Cia402State::kFaultReactionActive: return 0x001F;
    case Cia402State::kFault: return 0x0008;
    case Cia402State::kUnknown: return 0x0000;
  }
  return 0;
}

Cia402Command decode_controlword(std::uint16_t cw) noexcept {
  if ((cw & 0x80U) != 0) {
    return Cia402Command::kFaultReset;
  }
  if ((cw & 0x02U) == 0) {
    return Cia402Command::kDisableVoltage;
  }
  if ((cw & 0x04U) == 0) {
    return Cia402Command::kQuickStop;
  }
  if ((cw & 0x01U) == 0) {
    return Cia402Command::kShutdown;
  }
  if ((cw & 0x08U) == 0) {
    return Cia402Command::kSwitchOn;  // or disable operation, from operation enabled
  }
  return Cia402Command::kEnableOperation;
}

CanFrame make_rpdo_csp(std::uint32_t cob_id, std::uint16_t controlword, std::int32_t target_counts,
                       bool fd) noexcept {
  CanFrame f = frame(cob_id, kRpdo1Len);
  if (fd) {
    f.flags = kCanFlagFd | kCanFlagBrs;
  }
  put_u16(&f.data[0], controlword);
  put_u32(&f.data[2], static_cast<std::uint32_t>(target_counts));
  return f;
}

Result<CspCommand, FrameStatus> decode_rpdo_csp(const CanFrame& f) noexcept {
  if (f.is_extended() || f.is_error() || f.is_rtr()) {
    return FrameStatus::kWrongId;
  }
  if (f.len != kRpdo1Len) {
    return FrameStatus::kBadLength;
  }
  return CspCommand{get_u16(&f.data[0]), static_cast<std::int32_t>(get_u32(&f.data[2]))};
}

CanFrame make_tpdo_csp(std::uint32_t cob_id, const CspFeedback& fb, bool fd) noexcept {
  CanFrame f = frame(cob_id, fb.has_torque ? 8 : 6);
  if (fd) {
    f.flags = kCanFlagFd | kCanFlagBrs;
  }
  put_u16(&f.data[0], fb.statusword);
  put_u32(&f.data[2], static_cast<std::uint32_t>(fb.position_counts));
  if (fb.has_torque) {
    put_u16(&f.data[6], static_cast<std::uint16_t>(fb.torque_permille));
  }
  return f;
}

Result<CspFeedback, FrameStatus> decode_tpdo_csp(const CanFrame& f, bool with_torque) noexcept {
  if (f.is_extended() || f.is_error() || f.is_rtr()) {
    return FrameStatus::kWrongId;
  }
  if (f.len != (with_torque ? 8 : 6)) {
    return FrameStatus::kBadLength;
  }
  CspFeedback fb;
  fb.statusword = get_u16(&f.data[0]);
  fb.position_counts = static_cast<std::int32_t>(get_u32(&f.data[2]));
  if (with_torque) {
    fb.torque_permille = static_cast<std::int16_t>(get_u16(&f.data[6]));
    fb.has_torque = true;
  }
  return fb;
}

Result<InterpolationPeriod, FrameStatus> encode_interpolation_period(
    std::int64_t period_ns) noexcept {
  if (period_ns <= 0) {
    return FrameStatus::kBadLength;
  }
  std::int64_t divisor = 100'000'000;  // exponent -1: 10^8 ns
  for (int exp = -1; exp >= -6; --exp, divisor /= 10) {
    if (period_ns % divisor == 0 && period_ns / divisor <= 255) {
      return InterpolationPeriod{static_cast<std::uint8_t>(period_ns / divisor),
                                 static_cast<std::int8_t>(exp)};
    }
  }
  return FrameStatus::kBadLength;
}

std::int64_t interpolation_period_ns(InterpolationPeriod p) noexcept {
  if (p.exponent > 0 || p.exponent < -9) {
    return 0;
  }
  std::int64_t unit = 1;  // ns per count at exponent -9
  for (int e = -9; e < p.exponent; ++e) {
    unit *= 10;
  }
  return static_cast<std::int64_t>(p.value) * unit;
}

}  // namespace c3::hal::co
