#include "c3/hal/canopen/fake_io_node.hpp"

#include "c3/hal/can/can_frame.hpp"

#include "fake_slave.hpp"

namespace c3::hal {

using co::NmtState;

namespace {

constexpr std::uint32_t kDeviceType401 = 0x000F0191;  // CiA 401, digital inputs and outputs
constexpr std::uint32_t kInputsEntry = co::pdo_map_entry(co::kObjDigitalInputs, 1, 8);
constexpr std::uint32_t kOutputsEntry = co::pdo_map_entry(co::kObjDigitalOutputs, 1, 8);
constexpr std::int64_t kMsNs = 1'000'000;

}  // namespace

FakeIoNode::FakeIoNode(const FakeIoNodeConfig& config, CanChannel& channel) noexcept
    : cfg_(config), ch_(&channel), inputs_(config.initial_inputs) {
  reset_communication();
}

ChannelOptions FakeIoNode::default_rx_filter(std::uint8_t node_id, std::uint8_t master_node_id) {
  ChannelOptions o;
  // 5 ids in a kMaxChannelFilters (64) list: the pushes cannot fail.
  (void)o.ids.push_back(co::kCobNmt);
  (void)o.ids.push_back(co::kCobSync);
  (void)o.ids.push_back(co::kCobRpdo[0] + node_id);
  (void)o.ids.push_back(co::kCobSdoRx + node_id);
  (void)o.ids.push_back(co::kCobHeartbeat + master_node_id);
  return o;
}

void FakeIoNode::reset_communication() noexcept {
  heartbeat_ms_ = 0;
  consumer_heartbeat_ = 0;
  rpdo_cob_ = co::kCobRpdo[0] + cfg_.node_id;
  rpdo_type_ = 255;
  rpdo_count_ = 1;
  tpdo_cob_ = co::kCobTpdo[0] + cfg_.node_id;
  tpdo_type_ = 255;
  tpdo_count_ = 1;
  sync_countdown_ = 0;
  rpdo_pending_ = false;
  master_heartbeat_ns_ = -1;
  consumer_tripped_ = false;
  sent_any_ = false;
}

void FakeIoNode::send(const CanFrame& f) noexcept {
  if (!silent_.load(std::memory_order_relaxed)) {
    (void)ch_->send(&f, 1);
  }
}

void FakeIoNode::step(std::int64_t now_ns) noexcept {
  if (!started_) {
    started_ = true;
    boot_at_ns_ = now_ns + cfg_.boot_delay_ns;
  }
  for (;;) {
    const CanIoResult r = ch_->receive(rx_.data(), rx_.size());
    for (std::size_t i = 0; i < r.count; ++i) {
      if (booted_ && !rx_[i].frame.is_error() && !rx_[i].frame.is_extended() &&
          !rx_[i].frame.is_rtr()) {
        handle(rx_[i].frame, now_ns);
      }
    }
    if (r.count < rx_.size()) {
      break;
    }
  }
  if (!booted_ && now_ns >= boot_at_ns_) {
    booted_ = true;
    nmt_ = NmtState::kPreOperational;
    send(co::make_heartbeat(cfg_.node_id, NmtState::kBootUp));
    ++counters_.heartbeats;
    next_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(heartbeat_ms_) * kMsNs;
  }
  if (!booted_) {
    return;
  }
  run_heartbeats(now_ns);
  // Event-driven TPDO (254/255): on every change of the inputs, and once when started.
  const bool event_driven = tpdo_type_ >= 254;
  if (nmt_ == NmtState::kOperational && event_driven && (tpdo_cob_ & co::kCobInvalid) == 0 &&
      (!sent_any_ || inputs() != last_sent_inputs_)) {
    send_tpdo();
  }
}

void FakeIoNode::run_heartbeats(std::int64_t now_ns) noexcept {
  if (fake_slave::heartbeat_due(now_ns, heartbeat_ms_, next_heartbeat_ns_)) {
    send(co::make_heartbeat(cfg_.node_id, nmt_));
    ++counters_.heartbeats;
  }
  // The master's heartbeat, once seen, must keep coming; else the outputs go to their
  // error values (0x6206 selects which, 0x6207 says what).
  if (fake_slave::consumer_timed_out(now_ns, consumer_heartbeat_, master_heartbeat_ns_,
                                     consumer_tripped_)) {
    const auto out =
        static_cast<std::uint8_t>((outputs() & ~error_mode_) | (error_value_ & error_mode_));
    outputs_.store(out, std::memory_order_relaxed);
    co::Emergency e;
    e.error_code = co::kEmcyHeartbeatError;
    send(co::make_emcy(cfg_.node_id, e));
    ++counters_.emcy;
  }
}

void FakeIoNode::send_tpdo() noexcept {
  CanFrame f;
  f.id = tpdo_cob_ & kCanSffMask;
  f.len = 1;
  f.data[0] = inputs();
  last_sent_inputs_ = f.data[0];
  sent_any_ = true;
  send(f);
  ++counters_.tpdos;
}

void FakeIoNode::handle(const CanFrame& f, std::int64_t now_ns) noexcept {
  switch (fake_slave::classify(f.id, cfg_.node_id, consumer_heartbeat_, nmt_, co::kCobSync)) {
    case fake_slave::Frame::kNmt: handle_nmt(f, now_ns); return;
    case fake_slave::Frame::kConsumedHeartbeat:
      master_heartbeat_ns_ = now_ns;
      consumer_tripped_ = false;
      return;
    case fake_slave::Frame::kSdo: handle_sdo(f); return;
    case fake_slave::Frame::kSync: handle_sync(); return;
    case fake_slave::Frame::kIgnore: return;
    case fake_slave::Frame::kPdo: break;
  }
  if ((rpdo_cob_ & co::kCobInvalid) == 0 && f.id == (rpdo_cob_ & kCanSffMask) && f.len >= 1) {
    ++counters_.rpdos;
    if (rpdo_type_ <= 240U) {
      rpdo_pending_ = true;  // the newest value, at the next SYNC
      rpdo_value_ = f.data[0];
    } else {
      outputs_.store(f.data[0], std::memory_order_relaxed);
    }
  }
}

void FakeIoNode::handle_nmt(const CanFrame& f, std::int64_t now_ns) noexcept {
  co::NmtCommand c{};
  if (!fake_slave::nmt_command(f, cfg_.node_id, c) || fake_slave::nmt_state_change(c, nmt_)) {
    return;
  }
  // Reset node or reset communication: every object here is a communication one.
  reset_communication();
  booted_ = false;
  nmt_ = NmtState::kBootUp;
  boot_at_ns_ =
      now_ns + (c == co::NmtCommand::kResetNode ? cfg_.boot_delay_ns : cfg_.reset_comm_delay_ns);
}

void FakeIoNode::handle_sync() noexcept {
  ++counters_.syncs;
  if (rpdo_pending_) {
    rpdo_pending_ = false;
    outputs_.store(rpdo_value_, std::memory_order_relaxed);
  }
  if ((tpdo_cob_ & co::kCobInvalid) != 0 || tpdo_type_ == 0 || tpdo_type_ > 240U) {
    return;
  }
  if (sync_countdown_ == 0) {
    sync_countdown_ = tpdo_type_;
  }
  if (--sync_countdown_ == 0) {
    send_tpdo();
  }
}

void FakeIoNode::handle_sdo(const CanFrame& f) noexcept {
  const auto r = co::decode_sdo(f, false);
  if (!r.ok()) {
    return;  // not an expedited request this node answers
  }
  const co::SdoMessage& m = r.value();
  ++counters_.sdo_requests;
  std::uint32_t abort = co::kSdoAbortCommand;
  if (m.kind == co::SdoKind::kUploadRequest) {
    std::uint32_t value = 0;
    std::uint8_t size = 0;
    abort = read_object(m.index, m.sub, value, size);
    if (abort == 0) {
      send(co::make_sdo_upload_response(cfg_.node_id, m.index, m.sub, value, size));
      return;
    }
  } else if (m.kind == co::SdoKind::kDownloadRequest) {
    abort = write_object(m.index, m.sub, m.value);
    if (abort == 0) {
      send(co::make_sdo_download_response(cfg_.node_id, m.index, m.sub));
      return;
    }
  } else if (m.kind == co::SdoKind::kAbort) {
    return;
  }
  ++counters_.sdo_aborts;
  send(co::make_sdo_abort(cfg_.node_id, m.index, m.sub, abort, true));
}

std::uint32_t FakeIoNode::read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                      std::uint8_t& size) const noexcept {
  size = 1;
  switch (index) {
    case co::kObjDeviceType:
      value = kDeviceType401;
      size = 4;
      return sub == 0 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjProducerHeartbeat:
      value = heartbeat_ms_;
      size = 2;
      return sub == 0 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjConsumerHeartbeat:
      value = consumer_heartbeat_;
      size = 4;
      return sub == 1 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjRpdoComm:
      value = sub == 1 ? rpdo_cob_ : rpdo_type_;
      size = sub == 1 ? 4 : 1;
      return sub == 1 || sub == 2 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjTpdoComm:
      value = sub == 1 ? tpdo_cob_ : tpdo_type_;
      size = sub == 1 ? 4 : 1;
      return sub == 1 || sub == 2 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjRpdoMap:
      value = sub == 0 ? rpdo_count_ : kOutputsEntry;
      size = sub == 0 ? 1 : 4;
      return sub <= 1 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjTpdoMap:
      value = sub == 0 ? tpdo_count_ : kInputsEntry;
      size = sub == 0 ? 1 : 4;
      return sub <= 1 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjDigitalInputs: value = inputs(); return sub == 1 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjDigitalOutputs: value = outputs(); return sub == 1 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjOutputErrorMode:
      value = error_mode_;
      return sub == 1 ? 0 : co::kSdoAbortNoSubindex;
    case co::kObjOutputErrorValue:
      value = error_value_;
      return sub == 1 ? 0 : co::kSdoAbortNoSubindex;
    default: return co::kSdoAbortNoObject;
  }
}

std::uint32_t FakeIoNode::write_object(std::uint16_t index, std::uint8_t sub,
                                       std::uint32_t value) noexcept {
  const auto u8 = static_cast<std::uint8_t>(value & 0xFFU);
  switch (index) {
    case co::kObjDeviceType: return co::kSdoAbortReadOnly;
    case co::kObjProducerHeartbeat:
      heartbeat_ms_ = static_cast<std::uint16_t>(value & 0xFFFFU);
      return 0;
    case co::kObjConsumerHeartbeat:
      if (sub != 1) {
        return co::kSdoAbortNoSubindex;
      }
      consumer_heartbeat_ = value;
      return 0;
    case co::kObjRpdoComm:
    case co::kObjTpdoComm: {
      std::uint32_t& cob = index == co::kObjRpdoComm ? rpdo_cob_ : tpdo_cob_;
      std::uint8_t& type = index == co::kObjRpdoComm ? rpdo_type_ : tpdo_type_;
      if (sub == 1) {
        cob = value;
      } else if (sub == 2) {
        type = u8;
        sync_countdown_ = 0;
      } else {
        return co::kSdoAbortNoSubindex;
      }
      return 0;
    }
    case co::kObjRpdoMap:
    case co::kObjTpdoMap: {
      // Fixed mappings: the count may be 0 or 1, the entry only the node's own object.
      const bool rpdo = index == co::kObjRpdoMap;
      const std::uint32_t cob = rpdo ? rpdo_cob_ : tpdo_cob_;
      if ((cob & co::kCobInvalid) == 0) {
        return co::kSdoAbortDeviceState;  // remap only while the PDO is invalid (CiA 301)
      }
      if (sub == 0) {
        if (u8 > 1) {
          return co::kSdoAbortMappingLength;
        }
        (rpdo ? rpdo_count_ : tpdo_count_) = u8;
        return 0;
      }
      if (sub != 1) {
        return co::kSdoAbortNoSubindex;
      }
      return value == (rpdo ? kOutputsEntry : kInputsEntry) ? 0 : co::kSdoAbortNotMappable;
    }
    case co::kObjDigitalInputs: return co::kSdoAbortReadOnly;
    case co::kObjDigitalOutputs:
      if (sub != 1) {
        return co::kSdoAbortNoSubindex;
      }
      outputs_.store(u8, std::memory_order_relaxed);
      return 0;
    case co::kObjOutputErrorMode:
    case co::kObjOutputErrorValue:
      if (sub != 1) {
        return co::kSdoAbortNoSubindex;
      }
      (index == co::kObjOutputErrorMode ? error_mode_ : error_value_) = u8;
      return 0;
    default: return co::kSdoAbortNoObject;
  }
}

}  // namespace c3::hal
