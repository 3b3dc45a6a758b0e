// CanOpenBus: the public face over the master's two halves (canopen_master.hpp): boot and
// shutdown in canopen_boot.cpp, the cyclic exchange in canopen_cyclic.cpp.
#include "c3/hal/canopen/canopen_bus.hpp"

#include "c3/kin/robot.hpp"

#include "canopen_master.hpp"

namespace c3::hal {

using canopen_internal::Bus;
using canopen_internal::Node;

struct CanOpenBus::Impl {
  Impl(const CanOpenConfig& c, CanTransport& t) : state(c, t), cyclic(state), boot(state, cyclic) {}

  canopen_internal::MasterState state;
  canopen_internal::CyclicExchange cyclic;
  canopen_internal::BootSequence boot;
};

namespace {

void node_diag(const Node& n, CanOpenNodeDiag& d) noexcept {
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

CanOpenBusDiag bus_diag(const Bus& bus) noexcept {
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
  return d;
}

}  // namespace

CanOpenBus::CanOpenBus(const CanOpenConfig& config, CanTransport& transport)
    : impl_(std::make_unique<Impl>(config, transport)) {}

CanOpenBus::~CanOpenBus() {
  close();
}

BusStatus CanOpenBus::open() {
  if (impl_->state.open) {
    return BusStatus::kOk;
  }
  return impl_->boot.open();
}

void CanOpenBus::close() {
  impl_->boot.close();
}

BusStatus CanOpenBus::read_feedback(std::int64_t now_ns, Feedback& out) noexcept {
  return impl_->cyclic.read_feedback(now_ns, out);
}

BusStatus CanOpenBus::write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept {
  return impl_->cyclic.write_setpoints(now_ns, sp);
}

BusStatus CanOpenBus::request_power(kin::Arm arm, bool on) noexcept {
  return impl_->cyclic.request_power(arm, on);
}

BusStatus CanOpenBus::quick_stop(kin::Arm arm) noexcept {
  return impl_->cyclic.quick_stop(arm);
}

BusStatus CanOpenBus::disable_now(kin::Arm arm) noexcept {
  return impl_->cyclic.disable_now(arm);
}

BusStatus CanOpenBus::fault_reset() noexcept {
  return impl_->cyclic.request_fault_reset();
}

std::int32_t CanOpenBus::exchange_period_ticks() const noexcept {
  return impl_->state.cfg.timing.sync_period_ticks;
}

bool CanOpenBus::is_open() const noexcept {
  return impl_->state.open;
}

const BootReport& CanOpenBus::boot_report() const noexcept {
  return impl_->boot.report();
}

const CanOpenConfig& CanOpenBus::config() const noexcept {
  return impl_->state.cfg;
}

const std::string& CanOpenBus::log_path() const noexcept {
  return impl_->state.cfg.log.path;
}

void CanOpenBus::diagnostics(CanOpenDiagnostics& out) const noexcept {
  const canopen_internal::MasterState& m = impl_->state;
  for (const Node& n : m.nodes) {
    node_diag(n, out.nodes[n.joint]);
  }
  out.buses.clear();
  for (std::size_t b = 0; b < m.bus_count; ++b) {
    // Cannot overflow: bus_count <= kMaxCanBuses, the capacity of out.buses.
    (void)out.buses.push_back(bus_diag(m.buses[b]));
  }
  const canopen_internal::IoNode& io = m.io;
  out.io = CanOpenIoNodeDiag{io.enabled, io.bus,          io.id,      io.nmt,
                             io.inputs,  io.outputs,      io.tpdo_rx, io.malformed,
                             io.emcy_rx, io.last_tpdo_ns, io.hb_ns};
  for (const canopen_internal::GripNode& g : m.grips) {
    out.grippers[g.arm] = CanOpenGripperDiag{
        g.enabled, g.bus,         g.id,      g.state,     g.nmt,          g.sw,
        g.cw,      g.pos,         g.target,  g.emcy_code, g.faults,       g.set_points,
        g.tpdo_rx, g.tpdo_missed, g.emcy_rx, g.malformed, g.last_tpdo_ns, g.hb_ns};
  }
  out.ticks = impl_->cyclic.ticks();
  out.exchanges = impl_->cyclic.exchanges();
  out.log_dropped = m.log.dropped();
  out.log_written = m.log.written();
}

}  // namespace c3::hal
