#include "c3/hal/canopen/fake_drive.hpp"

#include <algorithm>
#include <cmath>

#include "fake_slave.hpp"

namespace c3::hal {

using co::Cia402State;
using co::NmtState;

namespace {

constexpr std::uint32_t kVendorId = 0x000000C3;
constexpr std::uint32_t kProductCode = 0x00000402;
constexpr std::uint16_t kObjIdentity = 0x1018;
constexpr std::uint16_t kDriveAreaStart = 0x2000;  // below: the communication profile area
// 11-bit ids only: bit 29 (extended frame) and bits 11..28 of a COB-ID value must be 0.
constexpr std::uint32_t kCobExtendedBit = 1U << 29U;
constexpr std::uint32_t kCobHighIdBits = 0x1FFFF800U;

std::uint8_t type_size(std::uint8_t bits) noexcept {
  return static_cast<std::uint8_t>(bits / 8U);
}

bool valid_transmission_type(std::uint32_t t) noexcept {
  return t <= 240U || t == 254U || t == 255U;
}

}  // namespace

ConfigError FakeDriveConfig::validate() const noexcept {
  if (!co::valid_node_id(node_id)) {
    return ConfigError::bad("node_id", "must be 1..127");
  }
  if (boot_delay_ns < 0 || reset_comm_delay_ns < 0) {
    return ConfigError::bad("boot_delay_ns, reset_comm_delay_ns", "must be >= 0");
  }
  if (!std::isfinite(lag_time_constant_s) || lag_time_constant_s <= 0.0 ||
      lag_time_constant_s > 10.0) {
    return ConfigError::bad("lag_time_constant_s", "must be in (0, 10] s");
  }
  if (!std::isfinite(max_velocity_counts_s) || max_velocity_counts_s <= 0.0) {
    return ConfigError::bad("max_velocity_counts_s", "must be finite and > 0");
  }
  if (!std::isfinite(quick_stop_decel_counts_s2) || quick_stop_decel_counts_s2 < 1.0 ||
      quick_stop_decel_counts_s2 > 4.0e9) {
    return ConfigError::bad("quick_stop_decel_counts_s2", "must be 1..4e9 (0x6085 is a U32)");
  }
  if (quick_stop_option_code != 0 && quick_stop_option_code != 2 && quick_stop_option_code != 6) {
    return ConfigError::bad("quick_stop_option_code", "this drive offers 0, 2 and 6 (0x605A)");
  }
  if (!std::isfinite(torque_permille_per_count)) {
    return ConfigError::bad("torque_permille_per_count", "must be finite");
  }
  return ConfigError::none();
}

FakeDrive::FakeDrive(const FakeDriveConfig& config, CanChannel& channel) noexcept
    : cfg_(config), ch_(&channel) {
  reset_application();
  reset_communication();
  pos_ = static_cast<double>(cfg_.initial_position_counts);
  demand_ = pos_;
  seg_start_ = pos_;
  seg_end_ = pos_;
  target_ = cfg_.initial_position_counts;
}

ChannelOptions FakeDrive::default_rx_filter(std::uint8_t node_id, std::uint8_t master_node_id) {
  ChannelOptions o;
  // 8 ids in a kMaxChannelFilters (64) list: the pushes cannot fail.
  (void)o.ids.push_back(co::kCobNmt);
  (void)o.ids.push_back(co::kCobSync);
  for (const std::uint32_t base : co::kCobRpdo) {
    (void)o.ids.push_back(base + node_id);
  }
  (void)o.ids.push_back(co::kCobSdoRx + node_id);
  (void)o.ids.push_back(co::kCobHeartbeat + master_node_id);
  return o;
}

void FakeDrive::reset_application() noexcept {
  state_ = Cia402State::kNotReadyToSwitchOn;
  controlword_ = 0;
  mode_ = 0;
  mode_display_ = 0;
  fe_window_ = cfg_.following_error_window_counts;
  fe_timeout_ms_ = cfg_.following_error_timeout_ms;
  qs_decel_ = static_cast<std::uint32_t>(std::min(cfg_.quick_stop_decel_counts_s2, 4.0e9));
  qs_option_ = cfg_.quick_stop_option_code;
  ip_value_ = 1;
  ip_exponent_ = -3;
  error_code_ = 0;
  error_register_ = 0;
  following_error_ = false;
  fe_since_ns_ = -1;
  vel_ = 0.0;
  demand_ = pos_;
  seg_start_ = pos_;
  seg_end_ = pos_;
  target_ = static_cast<std::int32_t>(std::lround(pos_));
  pp_target_ = pos_;
  pp_ack_ = false;
  pp_prev_new_set_point_ = false;
  pp_blocked_ = false;
  profile_velocity_ = 100'000;
  profile_accel_ = 1'000'000;
  profile_decel_ = 1'000'000;
  max_torque_ = 1000;
}

void FakeDrive::reset_communication() noexcept {
  const std::uint8_t id = cfg_.node_id;
  sync_cob_ = co::kCobSync;
  cycle_period_us_ = 0;
  consumer_heartbeat_ = 0;
  heartbeat_ms_ = 0;
  sync_overflow_ = 0;
  master_heartbeat_ns_ = -1;
  consumer_tripped_ = false;
  for (std::size_t n = 0; n < kPdos; ++n) {
    rpdo_[n] = Pdo{};
    tpdo_[n] = Pdo{};
    rpdo_[n].cob_id = co::kCobRpdo[n] + id;
    tpdo_[n].cob_id = co::kCobTpdo[n] + id;
    rpdo_[n].transmission_type = 255;
    tpdo_[n].transmission_type = 255;
    if (n != 0) {
      rpdo_[n].cob_id |= co::kCobInvalid;
      tpdo_[n].cob_id |= co::kCobInvalid;
    }
  }
  // Factory default as many CiA 402 drives ship: RPDO1 = controlword, TPDO1 = statusword.
  rpdo_[0].count = 1;
  rpdo_[0].map[0] = co::pdo_map_entry(co::kObjControlword, 0, 16);
  tpdo_[0].count = 1;
  tpdo_[0].map[0] = co::pdo_map_entry(co::kObjStatusword, 0, 16);
}

std::int64_t FakeDrive::interpolation_period_ns() const noexcept {
  return co::interpolation_period_ns(co::InterpolationPeriod{ip_value_, ip_exponent_});
}

std::uint16_t FakeDrive::statusword() const noexcept {
  std::uint16_t sw = co::statusword_for(state_);
  sw = static_cast<std::uint16_t>(sw | co::kSwRemote);
  if (warning_) {
    sw = static_cast<std::uint16_t>(sw | co::kSwWarning);
  }
  if (state_ == Cia402State::kOperationEnabled && mode_display_ == co::kModeCsp) {
    sw = static_cast<std::uint16_t>(sw | co::kSwCspFollowing);
    if (following_error_ || forced_following_error_) {
      sw = static_cast<std::uint16_t>(sw | co::kSwCspFollowingError);
    }
    if (std::abs(demand_ - pos_) < 100.0) {
      sw = static_cast<std::uint16_t>(sw | co::kSwTargetReached);
    }
  }
  if (profile_mode()) {
    if (pp_ack_) {
      sw = static_cast<std::uint16_t>(sw | co::kSwPpSetPointAck);
    }
    if (pp_blocked_) {
      sw = static_cast<std::uint16_t>(sw | co::kSwInternalLimit);  // on the part, at 0x6072
    } else if (vel_ == 0.0 && std::abs(pp_target_ - pos_) < 0.5) {
      sw = static_cast<std::uint16_t>(sw | co::kSwTargetReached);
    }
  }
  if (state_ == Cia402State::kQuickStopActive && vel_ == 0.0) {
    sw = static_cast<std::uint16_t>(sw | co::kSwTargetReached);  // halted on the ramp
  }
  return sw;
}

void FakeDrive::send(const CanFrame& f) noexcept {
  if (silent_) {
    return;
  }
  const CanIoResult r = ch_->send(&f, 1);
  if (r.count != 1) {
    ++counters_.tx_failures;
  }
}

void FakeDrive::send_emcy(std::uint16_t code) noexcept {
  co::Emergency e;
  e.error_code = code;
  e.error_register = error_register_;
  if (nmt_ == NmtState::kStopped || !booted_) {
    return;  // EMCY is not sent in stopped or before boot-up
  }
  ++counters_.emcy;
  send(co::make_emcy(cfg_.node_id, e));
}

void FakeDrive::inject_fault(std::uint16_t error_code) noexcept {
  if (state_ == Cia402State::kFault || state_ == Cia402State::kFaultReactionActive) {
    return;
  }
  error_code_ = error_code;
  error_register_ = static_cast<std::uint8_t>(error_register_ | 0x01U);  // generic error
  state_ = Cia402State::kFaultReactionActive;
  fault_reaction_until_ns_ = last_ns_ + 1'000'000;  // 1 ms reaction (brake engages)
  send_emcy(error_code);
}

void FakeDrive::set_position_frozen(bool on) noexcept {
  if (on && !frozen_) {
    frozen_pos_ = pos_;
  }
  frozen_ = on;
}

void FakeDrive::power_cycle() noexcept {
  reset_application();
  reset_communication();
  booted_ = false;
  nmt_ = NmtState::kBootUp;
  boot_at_ns_ = last_ns_ + cfg_.boot_delay_ns;
}

void FakeDrive::step(std::int64_t now_ns) noexcept {
  if (!started_) {
    started_ = true;
    last_ns_ = now_ns;
    boot_at_ns_ = now_ns + cfg_.boot_delay_ns;
  }
  advance_motion(now_ns);
  // Receive everything that arrived (a booting node discards it, as its CAN stack is down).
  for (;;) {
    const CanIoResult r = ch_->receive(rx_.data(), rx_.size());
    for (std::size_t i = 0; i < r.count; ++i) {
      if (booted_) {
        handle(rx_[i], now_ns);
      }
    }
    if (r.count < rx_.size()) {
      break;
    }
  }
  update_set_point();  // after the whole RPDO (controlword and target) is in
  if (!booted_ && now_ns >= boot_at_ns_) {
    booted_ = true;
    nmt_ = NmtState::kPreOperational;
    if (state_ == Cia402State::kNotReadyToSwitchOn) {
      state_ = Cia402State::kSwitchOnDisabled;  // self-test passed
    }
    send(co::make_heartbeat(cfg_.node_id, NmtState::kBootUp));
    ++counters_.heartbeats;
    next_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000;
  }
  if (!booted_) {
    return;
  }
  if (fake_slave::heartbeat_due(now_ns, heartbeat_ms_, next_heartbeat_ns_) && !heartbeat_muted_) {
    send(co::make_heartbeat(cfg_.node_id, nmt_));
    ++counters_.heartbeats;
  }
  // Heartbeat consumer: the master's heartbeat, once seen, must keep coming.
  if (fake_slave::consumer_timed_out(now_ns, consumer_heartbeat_, master_heartbeat_ns_,
                                     consumer_tripped_)) {
    if (state_ == Cia402State::kOperationEnabled || state_ == Cia402State::kSwitchedOn ||
        state_ == Cia402State::kQuickStopActive) {
      inject_fault(co::kEmcyHeartbeatError);
    } else {
      send_emcy(co::kEmcyHeartbeatError);
    }
  }
  mode_display_ = mode_;  // the mode switch completes within one step
}

void FakeDrive::handle(const CanRxFrame& rx, std::int64_t now_ns) noexcept {
  const CanFrame& f = rx.frame;
  if (f.is_error() || f.is_extended() || f.is_rtr()) {
    return;
  }
  switch (fake_slave::classify(f.id, cfg_.node_id, consumer_heartbeat_, nmt_,
                               sync_cob_ & kCanSffMask)) {
    case fake_slave::Frame::kNmt: handle_nmt(f, now_ns); return;
    case fake_slave::Frame::kConsumedHeartbeat:
      master_heartbeat_ns_ = now_ns;
      consumer_tripped_ = false;
      return;
    case fake_slave::Frame::kSdo: handle_sdo(f); return;
    case fake_slave::Frame::kSync: handle_sync(now_ns); return;
    case fake_slave::Frame::kIgnore: return;
    case fake_slave::Frame::kPdo: break;
  }
  for (Pdo& p : rpdo_) {
    if ((p.cob_id & co::kCobInvalid) == 0 && f.id == (p.cob_id & kCanSffMask)) {
      if (p.transmission_type <= 240U) {
        p.pending = true;  // latest value wins until the SYNC
        p.pending_frame = f;
      } else {
        apply_rpdo(p, f);
      }
      return;
    }
  }
}

void FakeDrive::handle_nmt(const CanFrame& f, std::int64_t now_ns) noexcept {
  co::NmtCommand c{};
  if (!fake_slave::nmt_command(f, cfg_.node_id, c) || fake_slave::nmt_state_change(c, nmt_)) {
    return;
  }
  const bool node = c == co::NmtCommand::kResetNode;
  if (node) {
    reset_application();  // reset node: the drive's objects too
  }
  reset_communication();
  booted_ = false;
  nmt_ = NmtState::kBootUp;
  boot_at_ns_ = now_ns + (node ? cfg_.boot_delay_ns : cfg_.reset_comm_delay_ns);
}

void FakeDrive::handle_sdo(const CanFrame& f) noexcept {
  const auto r = co::decode_sdo(f, false);
  if (!r.ok()) {
    if (r.error() == co::FrameStatus::kBadCommand) {
      ++counters_.sdo_aborts;
      send(co::make_sdo_abort(cfg_.node_id, get_u16(&f.data[1]), f.data[3], co::kSdoAbortCommand,
                              true));
    }
    return;  // a frame of the wrong length is not an SDO request
  }
  const co::SdoMessage& m = r.value();
  ++counters_.sdo_requests;
  std::uint32_t abort = 0;
  switch (m.kind) {
    case co::SdoKind::kUploadRequest: {
      std::uint32_t value = 0;
      std::uint8_t size = 0;
      abort = read_object(m.index, m.sub, value, size);
      if (abort == 0) {
        send(co::make_sdo_upload_response(cfg_.node_id, m.index, m.sub, value, size));
        return;
      }
      break;
    }
    case co::SdoKind::kDownloadRequest:
      abort = write_object(m.index, m.sub, m.value, m.size);
      if (abort == 0) {
        send(co::make_sdo_download_response(cfg_.node_id, m.index, m.sub));
        return;
      }
      break;
    case co::SdoKind::kSegmented: abort = co::kSdoAbortCommand; break;
    case co::SdoKind::kAbort: return;  // the client gave up; nothing to answer
    case co::SdoKind::kUploadResponse:
    case co::SdoKind::kDownloadResponse: abort = co::kSdoAbortCommand; break;
  }
  ++counters_.sdo_aborts;
  send(co::make_sdo_abort(cfg_.node_id, m.index, m.sub, abort, true));
}

void FakeDrive::handle_sync(std::int64_t now_ns) noexcept {
  ++counters_.syncs;
  last_sync_ns_ = now_ns;
  // Synchronous RPDOs received since the last SYNC take effect now ...
  for (Pdo& p : rpdo_) {
    if (p.pending) {
      p.pending = false;
      apply_rpdo(p, p.pending_frame);
    }
  }
  // ... the newest target becomes the end of the next interpolation segment ...
  if (state_ == Cia402State::kOperationEnabled && mode_display_ == co::kModeCsp) {
    seg_start_ = demand_;
    seg_end_ = static_cast<double>(target_);
    seg_t0_ns_ = now_ns;
  }
  // ... and synchronous TPDOs report the state sampled at this SYNC.
  for (std::size_t n = 0; n < kPdos; ++n) {
    Pdo& p = tpdo_[n];
    if ((p.cob_id & co::kCobInvalid) != 0 || p.transmission_type > 240U) {
      continue;
    }
    const std::uint8_t every = p.transmission_type == 0 ? 1 : p.transmission_type;
    if (p.sync_countdown == 0) {
      p.sync_countdown = every;
    }
    if (--p.sync_countdown == 0) {
      send_tpdo(n);
    }
  }
}

void FakeDrive::apply_rpdo(const Pdo& p, const CanFrame& f) noexcept {
  std::uint32_t bits = 0;
  for (std::size_t i = 0; i < p.count; ++i) {
    bits += p.map[i] & 0xFFU;
  }
  if (static_cast<std::uint32_t>(f.len) * 8U < bits) {
    ++counters_.rpdo_errors;
    send_emcy(0x8210);  // PDO not processed due to length error
    return;
  }
  ++counters_.rpdos;
  std::uint32_t offset = 0;  // in bytes; every mappable object is whole bytes
  for (std::size_t i = 0; i < p.count; ++i) {
    const std::uint32_t e = p.map[i];
    const auto nbytes = static_cast<std::uint8_t>((e & 0xFFU) / 8U);
    std::uint32_t v = 0;
    for (std::uint32_t b = 0; b < nbytes; ++b) {
      v |= static_cast<std::uint32_t>(f.data[offset + b]) << (8U * b);
    }
    offset += nbytes;
    // A PDO has no answer channel (unlike an SDO): an object that refuses the value (say,
    // a mode other than CSP) keeps its old one, which shows in the drive's feedback.
    (void)write_object(static_cast<std::uint16_t>(e >> 16U), static_cast<std::uint8_t>(e >> 8U), v,
                       nbytes);
  }
}

void FakeDrive::send_tpdo(std::size_t n) noexcept {
  if (tpdo_muted_) {
    return;
  }
  const Pdo& p = tpdo_[n];
  CanFrame f;
  f.id = p.cob_id & kCanSffMask;
  std::uint32_t offset = 0;
  for (std::size_t i = 0; i < p.count; ++i) {
    const std::uint32_t e = p.map[i];
    std::uint32_t v = 0;
    std::uint8_t size = 0;
    // Cannot fail: check_mapping() admitted only readable objects into the mapping.
    (void)read_object(static_cast<std::uint16_t>(e >> 16U), static_cast<std::uint8_t>(e >> 8U), v,
                      size);
    const std::uint8_t nbytes = type_size(static_cast<std::uint8_t>(e & 0xFFU));
    for (std::uint32_t b = 0; b < nbytes && offset + b < kCanFdMaxData; ++b) {
      f.data[offset + b] = static_cast<std::uint8_t>((v >> (8U * b)) & 0xFFU);
    }
    offset += nbytes;
  }
  f.len = static_cast<std::uint8_t>(offset);
  if (cfg_.fd) {
    f.flags = kCanFlagFd | kCanFlagBrs;
    f.len = can_fd_round_len(offset);
  }
  ++counters_.tpdos;
  send(f);
}

void FakeDrive::hold_here() noexcept {
  pp_target_ = pos_;
  pp_blocked_ = false;
  demand_ = pos_;
  seg_start_ = pos_;
  seg_end_ = pos_;
  vel_ = 0.0;
}

void FakeDrive::clear_fault() noexcept {
  state_ = Cia402State::kSwitchOnDisabled;
  error_code_ = 0;
  error_register_ = 0;
  following_error_ = false;
  fe_since_ns_ = -1;
  send_emcy(co::kEmcyNoError);  // error reset
}

// Transitions out of the states in which the drive holds no power (CiA 402 2, 3, 6, 7,
// 4 and their reverses); the moving states are in command_moving().
void FakeDrive::command_powered_off(co::Cia402Command c) noexcept {
  using Cmd = co::Cia402Command;
  const bool drop = c == Cmd::kDisableVoltage || c == Cmd::kQuickStop;
  switch (state_) {
    case Cia402State::kSwitchOnDisabled:
      if (c == Cmd::kShutdown) {
        state_ = Cia402State::kReadyToSwitchOn;
      }
      break;
    case Cia402State::kReadyToSwitchOn:
      if (c == Cmd::kSwitchOn || c == Cmd::kEnableOperation) {
        state_ = Cia402State::kSwitchedOn;
      } else if (drop) {
        state_ = Cia402State::kSwitchOnDisabled;
      }
      break;
    case Cia402State::kSwitchedOn:
      if (c == Cmd::kEnableOperation) {
        state_ = Cia402State::kOperationEnabled;
        hold_here();
      } else if (c == Cmd::kShutdown) {
        state_ = Cia402State::kReadyToSwitchOn;
      } else if (drop) {
        state_ = Cia402State::kSwitchOnDisabled;
      }
      break;
    default: break;
  }
}

// Transitions out of operation enabled and quick stop active.
void FakeDrive::command_moving(co::Cia402Command c) noexcept {
  using Cmd = co::Cia402Command;
  if (state_ == Cia402State::kOperationEnabled) {
    if (c == Cmd::kSwitchOn) {  // disable operation: stop and hold (brake)
      state_ = Cia402State::kSwitchedOn;
      hold_here();
    } else if (c == Cmd::kShutdown) {
      state_ = Cia402State::kReadyToSwitchOn;
      hold_here();
    } else if (c == Cmd::kDisableVoltage) {
      state_ = Cia402State::kSwitchOnDisabled;
      hold_here();
    } else if (c == Cmd::kQuickStop) {
      if (qs_option_ == 0) {
        state_ = Cia402State::kSwitchOnDisabled;  // 0x605A = 0: disable drive function
        hold_here();
      } else {
        state_ = Cia402State::kQuickStopActive;  // ramp down from the current velocity
        demand_ = pos_;
      }
    }
    return;
  }
  // Quick stop active: transition 12 (disable voltage; also what 0x605A = 2 does by
  // itself at standstill) and, for options 5..8, 16 (enable operation) once standing still.
  if (c == Cmd::kDisableVoltage) {
    state_ = Cia402State::kSwitchOnDisabled;
    hold_here();
  } else if (c == Cmd::kEnableOperation && qs_option_ >= 5 && vel_ == 0.0) {
    state_ = Cia402State::kOperationEnabled;
    hold_here();
  }
}

void FakeDrive::apply_controlword(std::uint16_t cw) noexcept {
  const bool reset_edge = (cw & co::kCwFaultReset) != 0 && (controlword_ & co::kCwFaultReset) == 0;
  controlword_ = cw;
  if (ignore_controlword_) {
    return;
  }
  const co::Cia402Command c = co::decode_controlword(cw);
  switch (state_) {
    case Cia402State::kNotReadyToSwitchOn:
    case Cia402State::kFaultReactionActive:
    case Cia402State::kUnknown: break;
    case Cia402State::kFault:
      if (reset_edge) {
        clear_fault();
      }
      break;
    case Cia402State::kSwitchOnDisabled:
    case Cia402State::kReadyToSwitchOn:
    case Cia402State::kSwitchedOn: command_powered_off(c); break;
    case Cia402State::kOperationEnabled:
    case Cia402State::kQuickStopActive: command_moving(c); break;
  }
}

void FakeDrive::advance_motion(std::int64_t now_ns) noexcept {
  const double dt = static_cast<double>(now_ns - last_ns_) * 1e-9;
  last_ns_ = now_ns;
  if (dt <= 0.0) {
    return;
  }
  if (state_ == Cia402State::kFaultReactionActive && now_ns >= fault_reaction_until_ns_) {
    state_ = Cia402State::kFault;
  }
  if (profile_mode()) {
    advance_profile(dt);
    return;
  }
  pp_blocked_ = false;
  if (state_ == Cia402State::kOperationEnabled) {
    const double period = static_cast<double>(interpolation_period_ns()) * 1e-9;
    const double s =
        period > 0.0
            ? std::clamp(static_cast<double>(now_ns - seg_t0_ns_) * 1e-9 / period, 0.0, 1.0)
            : 1.0;
    demand_ = seg_start_ + (seg_end_ - seg_start_) * s;
    const double tau = std::max(cfg_.lag_time_constant_s, 1e-6);
    double d = (demand_ - pos_) * (1.0 - std::exp(-dt / tau));
    const double dmax = cfg_.max_velocity_counts_s * dt;
    d = std::clamp(d, -dmax, dmax);
    pos_ += d;
    vel_ = d / dt;
    // Following error (0x6065 window for longer than 0x6066).
    if (std::abs(demand_ - pos_) > static_cast<double>(fe_window_)) {
      if (fe_since_ns_ < 0) {
        fe_since_ns_ = now_ns;
      }
      if (now_ns - fe_since_ns_ > static_cast<std::int64_t>(fe_timeout_ms_) * 1'000'000 &&
          !following_error_) {
        following_error_ = true;
        if (cfg_.following_error_faults) {
          inject_fault(co::kEmcyFollowingError);
        }
      }
    } else {
      fe_since_ns_ = -1;
      following_error_ = false;
    }
  } else if (state_ == Cia402State::kQuickStopActive) {
    // The 0x6085 ramp: constant deceleration from the velocity at the quick stop, the
    // position integrated exactly over the step (the travel is v^2 / 2a).
    const double a = static_cast<double>(qs_decel_);
    const double v0 = vel_;
    const double t_stop = std::abs(v0) / a;
    if (t_stop <= dt) {
      pos_ += 0.5 * v0 * t_stop;
      vel_ = 0.0;
      if (qs_option_ <= 4) {
        state_ = Cia402State::kSwitchOnDisabled;  // options 1..4: then disable by itself
      }
    } else {
      vel_ = v0 - std::copysign(a * dt, v0);
      pos_ += 0.5 * (v0 + vel_) * dt;
    }
    demand_ = pos_;
  } else {
    vel_ = 0.0;  // not enabled: the brake holds the axis
    demand_ = pos_;
  }
}

// A set-point is taken on the rising edge of bit 4 and acknowledged (bit 12) until bit 4
// falls; a new one needs bit 4 low first (CiA 402 profile position handshake).
void FakeDrive::update_set_point() noexcept {
  const bool new_set_point = (controlword_ & co::kCwPpNewSetPoint) != 0;
  const bool listening = profile_mode() && !ignore_controlword_;
  if (!listening || !new_set_point) {
    pp_ack_ = false;  // bit 4 low (or not in profile position): the acknowledge drops
  } else if (!pp_prev_new_set_point_ && !pp_ack_) {
    pp_target_ = static_cast<double>(target_);
    pp_ack_ = true;
    pp_blocked_ = false;
    ++counters_.set_points;
  }
  pp_prev_new_set_point_ = new_set_point;
}

// Toward the set-point at the profile velocity, accelerating at 0x6083 and braking on
// 0x6084 so as to stand at the goal; a part below the start stops a closing motion there.
void FakeDrive::advance_profile(double dt) noexcept {
  double goal = pp_target_;
  const bool meets_part = part_present_ && pos_ >= part_counts_ && goal < part_counts_;
  if (meets_part) {
    goal = part_counts_;
  }
  const double err = goal - pos_;
  const double brake = std::max(1.0, static_cast<double>(profile_decel_));
  const double v_goal = std::copysign(
      std::min(static_cast<double>(profile_velocity_), std::sqrt(2.0 * brake * std::abs(err))),
      err);
  const double dv_max = std::max(static_cast<double>(profile_accel_), brake) * dt;
  vel_ += std::clamp(v_goal - vel_, -dv_max, dv_max);
  const double step = vel_ * dt;
  if (err == 0.0 || std::abs(step) >= std::abs(err) || step * err < 0.0) {
    pos_ = goal;
    vel_ = 0.0;
  } else {
    pos_ += step;
  }
  pp_blocked_ = meets_part && pos_ == goal;
  demand_ = pos_;
}

FakeDrive::ValueType FakeDrive::mappable_type(std::uint32_t entry, bool rpdo) const noexcept {
  const auto index = static_cast<std::uint16_t>(entry >> 16U);
  const auto sub = static_cast<std::uint8_t>(entry >> 8U);
  const auto bits = static_cast<std::uint8_t>(entry & 0xFFU);
  if (sub != 0) {
    return ValueType::kNone;
  }
  struct M {
    std::uint16_t index;
    std::uint8_t bits;
    ValueType type;
    bool rx;
  };
  static constexpr M kMappable[] = {
      {co::kObjControlword, 16, ValueType::kU16, true},
      {co::kObjTargetPosition, 32, ValueType::kI32, true},
      {co::kObjModesOfOperation, 8, ValueType::kI8, true},
      {co::kObjStatusword, 16, ValueType::kU16, false},
      {co::kObjPositionActual, 32, ValueType::kI32, false},
      {co::kObjVelocityActual, 32, ValueType::kI32, false},
      {co::kObjTorqueActual, 16, ValueType::kI16, false},
      {co::kObjModesOfOperationDisplay, 8, ValueType::kI8, false},
      {co::kObjErrorCode, 16, ValueType::kU16, false},
  };
  for (const M& m : kMappable) {
    if (m.index == index && m.bits == bits && m.rx == rpdo) {
      return m.type;
    }
  }
  return ValueType::kNone;
}

std::uint32_t FakeDrive::check_mapping(const Pdo& p, std::uint8_t count, bool rpdo) const noexcept {
  if (count > kMapEntries) {
    return co::kSdoAbortValueRange;
  }
  std::uint32_t bits = 0;
  for (std::size_t i = 0; i < count; ++i) {
    if (mappable_type(p.map[i], rpdo) == ValueType::kNone) {
      return co::kSdoAbortNotMappable;
    }
    bits += p.map[i] & 0xFFU;
  }
  if (bits > (cfg_.fd ? 512U : 64U)) {
    return co::kSdoAbortMappingLength;
  }
  return 0;
}

namespace {

// One object value of `size` bytes into value/size: abort code 0.
std::uint32_t give(std::uint32_t v, std::uint8_t s, std::uint32_t& value,
                   std::uint8_t& size) noexcept {
  value = v;
  size = s;
  return 0;
}

}  // namespace

bool FakeDrive::pdo_object(std::uint16_t index, PdoObject& o) noexcept {
  const std::uint16_t bases[] = {co::kObjRpdoComm, co::kObjTpdoComm, co::kObjRpdoMap,
                                 co::kObjTpdoMap};
  for (std::size_t k = 0; k < 4; ++k) {
    if (index >= bases[k] && index < bases[k] + kPdos) {
      o.n = index - bases[k];
      o.rpdo = k == 0 || k == 2;
      o.mapping = k >= 2;
      return true;
    }
  }
  return false;
}

// 0x1400.. / 0x1800..: sub0 = highest sub-index, 1 = COB-ID, 2 = transmission type.
std::uint32_t FakeDrive::read_pdo_comm(const Pdo& p, std::uint8_t sub, std::uint32_t& value,
                                       std::uint8_t& size) noexcept {
  switch (sub) {
    case 0: return give(2, 1, value, size);
    case 1: return give(p.cob_id, 4, value, size);
    case 2: return give(p.transmission_type, 1, value, size);
    default: return co::kSdoAbortNoSubindex;
  }
}

// 0x1600.. / 0x1A00..: sub0 = number of entries, 1..8 = the entries.
std::uint32_t FakeDrive::read_pdo_map(const Pdo& p, std::uint8_t sub, std::uint32_t& value,
                                      std::uint8_t& size) noexcept {
  if (sub == 0) {
    return give(p.count, 1, value, size);
  }
  if (sub <= kMapEntries) {
    return give(p.map[sub - 1U], 4, value, size);
  }
  return co::kSdoAbortNoSubindex;
}

// 0x1018 identity: vendor, product, revision, serial (= the node id).
std::uint32_t FakeDrive::read_identity(std::uint8_t sub, std::uint32_t& value,
                                       std::uint8_t& size) const noexcept {
  switch (sub) {
    case 0: return give(4, 1, value, size);
    case 1: return give(kVendorId, 4, value, size);
    case 2: return give(kProductCode, 4, value, size);
    case 3: return give(1, 4, value, size);
    case 4: return give(cfg_.node_id, 4, value, size);
    default: return co::kSdoAbortNoSubindex;
  }
}

// The communication profile area (0x1000-0x1FFF) outside the PDO objects.
std::uint32_t FakeDrive::read_comm_object(std::uint16_t index, std::uint8_t sub,
                                          std::uint32_t& value, std::uint8_t& size) const noexcept {
  const auto only_sub0 = [&](std::uint32_t v, std::uint8_t s) -> std::uint32_t {
    return sub != 0 ? co::kSdoAbortNoSubindex : give(v, s, value, size);
  };
  switch (index) {
    case co::kObjDeviceType: return only_sub0(cfg_.device_type, 4);
    case co::kObjErrorRegister: return only_sub0(error_register_, 1);
    case co::kObjSyncCobId: return only_sub0(sync_cob_, 4);
    case co::kObjCyclePeriod: return only_sub0(cycle_period_us_, 4);
    case co::kObjConsumerHeartbeat:
      if (sub == 0) {
        return give(1, 1, value, size);
      }
      return sub == 1 ? give(consumer_heartbeat_, 4, value, size) : co::kSdoAbortNoSubindex;
    case co::kObjProducerHeartbeat: return only_sub0(heartbeat_ms_, 2);
    case kObjIdentity: return read_identity(sub, value, size);
    case co::kObjSyncOverflow: return only_sub0(sync_overflow_, 1);
    default: return co::kSdoAbortNoObject;
  }
}

// The drive profile area (0x2000 upwards: manufacturer and CiA 402 objects).
std::uint32_t FakeDrive::read_drive_object(std::uint16_t index, std::uint8_t sub,
                                           std::uint32_t& value,
                                           std::uint8_t& size) const noexcept {
  const auto only_sub0 = [&](std::uint32_t v, std::uint8_t s) -> std::uint32_t {
    return sub != 0 ? co::kSdoAbortNoSubindex : give(v, s, value, size);
  };
  const auto u = [](std::int32_t v) { return static_cast<std::uint32_t>(v); };
  switch (index) {
    case co::kObjFaultInject: return sub == 0 ? co::kSdoAbortWriteOnly : co::kSdoAbortNoSubindex;
    case co::kObjErrorCode: return only_sub0(error_code_, 2);
    case co::kObjControlword: return only_sub0(controlword_, 2);
    case co::kObjStatusword: return only_sub0(statusword(), 2);
    case co::kObjModesOfOperation: return only_sub0(static_cast<std::uint8_t>(mode_), 1);
    case co::kObjModesOfOperationDisplay:
      return only_sub0(static_cast<std::uint8_t>(mode_display_), 1);
    case co::kObjPositionActual:
      return only_sub0(u(static_cast<std::int32_t>(std::lround(frozen_ ? frozen_pos_ : pos_))), 4);
    case co::kObjFollowingErrorWindow: return only_sub0(fe_window_, 4);
    case co::kObjFollowingErrorTimeout: return only_sub0(fe_timeout_ms_, 2);
    case co::kObjVelocityActual:
      return only_sub0(u(static_cast<std::int32_t>(std::lround(frozen_ ? 0.0 : vel_))), 4);
    case co::kObjTorqueActual: {
      if (profile_mode()) {  // on a part: the limit; moving or standing free: nothing
        return only_sub0(pp_blocked_ ? max_torque_ : 0U, 2);
      }
      const double t =
          std::clamp(cfg_.torque_permille_per_count * (demand_ - pos_), -3000.0, 3000.0);
      return only_sub0(static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(t))), 2);
    }
    case co::kObjTargetPosition: return only_sub0(u(target_), 4);
    case co::kObjQuickStopDecel: return only_sub0(qs_decel_, 4);
    case co::kObjQuickStopOptionCode: return only_sub0(static_cast<std::uint16_t>(qs_option_), 2);
    case co::kObjMaxTorque:
    case co::kObjProfileVelocity:
    case co::kObjProfileAcceleration:
    case co::kObjProfileDeceleration: return read_profile_object(index, sub, value, size);
    case co::kObjInterpolationPeriod:
      switch (sub) {
        case 0: return give(2, 1, value, size);
        case 1: return give(ip_value_, 1, value, size);
        case 2: return give(static_cast<std::uint8_t>(ip_exponent_), 1, value, size);
        default: return co::kSdoAbortNoSubindex;
      }
    default: return co::kSdoAbortNoObject;
  }
}

std::uint32_t FakeDrive::read_profile_object(std::uint16_t index, std::uint8_t sub,
                                             std::uint32_t& value,
                                             std::uint8_t& size) const noexcept {
  if (sub != 0) {
    return co::kSdoAbortNoSubindex;
  }
  switch (index) {
    case co::kObjMaxTorque: return give(max_torque_, 2, value, size);
    case co::kObjProfileVelocity: return give(profile_velocity_, 4, value, size);
    case co::kObjProfileAcceleration: return give(profile_accel_, 4, value, size);
    default: return give(profile_decel_, 4, value, size);  // co::kObjProfileDeceleration
  }
}

std::uint32_t FakeDrive::write_profile_object(std::uint16_t index, std::uint32_t value) noexcept {
  switch (index) {
    case co::kObjMaxTorque:
      if (value > 3000U) {
        return co::kSdoAbortValueRange;  // 300 % of rated: the fake's peak
      }
      max_torque_ = static_cast<std::uint16_t>(value);
      return 0;
    case co::kObjProfileVelocity: profile_velocity_ = value; return 0;
    case co::kObjProfileAcceleration:
    case co::kObjProfileDeceleration:
      if (value == 0) {
        return co::kSdoAbortValueRange;
      }
      (index == co::kObjProfileAcceleration ? profile_accel_ : profile_decel_) = value;
      return 0;
    default: return co::kSdoAbortNoObject;
  }
}

std::uint32_t FakeDrive::read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                     std::uint8_t& size) const noexcept {
  PdoObject o;
  if (pdo_object(index, o)) {
    const Pdo& p = o.rpdo ? rpdo_[o.n] : tpdo_[o.n];
    return o.mapping ? read_pdo_map(p, sub, value, size) : read_pdo_comm(p, sub, value, size);
  }
  return index < kDriveAreaStart ? read_comm_object(index, sub, value, size)
                                 : read_drive_object(index, sub, value, size);
}

// 0x1400.. / 0x1800..: the COB-ID (valid bit 31; the id changes only while invalid, and
// a valid PDO needs a valid mapping) and the transmission type.
std::uint32_t FakeDrive::write_pdo_comm(Pdo& p, bool rpdo, std::uint8_t sub,
                                        std::uint32_t value) noexcept {
  if (sub == 0) {
    return co::kSdoAbortReadOnly;
  }
  if (sub != 1) {
    if (!valid_transmission_type(value)) {
      return co::kSdoAbortValueRange;
    }
    p.transmission_type = static_cast<std::uint8_t>(value);
    return 0;
  }
  if ((value & kCobExtendedBit) != 0 || (value & kCobHighIdBits) != 0) {
    return co::kSdoAbortValueRange;  // extended ids are not supported
  }
  const bool valid_now = (p.cob_id & co::kCobInvalid) == 0;
  const bool valid_new = (value & co::kCobInvalid) == 0;
  if (valid_now && valid_new && (value & kCanSffMask) != (p.cob_id & kCanSffMask)) {
    return co::kSdoAbortValueRange;  // change the id only while the PDO is invalid
  }
  if (valid_new) {
    const std::uint32_t a = check_mapping(p, p.count, rpdo);
    if (a != 0) {
      return a;
    }
  }
  p.cob_id = value & (co::kCobInvalid | kCanSffMask);
  p.pending = false;
  p.sync_countdown = 0;
  return 0;
}

// 0x1600.. / 0x1A00..: remap only while the PDO is invalid, entries only while sub0 = 0.
std::uint32_t FakeDrive::write_pdo_map(Pdo& p, bool rpdo, std::uint8_t sub,
                                       std::uint32_t value) noexcept {
  if ((p.cob_id & co::kCobInvalid) == 0) {
    return co::kSdoAbortDeviceState;  // remap only while the PDO is invalid
  }
  if (sub == 0) {
    if (value > kMapEntries) {
      return co::kSdoAbortValueRange;
    }
    const auto n = static_cast<std::uint8_t>(value);
    const std::uint32_t a = check_mapping(p, n, rpdo);
    if (a != 0) {
      return a;
    }
    p.count = n;
    return 0;
  }
  if (p.count != 0) {
    return co::kSdoAbortDeviceState;  // entries change only while sub0 = 0
  }
  if (mappable_type(value, rpdo) == ValueType::kNone) {
    return co::kSdoAbortNotMappable;
  }
  p.map[sub - 1U] = value;
  return 0;
}

// The communication profile area outside the PDO objects (read succeeded: it exists).
std::uint32_t FakeDrive::write_comm_object(std::uint16_t index, std::uint8_t sub,
                                           std::uint32_t value) noexcept {
  switch (index) {
    case co::kObjSyncCobId:
      if ((value & kCobHighIdBits) != 0) {
        return co::kSdoAbortValueRange;
      }
      sync_cob_ = value;
      return 0;
    case co::kObjCyclePeriod: cycle_period_us_ = value; return 0;
    case co::kObjConsumerHeartbeat:
      if (sub == 0) {
        return co::kSdoAbortReadOnly;
      }
      if (((value >> 16U) & 0xFFU) > co::kMaxNodeId || (value >> 24U) != 0) {
        return co::kSdoAbortValueRange;
      }
      consumer_heartbeat_ = value;
      master_heartbeat_ns_ = -1;
      consumer_tripped_ = false;
      return 0;
    case co::kObjProducerHeartbeat:
      heartbeat_ms_ = static_cast<std::uint16_t>(value);
      next_heartbeat_ns_ = last_ns_ + static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000;
      return 0;
    case co::kObjSyncOverflow:
      if (value == 1 || value > 240) {
        return co::kSdoAbortValueRange;
      }
      sync_overflow_ = static_cast<std::uint8_t>(value);
      return 0;
    default: return co::kSdoAbortReadOnly;  // the object exists (read succeeded) but is RO
  }
}

// 0x6060, 0x605A, 0x60C2: the values this drive offers, and not while they are in use.
std::uint32_t FakeDrive::write_mode_object(std::uint16_t index, std::uint8_t sub,
                                           std::uint32_t value) noexcept {
  const auto i8 = static_cast<std::int8_t>(static_cast<std::uint8_t>(value));
  switch (index) {
    case co::kObjModesOfOperation:
      if (i8 != co::kModeCsp && i8 != co::kModeProfilePosition && i8 != 0) {
        return co::kSdoAbortValueRange;  // this drive offers CSP and profile position
      }
      if (state_ == Cia402State::kOperationEnabled && i8 != mode_) {
        return co::kSdoAbortDeviceState;
      }
      mode_ = i8;
      return 0;
    case co::kObjQuickStopOptionCode: {
      const auto code = static_cast<std::int16_t>(static_cast<std::uint16_t>(value));
      if (code != 0 && code != 2 && code != 6) {
        return co::kSdoAbortValueRange;  // this drive offers 0, 2 and 6
      }
      if (state_ == Cia402State::kQuickStopActive) {
        return co::kSdoAbortDeviceState;
      }
      qs_option_ = code;
      return 0;
    }
    default:  // co::kObjInterpolationPeriod
      if (sub == 0) {
        return co::kSdoAbortReadOnly;
      }
      if (sub == 1) {
        ip_value_ = static_cast<std::uint8_t>(value);
        return 0;
      }
      if (i8 < -9 || i8 > 0) {
        return co::kSdoAbortValueRange;
      }
      ip_exponent_ = i8;
      return 0;
  }
}

// The drive profile area (read succeeded, or the write-only fault injection).
std::uint32_t FakeDrive::write_drive_object(std::uint16_t index, std::uint8_t sub,
                                            std::uint32_t value) noexcept {
  switch (index) {
    case co::kObjFaultInject: inject_fault(static_cast<std::uint16_t>(value)); return 0;
    case co::kObjControlword: apply_controlword(static_cast<std::uint16_t>(value)); return 0;
    case co::kObjModesOfOperation:
    case co::kObjQuickStopOptionCode:
    case co::kObjInterpolationPeriod: return write_mode_object(index, sub, value);
    case co::kObjFollowingErrorWindow: fe_window_ = value; return 0;
    case co::kObjFollowingErrorTimeout:
      fe_timeout_ms_ = static_cast<std::uint16_t>(value);
      return 0;
    case co::kObjTargetPosition: target_ = static_cast<std::int32_t>(value); return 0;
    case co::kObjMaxTorque:
    case co::kObjProfileVelocity:
    case co::kObjProfileAcceleration:
    case co::kObjProfileDeceleration: return write_profile_object(index, value);
    case co::kObjQuickStopDecel:
      if (value == 0) {
        return co::kSdoAbortValueRange;
      }
      qs_decel_ = value;
      return 0;
    default: return co::kSdoAbortReadOnly;  // the object exists (read succeeded) but is RO
  }
}

std::uint32_t FakeDrive::write_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                      std::uint8_t size) noexcept {
  std::uint32_t current = 0;
  std::uint8_t expected = 0;
  if (index == co::kObjFaultInject) {
    if (sub != 0) {
      return co::kSdoAbortNoSubindex;
    }
    expected = 2;
  } else {
    const std::uint32_t a = read_object(index, sub, current, expected);
    if (a != 0) {
      return a;
    }
  }
  if (size != 0 && size != expected) {
    return co::kSdoAbortLength;
  }
  PdoObject o;
  if (pdo_object(index, o)) {
    Pdo& p = o.rpdo ? rpdo_[o.n] : tpdo_[o.n];
    return o.mapping ? write_pdo_map(p, o.rpdo, sub, value) : write_pdo_comm(p, o.rpdo, sub, value);
  }
  return index < kDriveAreaStart ? write_comm_object(index, sub, value)
                                 : write_drive_object(index, sub, value);
}

}  // namespace c3::hal
