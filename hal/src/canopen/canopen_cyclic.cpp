// The cyclic exchange of CanOpenBus (RT): see canopen_master.hpp for the seam and
// canopen_bus.hpp for the contract. Nothing here allocates, locks, blocks or logs.
#include <algorithm>
#include <array>
#include <cmath>

#include "c3/kin/robot.hpp"

#include "canopen_master.hpp"

namespace c3::hal::canopen_internal {

using co::Cia402State;
using co::NmtState;

namespace {

BusStatus from_can(CanStatus s) noexcept {
  switch (s) {
    case CanStatus::kOk: return BusStatus::kOk;
    case CanStatus::kTxFull: return BusStatus::kTxOverrun;
    case CanStatus::kInvalidArgument: return BusStatus::kInvalidArgument;
    case CanStatus::kUnsupported: return BusStatus::kUnsupported;
    default: return BusStatus::kIoError;
  }
}

}  // namespace

// --- MasterState -----------------------------------------------------------------------

void MasterState::log_frame(std::size_t b, std::int64_t t, const CanFrame& f) noexcept {
  if (log.is_open()) {
    // false = the ring was full: the frame is counted in log.dropped() (diagnostics).
    (void)log.log(static_cast<std::uint8_t>(b), t, f);
  }
}

std::uint32_t MasterState::arm_faults(std::size_t a) const noexcept {
  std::uint32_t f = 0;
  for (const Node& n : nodes) {
    if (n.arm == a) {
      f |= n.faults | buses[n.bus].faults;
    }
  }
  return f;
}

// --- start, commands -------------------------------------------------------------------

void CyclicExchange::start() noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    arms_[a] = ArmState{};
  }
  sp_active_.fill(false);
  for (const Node& n : m_.nodes) {
    sp_counts_[n.joint] = n.pos;
  }
  ticks_ = 0;
  exchanges_ = 0;
  sample_seq_ = 0;
  started_ = false;
  reset_requested_ = false;
  reset_phase_ = 0;
}

BusStatus CyclicExchange::command_arm(kin::Arm arm, std::size_t& a) const noexcept {
  if (!m_.open) {
    return BusStatus::kNotOpen;
  }
  a = kin::index(arm);
  return a < kin::kArms ? BusStatus::kOk : BusStatus::kInvalidArgument;
}

BusStatus CyclicExchange::request_power(kin::Arm arm, bool on) noexcept {
  std::size_t a = 0;
  if (const BusStatus st = command_arm(arm, a); st != BusStatus::kOk) {
    return st;
  }
  ArmState& s = arms_[a];
  if (s.intent == Intent::kDisableNow && (!on || s.power != PowerState::kOff)) {
    // Stop category 0 stands until every drive is off; only then may servo on follow.
    return on ? BusStatus::kFault : BusStatus::kOk;
  }
  if (s.qs || s.intent == Intent::kQuickStop) {
    // A quick stop is a complete stop-then-power-off request: servo off cannot turn it
    // into a normal disable (0x0007 while the drive ramps), and servo on waits for it.
    return on ? BusStatus::kFault : BusStatus::kOk;
  }
  if (on) {
    if ((m_.arm_faults(a) & kCanOpenStopFaults) != 0 || reset_phase_ != 0 || reset_requested_) {
      return BusStatus::kFault;
    }
    if (s.intent != Intent::kOn) {
      s.intent = Intent::kOn;
      s.intent_ns = last_now_;
      if (s.power != PowerState::kOn) {
        s.power = PowerState::kEnabling;
      }
    }
  } else if (s.intent != Intent::kOff) {
    s.intent = Intent::kOff;
    s.intent_ns = last_now_;
    if (s.power == PowerState::kOn || s.power == PowerState::kEnabling) {
      s.power = PowerState::kDisabling;
    }
  }
  return BusStatus::kOk;
}

BusStatus CyclicExchange::quick_stop(kin::Arm arm) noexcept {
  std::size_t a = 0;
  if (const BusStatus st = command_arm(arm, a); st != BusStatus::kOk) {
    return st;
  }
  ArmState& s = arms_[a];
  if (s.intent == Intent::kDisableNow) {
    return BusStatus::kOk;  // power is already being removed: no ramp now
  }
  // Also in a fault reaction: the intent outlives the fault, so a fault reset during the
  // ramp does not end the quick stop early.
  begin_quick_stop(a, last_now_);
  s.intent = Intent::kQuickStop;
  s.intent_ns = last_now_;
  if (s.power == PowerState::kOn || s.power == PowerState::kEnabling) {
    s.power = PowerState::kDisabling;
  }
  return BusStatus::kOk;
}

BusStatus CyclicExchange::disable_now(kin::Arm arm) noexcept {
  std::size_t a = 0;
  if (const BusStatus st = command_arm(arm, a); st != BusStatus::kOk) {
    return st;
  }
  ArmState& s = arms_[a];
  s.qs = false;  // no ramp: 0x0000 to every drive at the next exchange
  s.intent = Intent::kDisableNow;
  s.intent_ns = last_now_;
  if (s.power == PowerState::kOn || s.power == PowerState::kEnabling) {
    s.power = PowerState::kDisabling;
  }
  return BusStatus::kOk;
}

BusStatus CyclicExchange::request_fault_reset() noexcept {
  if (!m_.open) {
    return BusStatus::kNotOpen;
  }
  reset_requested_ = true;
  return BusStatus::kOk;
}

bool CyclicExchange::begin_shutdown() noexcept {
  bool quick_stopping = false;
  for (ArmState& a : arms_) {
    quick_stopping = quick_stopping || a.qs;
    if (a.intent != Intent::kQuickStop && a.intent != Intent::kDisableNow) {
      a.intent = Intent::kOff;
    }
  }
  return quick_stopping;
}

// --- read_feedback ---------------------------------------------------------------------

BusStatus CyclicExchange::read_feedback(std::int64_t now, Feedback& out) noexcept {
  if (!m_.open) {
    return BusStatus::kNotOpen;
  }
  last_now_ = now;
  BusStatus st = BusStatus::kOk;
  for (std::size_t b = 0; b < m_.bus_count; ++b) {
    if (drain_bus(b) != BusStatus::kOk) {
      st = BusStatus::kIoError;
    }
  }
  if (!started_) {
    start_supervision(now);
  }
  supervise_heartbeats(now);
  if (m_.is_exchange_tick(ticks_)) {
    if (exchanges_ > 0) {
      close_cycle();
    }
    process_reset(now);
    step_power(now);
  }
  fill(out);
  return st;
}

// Receives and dispatches what waits on bus b's cyclic channel; accounts for receive-queue
// drops. kIoError when a receive failed (and kFaultBusError is latched).
BusStatus CyclicExchange::drain_bus(std::size_t b) noexcept {
  Bus& bus = m_.buses[b];
  BusStatus st = BusStatus::kOk;
  // Before the first tick the backlog is history, and it must not reach the running
  // system: SocketCAN reports drops (SO_RXQ_OVFL) only with the frames queued after
  // them, so a backlog left for later ticks would turn start-up latency into
  // kFaultRxOverflow there, and its old heartbeats into kFaultHeartbeatLost.
  const std::size_t batches = started_ ? kMaxRxBatchesPerRead : kMaxRxBatchesAtStart;
  std::size_t got = 0;
  for (std::size_t k = 0; k < batches; ++k) {
    const CanIoResult r = bus.cyclic->receive(bus.rx.data(), bus.rx.size());
    got += r.count;
    if (r.status != CanStatus::kOk) {
      st = BusStatus::kIoError;
      bus.faults |= kFaultBusError;
    }
    bus.frames_received += r.count;
    for (std::size_t i = 0; i < r.count; ++i) {
      m_.log_frame(b, bus.rx[i].timestamp_ns, bus.rx[i].frame);
      dispatch(b, bus.rx[i]);
    }
    if (r.count < bus.rx.size()) {
      break;
    }
  }
  const std::uint64_t dropped = bus.cyclic->rx_dropped();
  if (!started_) {
    bus.absorb_drop_report = true;  // the start drain emptied the queue (or tried to)
  } else if (bus.absorb_drop_report && got > 0) {
    bus.absorb_drop_report = false;
    bus.rx_dropped_seen = dropped;  // pre-start drops, reported by the first new frame
  }
  if (dropped != bus.rx_dropped_seen) {
    if (started_) {
      bus.faults |= kFaultRxOverflow;
    }
    bus.rx_dropped_seen = dropped;
  }
  return st;
}

// Heartbeat supervision starts with the cyclic task; drops before it (the time between
// open() and the first tick) are not faults of the running system.
void CyclicExchange::start_supervision(std::int64_t now) noexcept {
  started_ = true;
  for (Node& n : m_.nodes) {
    n.hb_ns = std::max(n.hb_ns, now);
    n.state_since_ns = now;
  }
  m_.io.hb_ns = std::max(m_.io.hb_ns, now);
  for (GripNode& g : m_.grips) {
    g.hb_ns = std::max(g.hb_ns, now);
    g.state_since_ns = now;
  }
}

void CyclicExchange::supervise_heartbeats(std::int64_t now) noexcept {
  for (Node& n : m_.nodes) {
    if (now - n.hb_ns > m_.hb_timeout_ns) {
      n.faults |= kFaultHeartbeatLost;
    }
  }
  for (GripNode& g : m_.grips) {
    if (g.enabled && now - g.hb_ns > m_.hb_timeout_ns) {
      g.faults |= kFaultHeartbeatLost;  // the gripper's own: reported, never an arm stop
    }
  }
}

void CyclicExchange::on_error_frame(Bus& bus, const CanFrame& f) noexcept {
  ++bus.error_frames;
  const CanErrorInfo e = decode_error_frame(f);
  if (e.bus_off) {
    bus.bus_off = true;
    bus.faults |= kFaultBusOff;
  }
  if (e.restarted) {
    bus.bus_off = false;
  }
  if (e.rx_overflow) {
    bus.faults |= kFaultRxOverflow;
  }
  if (e.tx_overflow) {
    bus.faults |= kFaultTxOverrun;
  }
  if (e.error_passive || e.error_warning || e.no_ack || e.tx_timeout || e.protocol ||
      e.transceiver || e.bus_error) {
    bus.faults |= kFaultBusError;
  }
}

void CyclicExchange::on_tpdo(Bus& bus, Node& n, const CanRxFrame& rx) noexcept {
  const auto r = co::decode_tpdo_csp(rx.frame, m_.cfg.torque_feedback);
  if (!r.ok()) {
    ++n.malformed;
    n.faults |= kFaultProtocol;
    return;
  }
  const co::CspFeedback& fb = r.value();
  ++n.tpdo_rx;
  n.sw = fb.statusword;
  n.pos = fb.position_counts;
  n.torque = fb.torque_permille;
  n.last_tpdo_ns = rx.timestamp_ns;
  ++sample_seq_;
  const std::int64_t age = rx.timestamp_ns - bus.sync_ns;
  const bool on_time = bus.syncs > 0 && age >= 0 && age <= m_.deadline_ns;
  if (bus.syncs > 0 && !on_time) {
    ++n.tpdo_late;
  }
  const Cia402State s = co::decode_statusword(n.sw);
  if (on_time && !n.got_on_time) {
    n.got_on_time = true;
    bool fresh = false;
    if (n.have_prev && bus.sync_ns > n.prev_sync_ns) {
      n.qd_counts_s = static_cast<double>(n.pos - n.prev_pos) * 1e9 /
                      static_cast<double>(bus.sync_ns - n.prev_sync_ns);
      fresh = true;
    }
    // Standstill in quick stop: the drive's own ramp has ended (velocity from two
    // consecutive SYNC samples, so a drive that reports no velocity object works too).
    if (s == Cia402State::kQuickStopActive && fresh &&
        std::abs(n.qd_counts_s) <= n.still_counts_s) {
      ++n.still;
    } else {
      n.still = 0;
    }
    n.have_prev = true;
    n.prev_pos = n.pos;
    n.prev_sync_ns = bus.sync_ns;
    n.sample_sync_ns = bus.sync_ns;
  }
  if (s != n.state) {
    n.state = s;
    n.state_since_ns = rx.timestamp_ns;
  }
  if (is_faulted(s)) {
    n.faults |= kFaultDrive;
  }
  if (m_.cfg.monitor.report_warnings && (n.sw & co::kSwWarning) != 0) {
    n.faults |= kFaultWarning;
  }
  if (s == Cia402State::kOperationEnabled && (n.sw & co::kSwCspFollowingError) != 0) {
    n.faults |= kFaultFollowingError;
  }
}

void CyclicExchange::on_emcy(Node& n, const CanFrame& f) noexcept {
  const auto e = co::decode_emcy(f);
  if (!e.ok()) {
    ++n.malformed;
    n.faults |= kFaultProtocol;
    return;
  }
  ++n.emcy_rx;
  n.emcy_code = e.value().error_code;
  if (e.value().error_code != co::kEmcyNoError) {
    n.faults |= kFaultEmergency;
  }
}

void CyclicExchange::on_heartbeat(Node& n, const CanRxFrame& rx) noexcept {
  const auto h = co::decode_heartbeat(rx.frame);
  if (!h.ok()) {
    ++n.malformed;
    n.faults |= kFaultProtocol;
    return;
  }
  n.hb_ns = std::max(n.hb_ns, rx.timestamp_ns);  // a late-read old frame is no news
  n.nmt = h.value();
  if (h.value() != NmtState::kOperational) {
    n.faults |= kFaultProtocol;  // the node rebooted or left operational
  }
}

void CyclicExchange::on_io_frame(Bus& bus, const CanRxFrame& rx) noexcept {
  IoNode& io = m_.io;
  const CanFrame& f = rx.frame;
  const std::uint32_t fn = f.id & ~kNodeIdMask;
  if (fn == co::kCobTpdo[0]) {
    if (f.len < 1) {
      ++io.malformed;  // counted and dropped: the inputs stand as last read
      return;
    }
    io.inputs = f.data[0];
    io.last_tpdo_ns = rx.timestamp_ns;
    io.heard = true;
    ++io.tpdo_rx;
    const std::int64_t age = rx.timestamp_ns - bus.sync_ns;
    io.got_on_time = io.got_on_time || (bus.syncs > 0 && age >= 0 && age <= m_.deadline_ns);
  } else if (fn == co::kCobHeartbeat) {
    const auto h = co::decode_heartbeat(f);
    if (!h.ok()) {
      ++io.malformed;
      return;
    }
    io.hb_ns = std::max(io.hb_ns, rx.timestamp_ns);
    io.nmt = h.value();
  } else if (fn == co::kCobEmcy) {
    ++io.emcy_rx;
  } else {
    ++bus.unexpected;
  }
}

void CyclicExchange::on_grip_tpdo(Bus& bus, GripNode& g, const CanRxFrame& rx) noexcept {
  const auto r = co::decode_tpdo_csp(rx.frame, false);  // statusword + position, 6 bytes
  if (!r.ok()) {
    ++g.malformed;
    g.faults |= kFaultProtocol;
    return;
  }
  ++g.tpdo_rx;
  g.sw = r.value().statusword;
  g.pos = r.value().position_counts;
  g.last_tpdo_ns = rx.timestamp_ns;
  g.heard = true;
  const std::int64_t age = rx.timestamp_ns - bus.sync_ns;
  g.got_on_time = g.got_on_time || (bus.syncs > 0 && age >= 0 && age <= m_.deadline_ns);
  const Cia402State s = co::decode_statusword(g.sw);
  if (s != g.state) {
    g.state = s;
    g.state_since_ns = rx.timestamp_ns;
  }
  if (is_faulted(s)) {
    g.faults |= kFaultDrive;
  }
}

void CyclicExchange::on_grip_frame(Bus& bus, GripNode& g, const CanRxFrame& rx) noexcept {
  const CanFrame& f = rx.frame;
  const std::uint32_t fn = f.id & ~kNodeIdMask;
  if (f.id == g.cob_tpdo) {
    on_grip_tpdo(bus, g, rx);
  } else if (fn == co::kCobHeartbeat) {
    const auto h = co::decode_heartbeat(f);
    if (!h.ok()) {
      ++g.malformed;
      g.faults |= kFaultProtocol;
      return;
    }
    g.hb_ns = std::max(g.hb_ns, rx.timestamp_ns);
    g.nmt = h.value();
    if (h.value() != NmtState::kOperational) {
      g.faults |= kFaultProtocol;  // rebooted or left operational
    }
  } else if (fn == co::kCobEmcy) {
    const auto e = co::decode_emcy(f);
    ++g.emcy_rx;
    if (!e.ok()) {
      ++g.malformed;
      g.faults |= kFaultProtocol;
    } else if (e.value().error_code != co::kEmcyNoError) {
      g.emcy_code = e.value().error_code;
      g.faults |= kFaultEmergency;
    }
  } else {
    ++bus.unexpected;
  }
}

void CyclicExchange::dispatch(std::size_t b, const CanRxFrame& rx) noexcept {
  Bus& bus = m_.buses[b];
  const CanFrame& f = rx.frame;
  if (f.is_error()) {
    on_error_frame(bus, f);
    return;
  }
  const std::uint32_t nid = f.id & kNodeIdMask;
  if (m_.io.enabled && b == m_.io.bus && nid == m_.io.id && !f.is_extended() && !f.is_rtr()) {
    on_io_frame(bus, rx);
    return;
  }
  if (GripNode* g = f.is_extended() || f.is_rtr() ? nullptr : m_.grip_at(b, nid)) {
    on_grip_frame(bus, *g, rx);
    return;
  }
  const std::uint32_t fn = f.id & ~kNodeIdMask;
  const int j = nid == 0 ? -1 : bus.joint_of_node[nid];
  if (f.is_extended() || f.is_rtr() || j < 0) {
    ++bus.unexpected;
    return;
  }
  Node& n = m_.nodes[static_cast<std::size_t>(j)];
  if (f.id == n.cob_tpdo) {
    on_tpdo(bus, n, rx);
  } else if (fn == co::kCobEmcy) {
    on_emcy(n, f);
  } else if (fn == co::kCobHeartbeat) {
    on_heartbeat(n, rx);
  } else {
    ++bus.unexpected;
  }
}

void CyclicExchange::close_grip_cycles() noexcept {
  for (GripNode& g : m_.grips) {
    if (!g.enabled || m_.buses[g.bus].syncs == 0) {
      continue;
    }
    if (g.got_on_time) {
      g.misses = 0;
    } else {
      ++g.tpdo_missed;
      if (++g.misses >= kGripperPdoEverySyncs * m_.cfg.timing.tpdo_miss_limit) {
        g.faults |= kFaultFeedbackMissing;
      }
    }
    g.got_on_time = false;
  }
}

// End of a SYNC cycle (at the exchange tick, before the next SYNC).
void CyclicExchange::close_cycle() noexcept {
  const CanOpenConfig& cfg = m_.cfg;
  close_grip_cycles();
  if (m_.io.enabled && m_.buses[m_.io.bus].syncs > 0) {
    m_.io.misses = m_.io.got_on_time ? 0 : m_.io.misses + 1;
    m_.io.got_on_time = false;
  }
  for (Node& n : m_.nodes) {
    if (m_.buses[n.bus].syncs == 0) {
      continue;
    }
    if (n.got_on_time) {
      n.misses = 0;
    } else {
      ++n.misses;
      ++n.tpdo_missed;
      if (n.misses >= cfg.timing.tpdo_miss_limit) {
        n.faults |= kFaultFeedbackMissing;
      }
    }
    // Frozen feedback: bit-identical positions while the target keeps moving.
    const bool watching = cfg.monitor.frozen_cycles > 0 && n.follow && n.got_on_time;
    if (!watching || n.pos != n.frozen_ref) {
      n.frozen_ref = n.pos;
      n.frozen_n = 0;
      n.frozen_motion = 0.0;
    } else {
      ++n.frozen_n;
      n.frozen_motion +=
          std::abs(static_cast<double>(n.target) - static_cast<double>(n.last_cycle_target));
      if (n.frozen_n >= cfg.monitor.frozen_cycles &&
          n.frozen_motion >= cfg.monitor.frozen_min_motion_rad * n.scaling.counts_per_rad()) {
        n.faults |= kFaultFeedbackFrozen;
      }
    }
    n.last_cycle_target = n.target;
    n.got_on_time = false;
  }
}

// A fault reset clears a gripper's faults as a drive's: what still holds stays latched.
void CyclicExchange::reset_grip_faults(std::int64_t now, bool phase_start) noexcept {
  for (GripNode& g : m_.grips) {
    if (!phase_start) {
      if (!is_faulted(g.state)) {
        g.faults &= ~kFaultDrive;
      }
      continue;
    }
    std::uint32_t keep = 0;
    if (now - g.hb_ns > m_.hb_timeout_ns) {
      keep |= kFaultHeartbeatLost;
    }
    if (g.misses >= kGripperPdoEverySyncs) {  // (its TPDO1 comes every few SYNCs)
      keep |= kFaultFeedbackMissing;
    }
    if (is_faulted(g.state)) {
      keep |= kFaultDrive;
    }
    g.faults &= keep;
  }
}

void CyclicExchange::process_reset(std::int64_t now) noexcept {
  if (reset_requested_) {
    reset_grip_faults(now, true);
    reset_requested_ = false;
    reset_phase_ = 1;
    reset_started_ns_ = now;
    for (Node& n : m_.nodes) {
      std::uint32_t keep = 0;
      if (now - n.hb_ns > m_.hb_timeout_ns) {
        keep |= kFaultHeartbeatLost;
      }
      if (n.misses > 0) {
        keep |= kFaultFeedbackMissing;
      }
      if (is_faulted(n.state)) {
        keep |= kFaultDrive;
      }
      n.faults &= keep;
      n.frozen_n = 0;
      n.frozen_motion = 0.0;
    }
    for (std::size_t b = 0; b < m_.bus_count; ++b) {
      m_.buses[b].faults &= m_.buses[b].bus_off ? kFaultBusOff : 0U;
    }
  } else if (reset_phase_ >= 3) {
    reset_grip_faults(now, false);
    bool any_faulted = false;
    for (Node& n : m_.nodes) {
      if (is_faulted(n.state)) {
        any_faulted = true;
      } else {
        n.faults &= ~kFaultDrive;
      }
    }
    if (!any_faulted || now - reset_started_ns_ > m_.cfg.power.step_timeout_ns) {
      reset_phase_ = 0;
    }
  }
}

void CyclicExchange::fill(Feedback& out) const noexcept {
  std::int64_t ts = 0;
  std::uint32_t all = 0;
  for (const Node& n : m_.nodes) {
    out.q_rad[n.joint] = counts_to_joint(n.scaling, n.pos);
    out.qd_rad_s[n.joint] =
        static_cast<double>(n.scaling.direction) * n.qd_counts_s / n.scaling.counts_per_rad();
    const std::uint32_t f = n.faults | m_.buses[n.bus].faults;
    out.joint_faults[n.joint] = f;
    all |= f;
    ts = std::max(ts, n.sample_sync_ns != 0 ? n.sample_sync_ns : n.last_tpdo_ns);
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    // A stop fault shows at once, not only at the next exchange.
    out.power[a] =
        (m_.arm_faults(a) & kCanOpenStopFaults) != 0 ? PowerState::kFault : arms_[a].power;
  }
  out.faults = all;
  out.timestamp_ns = ts;
  out.sample_seq = sample_seq_;
  // The safety I/O node: trusted while operational, its heartbeat fresh and its TPDO1 on
  // time (a miss limit as for the drives). The controller judges the bits.
  const IoNode& io = m_.io;
  out.io.present = io.enabled;
  out.io.valid = io.enabled && io.heard && io.nmt == NmtState::kOperational &&
                 last_now_ - io.hb_ns <= m_.hb_timeout_ns &&
                 io.misses < m_.cfg.timing.tpdo_miss_limit;
  out.io.inputs = io.inputs;
  fill_grips(out);
}

void CyclicExchange::fill_grips(Feedback& out) const noexcept {
  for (const GripNode& g : m_.grips) {
    GripperSample& s = out.grip[g.arm];
    if (!g.enabled) {
      s = GripperSample{};
      continue;
    }
    s.present = true;
    s.closed_fraction = m_.cfg.grippers.drive.closed_fraction(g.pos);
    // Trusted while operational, heard lately, on time and enabled.
    s.valid = g.heard && g.nmt == NmtState::kOperational &&
              last_now_ - g.hb_ns <= m_.hb_timeout_ns &&
              g.misses < kGripperPdoEverySyncs * m_.cfg.timing.tpdo_miss_limit &&
              g.state == Cia402State::kOperationEnabled;
    s.faults = g.faults;
  }
}

// --- power state machine ---------------------------------------------------------------

void CyclicExchange::begin_quick_stop(std::size_t a, std::int64_t now) noexcept {
  ArmState& arm = arms_[a];
  if (arm.qs) {
    return;  // one sequence, one timeout: a second request does not extend it
  }
  arm.qs = true;
  arm.qs_start_ns = now;
  for (Node& n : m_.nodes) {
    if (n.arm == a) {
      n.qs_disable = false;
      n.still = 0;
    }
  }
}

// The controlword of one drive during a quick stop: 0x0002 while it moves (operation
// enabled, or quick stop active before standstill), 0x0000 once it stands still, went to
// switch on disabled by itself (0x605A) or ran out of time (kFaultPowerTimeout).
std::uint16_t CyclicExchange::quick_stop_cw(Node& n, const ArmState& arm,
                                            std::int64_t now) noexcept {
  const Cia402State s = n.state;
  if (!is_moving_state(s)) {
    return co::kCwDisableVoltage;
  }
  if (!n.qs_disable) {
    if (s == Cia402State::kQuickStopActive && n.still >= m_.cfg.power.standstill_samples) {
      n.qs_disable = true;
    } else if (now - arm.qs_start_ns > m_.cfg.power.quick_stop_timeout_ns) {
      n.faults |= kFaultPowerTimeout;
      n.qs_disable = true;
    }
  }
  return n.qs_disable ? co::kCwDisableVoltage : co::kCwQuickStop;
}

// The controlword that walks a drive up to operation enabled (intent on); a drive that
// does not get there within power.step_timeout_ns latches kFaultPowerTimeout.
std::uint16_t CyclicExchange::enable_cw(Node& n, std::int64_t since, std::int64_t now) noexcept {
  const Cia402State s = n.state;
  std::uint16_t cw = co::kCwDisableVoltage;
  switch (s) {
    case Cia402State::kSwitchOnDisabled: cw = co::kCwShutdown; break;
    case Cia402State::kReadyToSwitchOn: cw = co::kCwSwitchOn; break;
    case Cia402State::kSwitchedOn:
      n.target = n.pos;  // no jump: the drive starts where it stands
      cw = co::kCwEnableOperation;
      break;
    case Cia402State::kOperationEnabled: cw = co::kCwEnableOperation; break;
    // A drive that quick-stopped by itself keeps its ramp; the power timeout below makes
    // it a stop fault, which finishes the quick stop.
    case Cia402State::kQuickStopActive: cw = co::kCwQuickStop; break;
    default: cw = co::kCwDisableVoltage; break;
  }
  if (s != Cia402State::kOperationEnabled && now - since > m_.cfg.power.step_timeout_ns) {
    n.faults |= kFaultPowerTimeout;
  }
  return cw;
}

// The controlword that walks a drive down to switch on disabled (intent off); a drive
// still in a moving state after power.step_timeout_ns latches kFaultPowerTimeout.
std::uint16_t CyclicExchange::disable_cw(Node& n, std::int64_t since, std::int64_t now) noexcept {
  const Cia402State s = n.state;
  std::uint16_t cw = co::kCwDisableVoltage;
  switch (s) {
    case Cia402State::kOperationEnabled: cw = co::kCwDisableOperation; break;
    case Cia402State::kSwitchedOn:
    case Cia402State::kReadyToSwitchOn: cw = co::kCwShutdown; break;
    default: cw = co::kCwDisableVoltage; break;
  }
  if (is_moving_state(s) && now - since > m_.cfg.power.step_timeout_ns) {
    n.faults |= kFaultPowerTimeout;
  }
  return cw;
}

std::uint16_t CyclicExchange::node_controlword(Node& n, const ArmState& arm,
                                               std::int64_t now) noexcept {
  const std::int64_t since = std::max(n.state_since_ns, arm.intent_ns);
  std::uint16_t cw = co::kCwDisableVoltage;
  if (arm.intent == Intent::kDisableNow) {
    cw = co::kCwDisableVoltage;  // stop category 0, whatever state the drive is in
  } else if (arm.qs) {
    cw = quick_stop_cw(n, arm, now);
  } else {
    switch (arm.intent) {
      case Intent::kOn: cw = enable_cw(n, since, now); break;
      case Intent::kOff:
      case Intent::kQuickStop:  // (kQuickStop always runs with arm.qs)
        cw = disable_cw(n, since, now);
        break;
      case Intent::kDisableNow: break;  // above
    }
  }
  // Fault reset: 0x0000 (bit 7 low), then the rising edge 0x0080, then 0x0000.
  if (reset_phase_ == 2 && is_faulted(n.state)) {
    cw = co::kCwFaultReset;
  }
  return cw;
}

void CyclicExchange::step_arm_power(std::size_t a, std::int64_t now) noexcept {
  ArmState& arm = arms_[a];
  const bool stop = (m_.arm_faults(a) & kCanOpenStopFaults) != 0;
  if (stop) {
    if (arm.intent != Intent::kDisableNow) {  // a category 0 stop is not slowed to a ramp
      arm.intent = Intent::kOff;
      begin_quick_stop(a, now);
    }
    arm.power = PowerState::kFault;
  }
  bool all_enabled = true;
  bool any_moving = false;
  bool any_quick_stop_active = false;
  for (const Node& n : m_.nodes) {
    if (n.arm != a) {
      continue;
    }
    all_enabled = all_enabled && n.state == Cia402State::kOperationEnabled;
    any_moving = any_moving || is_moving_state(n.state);
    any_quick_stop_active = any_quick_stop_active || n.state == Cia402State::kQuickStopActive;
  }
  if (!stop && arm.qs && !any_moving) {
    // Every drive stands disabled: the quick stop is complete.
    arm.qs = false;
    if (arm.intent == Intent::kQuickStop) {
      arm.intent = Intent::kOff;
      arm.intent_ns = now;
    }
  }
  if (!arm.qs && arm.intent == Intent::kOff && any_quick_stop_active) {
    // A drive in quick stop active (on its own, or left there by an earlier stop): finish
    // it as a quick stop, never with 0x0007 while it ramps.
    begin_quick_stop(a, now);
  }
  for (Node& n : m_.nodes) {
    if (n.arm != a) {
      continue;
    }
    const std::uint16_t cw = node_controlword(n, arm, now);
    if (n.state != Cia402State::kOperationEnabled) {
      n.target = n.pos;  // a disabled drive's target tracks its position
    }
    n.cw = cw;
    n.follow = !stop && !arm.qs && arm.intent == Intent::kOn && all_enabled;
  }
  if (!stop) {
    if (arm.qs) {
      arm.power = PowerState::kDisabling;
    } else if (arm.intent == Intent::kOn) {
      arm.power = all_enabled ? PowerState::kOn : PowerState::kEnabling;
    } else {
      arm.power = any_moving ? PowerState::kDisabling : PowerState::kOff;
    }
  }
}

// Profile position handshake (CiA 402): bit 4 high with the new target until the drive
// acknowledges (statusword bit 12), then bit 4 low until it clears bit 12; only then the
// next set-point. Bit 5 (change immediately): a new command replaces one under way.
std::uint16_t CyclicExchange::grip_set_point_cw(GripNode& g, std::int64_t now) noexcept {
  std::uint16_t cw = co::kCwEnableOperation | co::kCwPpChangeImmediately;
  const bool ack = (g.sw & co::kSwPpSetPointAck) != 0;
  if (g.pending) {
    if (ack) {
      g.pending = false;
      g.await_ack_low = true;
      return cw;
    }
    if (now - g.set_point_ns > m_.cfg.power.step_timeout_ns) {
      g.faults |= kFaultPowerTimeout;  // not acknowledged in time: still asking
    }
    return static_cast<std::uint16_t>(cw | co::kCwPpNewSetPoint);
  }
  if (g.await_ack_low && !ack) {
    g.await_ack_low = false;
  }
  if (!g.await_ack_low && g.have_command && (g.want_close != g.issued_close || g.reissue)) {
    g.reissue = false;
    const ElectricGripperConfig& d = m_.cfg.grippers.drive;
    g.issued_close = g.want_close;
    g.target = g.want_close ? d.closed_counts() : d.open_counts();
    g.pending = true;
    g.set_point_ns = now;
    ++g.set_points;
    cw = static_cast<std::uint16_t>(cw | co::kCwPpNewSetPoint);
  }
  return cw;
}

// A gripper is walked up to operation enabled and kept there, whatever its arm does: it
// holds its part through servo off, stops and faults (ADR 0103). A faulted one waits for a
// fault reset; one that does not reach operation enabled in time latches
// kFaultPowerTimeout (its own).
void CyclicExchange::step_grip(GripNode& g, std::int64_t now) noexcept {
  std::uint16_t cw = co::kCwDisableVoltage;
  switch (g.state) {
    case Cia402State::kSwitchOnDisabled: cw = co::kCwShutdown; break;
    case Cia402State::kReadyToSwitchOn: cw = co::kCwSwitchOn; break;
    case Cia402State::kSwitchedOn:
      g.target = g.pos;  // enabled where it stands: no jump
      if (!g.have_command) {
        // The first enable: what the jaws hold is the baseline (closed at or beyond half
        // way), so a gripper holding a part at start keeps it until it is told to open,
        // and then opens (the controller takes the same state from Feedback::grip).
        g.have_command = true;
        g.issued_close = m_.cfg.grippers.drive.closed_fraction(g.pos) >= 0.5;
      }
      cw = co::kCwEnableOperation;
      break;
    case Cia402State::kOperationEnabled: cw = grip_set_point_cw(g, now); break;
    case Cia402State::kQuickStopActive: cw = co::kCwEnableOperation; break;
    default: cw = co::kCwDisableVoltage; break;
  }
  if (g.state != Cia402State::kOperationEnabled) {
    // Enabled again (after a fault reset) the drive stands where it is: the standing
    // command is issued anew then. Before the first set-point there is none (at start the
    // jaws stay put).
    g.pending = false;
    g.await_ack_low = false;
    g.reissue = g.set_points > 0;
    if (!is_faulted(g.state) && now - g.state_since_ns > m_.cfg.power.step_timeout_ns) {
      g.faults |= kFaultPowerTimeout;
    }
  }
  if (reset_phase_ == 2 && is_faulted(g.state)) {
    cw = co::kCwFaultReset;
  }
  g.cw = cw;
}

void CyclicExchange::step_power(std::int64_t now) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    step_arm_power(a, now);
  }
  for (GripNode& g : m_.grips) {
    if (g.enabled) {
      step_grip(g, now);
    }
  }
  if (reset_phase_ == 1 || reset_phase_ == 2) {
    ++reset_phase_;
  }
}

// --- write_setpoints -------------------------------------------------------------------

BusStatus CyclicExchange::write_setpoints(std::int64_t now, const Setpoints& sp) noexcept {
  if (!m_.open) {
    return BusStatus::kNotOpen;
  }
  std::array<std::int32_t, kin::kJoints> counts = sp_counts_;
  for (const Node& n : m_.nodes) {
    if (!sp.active[n.arm]) {
      continue;
    }
    if (!std::isfinite(sp.qd_rad_s[n.joint]) ||
        !joint_to_counts(n.scaling, sp.q_rad[n.joint], counts[n.joint])) {
      return BusStatus::kInvalidArgument;  // nothing changes: the last setpoints stand
    }
  }
  sp_counts_ = counts;
  sp_active_ = sp.active;
  m_.io.outputs = sp.io_outputs;
  for (GripNode& g : m_.grips) {
    g.want_close = sp.grip_close[g.arm];
  }
  const bool exchange = m_.is_exchange_tick(ticks_);
  ++ticks_;
  BusStatus st = BusStatus::kOk;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (sp.active[a] && arms_[a].power == PowerState::kFault) {
      st = BusStatus::kFault;
    }
  }
  if (!exchange) {
    return st;
  }
  ++exchanges_;
  for (std::size_t b = 0; b < m_.bus_count; ++b) {
    const BusStatus sent = send_exchange(b, now);
    if (sent != BusStatus::kOk) {
      st = sent;
    }
  }
  return st;
}

// One exchange on bus b: SYNC, one RPDO per node, the master heartbeat when due, in one
// batch. A partial send latches the fault of its cause and returns its status.
BusStatus CyclicExchange::send_exchange(std::size_t b, std::int64_t now) noexcept {
  const CanOpenTiming& timing = m_.cfg.timing;
  Bus& bus = m_.buses[b];
  std::size_t k = 0;
  if (timing.sync_counter) {
    bus.sync_counter =
        static_cast<std::uint8_t>(bus.sync_counter >= kSyncCounterMax ? 1 : bus.sync_counter + 1);
  }
  bus.tx[k++] = co::make_sync(timing.sync_counter, bus.sync_counter);
  for (const std::uint8_t j : bus.joints) {
    Node& n = m_.nodes[j];
    if (n.follow && sp_active_[n.arm]) {
      n.target = sp_counts_[j];
    }
    bus.tx[k++] = co::make_rpdo_csp(n.cob_rpdo, n.cw, n.target, bus.fd);
  }
  if (m_.io.enabled && m_.io.bus == b) {  // the outputs (lamps, valves), at every exchange
    CanFrame& f = bus.tx[k++];
    f = CanFrame{};
    f.id = co::kCobRpdo[0] + m_.io.id;
    f.len = 1;
    f.data[0] = m_.io.outputs;
  }
  for (GripNode& g : m_.grips) {  // controlword + target, like a drive's RPDO1
    const bool due =
        bus.syncs % kGripperPdoEverySyncs == 0 || g.cw != g.sent_cw || g.target != g.sent_target;
    if (g.enabled && g.bus == b && due) {
      bus.tx[k++] = co::make_rpdo_csp(g.cob_rpdo, g.cw, g.target, bus.fd);
      g.sent_cw = g.cw;
      g.sent_target = g.target;
    }
  }
  if (m_.master_hb_ns > 0 && now >= bus.next_master_hb_ns) {
    bus.tx[k++] = co::make_heartbeat(timing.master_node_id, NmtState::kOperational);
    bus.next_master_hb_ns = bus.next_master_hb_ns + m_.master_hb_ns > now
                                ? bus.next_master_hb_ns + m_.master_hb_ns
                                : now + m_.master_hb_ns;
  }
  const CanIoResult r = bus.cyclic->send(bus.tx.data(), k);
  bus.frames_sent += r.count;
  for (std::size_t i = 0; i < r.count; ++i) {
    m_.log_frame(b, now, bus.tx[i]);
  }
  if (r.count > 0) {
    bus.sync_ns = now;
    ++bus.syncs;
  }
  if (r.count >= k) {
    return BusStatus::kOk;
  }
  switch (r.status) {
    case CanStatus::kTxFull:
      ++bus.tx_overruns;
      bus.faults |= kFaultTxOverrun;
      return BusStatus::kTxOverrun;
    case CanStatus::kBusOff:
      bus.faults |= kFaultBusOff;
      bus.bus_off = true;
      return BusStatus::kIoError;
    default:
      bus.faults |= kFaultBusError;
      return from_can(r.status) == BusStatus::kOk ? BusStatus::kIoError : from_can(r.status);
  }
}

}  // namespace c3::hal::canopen_internal
