// Boot and shutdown of CanOpenBus (host side; blocks, allocates, formats the operator's
// messages): see canopen_master.hpp for the seam and canopen_bus.hpp for the sequence.
#include <algorithm>
#include <array>
#include <cstdarg>
#include <cstdio>
#include <string>
#include <vector>

#include "c3/hal/canopen/bus_load.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

#include "canopen_master.hpp"

namespace c3::hal::canopen_internal {

using co::NmtState;

namespace {

constexpr std::int64_t kBootPollNs = 1'000'000;       // longest wait between polls
constexpr std::int64_t kModePollNs = 5 * kMs;         // between reads of 0x6061
constexpr std::int64_t kBootSyncRepeatNs = 10 * kMs;  // SYNC repeat while awaiting TPDO1
constexpr std::size_t kFormatBuffer = 512;
// CiA 301 values written at boot.
constexpr std::uint8_t kOtherPdos = 3;  // PDOs 2..4, switched off
constexpr std::uint32_t kDeviceProfileMask = 0xFFFFU;
// The service channel hears 4 ids per node (TPDO1, EMCY, heartbeat, SDO response).
static_assert(4 * (kin::kJoints + 1 + kin::kArms) <= kMaxChannelFilters,
              "channel filter lists too short");

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
  char buf[kFormatBuffer];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  return buf;
}

}  // namespace

// --- service-channel I/O ---------------------------------------------------------------

BusStatus BootSequence::fail(BusStatus status, const char* step, int bus, int node,
                             std::string message) {
  report_.status = status;
  report_.step = step;
  report_.bus = bus;
  report_.node = node;
  report_.message = std::move(message);
  for (std::size_t b = 0; b < m_.bus_count; ++b) {
    m_.buses[b].cyclic.reset();
    m_.buses[b].service.reset();
  }
  m_.log.close();
  return status;
}

const char* BootSequence::iface(std::size_t b) const {
  return m_.cfg.buses[b].interface.c_str();
}

bool BootSequence::service_send(std::size_t b, const CanFrame& f) {
  const CanIoResult r = m_.buses[b].service->send(&f, 1);
  if (r.count == 1) {
    m_.log_frame(b, m_.transport.now_ns(), f);
    return true;
  }
  return false;
}

// Receives what is waiting on a service channel, calling on_frame for each.
template <class F>
void BootSequence::service_poll(std::size_t b, F&& on_frame) {
  Bus& bus = m_.buses[b];
  for (;;) {
    const CanIoResult r = bus.service->receive(bus.rx.data(), bus.rx.size());
    for (std::size_t i = 0; i < r.count; ++i) {
      m_.log_frame(b, bus.rx[i].timestamp_ns, bus.rx[i].frame);
      on_frame(bus.rx[i]);
    }
    if (r.count < bus.rx.size()) {
      return;
    }
  }
}

void BootSequence::boot_wait(std::size_t b, std::int64_t deadline) {
  const std::int64_t left = deadline - m_.transport.now_ns();
  m_.buses[b].service->wait_readable(std::clamp<std::int64_t>(left, 1, kBootPollNs));
}

bool BootSequence::all_marked(const NodeMarks& ok) const noexcept {
  bool all = !m_.io.enabled || ok.io;
  for (const Node& n : m_.nodes) {
    all = all && ok.joint[n.joint];
  }
  for (const GripNode& g : m_.grips) {
    all = all && (!g.enabled || ok.grip[g.arm]);
  }
  return all;
}

// Waits until every node is marked in ok, feeding frames to on_frame (which marks them).
template <class OnFrame>
bool BootSequence::wait_all(std::int64_t deadline, OnFrame&& on_frame, const NodeMarks& ok) {
  for (;;) {
    for (std::size_t b = 0; b < m_.bus_count; ++b) {
      service_poll(b, [&](const CanRxFrame& rx) { on_frame(b, rx); });
    }
    if (all_marked(ok)) {
      return true;
    }
    if (m_.transport.now_ns() >= deadline) {
      return false;
    }
    boot_wait(0, deadline);
  }
}

std::string BootSequence::missing_nodes(const NodeMarks& ok) const {
  std::string s;
  for (const Node& n : m_.nodes) {
    if (!ok.joint[n.joint]) {
      s += format("%s%u@%s", s.empty() ? "" : ", ", n.id, iface(n.bus));
    }
  }
  if (m_.io.enabled && !ok.io) {
    s += format("%s%u@%s (the safety I/O node)", s.empty() ? "" : ", ", m_.io.id, iface(m_.io.bus));
  }
  for (const GripNode& g : m_.grips) {
    if (g.enabled && !ok.grip[g.arm]) {
      s += format("%s%u@%s (the %s gripper)", s.empty() ? "" : ", ", g.id, iface(g.bus),
                  g.arm == 0 ? "left" : "right");
    }
  }
  return s;
}

// --- SDO -------------------------------------------------------------------------------

// Whether rx completes the SDO transfer of (node, index, sub); fills out if so.
bool BootSequence::sdo_response(std::uint8_t node, const CanRxFrame& rx, std::uint16_t index,
                                std::uint8_t sub, bool upload, std::size_t b, SdoOutcome& out) {
  if (rx.frame.id != co::kCobSdoTx + node) {
    return false;
  }
  const auto m = co::decode_sdo(rx.frame, true);
  if (!m.ok() || m.value().index != index || m.value().sub != sub) {
    return false;
  }
  switch (m.value().kind) {
    case co::SdoKind::kAbort: out.abort = m.value().abort_code; return true;
    case co::SdoKind::kUploadResponse:
      if (upload) {
        out.ok = true;
        out.value = m.value().value;
      }
      return upload;
    case co::SdoKind::kDownloadResponse:
      if (!upload) {
        out.ok = true;
      }
      return !upload;
    case co::SdoKind::kSegmented:
      // Best effort: the transfer fails as unsupported whether or not the drive hears the
      // abort, and an unanswered transfer times out on the drive's side.
      (void)service_send(b, co::make_sdo_abort(node, index, sub, co::kSdoAbortCommand, false));
      out.unsupported = true;
      return true;
    default: return false;
  }
}

BootSequence::SdoOutcome BootSequence::sdo(std::size_t b, std::uint8_t node,
                                           const CanFrame& request, std::uint16_t index,
                                           std::uint8_t sub, bool upload) {
  SdoOutcome out;
  ++report_.sdo_transfers;
  for (int attempt = 0; attempt <= m_.cfg.boot.sdo_retries; ++attempt) {
    if (!service_send(b, request)) {
      out.timeout = true;
      return out;
    }
    const std::int64_t deadline = m_.transport.now_ns() + m_.cfg.boot.sdo_timeout_ns;
    bool done = false;
    while (!done && m_.transport.now_ns() < deadline) {
      service_poll(b, [&](const CanRxFrame& rx) {
        done = done || sdo_response(node, rx, index, sub, upload, b, out);
      });
      if (!done) {
        boot_wait(b, deadline);
      }
    }
    if (done) {
      return out;
    }
  }
  out.timeout = true;
  return out;
}

BusStatus BootSequence::sdo_fail(const Node& n, const char* what, std::uint16_t index,
                                 std::uint8_t sub, const SdoOutcome& o) {
  report_.index = index;
  report_.sub = sub;
  report_.abort_code = o.abort;
  std::string why;
  BusStatus st = BusStatus::kFault;
  if (o.timeout) {
    why = "no response (timeout)";
    st = BusStatus::kTimeout;
  } else if (o.unsupported) {
    why = "the drive answered with a segmented transfer (not supported)";
    st = BusStatus::kUnsupported;
  } else {
    why = format("abort 0x%08X (%s)", o.abort, co::sdo_abort_text(o.abort));
  }
  return fail(st, "sdo", n.bus, n.id,
              format("node %u on %s: SDO %s 0x%04X:%02X failed: %s", n.id, iface(n.bus), what,
                     index, sub, why.c_str()));
}

// SDO write; missing_ok accepts "object / sub-index does not exist".
bool BootSequence::write(const Node& n, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                         std::uint8_t size, BusStatus& st, bool missing_ok) {
  const SdoOutcome o = sdo(
      n.bus, n.id, co::make_sdo_download_request(n.id, index, sub, value, size), index, sub, false);
  if (o.ok ||
      (missing_ok && (o.abort == co::kSdoAbortNoObject || o.abort == co::kSdoAbortNoSubindex))) {
    return true;
  }
  st = sdo_fail(n, "write", index, sub, o);
  return false;
}

bool BootSequence::read(const Node& n, std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                        BusStatus& st) {
  const SdoOutcome o =
      sdo(n.bus, n.id, co::make_sdo_upload_request(n.id, index, sub), index, sub, true);
  if (o.ok) {
    value = o.value;
    return true;
  }
  st = sdo_fail(n, "read", index, sub, o);
  return false;
}

// --- node configuration ----------------------------------------------------------------

bool BootSequence::check_device_type(const Node& n, BusStatus& st) {
  std::uint32_t v = 0;
  if (!read(n, co::kObjDeviceType, 0, v, st)) {
    return false;
  }
  if ((v & kDeviceProfileMask) != co::kDeviceProfile402) {
    st = fail(
        BusStatus::kFault, "device type", n.bus, n.id,
        format("node %u on %s: device type 0x%08X is not a CiA 402 drive", n.id, iface(n.bus), v));
    return false;
  }
  return true;
}

// Heartbeats both ways, the SYNC counter, CSP mode and the interpolation period.
bool BootSequence::configure_timing(const Node& n, co::InterpolationPeriod ip, BusStatus& st) {
  const CanOpenTiming& t = m_.cfg.timing;
  if (!write(n, co::kObjProducerHeartbeat, 0, t.drive_heartbeat_ms, 2, st)) {
    return false;
  }
  if (t.drive_master_timeout_ms > 0 &&
      !write(n, co::kObjConsumerHeartbeat, 1,
             (static_cast<std::uint32_t>(t.master_node_id) << 16U) | t.drive_master_timeout_ms, 4,
             st)) {
    return false;
  }
  // SYNC counter (1..240) when configured; a drive without 0x1019 simply ignores it.
  if (t.sync_counter && !write(n, co::kObjSyncOverflow, 0, kSyncCounterMax, 1, st, true)) {
    return false;
  }
  if (!write(n, co::kObjModesOfOperation, 0, static_cast<std::uint8_t>(co::kModeCsp), 1, st)) {
    return false;
  }
  return write(n, co::kObjInterpolationPeriod, 1, ip.value, 1, st) &&
         write(n, co::kObjInterpolationPeriod, 2, static_cast<std::uint8_t>(ip.exponent), 1, st);
}

// RPDO1: controlword + target position, acted on at the next SYNC.
bool BootSequence::map_rpdo1(const Node& n, BusStatus& st) {
  return write(n, co::kObjRpdoComm, 1, co::kCobInvalid | n.cob_rpdo, 4, st) &&
         write(n, co::kObjRpdoComm, 2, 1, 1, st) && write(n, co::kObjRpdoMap, 0, 0, 1, st) &&
         write(n, co::kObjRpdoMap, 1, co::pdo_map_entry(co::kObjControlword, 0, 16), 4, st) &&
         write(n, co::kObjRpdoMap, 2, co::pdo_map_entry(co::kObjTargetPosition, 0, 32), 4, st) &&
         write(n, co::kObjRpdoMap, 0, 2, 1, st) && write(n, co::kObjRpdoComm, 1, n.cob_rpdo, 4, st);
}

// TPDO1: statusword + position actual (+ torque actual), every `every` SYNCs.
bool BootSequence::map_tpdo1(const Node& n, bool torque, BusStatus& st, std::uint8_t every) {
  const std::uint8_t entries = torque ? 3 : 2;
  return write(n, co::kObjTpdoComm, 1, co::kCobInvalid | n.cob_tpdo, 4, st) &&
         write(n, co::kObjTpdoComm, 2, every, 1, st) && write(n, co::kObjTpdoMap, 0, 0, 1, st) &&
         write(n, co::kObjTpdoMap, 1, co::pdo_map_entry(co::kObjStatusword, 0, 16), 4, st) &&
         write(n, co::kObjTpdoMap, 2, co::pdo_map_entry(co::kObjPositionActual, 0, 32), 4, st) &&
         (!torque ||
          write(n, co::kObjTpdoMap, 3, co::pdo_map_entry(co::kObjTorqueActual, 0, 16), 4, st)) &&
         write(n, co::kObjTpdoMap, 0, entries, 1, st) &&
         write(n, co::kObjTpdoComm, 1, n.cob_tpdo, 4, st);
}

// PDOs 2..4 off: nothing on the bus the load calculation does not count.
bool BootSequence::disable_other_pdos(const Node& n, BusStatus& st) {
  for (std::uint16_t k = 1; k <= kOtherPdos; ++k) {
    if (!write(n, static_cast<std::uint16_t>(co::kObjRpdoComm + k), 1,
               co::kCobInvalid | (co::kCobRpdo[k] + n.id), 4, st, true) ||
        !write(n, static_cast<std::uint16_t>(co::kObjTpdoComm + k), 1,
               co::kCobInvalid | (co::kCobTpdo[k] + n.id), 4, st, true)) {
      return false;
    }
  }
  return true;
}

// The mode switch must show in 0x6061 before the drive may be enabled.
BusStatus BootSequence::await_mode(const Node& n, std::int8_t mode, const char* name) {
  BusStatus st = BusStatus::kOk;
  std::uint32_t v = 0;
  const std::int64_t deadline = m_.transport.now_ns() + m_.cfg.boot.mode_check_timeout_ns;
  for (;;) {
    if (!read(n, co::kObjModesOfOperationDisplay, 0, v, st)) {
      return st;
    }
    if (static_cast<std::int8_t>(v & 0xFFU) == mode) {
      return BusStatus::kOk;
    }
    if (m_.transport.now_ns() >= deadline) {
      return fail(BusStatus::kFault, "mode check", n.bus, n.id,
                  format("node %u on %s: 0x6061 shows mode %d, not %d (%s), %lld ms after "
                         "0x6060 = %d",
                         n.id, iface(n.bus), static_cast<int>(static_cast<std::int8_t>(v)),
                         static_cast<int>(mode), name,
                         static_cast<long long>(m_.cfg.boot.mode_check_timeout_ns / kMs),
                         static_cast<int>(mode)));
    }
    m_.transport.wait_until(m_.transport.now_ns() + kModePollNs);
  }
}

BusStatus BootSequence::configure_io_node() {
  const Node n = m_.io.as_node();
  const CanOpenTiming& t = m_.cfg.timing;
  BusStatus st = BusStatus::kOk;
  std::uint32_t v = 0;
  if (!read(n, co::kObjDeviceType, 0, v, st)) {
    return st;
  }
  if ((v & kDeviceProfileMask) != co::kDeviceProfile401) {
    return fail(BusStatus::kFault, "device type", n.bus, n.id,
                format("node %u on %s: device type 0x%08X is not a CiA 401 I/O node "
                       "(canopen.io_node_id)",
                       n.id, iface(n.bus), v));
  }
  const bool ok =
      write(n, co::kObjProducerHeartbeat, 0, t.drive_heartbeat_ms, 2, st) &&
      (t.drive_master_timeout_ms == 0 ||
       write(n, co::kObjConsumerHeartbeat, 1,
             (static_cast<std::uint32_t>(t.master_node_id) << 16U) | t.drive_master_timeout_ms, 4,
             st)) &&
      // On an error (the master's heartbeat lost) every output goes off: no lamp lies, no
      // valve stays open for a master that is gone.
      write(n, co::kObjOutputErrorMode, 1, 0xFF, 1, st) &&
      write(n, co::kObjOutputErrorValue, 1, 0x00, 1, st) &&
      // RPDO1: the outputs, applied on receipt (type 255).
      write(n, co::kObjRpdoComm, 1, co::kCobInvalid | n.cob_rpdo, 4, st) &&
      write(n, co::kObjRpdoComm, 2, 255, 1, st) && write(n, co::kObjRpdoMap, 0, 0, 1, st) &&
      write(n, co::kObjRpdoMap, 1, co::pdo_map_entry(co::kObjDigitalOutputs, 1, 8), 4, st) &&
      write(n, co::kObjRpdoMap, 0, 1, 1, st) && write(n, co::kObjRpdoComm, 1, n.cob_rpdo, 4, st) &&
      // TPDO1: the inputs, on every SYNC (supervised like a drive's TPDO1).
      write(n, co::kObjTpdoComm, 1, co::kCobInvalid | n.cob_tpdo, 4, st) &&
      write(n, co::kObjTpdoComm, 2, 1, 1, st) && write(n, co::kObjTpdoMap, 0, 0, 1, st) &&
      write(n, co::kObjTpdoMap, 1, co::pdo_map_entry(co::kObjDigitalInputs, 1, 8), 4, st) &&
      write(n, co::kObjTpdoMap, 0, 1, 1, st) && write(n, co::kObjTpdoComm, 1, n.cob_tpdo, 4, st);
  return ok ? BusStatus::kOk : st;
}

BusStatus BootSequence::configure_node(const Node& n, co::InterpolationPeriod ip) {
  BusStatus st = BusStatus::kOk;
  if (m_.cfg.boot.check_device_type && !check_device_type(n, st)) {
    return st;
  }
  if (!configure_timing(n, ip, st) || !map_rpdo1(n, st) ||
      !map_tpdo1(n, m_.cfg.torque_feedback, st) || !disable_other_pdos(n, st)) {
    return st;
  }
  return await_mode(n, co::kModeCsp, "CSP");
}

BusStatus BootSequence::configure_grip_node(const GripNode& g) {
  const Node n = g.as_node();
  const ElectricGripperConfig& d = m_.cfg.grippers.drive;
  BusStatus st = BusStatus::kOk;
  if (m_.cfg.boot.check_device_type && !check_device_type(n, st)) {
    return st;
  }
  // No 0x1016 consumer of the master's heartbeat: a gripper that loses the master keeps
  // its grip (its own heartbeat still tells the master it is alive).
  const bool ok = write(n, co::kObjProducerHeartbeat, 0, m_.cfg.timing.drive_heartbeat_ms, 2, st) &&
                  write(n, co::kObjModesOfOperation, 0,
                        static_cast<std::uint8_t>(co::kModeProfilePosition), 1, st) &&
                  write(n, co::kObjProfileVelocity, 0, d.speed_counts_s(), 4, st) &&
                  write(n, co::kObjProfileAcceleration, 0, d.accel_counts_s2(), 4, st) &&
                  write(n, co::kObjProfileDeceleration, 0, d.accel_counts_s2(), 4, st) &&
                  write(n, co::kObjMaxTorque, 0, d.max_torque_permille(), 2, st) &&
                  map_rpdo1(n, st) &&
                  map_tpdo1(n, false, st, static_cast<std::uint8_t>(kGripperPdoEverySyncs)) &&
                  disable_other_pdos(n, st);
  if (!ok) {
    return st;
  }
  return await_mode(n, co::kModeProfilePosition, "profile position");
}

// --- open() stages ---------------------------------------------------------------------

BusStatus BootSequence::check_config() {
  const CanOpenConfig& cfg = m_.cfg;
  const ConfigError ce = cfg.validate();
  if (!ce.ok()) {
    return fail(BusStatus::kInvalidArgument, "config", -1, -1,
                "invalid CANopen configuration: " + ce.message());
  }
  const BusLoadReport load = compute_bus_load(cfg);
  if (load.within_limit) {
    return BusStatus::kOk;
  }
  for (const BusLoad& l : load.buses) {
    if (l.load_worst > load.limit || l.peak_cycle_load > 1.0) {
      return fail(BusStatus::kInvalidArgument, "bus load", l.bus, -1,
                  format("bus %u (%s): worst-case load %.1f %% (peak cycle %.1f %%) exceeds "
                         "the limit of %.0f %% (bus_load_limit); fewer nodes per bus, a "
                         "longer SYNC period or CAN FD",
                         static_cast<unsigned>(l.bus), iface(l.bus), 100.0 * l.load_worst,
                         100.0 * l.peak_cycle_load, 100.0 * load.limit));
    }
  }
  return BusStatus::kOk;
}

void BootSequence::derive_timing() {
  const CanOpenTiming& t = m_.cfg.timing;
  m_.sync_period_ns = t.sync_period_ns();
  m_.deadline_ns =
      static_cast<std::int64_t>(t.tpdo_deadline_fraction * static_cast<double>(m_.sync_period_ns));
  m_.hb_timeout_ns = static_cast<std::int64_t>(t.heartbeat_timeout_ms) * kMs;
  m_.master_hb_ns = static_cast<std::int64_t>(t.master_heartbeat_ms) * kMs;
}

void BootSequence::build_topology() {
  const CanOpenConfig& cfg = m_.cfg;
  m_.bus_count = cfg.buses.size();
  for (std::size_t b = 0; b < hal::kMaxCanBuses; ++b) {
    Bus& bus = m_.buses[b];
    bus.cyclic.reset();
    bus.service.reset();
    bus.joints.clear();
    bus.joint_of_node.fill(-1);
    bus.fd = b < m_.bus_count && cfg.buses[b].fd;
    bus.sync_ns = 0;
    bus.syncs = 0;
    bus.sync_counter = 0;
    bus.rx_dropped_seen = 0;
    bus.bus_off = false;
    bus.faults = 0;
    bus.frames_sent = bus.frames_received = bus.tx_overruns = 0;
    bus.error_frames = bus.unexpected = 0;
  }
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    const JointBinding& jb = cfg.joints[j];
    Node& n = m_.nodes[j];
    n = Node{};
    n.bus = jb.bus;
    n.id = jb.node_id;
    n.joint = static_cast<std::uint8_t>(j);
    n.arm = static_cast<std::uint8_t>(j / kin::kJointsPerArm);
    n.scaling = jb.scaling;
    n.still_counts_s = cfg.power.standstill_velocity_rad_s * jb.scaling.counts_per_rad();
    n.cob_tpdo = co::kCobTpdo[0] + n.id;
    n.cob_rpdo = co::kCobRpdo[0] + n.id;
    // Cannot overflow: kJoints slots, and each joint is on exactly one bus.
    (void)m_.buses[n.bus].joints.push_back(n.joint);
    m_.buses[n.bus].joint_of_node[n.id] = static_cast<std::int8_t>(j);
  }
  m_.io = IoNode{};
  m_.io.enabled = cfg.io.enabled;
  m_.io.bus = cfg.io.bus;
  m_.io.id = cfg.io.node_id;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    GripNode& g = m_.grips[a];
    g = GripNode{};
    g.enabled = cfg.grippers.enabled;
    g.arm = static_cast<std::uint8_t>(a);
    g.bus = cfg.gripper_bus(a);
    g.id = cfg.grippers.node_id(a);
    g.cob_tpdo = co::kCobTpdo[0] + g.id;
    g.cob_rpdo = co::kCobRpdo[0] + g.id;
  }
}

// The cyclic channel hears only what the RT path handles; the service one also the SDO
// responses.
BusStatus BootSequence::open_channels() {
  for (std::size_t b = 0; b < m_.bus_count; ++b) {
    ChannelOptions cyc;
    ChannelOptions svc;
    cyc.receive_errors = true;
    cyc.fd = svc.fd = m_.cfg.buses[b].fd;
    // Cannot overflow: kMaxChannelFilters holds 4 ids for each of the kJoints nodes a bus
    // can carry at most.
    for (const std::uint8_t j : m_.buses[b].joints) {
      const Node& n = m_.nodes[j];
      (void)cyc.ids.push_back(n.cob_tpdo);
      (void)cyc.ids.push_back(co::kCobEmcy + n.id);
      (void)cyc.ids.push_back(co::kCobHeartbeat + n.id);
      (void)svc.ids.push_back(n.cob_tpdo);
      (void)svc.ids.push_back(co::kCobEmcy + n.id);
      (void)svc.ids.push_back(co::kCobHeartbeat + n.id);
      (void)svc.ids.push_back(co::kCobSdoTx + n.id);
    }
    if (m_.io.enabled && m_.io.bus == b) {  // the safety I/O node: 4 more of the 64
      for (const std::uint32_t base : {co::kCobTpdo[0], co::kCobEmcy, co::kCobHeartbeat}) {
        (void)cyc.ids.push_back(base + m_.io.id);
        (void)svc.ids.push_back(base + m_.io.id);
      }
      (void)svc.ids.push_back(co::kCobSdoTx + m_.io.id);
    }
    for (const GripNode& g : m_.grips) {  // the grippers: 4 more each
      if (g.enabled && g.bus == b) {
        for (const std::uint32_t base : {co::kCobTpdo[0], co::kCobEmcy, co::kCobHeartbeat}) {
          (void)cyc.ids.push_back(base + g.id);
          (void)svc.ids.push_back(base + g.id);
        }
        (void)svc.ids.push_back(co::kCobSdoTx + g.id);
      }
    }
    for (auto* pair : {&m_.buses[b].service, &m_.buses[b].cyclic}) {
      std::unique_ptr<CanChannel> ch;
      const ChannelOptions& o = pair == &m_.buses[b].service ? svc : cyc;
      const CanStatus s = m_.transport.open_channel(b, o, ch);
      if (s != CanStatus::kOk) {
        return fail(s == CanStatus::kUnsupported ? BusStatus::kUnsupported : BusStatus::kIoError,
                    "channels", static_cast<int>(b), -1,
                    format("bus %zu (%s): cannot open a CAN channel: %s [%s]", b, iface(b),
                           m_.transport.error_text(), to_string(s)));
      }
      *pair = std::move(ch);
    }
  }
  return BusStatus::kOk;
}

BusStatus BootSequence::open_log() {
  const CanOpenConfig& cfg = m_.cfg;
  if (cfg.log.path.empty()) {
    return BusStatus::kOk;
  }
  std::vector<std::string> names;
  for (const CanBusConfig& bc : cfg.buses) {
    names.push_back(bc.interface);
  }
  if (!m_.log.open(cfg.log.path, cfg.log.ring_capacity, m_.transport.realtime_offset_ns(),
                   std::move(names))) {
    return fail(BusStatus::kIoError, "log", -1, -1, m_.log.error_text());
  }
  return BusStatus::kOk;
}

// A heartbeat heard during boot: records the node's NMT state; ok[joint] once it is want.
void BootSequence::record_heartbeat(std::size_t b, const CanRxFrame& rx, NmtState want,
                                    NodeMarks& ok) {
  const CanFrame& f = rx.frame;
  if (f.id <= co::kCobHeartbeat || f.id > co::kCobHeartbeat + co::kMaxNodeId) {
    return;
  }
  if (m_.io.enabled && b == m_.io.bus && f.id == co::kCobHeartbeat + m_.io.id) {
    const auto hb = co::decode_heartbeat(f);
    if (hb.ok()) {
      m_.io.nmt = hb.value();
      m_.io.hb_ns = rx.timestamp_ns;
      ok.io = ok.io || hb.value() == want;
    }
    return;
  }
  if (GripNode* g = m_.grip_at(b, f.id - co::kCobHeartbeat)) {
    const auto hb = co::decode_heartbeat(f);
    if (hb.ok()) {
      g->nmt = hb.value();
      g->hb_ns = rx.timestamp_ns;
      ok.grip[g->arm] = ok.grip[g->arm] || hb.value() == want;
    }
    return;
  }
  // joint_of_node is a signed index: -1 marks a node id with no joint.
  const int j =
      m_.buses[b].joint_of_node[f.id - co::kCobHeartbeat];  // NOLINT(bugprone-signed-char-misuse)
  const auto hb = co::decode_heartbeat(f);
  if (j >= 0 && hb.ok()) {
    Node& n = m_.nodes[static_cast<std::size_t>(j)];
    n.nmt = hb.value();
    n.hb_ns = rx.timestamp_ns;
    if (hb.value() == want) {
      ok.joint[static_cast<std::size_t>(j)] = true;
    }
  }
}

// Waits for a heartbeat in state want from every node; names the silent ones on timeout.
BusStatus BootSequence::await_heartbeats(NmtState want, std::int64_t timeout_ns, const char* step,
                                         const char* heard, const char* after, NodeMarks& ok) {
  if (wait_all(
          m_.transport.now_ns() + timeout_ns,
          [&](std::size_t b, const CanRxFrame& rx) { record_heartbeat(b, rx, want, ok); }, ok)) {
    return BusStatus::kOk;
  }
  return fail(BusStatus::kTimeout, step, -1, -1,
              format("no %s within %lld ms after %s from node(s) %s", heard,
                     static_cast<long long>(timeout_ns / kMs), after, missing_nodes(ok).c_str()));
}

// NMT reset communication, then every node's boot-up.
BusStatus BootSequence::reset_and_await_bootup(NodeMarks& ok) {
  for (std::size_t b = 0; b < m_.bus_count; ++b) {
    if (!service_send(b, co::make_nmt(co::NmtCommand::kResetCommunication, 0))) {
      return fail(BusStatus::kIoError, "nmt", static_cast<int>(b), -1,
                  format("bus %zu (%s): cannot send NMT reset communication", b, iface(b)));
    }
  }
  return await_heartbeats(NmtState::kBootUp, m_.cfg.boot.bootup_timeout_ns, "boot-up",
                          "boot-up message", "NMT reset communication", ok);
}

// SDO configuration, node by node.
BusStatus BootSequence::configure_nodes() {
  const auto ip = co::encode_interpolation_period(m_.cfg.timing.sync_period_ns());
  for (const Node& n : m_.nodes) {
    const BusStatus st = configure_node(n, ip.value());
    if (st != BusStatus::kOk) {
      return st;
    }
  }
  if (m_.io.enabled) {
    if (const BusStatus st = configure_io_node(); st != BusStatus::kOk) {
      return st;
    }
  }
  for (const GripNode& g : m_.grips) {
    if (g.enabled) {
      if (const BusStatus st = configure_grip_node(g); st != BusStatus::kOk) {
        return st;
      }
    }
  }
  return BusStatus::kOk;
}

// NMT start; every node must report operational.
BusStatus BootSequence::start_and_await_operational(NodeMarks& ok) {
  ok.clear();
  const auto start = [this](const Node& n) {
    return service_send(n.bus, co::make_nmt(co::NmtCommand::kStart, n.id))
               ? BusStatus::kOk
               : fail(BusStatus::kIoError, "nmt", n.bus, n.id,
                      format("node %u on %s: cannot send NMT start", n.id, iface(n.bus)));
  };
  for (const Node& n : m_.nodes) {
    if (const BusStatus st = start(n); st != BusStatus::kOk) {
      return st;
    }
  }
  if (m_.io.enabled) {
    if (const BusStatus st = start(m_.io.as_node()); st != BusStatus::kOk) {
      return st;
    }
  }
  for (const GripNode& g : m_.grips) {
    if (g.enabled) {
      if (const BusStatus st = start(g.as_node()); st != BusStatus::kOk) {
        return st;
      }
    }
  }
  return await_heartbeats(NmtState::kOperational, m_.cfg.boot.start_timeout_ns, "start",
                          "operational heartbeat", "NMT start", ok);
}

// A TPDO1 heard after the boot SYNC: the node's first feedback; its target starts there.
void BootSequence::record_first_tpdo(std::size_t b, const CanRxFrame& rx, NodeMarks& ok) {
  const CanFrame& f = rx.frame;
  const std::uint32_t nid = f.id & kNodeIdMask;
  if (m_.io.enabled && b == m_.io.bus && f.id == co::kCobTpdo[0] + m_.io.id) {
    if (f.len >= 1) {  // the inputs byte
      m_.io.inputs = f.data[0];
      m_.io.last_tpdo_ns = rx.timestamp_ns;
      m_.io.heard = true;
      ok.io = true;
    }
    return;
  }
  GripNode* g = m_.grip_at(b, nid);
  if (g != nullptr && f.id == g->cob_tpdo) {
    const auto fb = co::decode_tpdo_csp(f, false);
    if (fb.ok()) {  // the gripper holds where it stands until a command changes
      g->sw = fb.value().statusword;
      g->state = co::decode_statusword(g->sw);
      g->pos = fb.value().position_counts;
      g->target = g->pos;
      g->last_tpdo_ns = rx.timestamp_ns;
      g->heard = true;
      ok.grip[g->arm] = true;
    }
    return;
  }
  if ((f.id & ~kNodeIdMask) != co::kCobTpdo[0] || m_.buses[b].joint_of_node[nid] < 0) {
    return;
  }
  // A signed index (-1: no joint); the caller has checked it is a joint.
  Node& n = m_.nodes[static_cast<std::size_t>(
      m_.buses[b].joint_of_node[nid])];  // NOLINT(bugprone-signed-char-misuse)
  const auto fb = co::decode_tpdo_csp(f, m_.cfg.torque_feedback);
  if (!fb.ok()) {
    return;
  }
  n.sw = fb.value().statusword;
  n.state = co::decode_statusword(n.sw);
  n.pos = fb.value().position_counts;
  n.torque = fb.value().torque_permille;
  n.target = n.pos;
  n.last_cycle_target = n.pos;
  n.frozen_ref = n.pos;
  n.last_tpdo_ns = rx.timestamp_ns;
  ok.joint[n.joint] = true;
}

// One SYNC (repeated until answered): every node's TPDO1 proves the PDO path and gives
// the first feedback.
BusStatus BootSequence::await_first_feedback(NodeMarks& ok) {
  ok.clear();
  const std::int64_t timeout_ns = m_.cfg.boot.start_timeout_ns;
  const std::int64_t start_deadline = m_.transport.now_ns() + timeout_ns;
  std::int64_t next_sync = 0;
  for (;;) {
    const std::int64_t now = m_.transport.now_ns();
    if (now >= next_sync) {
      for (std::size_t b = 0; b < m_.bus_count; ++b) {
        // A SYNC that does not leave is repeated below, and the deadline reports it.
        (void)service_send(b, co::make_sync(false, 0));
      }
      next_sync = now + kBootSyncRepeatNs;
    }
    for (std::size_t b = 0; b < m_.bus_count; ++b) {
      service_poll(b, [&](const CanRxFrame& rx) { record_first_tpdo(b, rx, ok); });
    }
    if (all_marked(ok)) {
      return BusStatus::kOk;
    }
    if (now >= start_deadline) {
      return fail(BusStatus::kTimeout, "first tpdo", -1, -1,
                  format("no TPDO1 (statusword + position) after SYNC within %lld ms from "
                         "node(s) %s: check the PDO mapping",
                         static_cast<long long>(timeout_ns / kMs), missing_nodes(ok).c_str()));
    }
    boot_wait(0, std::min(next_sync, start_deadline));
  }
}

// Boot succeeded: drive faults are latched, the service channels close, the boot history
// on the cyclic channels is dropped, and the cyclic exchange starts from the first
// feedback.
void BootSequence::finish(std::int64_t t0) {
  for (Node& n : m_.nodes) {
    if (is_faulted(n.state)) {
      // Not a boot failure: the fault is reported and a fault reset may clear it.
      n.faults |= kFaultDrive;
    }
  }
  for (GripNode& g : m_.grips) {
    if (g.enabled && is_faulted(g.state)) {
      g.faults |= kFaultDrive;  // reported; a fault reset may clear it
    }
  }
  for (std::size_t b = 0; b < m_.bus_count; ++b) {
    Bus& bus = m_.buses[b];
    bus.service.reset();
    // The cyclic channel heard the whole boot (boot-ups, pre-operational heartbeats):
    // that is history, not something the running system must react to.
    for (;;) {
      const CanIoResult r = bus.cyclic->receive(bus.rx.data(), bus.rx.size());
      if (r.count < bus.rx.size()) {
        break;
      }
    }
    bus.rx_dropped_seen = bus.cyclic->rx_dropped();
  }
  cyclic_.start();
  m_.open = true;
  report_.status = BusStatus::kOk;
  report_.step = "done";
  report_.duration_ns = m_.transport.now_ns() - t0;
  report_.message =
      format("%zu nodes on %zu bus(es) booted in %.1f ms (%u SDO transfers), CSP, SYNC %lld us",
             m_.nodes.size(), m_.bus_count, static_cast<double>(report_.duration_ns) / 1e6,
             report_.sdo_transfers, static_cast<long long>(m_.sync_period_ns / 1000));
}

BusStatus BootSequence::open() {
  const std::int64_t t0 = m_.transport.now_ns();
  report_ = BootReport{};
  BusStatus st = check_config();
  if (st != BusStatus::kOk) {
    return st;
  }
  derive_timing();
  build_topology();
  NodeMarks ok{};
  if ((st = open_channels()) != BusStatus::kOk || (st = open_log()) != BusStatus::kOk ||
      (st = reset_and_await_bootup(ok)) != BusStatus::kOk ||
      (st = configure_nodes()) != BusStatus::kOk ||
      (st = start_and_await_operational(ok)) != BusStatus::kOk ||
      (st = await_first_feedback(ok)) != BusStatus::kOk) {
    return st;
  }
  finish(t0);
  return BusStatus::kOk;
}

// --- close() ---------------------------------------------------------------------------

// Servo off within the power timeouts (best effort): the cyclic exchange runs on this
// thread (the RT task no longer calls the bus) until no drive is in a moving state.
void BootSequence::bring_drives_down() {
  // A quick stop in progress is finished, not cut short by a normal disable.
  const bool quick_stopping = cyclic_.begin_shutdown();
  Setpoints hold{};
  Feedback fb{};
  const std::int64_t deadline = m_.transport.now_ns() + 2 * m_.cfg.power.step_timeout_ns +
                                (quick_stopping ? m_.cfg.power.quick_stop_timeout_ns : 0);
  std::int64_t t = m_.transport.now_ns();
  for (;;) {
    // Best effort by design: a failing bus cannot be brought down more gently than by the
    // deadline below and the NMT reset that follows; the faults stay in the diagnostics.
    (void)cyclic_.read_feedback(t, fb);
    bool off = true;
    for (const Node& n : m_.nodes) {
      off = off && !is_moving_state(n.state);
    }
    if (off && m_.is_exchange_tick(cyclic_.ticks()) && cyclic_.exchanges() > 2) {
      break;
    }
    if (t >= deadline) {
      break;
    }
    (void)cyclic_.write_setpoints(t, hold);  // (as read_feedback above)
    t += m_.cfg.timing.rt_period_ns;
    m_.transport.wait_until(t);
  }
}

// NMT reset communication: PDOs stop, and the drives' consumer of the master's heartbeat
// returns to its default (off), so no drive faults after we leave.
void BootSequence::release_drives() {
  for (std::size_t b = 0; b < m_.bus_count; ++b) {
    const CanFrame f = co::make_nmt(co::NmtCommand::kResetCommunication, 0);
    if (m_.buses[b].cyclic->send(&f, 1).count == 1) {
      m_.log_frame(b, m_.transport.now_ns(), f);
    }
  }
  m_.transport.wait_until(m_.transport.now_ns() + kMs);  // let it leave before the socket closes
}

void BootSequence::close() {
  if (m_.open) {
    bring_drives_down();
    release_drives();
    m_.open = false;
  }
  for (std::size_t b = 0; b < hal::kMaxCanBuses; ++b) {
    m_.buses[b].cyclic.reset();
    m_.buses[b].service.reset();
  }
  m_.log.close();
}

}  // namespace c3::hal::canopen_internal
