#include "c3/hal/canopen/canopen_bus.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <string>
#include <vector>

#include "c3/hal/can/candump_log.hpp"
#include "c3/hal/canopen/bus_load.hpp"

namespace c3::hal {

using co::Cia402State;
using co::NmtState;

namespace {

constexpr std::size_t kMaxRxBatchesPerRead = 4;  // 4 x kCanRxBatch frames per bus and tick
// The first cyclic call drains what queued up since open() (heartbeats only: no SYNC was
// sent), bounded by the kernel's default receive buffer (~555 frames) with a margin.
constexpr std::size_t kMaxRxBatchesAtStart = 64;
constexpr std::size_t kMaxTxPerBus = 1 + cfg::kJoints + 1;  // SYNC + RPDOs + heartbeat
constexpr std::int64_t kBootPollNs = 1'000'000;             // longest wait between polls
constexpr std::int64_t kMs = 1'000'000;

enum class Intent : std::uint8_t { kOff = 0, kOn, kQuickStop };

struct Node {
  // topology
  std::uint8_t bus = 0;
  std::uint8_t id = 0;
  std::uint8_t joint = 0;
  std::uint8_t arm = 0;
  JointScaling scaling;
  std::uint32_t cob_tpdo = 0;
  std::uint32_t cob_rpdo = 0;
  // feedback
  std::uint16_t sw = 0;
  Cia402State state = Cia402State::kUnknown;
  std::int64_t state_since_ns = 0;
  std::int32_t pos = 0;
  std::int16_t torque = 0;
  std::int64_t last_tpdo_ns = 0;
  bool got_on_time = false;         // an on-time TPDO in the current SYNC cycle
  std::int32_t misses = 0;          // consecutive cycles without one
  std::int64_t sample_sync_ns = 0;  // SYNC at which the newest on-time sample was taken
  bool have_prev = false;
  std::int32_t prev_pos = 0;
  std::int64_t prev_sync_ns = 0;
  double qd_counts_s = 0.0;
  // heartbeat / NMT
  std::int64_t hb_ns = 0;
  NmtState nmt = NmtState::kBootUp;
  // EMCY
  std::uint16_t emcy_code = 0;
  // command
  std::uint16_t cw = 0;
  std::int32_t target = 0;
  bool follow = false;  // the target follows the setpoints
  // quick stop (see step_power)
  std::int32_t still = 0;       // consecutive on-time samples at standstill in quick stop
  bool qs_disable = false;      // quick stop done (standstill or timeout): send 0x0000
  double still_counts_s = 0.0;  // standstill_velocity_rad_s in counts/s
  // frozen-feedback monitor
  std::int32_t frozen_ref = 0;
  std::int32_t frozen_n = 0;
  double frozen_motion = 0.0;
  std::int32_t last_cycle_target = 0;
  // latched BusFault bits
  std::uint32_t faults = 0;
  // counters
  std::uint64_t tpdo_rx = 0;
  std::uint64_t tpdo_late = 0;
  std::uint64_t tpdo_missed = 0;
  std::uint64_t emcy_rx = 0;
  std::uint64_t malformed = 0;
};

struct Bus {
  std::unique_ptr<CanChannel> cyclic;
  std::unique_ptr<CanChannel> service;
  c3::FixedVector<std::uint8_t, cfg::kJoints> joints;  // joints on this bus
  std::array<std::int8_t, 128> joint_of_node{};        // node id -> joint, -1 none
  std::array<CanFrame, kMaxTxPerBus> tx{};
  std::array<CanRxFrame, cfg::kCanRxBatch> rx{};
  bool fd = false;
  std::int64_t sync_ns = 0;
  std::uint64_t syncs = 0;
  std::uint8_t sync_counter = 0;
  std::int64_t next_master_hb_ns = 0;
  std::uint64_t rx_dropped_seen = 0;
  // The drop count that the first frame queued after the start drain reports covers the
  // drops before the start (SO_RXQ_OVFL travels with frames queued after the drops).
  bool absorb_drop_report = false;
  bool bus_off = false;
  std::uint32_t faults = 0;
  // counters
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_received = 0;
  std::uint64_t tx_overruns = 0;
  std::uint64_t error_frames = 0;
  std::uint64_t unexpected = 0;
};

struct ArmState {
  Intent intent = Intent::kOff;
  PowerState power = PowerState::kOff;
  std::int64_t intent_ns = 0;
  // A quick stop sequence is running (quick_stop() or a stop fault): it ends only when no
  // drive of the arm is in a moving state and no stop fault remains, whatever
  // request_power(false) says meanwhile (servo_bus.hpp).
  bool qs = false;
  std::int64_t qs_start_ns = 0;
};

bool is_faulted(Cia402State s) noexcept {
  return s == Cia402State::kFault || s == Cia402State::kFaultReactionActive;
}

bool is_moving_state(Cia402State s) noexcept {
  return s == Cia402State::kOperationEnabled || s == Cia402State::kQuickStopActive;
}

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
  char buf[512];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  return buf;
}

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

struct CanOpenBus::Impl {
  Impl(const CanOpenConfig& c, CanTransport& t) : cfg(c), transport(t) {}

  CanOpenConfig cfg;
  CanTransport& transport;
  BootReport report;
  bool open = false;
  bool started = false;  // first cyclic call seen
  std::array<Node, cfg::kJoints> nodes{};
  std::array<Bus, cfg::kMaxCanBuses> buses{};
  std::size_t bus_count = 0;
  std::array<ArmState, cfg::kArms> arms{};
  std::array<std::int32_t, cfg::kJoints> sp_counts{};
  std::array<bool, cfg::kArms> sp_active{};
  std::uint64_t ticks = 0;
  std::uint64_t exchanges = 0;
  std::uint64_t sample_seq = 0;
  std::int64_t last_now = 0;
  // derived timing
  std::int64_t sync_period_ns = 0;
  std::int64_t deadline_ns = 0;
  std::int64_t hb_timeout_ns = 0;
  std::int64_t master_hb_ns = 0;
  // fault reset
  bool reset_requested = false;
  int reset_phase = 0;
  std::int64_t reset_started_ns = 0;
  CandumpLog log;

  // --- helpers shared by boot and cyclic -------------------------------------------------
  void log_frame(std::size_t b, std::int64_t t, const CanFrame& f) noexcept {
    if (log.is_open()) {
      (void)log.log(static_cast<std::uint8_t>(b), t, f);
    }
  }

  std::uint32_t arm_faults(std::size_t a) const noexcept {
    std::uint32_t f = 0;
    for (const Node& n : nodes) {
      if (n.arm == a) {
        f |= n.faults | buses[n.bus].faults;
      }
    }
    return f;
  }

  // --- boot (non-RT) ---------------------------------------------------------------------
  BusStatus fail(BusStatus status, const char* step, int bus, int node, std::string message) {
    report.status = status;
    report.step = step;
    report.bus = bus;
    report.node = node;
    report.message = std::move(message);
    for (std::size_t b = 0; b < bus_count; ++b) {
      buses[b].cyclic.reset();
      buses[b].service.reset();
    }
    log.close();
    return status;
  }

  const char* iface(std::size_t b) const { return cfg.buses[b].interface.c_str(); }

  bool service_send(std::size_t b, const CanFrame& f) {
    const CanIoResult r = buses[b].service->send(&f, 1);
    if (r.count == 1) {
      log_frame(b, transport.now_ns(), f);
      return true;
    }
    return false;
  }

  // Receives what is waiting on a service channel, calling on_frame for each.
  template <class F>
  void service_poll(std::size_t b, F&& on_frame) {
    Bus& bus = buses[b];
    for (;;) {
      const CanIoResult r = bus.service->receive(bus.rx.data(), bus.rx.size());
      for (std::size_t i = 0; i < r.count; ++i) {
        log_frame(b, bus.rx[i].timestamp_ns, bus.rx[i].frame);
        on_frame(bus.rx[i]);
      }
      if (r.count < bus.rx.size()) {
        return;
      }
    }
  }

  void boot_wait(std::size_t b, std::int64_t deadline) {
    const std::int64_t left = deadline - transport.now_ns();
    buses[b].service->wait_readable(std::clamp<std::int64_t>(left, 1, kBootPollNs));
  }

  struct SdoOutcome {
    bool ok = false;
    std::uint32_t value = 0;
    std::uint32_t abort = 0;
    bool timeout = false;
    bool unsupported = false;
  };

  SdoOutcome sdo(std::size_t b, std::uint8_t node, const CanFrame& request, std::uint16_t index,
                 std::uint8_t sub, bool upload) {
    SdoOutcome out;
    ++report.sdo_transfers;
    for (int attempt = 0; attempt <= cfg.boot.sdo_retries; ++attempt) {
      if (!service_send(b, request)) {
        out.timeout = true;
        return out;
      }
      const std::int64_t deadline = transport.now_ns() + cfg.boot.sdo_timeout_ns;
      bool done = false;
      while (!done && transport.now_ns() < deadline) {
        service_poll(b, [&](const CanRxFrame& rx) {
          if (done || rx.frame.id != co::kCobSdoTx + node) {
            return;
          }
          const auto m = co::decode_sdo(rx.frame, true);
          if (!m.ok() || m.value().index != index || m.value().sub != sub) {
            return;
          }
          switch (m.value().kind) {
            case co::SdoKind::kAbort:
              out.abort = m.value().abort_code;
              done = true;
              break;
            case co::SdoKind::kUploadResponse:
              if (upload) {
                out.ok = true;
                out.value = m.value().value;
                done = true;
              }
              break;
            case co::SdoKind::kDownloadResponse:
              if (!upload) {
                out.ok = true;
                done = true;
              }
              break;
            case co::SdoKind::kSegmented:
              (void)service_send(b,
                                 co::make_sdo_abort(node, index, sub, co::kSdoAbortCommand, false));
              out.unsupported = true;
              done = true;
              break;
            default: break;
          }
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

  BusStatus sdo_fail(const Node& n, const char* what, std::uint16_t index, std::uint8_t sub,
                     const SdoOutcome& o) {
    report.index = index;
    report.sub = sub;
    report.abort_code = o.abort;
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
  bool write(const Node& n, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
             std::uint8_t size, BusStatus& st, bool missing_ok = false) {
    const SdoOutcome o =
        sdo(n.bus, n.id, co::make_sdo_download_request(n.id, index, sub, value, size), index, sub,
            false);
    if (o.ok ||
        (missing_ok && (o.abort == co::kSdoAbortNoObject || o.abort == co::kSdoAbortNoSubindex))) {
      return true;
    }
    st = sdo_fail(n, "write", index, sub, o);
    return false;
  }

  bool read(const Node& n, std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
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

  BusStatus configure_node(const Node& n, co::InterpolationPeriod ip) {
    BusStatus st = BusStatus::kOk;
    std::uint32_t v = 0;
    if (cfg.boot.check_device_type) {
      if (!read(n, co::kObjDeviceType, 0, v, st)) {
        return st;
      }
      if ((v & 0xFFFFU) != co::kDeviceProfile402) {
        return fail(BusStatus::kFault, "device type", n.bus, n.id,
                    format("node %u on %s: device type 0x%08X is not a CiA 402 drive", n.id,
                           iface(n.bus), v));
      }
    }
    const CanOpenTiming& t = cfg.timing;
    if (!write(n, co::kObjProducerHeartbeat, 0, t.drive_heartbeat_ms, 2, st)) {
      return st;
    }
    if (t.drive_master_timeout_ms > 0 &&
        !write(n, co::kObjConsumerHeartbeat, 1,
               (static_cast<std::uint32_t>(t.master_node_id) << 16U) | t.drive_master_timeout_ms, 4,
               st)) {
      return st;
    }
    // SYNC counter (1..240) when configured; a drive without 0x1019 simply ignores it.
    if (t.sync_counter && !write(n, co::kObjSyncOverflow, 0, 240, 1, st, true)) {
      return st;
    }
    if (!write(n, co::kObjModesOfOperation, 0, static_cast<std::uint8_t>(co::kModeCsp), 1, st)) {
      return st;
    }
    if (!write(n, co::kObjInterpolationPeriod, 1, ip.value, 1, st) ||
        !write(n, co::kObjInterpolationPeriod, 2, static_cast<std::uint8_t>(ip.exponent), 1, st)) {
      return st;
    }
    // RPDO1: controlword + target position, acted on at the next SYNC.
    if (!write(n, co::kObjRpdoComm, 1, co::kCobInvalid | n.cob_rpdo, 4, st) ||
        !write(n, co::kObjRpdoComm, 2, 1, 1, st) || !write(n, co::kObjRpdoMap, 0, 0, 1, st) ||
        !write(n, co::kObjRpdoMap, 1, co::pdo_map_entry(co::kObjControlword, 0, 16), 4, st) ||
        !write(n, co::kObjRpdoMap, 2, co::pdo_map_entry(co::kObjTargetPosition, 0, 32), 4, st) ||
        !write(n, co::kObjRpdoMap, 0, 2, 1, st) ||
        !write(n, co::kObjRpdoComm, 1, n.cob_rpdo, 4, st)) {
      return st;
    }
    // TPDO1: statusword + position actual (+ torque actual), on every SYNC.
    const std::uint8_t entries = cfg.torque_feedback ? 3 : 2;
    if (!write(n, co::kObjTpdoComm, 1, co::kCobInvalid | n.cob_tpdo, 4, st) ||
        !write(n, co::kObjTpdoComm, 2, 1, 1, st) || !write(n, co::kObjTpdoMap, 0, 0, 1, st) ||
        !write(n, co::kObjTpdoMap, 1, co::pdo_map_entry(co::kObjStatusword, 0, 16), 4, st) ||
        !write(n, co::kObjTpdoMap, 2, co::pdo_map_entry(co::kObjPositionActual, 0, 32), 4, st) ||
        (cfg.torque_feedback &&
         !write(n, co::kObjTpdoMap, 3, co::pdo_map_entry(co::kObjTorqueActual, 0, 16), 4, st)) ||
        !write(n, co::kObjTpdoMap, 0, entries, 1, st) ||
        !write(n, co::kObjTpdoComm, 1, n.cob_tpdo, 4, st)) {
      return st;
    }
    // PDOs 2..4 off: nothing on the bus the load calculation does not count.
    for (std::uint16_t k = 1; k < 4; ++k) {
      if (!write(n, static_cast<std::uint16_t>(co::kObjRpdoComm + k), 1,
                 co::kCobInvalid | (co::kCobRpdo[k] + n.id), 4, st, true) ||
          !write(n, static_cast<std::uint16_t>(co::kObjTpdoComm + k), 1,
                 co::kCobInvalid | (co::kCobTpdo[k] + n.id), 4, st, true)) {
        return st;
      }
    }
    // The mode switch must show in 0x6061 before the drive may be enabled.
    const std::int64_t deadline = transport.now_ns() + cfg.boot.mode_check_timeout_ns;
    for (;;) {
      if (!read(n, co::kObjModesOfOperationDisplay, 0, v, st)) {
        return st;
      }
      if (static_cast<std::int8_t>(v & 0xFFU) == co::kModeCsp) {
        return BusStatus::kOk;
      }
      if (transport.now_ns() >= deadline) {
        return fail(BusStatus::kFault, "mode check", n.bus, n.id,
                    format("node %u on %s: 0x6061 shows mode %d, not 8 (CSP), %lld ms after "
                           "0x6060 = 8",
                           n.id, iface(n.bus), static_cast<int>(static_cast<std::int8_t>(v)),
                           static_cast<long long>(cfg.boot.mode_check_timeout_ns / kMs)));
      }
      transport.wait_until(transport.now_ns() + 5 * kMs);
    }
  }

  // Waits until pred(joint) holds for every node, feeding frames to on_frame.
  template <class OnFrame, class Done>
  bool wait_all(std::int64_t deadline, OnFrame&& on_frame, Done&& done) {
    for (;;) {
      for (std::size_t b = 0; b < bus_count; ++b) {
        service_poll(b, [&](const CanRxFrame& rx) { on_frame(b, rx); });
      }
      bool all = true;
      for (const Node& n : nodes) {
        all = all && done(n);
      }
      if (all) {
        return true;
      }
      if (transport.now_ns() >= deadline) {
        return false;
      }
      boot_wait(0, deadline);
    }
  }

  std::string missing_nodes(const std::array<bool, cfg::kJoints>& ok) const {
    std::string s;
    for (const Node& n : nodes) {
      if (!ok[n.joint]) {
        s += format("%s%u@%s", s.empty() ? "" : ", ", n.id, iface(n.bus));
      }
    }
    return s;
  }

  BusStatus do_open() {
    const std::int64_t t0 = transport.now_ns();
    report = BootReport{};
    const ConfigError ce = cfg.validate();
    if (!ce.ok()) {
      return fail(BusStatus::kInvalidArgument, "config", -1, -1,
                  "invalid CANopen configuration: " + ce.message());
    }
    const BusLoadReport load = compute_bus_load(cfg);
    if (!load.within_limit) {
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
    }
    const auto ip = co::encode_interpolation_period(cfg.timing.sync_period_ns());
    sync_period_ns = cfg.timing.sync_period_ns();
    deadline_ns = static_cast<std::int64_t>(cfg.timing.tpdo_deadline_fraction *
                                            static_cast<double>(sync_period_ns));
    hb_timeout_ns = static_cast<std::int64_t>(cfg.timing.heartbeat_timeout_ms) * kMs;
    master_hb_ns = static_cast<std::int64_t>(cfg.timing.master_heartbeat_ms) * kMs;

    // Topology tables.
    bus_count = cfg.buses.size();
    for (std::size_t b = 0; b < cfg::kMaxCanBuses; ++b) {
      Bus& bus = buses[b];
      bus.cyclic.reset();
      bus.service.reset();
      bus.joints.clear();
      bus.joint_of_node.fill(-1);
      bus.fd = b < bus_count && cfg.buses[b].fd;
      bus.sync_ns = 0;
      bus.syncs = 0;
      bus.sync_counter = 0;
      bus.rx_dropped_seen = 0;
      bus.bus_off = false;
      bus.faults = 0;
      bus.frames_sent = bus.frames_received = bus.tx_overruns = 0;
      bus.error_frames = bus.unexpected = 0;
    }
    for (std::size_t j = 0; j < cfg::kJoints; ++j) {
      const JointBinding& jb = cfg.joints[j];
      Node& n = nodes[j];
      n = Node{};
      n.bus = jb.bus;
      n.id = jb.node_id;
      n.joint = static_cast<std::uint8_t>(j);
      n.arm = static_cast<std::uint8_t>(j / cfg::kJointsPerArm);
      n.scaling = jb.scaling;
      n.still_counts_s = cfg.power.standstill_velocity_rad_s * jb.scaling.counts_per_rad();
      n.cob_tpdo = co::kCobTpdo[0] + n.id;
      n.cob_rpdo = co::kCobRpdo[0] + n.id;
      (void)buses[n.bus].joints.push_back(n.joint);
      buses[n.bus].joint_of_node[n.id] = static_cast<std::int8_t>(j);
    }

    // Channels: the cyclic one hears only what the RT path handles; the service one also
    // the SDO responses.
    for (std::size_t b = 0; b < bus_count; ++b) {
      ChannelOptions cyc;
      ChannelOptions svc;
      cyc.receive_errors = true;
      cyc.fd = svc.fd = cfg.buses[b].fd;
      for (const std::uint8_t j : buses[b].joints) {
        const Node& n = nodes[j];
        (void)cyc.ids.push_back(n.cob_tpdo);
        (void)cyc.ids.push_back(co::kCobEmcy + n.id);
        (void)cyc.ids.push_back(co::kCobHeartbeat + n.id);
        (void)svc.ids.push_back(n.cob_tpdo);
        (void)svc.ids.push_back(co::kCobEmcy + n.id);
        (void)svc.ids.push_back(co::kCobHeartbeat + n.id);
        (void)svc.ids.push_back(co::kCobSdoTx + n.id);
      }
      for (auto* pair : {&buses[b].service, &buses[b].cyclic}) {
        std::unique_ptr<CanChannel> ch;
        const ChannelOptions& o = pair == &buses[b].service ? svc : cyc;
        const CanStatus s = transport.open_channel(b, o, ch);
        if (s != CanStatus::kOk) {
          return fail(s == CanStatus::kUnsupported ? BusStatus::kUnsupported : BusStatus::kIoError,
                      "channels", static_cast<int>(b), -1,
                      format("bus %zu (%s): cannot open a CAN channel: %s [%s]", b, iface(b),
                             transport.error_text(), to_string(s)));
        }
        *pair = std::move(ch);
      }
    }
    if (!cfg.log.path.empty()) {
      std::vector<std::string> names;
      for (const CanBusConfig& bc : cfg.buses) {
        names.push_back(bc.interface);
      }
      if (!log.open(cfg.log.path, cfg.log.ring_capacity, transport.realtime_offset_ns(),
                    std::move(names))) {
        return fail(BusStatus::kIoError, "log", -1, -1, log.error_text());
      }
    }

    // NMT reset communication, then every node's boot-up.
    std::array<bool, cfg::kJoints> ok{};
    for (std::size_t b = 0; b < bus_count; ++b) {
      if (!service_send(b, co::make_nmt(co::NmtCommand::kResetCommunication, 0))) {
        return fail(BusStatus::kIoError, "nmt", static_cast<int>(b), -1,
                    format("bus %zu (%s): cannot send NMT reset communication", b, iface(b)));
      }
    }
    const auto on_heartbeat = [&](std::size_t b, const CanRxFrame& rx, NmtState want) {
      const CanFrame& f = rx.frame;
      if (f.id <= co::kCobHeartbeat || f.id > co::kCobHeartbeat + co::kMaxNodeId) {
        return;
      }
      const int j = buses[b].joint_of_node[f.id - co::kCobHeartbeat];
      const auto hb = co::decode_heartbeat(f);
      if (j >= 0 && hb.ok()) {
        nodes[static_cast<std::size_t>(j)].nmt = hb.value();
        nodes[static_cast<std::size_t>(j)].hb_ns = rx.timestamp_ns;
        if (hb.value() == want) {
          ok[static_cast<std::size_t>(j)] = true;
        }
      }
    };
    if (!wait_all(
            transport.now_ns() + cfg.boot.bootup_timeout_ns,
            [&](std::size_t b, const CanRxFrame& rx) { on_heartbeat(b, rx, NmtState::kBootUp); },
            [&](const Node& n) { return ok[n.joint]; })) {
      return fail(BusStatus::kTimeout, "boot-up", -1, -1,
                  format("no boot-up message within %lld ms after NMT reset communication from "
                         "node(s) %s",
                         static_cast<long long>(cfg.boot.bootup_timeout_ns / kMs),
                         missing_nodes(ok).c_str()));
    }

    // SDO configuration, node by node.
    for (const Node& n : nodes) {
      const BusStatus st = configure_node(n, ip.value());
      if (st != BusStatus::kOk) {
        return st;
      }
    }

    // NMT start; every node must report operational.
    ok.fill(false);
    for (const Node& n : nodes) {
      if (!service_send(n.bus, co::make_nmt(co::NmtCommand::kStart, n.id))) {
        return fail(BusStatus::kIoError, "nmt", n.bus, n.id,
                    format("node %u on %s: cannot send NMT start", n.id, iface(n.bus)));
      }
    }
    if (!wait_all(
            transport.now_ns() + cfg.boot.start_timeout_ns,
            [&](std::size_t b, const CanRxFrame& rx) {
              on_heartbeat(b, rx, NmtState::kOperational);
            },
            [&](const Node& n) { return ok[n.joint]; })) {
      return fail(BusStatus::kTimeout, "start", -1, -1,
                  format("no operational heartbeat within %lld ms after NMT start from node(s) %s",
                         static_cast<long long>(cfg.boot.start_timeout_ns / kMs),
                         missing_nodes(ok).c_str()));
    }

    // One SYNC: every node's TPDO1 proves the PDO path and gives the first feedback.
    ok.fill(false);
    const std::int64_t start_deadline = transport.now_ns() + cfg.boot.start_timeout_ns;
    std::int64_t next_sync = 0;
    for (;;) {
      const std::int64_t now = transport.now_ns();
      if (now >= next_sync) {
        for (std::size_t b = 0; b < bus_count; ++b) {
          (void)service_send(b, co::make_sync(false, 0));
        }
        next_sync = now + 10 * kMs;
      }
      bool all = true;
      for (std::size_t b = 0; b < bus_count; ++b) {
        service_poll(b, [&](const CanRxFrame& rx) {
          const CanFrame& f = rx.frame;
          const std::uint32_t nid = f.id & 0x7FU;
          if ((f.id & ~0x7FU) != co::kCobTpdo[0] || buses[b].joint_of_node[nid] < 0) {
            return;
          }
          Node& n = nodes[static_cast<std::size_t>(buses[b].joint_of_node[nid])];
          const auto fb = co::decode_tpdo_csp(f, cfg.torque_feedback);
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
          ok[n.joint] = true;
        });
      }
      for (const Node& n : nodes) {
        all = all && ok[n.joint];
      }
      if (all) {
        break;
      }
      if (now >= start_deadline) {
        return fail(BusStatus::kTimeout, "first tpdo", -1, -1,
                    format("no TPDO1 (statusword + position) after SYNC within %lld ms from "
                           "node(s) %s: check the PDO mapping",
                           static_cast<long long>(cfg.boot.start_timeout_ns / kMs),
                           missing_nodes(ok).c_str()));
      }
      boot_wait(0, std::min(next_sync, start_deadline));
    }
    for (const Node& n : nodes) {
      if (is_faulted(n.state)) {
        // Not a boot failure: the fault is reported and a fault reset may clear it.
        nodes[n.joint].faults |= kFaultDrive;
      }
    }
    for (std::size_t b = 0; b < bus_count; ++b) {
      buses[b].service.reset();
      // The cyclic channel heard the whole boot (boot-ups, pre-operational heartbeats):
      // that is history, not something the running system must react to.
      Bus& bus = buses[b];
      for (;;) {
        const CanIoResult r = bus.cyclic->receive(bus.rx.data(), bus.rx.size());
        if (r.count < bus.rx.size()) {
          break;
        }
      }
      bus.rx_dropped_seen = bus.cyclic->rx_dropped();
    }
    for (std::size_t a = 0; a < cfg::kArms; ++a) {
      arms[a] = ArmState{};
    }
    sp_active.fill(false);
    for (const Node& n : nodes) {
      sp_counts[n.joint] = n.pos;
    }
    ticks = 0;
    exchanges = 0;
    sample_seq = 0;
    started = false;
    reset_requested = false;
    reset_phase = 0;
    open = true;
    report.status = BusStatus::kOk;
    report.step = "done";
    report.duration_ns = transport.now_ns() - t0;
    report.message =
        format("%zu nodes on %zu bus(es) booted in %.1f ms (%u SDO transfers), CSP, SYNC %lld us",
               nodes.size(), bus_count, static_cast<double>(report.duration_ns) / 1e6,
               report.sdo_transfers, static_cast<long long>(sync_period_ns / 1000));
    return BusStatus::kOk;
  }

  // --- cyclic (RT) -----------------------------------------------------------------------
  void on_error_frame(Bus& bus, const CanFrame& f) noexcept {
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

  void on_tpdo(Bus& bus, Node& n, const CanRxFrame& rx) noexcept {
    const auto r = co::decode_tpdo_csp(rx.frame, cfg.torque_feedback);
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
    ++sample_seq;
    const std::int64_t age = rx.timestamp_ns - bus.sync_ns;
    const bool on_time = bus.syncs > 0 && age >= 0 && age <= deadline_ns;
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
    if (cfg.monitor.report_warnings && (n.sw & co::kSwWarning) != 0) {
      n.faults |= kFaultWarning;
    }
    if (s == Cia402State::kOperationEnabled && (n.sw & co::kSwCspFollowingError) != 0) {
      n.faults |= kFaultFollowingError;
    }
  }

  void dispatch(std::size_t b, const CanRxFrame& rx) noexcept {
    Bus& bus = buses[b];
    const CanFrame& f = rx.frame;
    if (f.is_error()) {
      on_error_frame(bus, f);
      return;
    }
    const std::uint32_t nid = f.id & 0x7FU;
    const std::uint32_t fn = f.id & ~0x7FU;
    const int j = nid == 0 ? -1 : bus.joint_of_node[nid];
    if (f.is_extended() || f.is_rtr() || j < 0) {
      ++bus.unexpected;
      return;
    }
    Node& n = nodes[static_cast<std::size_t>(j)];
    if (f.id == n.cob_tpdo) {
      on_tpdo(bus, n, rx);
    } else if (fn == co::kCobEmcy) {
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
    } else if (fn == co::kCobHeartbeat) {
      const auto h = co::decode_heartbeat(f);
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
    } else {
      ++bus.unexpected;
    }
  }

  // End of a SYNC cycle (at the exchange tick, before the next SYNC).
  void close_cycle() noexcept {
    for (Node& n : nodes) {
      if (buses[n.bus].syncs == 0) {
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

  void process_reset(std::int64_t now) noexcept {
    if (reset_requested) {
      reset_requested = false;
      reset_phase = 1;
      reset_started_ns = now;
      for (Node& n : nodes) {
        std::uint32_t keep = 0;
        if (now - n.hb_ns > hb_timeout_ns) {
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
      for (std::size_t b = 0; b < bus_count; ++b) {
        buses[b].faults &= buses[b].bus_off ? kFaultBusOff : 0U;
      }
    } else if (reset_phase >= 3) {
      bool any_faulted = false;
      for (Node& n : nodes) {
        if (is_faulted(n.state)) {
          any_faulted = true;
        } else {
          n.faults &= ~kFaultDrive;
        }
      }
      if (!any_faulted || now - reset_started_ns > cfg.power.step_timeout_ns) {
        reset_phase = 0;
      }
    }
  }

  void begin_quick_stop(std::size_t a, std::int64_t now) noexcept {
    ArmState& arm = arms[a];
    if (arm.qs) {
      return;  // one sequence, one timeout: a second request does not extend it
    }
    arm.qs = true;
    arm.qs_start_ns = now;
    for (Node& n : nodes) {
      if (n.arm == a) {
        n.qs_disable = false;
        n.still = 0;
      }
    }
  }

  // The controlword of one drive during a quick stop: 0x0002 while it moves (operation
  // enabled, or quick stop active before standstill), 0x0000 once it stands still, went to
  // switch on disabled by itself (0x605A) or ran out of time (kFaultPowerTimeout).
  std::uint16_t quick_stop_cw(Node& n, const ArmState& arm, std::int64_t now) noexcept {
    const Cia402State s = n.state;
    if (!is_moving_state(s)) {
      return co::kCwDisableVoltage;
    }
    if (!n.qs_disable) {
      if (s == Cia402State::kQuickStopActive && n.still >= cfg.power.standstill_samples) {
        n.qs_disable = true;
      } else if (now - arm.qs_start_ns > cfg.power.quick_stop_timeout_ns) {
        n.faults |= kFaultPowerTimeout;
        n.qs_disable = true;
      }
    }
    return n.qs_disable ? co::kCwDisableVoltage : co::kCwQuickStop;
  }

  void step_power(std::int64_t now) noexcept {
    for (std::size_t a = 0; a < cfg::kArms; ++a) {
      ArmState& arm = arms[a];
      const bool stop = (arm_faults(a) & kCanOpenStopFaults) != 0;
      if (stop) {
        arm.intent = Intent::kOff;
        arm.power = PowerState::kFault;
        begin_quick_stop(a, now);
      }
      bool all_enabled = true;
      bool any_moving = false;
      for (Node& n : nodes) {
        if (n.arm != a) {
          continue;
        }
        all_enabled = all_enabled && n.state == Cia402State::kOperationEnabled;
        any_moving = any_moving || is_moving_state(n.state);
      }
      if (!stop && arm.qs && !any_moving) {
        // Every drive stands disabled: the quick stop is complete.
        arm.qs = false;
        if (arm.intent == Intent::kQuickStop) {
          arm.intent = Intent::kOff;
          arm.intent_ns = now;
        }
      }
      if (!arm.qs && arm.intent == Intent::kOff) {
        for (const Node& n : nodes) {
          if (n.arm == a && n.state == Cia402State::kQuickStopActive) {
            // A drive in quick stop active (on its own, or left there by an earlier
            // stop): finish it as a quick stop, never with 0x0007 while it ramps.
            begin_quick_stop(a, now);
            break;
          }
        }
      }
      for (Node& n : nodes) {
        if (n.arm != a) {
          continue;
        }
        const Cia402State s = n.state;
        const std::int64_t since = std::max(n.state_since_ns, arm.intent_ns);
        std::uint16_t cw = co::kCwDisableVoltage;
        if (arm.qs) {
          cw = quick_stop_cw(n, arm, now);
        } else {
          switch (arm.intent) {
            case Intent::kOn:
              switch (s) {
                case Cia402State::kSwitchOnDisabled: cw = co::kCwShutdown; break;
                case Cia402State::kReadyToSwitchOn: cw = co::kCwSwitchOn; break;
                case Cia402State::kSwitchedOn:
                  n.target = n.pos;  // no jump: the drive starts where it stands
                  cw = co::kCwEnableOperation;
                  break;
                case Cia402State::kOperationEnabled: cw = co::kCwEnableOperation; break;
                // A drive that quick-stopped by itself keeps its ramp; the power timeout
                // below makes it a stop fault, which finishes the quick stop.
                case Cia402State::kQuickStopActive: cw = co::kCwQuickStop; break;
                default: cw = co::kCwDisableVoltage; break;
              }
              if (s != Cia402State::kOperationEnabled && now - since > cfg.power.step_timeout_ns) {
                n.faults |= kFaultPowerTimeout;
              }
              break;
            case Intent::kOff:
            case Intent::kQuickStop:  // (kQuickStop always runs with arm.qs)
              switch (s) {
                case Cia402State::kOperationEnabled: cw = co::kCwDisableOperation; break;
                case Cia402State::kSwitchedOn:
                case Cia402State::kReadyToSwitchOn: cw = co::kCwShutdown; break;
                default: cw = co::kCwDisableVoltage; break;
              }
              if (is_moving_state(s) && now - since > cfg.power.step_timeout_ns) {
                n.faults |= kFaultPowerTimeout;
              }
              break;
          }
        }
        // Fault reset: 0x0000 (bit 7 low), then the rising edge 0x0080, then 0x0000.
        if (reset_phase == 2 && is_faulted(s)) {
          cw = co::kCwFaultReset;
        }
        if (s != Cia402State::kOperationEnabled) {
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
    if (reset_phase == 1 || reset_phase == 2) {
      ++reset_phase;
    }
  }

  BusStatus read_feedback(std::int64_t now, Feedback& out) noexcept {
    if (!open) {
      return BusStatus::kNotOpen;
    }
    last_now = now;
    BusStatus st = BusStatus::kOk;
    for (std::size_t b = 0; b < bus_count; ++b) {
      Bus& bus = buses[b];
      // Before the first tick the backlog is history, and it must not reach the running
      // system: SocketCAN reports drops (SO_RXQ_OVFL) only with the frames queued after
      // them, so a backlog left for later ticks would turn start-up latency into
      // kFaultRxOverflow there, and its old heartbeats into kFaultHeartbeatLost.
      const std::size_t batches = started ? kMaxRxBatchesPerRead : kMaxRxBatchesAtStart;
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
          log_frame(b, bus.rx[i].timestamp_ns, bus.rx[i].frame);
          dispatch(b, bus.rx[i]);
        }
        if (r.count < bus.rx.size()) {
          break;
        }
      }
      const std::uint64_t dropped = bus.cyclic->rx_dropped();
      if (!started) {
        bus.absorb_drop_report = true;  // the start drain emptied the queue (or tried to)
      } else if (bus.absorb_drop_report && got > 0) {
        bus.absorb_drop_report = false;
        bus.rx_dropped_seen = dropped;  // pre-start drops, reported by the first new frame
      }
      if (dropped != bus.rx_dropped_seen) {
        if (started) {
          bus.faults |= kFaultRxOverflow;
        }
        bus.rx_dropped_seen = dropped;
      }
    }
    if (!started) {
      // Heartbeat supervision starts with the cyclic task; drops before it (the time
      // between open() and the first tick) are not faults of the running system.
      started = true;
      for (Node& n : nodes) {
        n.hb_ns = std::max(n.hb_ns, now);
        n.state_since_ns = now;
      }
    }
    for (Node& n : nodes) {
      if (now - n.hb_ns > hb_timeout_ns) {
        n.faults |= kFaultHeartbeatLost;
      }
    }
    const bool exchange = ticks % static_cast<std::uint64_t>(cfg.timing.sync_period_ticks) == 0;
    if (exchange) {
      if (exchanges > 0) {
        close_cycle();
      }
      process_reset(now);
      step_power(now);
    }
    fill(out);
    return st;
  }

  void fill(Feedback& out) const noexcept {
    std::int64_t ts = 0;
    std::uint32_t all = 0;
    for (const Node& n : nodes) {
      out.q_rad[n.joint] = counts_to_joint(n.scaling, n.pos);
      out.qd_rad_s[n.joint] =
          static_cast<double>(n.scaling.direction) * n.qd_counts_s / n.scaling.counts_per_rad();
      const std::uint32_t f = n.faults | buses[n.bus].faults;
      out.joint_faults[n.joint] = f;
      all |= f;
      ts = std::max(ts, n.sample_sync_ns != 0 ? n.sample_sync_ns : n.last_tpdo_ns);
    }
    for (std::size_t a = 0; a < cfg::kArms; ++a) {
      // A stop fault shows at once, not only at the next exchange.
      out.power[a] = (arm_faults(a) & kCanOpenStopFaults) != 0 ? PowerState::kFault : arms[a].power;
    }
    out.faults = all;
    out.timestamp_ns = ts;
    out.sample_seq = sample_seq;
  }

  BusStatus write_setpoints(std::int64_t now, const Setpoints& sp) noexcept {
    if (!open) {
      return BusStatus::kNotOpen;
    }
    std::array<std::int32_t, cfg::kJoints> counts = sp_counts;
    for (const Node& n : nodes) {
      if (!sp.active[n.arm]) {
        continue;
      }
      if (!std::isfinite(sp.qd_rad_s[n.joint]) ||
          !joint_to_counts(n.scaling, sp.q_rad[n.joint], counts[n.joint])) {
        return BusStatus::kInvalidArgument;  // nothing changes: the last setpoints stand
      }
    }
    sp_counts = counts;
    sp_active = sp.active;
    const bool exchange = ticks % static_cast<std::uint64_t>(cfg.timing.sync_period_ticks) == 0;
    ++ticks;
    BusStatus st = BusStatus::kOk;
    for (std::size_t a = 0; a < cfg::kArms; ++a) {
      if (sp.active[a] && arms[a].power == PowerState::kFault) {
        st = BusStatus::kFault;
      }
    }
    if (!exchange) {
      return st;
    }
    ++exchanges;
    for (std::size_t b = 0; b < bus_count; ++b) {
      Bus& bus = buses[b];
      std::size_t k = 0;
      if (cfg.timing.sync_counter) {
        bus.sync_counter =
            static_cast<std::uint8_t>(bus.sync_counter >= 240 ? 1 : bus.sync_counter + 1);
      }
      bus.tx[k++] = co::make_sync(cfg.timing.sync_counter, bus.sync_counter);
      for (const std::uint8_t j : bus.joints) {
        Node& n = nodes[j];
        if (n.follow && sp_active[n.arm]) {
          n.target = sp_counts[j];
        }
        bus.tx[k++] = co::make_rpdo_csp(n.cob_rpdo, n.cw, n.target, bus.fd);
      }
      if (master_hb_ns > 0 && now >= bus.next_master_hb_ns) {
        bus.tx[k++] = co::make_heartbeat(cfg.timing.master_node_id, NmtState::kOperational);
        bus.next_master_hb_ns = bus.next_master_hb_ns + master_hb_ns > now
                                    ? bus.next_master_hb_ns + master_hb_ns
                                    : now + master_hb_ns;
      }
      const CanIoResult r = bus.cyclic->send(bus.tx.data(), k);
      bus.frames_sent += r.count;
      for (std::size_t i = 0; i < r.count; ++i) {
        log_frame(b, now, bus.tx[i]);
      }
      if (r.count > 0) {
        bus.sync_ns = now;
        ++bus.syncs;
      }
      if (r.count < k) {
        switch (r.status) {
          case CanStatus::kTxFull:
            ++bus.tx_overruns;
            bus.faults |= kFaultTxOverrun;
            st = BusStatus::kTxOverrun;
            break;
          case CanStatus::kBusOff:
            bus.faults |= kFaultBusOff;
            bus.bus_off = true;
            st = BusStatus::kIoError;
            break;
          default:
            bus.faults |= kFaultBusError;
            st = from_can(r.status) == BusStatus::kOk ? BusStatus::kIoError : from_can(r.status);
            break;
        }
      }
    }
    return st;
  }

  BusStatus request_power(cfg::Arm arm, bool on) noexcept {
    if (!open) {
      return BusStatus::kNotOpen;
    }
    const std::size_t a = cfg::index(arm);
    if (a >= cfg::kArms) {
      return BusStatus::kInvalidArgument;
    }
    ArmState& s = arms[a];
    if (s.qs || s.intent == Intent::kQuickStop) {
      // A quick stop is a complete stop-then-power-off request: servo off cannot turn it
      // into a normal disable (0x0007 while the drive ramps), and servo on waits for it.
      return on ? BusStatus::kFault : BusStatus::kOk;
    }
    if (on) {
      if ((arm_faults(a) & kCanOpenStopFaults) != 0 || reset_phase != 0 || reset_requested) {
        return BusStatus::kFault;
      }
      if (s.intent != Intent::kOn) {
        s.intent = Intent::kOn;
        s.intent_ns = last_now;
        if (s.power != PowerState::kOn) {
          s.power = PowerState::kEnabling;
        }
      }
    } else if (s.intent != Intent::kOff) {
      s.intent = Intent::kOff;
      s.intent_ns = last_now;
      if (s.power == PowerState::kOn || s.power == PowerState::kEnabling) {
        s.power = PowerState::kDisabling;
      }
    }
    return BusStatus::kOk;
  }

  BusStatus quick_stop(cfg::Arm arm) noexcept {
    if (!open) {
      return BusStatus::kNotOpen;
    }
    const std::size_t a = cfg::index(arm);
    if (a >= cfg::kArms) {
      return BusStatus::kInvalidArgument;
    }
    ArmState& s = arms[a];
    // Also in a fault reaction: the intent outlives the fault, so a fault reset during the
    // ramp does not end the quick stop early.
    begin_quick_stop(a, last_now);
    s.intent = Intent::kQuickStop;
    s.intent_ns = last_now;
    if (s.power == PowerState::kOn || s.power == PowerState::kEnabling) {
      s.power = PowerState::kDisabling;
    }
    return BusStatus::kOk;
  }

  void do_close() {
    if (open) {
      // Servo off within the power timeouts (best effort), then release the drives.
      bool quick_stopping = false;
      for (ArmState& a : arms) {
        quick_stopping = quick_stopping || a.qs;
        if (a.intent != Intent::kQuickStop) {
          a.intent = Intent::kOff;
        }
      }
      Setpoints hold{};
      Feedback fb{};
      // A quick stop in progress is finished, not cut short by a normal disable.
      const std::int64_t deadline = transport.now_ns() + 2 * cfg.power.step_timeout_ns +
                                    (quick_stopping ? cfg.power.quick_stop_timeout_ns : 0);
      std::int64_t t = transport.now_ns();
      for (;;) {
        (void)read_feedback(t, fb);
        bool off = true;
        for (const Node& n : nodes) {
          off = off && !is_moving_state(n.state);
        }
        if (off && ticks % static_cast<std::uint64_t>(cfg.timing.sync_period_ticks) == 0 &&
            exchanges > 2) {
          break;
        }
        if (t >= deadline) {
          break;
        }
        (void)write_setpoints(t, hold);
        t += cfg.timing.rt_period_ns;
        transport.wait_until(t);
      }
      // NMT reset communication: PDOs stop, and the drives' consumer of the master's
      // heartbeat returns to its default (off), so no drive faults after we leave.
      for (std::size_t b = 0; b < bus_count; ++b) {
        const CanFrame f = co::make_nmt(co::NmtCommand::kResetCommunication, 0);
        if (buses[b].cyclic->send(&f, 1).count == 1) {
          log_frame(b, transport.now_ns(), f);
        }
      }
      transport.wait_until(transport.now_ns() + kMs);  // let it leave before the socket closes
      open = false;
    }
    for (std::size_t b = 0; b < cfg::kMaxCanBuses; ++b) {
      buses[b].cyclic.reset();
      buses[b].service.reset();
    }
    log.close();
  }
};

CanOpenBus::CanOpenBus(const CanOpenConfig& config, CanTransport& transport)
    : impl_(std::make_unique<Impl>(config, transport)) {}

CanOpenBus::~CanOpenBus() {
  close();
}

BusStatus CanOpenBus::open() {
  if (impl_->open) {
    return BusStatus::kOk;
  }
  return impl_->do_open();
}

void CanOpenBus::close() {
  impl_->do_close();
}

BusStatus CanOpenBus::read_feedback(std::int64_t now_ns, Feedback& out) noexcept {
  return impl_->read_feedback(now_ns, out);
}

BusStatus CanOpenBus::write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept {
  return impl_->write_setpoints(now_ns, sp);
}

BusStatus CanOpenBus::request_power(cfg::Arm arm, bool on) noexcept {
  return impl_->request_power(arm, on);
}

BusStatus CanOpenBus::quick_stop(cfg::Arm arm) noexcept {
  return impl_->quick_stop(arm);
}

BusStatus CanOpenBus::fault_reset() noexcept {
  if (!impl_->open) {
    return BusStatus::kNotOpen;
  }
  impl_->reset_requested = true;
  return BusStatus::kOk;
}

std::int32_t CanOpenBus::exchange_period_ticks() const noexcept {
  return impl_->cfg.timing.sync_period_ticks;
}

bool CanOpenBus::is_open() const noexcept {
  return impl_->open;
}

const BootReport& CanOpenBus::boot_report() const noexcept {
  return impl_->report;
}

const CanOpenConfig& CanOpenBus::config() const noexcept {
  return impl_->cfg;
}

const std::string& CanOpenBus::log_path() const noexcept {
  return impl_->cfg.log.path;
}

void CanOpenBus::diagnostics(CanOpenDiagnostics& out) const noexcept {
  const Impl& m = *impl_;
  for (const Node& n : m.nodes) {
    CanOpenNodeDiag& d = out.nodes[n.joint];
    d.bus = n.bus;
    d.node_id = n.id;
    d.state = n.state;
    d.nmt = n.nmt;
    d.statusword = n.sw;
    d.controlword = n.cw;
    d.position_counts = n.pos;
    d.target_counts = n.target;
    d.torque_permille = n.torque;
    d.last_emcy_code = n.emcy_code;
    d.faults = n.faults;
    d.tpdo_received = n.tpdo_rx;
    d.tpdo_late = n.tpdo_late;
    d.tpdo_missed = n.tpdo_missed;
    d.emcy_received = n.emcy_rx;
    d.malformed = n.malformed;
    d.last_tpdo_ns = n.last_tpdo_ns;
    d.last_heartbeat_ns = n.hb_ns;
  }
  out.buses.clear();
  for (std::size_t b = 0; b < m.bus_count; ++b) {
    const Bus& bus = m.buses[b];
    CanOpenBusDiag d;
    d.syncs_sent = bus.syncs;
    d.frames_sent = bus.frames_sent;
    d.frames_received = bus.frames_received;
    d.tx_overruns = bus.tx_overruns;
    d.rx_dropped = bus.rx_dropped_seen;
    d.error_frames = bus.error_frames;
    d.unexpected = bus.unexpected;
    d.bus_off = bus.bus_off;
    d.faults = bus.faults;
    (void)out.buses.push_back(d);
  }
  out.ticks = m.ticks;
  out.exchanges = m.exchanges;
  out.log_dropped = m.log.dropped();
  out.log_written = m.log.written();
}

}  // namespace c3::hal
