#include "c3/hal/canopen/stack.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "c3/kin/robot.hpp"

namespace c3::hal {

const char* to_string(CanTransportKind k) noexcept {
  switch (k) {
    case CanTransportKind::kSocketCan: return "socketcan";
    case CanTransportKind::kVirtual: return "virtual";
  }
  return "unknown";
}

bool parse_transport_kind(std::string_view s, CanTransportKind& out) noexcept {
  if (s == "socketcan") {
    out = CanTransportKind::kSocketCan;
    return true;
  }
  if (s == "virtual") {
    out = CanTransportKind::kVirtual;
    return true;
  }
  return false;
}

std::unique_ptr<CanOpenStack> CanOpenStack::create(const CanOpenConfig& config,
                                                   CanTransportKind kind,
                                                   const VirtualRigConfig& rig,
                                                   std::string* error) {
  if (kind == CanTransportKind::kVirtual) {
    ConfigError why = rig.bus.validate();
    const char* prefix = "rig.bus.";
    if (why.ok()) {
      why = rig.drive.validate();
      prefix = "rig.drive.";
    }
    if (why.ok() && config.grippers.enabled) {
      why = rig.gripper.validate();
      prefix = "rig.gripper.";
    }
    if (!why.ok()) {
      if (error != nullptr) {
        *error = std::string(prefix) + why.message();
      }
      return nullptr;
    }
  }
  std::unique_ptr<CanOpenStack> s(new CanOpenStack());
  s->kind_ = kind;
  if (kind == CanTransportKind::kSocketCan) {
    std::vector<std::string> names;
    for (const CanBusConfig& b : config.buses) {
      names.push_back(b.interface);
    }
    s->socketcan_ = std::make_unique<SocketCanTransport>(std::move(names));
    s->master_ = std::make_unique<CanOpenBus>(config, *s->socketcan_);
    return s;
  }
  const std::size_t nbus = config.buses.empty() ? 1 : config.buses.size();
  s->world_ = std::make_unique<VirtualCanWorld>(nbus, rig.bus, config.timing.rt_period_ns);
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    const JointBinding& jb = config.joints[j];
    if (jb.bus >= nbus) {
      continue;  // invalid topology: open() refuses it with the config error
    }
    ChannelOptions o = FakeDrive::default_rx_filter(jb.node_id, config.timing.master_node_id);
    o.fd = jb.bus < config.buses.size() && config.buses[jb.bus].fd;
    s->ports_.push_back(s->world_->bus(jb.bus).attach(o));
    FakeDriveConfig dc = rig.drive;
    dc.node_id = jb.node_id;
    dc.fd = o.fd;
    std::int32_t counts = 0;
    dc.initial_position_counts =
        joint_to_counts(jb.scaling, rig.initial_q_rad[j], counts) ? counts : 0;
    s->drives_.push_back(std::make_unique<FakeDrive>(dc, *s->ports_.back()));
    s->world_->add_participant(s->drives_.back().get());
  }
  if (config.io.enabled && config.io.bus < nbus) {
    ChannelOptions o =
        FakeIoNode::default_rx_filter(config.io.node_id, config.timing.master_node_id);
    o.fd = config.io.bus < config.buses.size() && config.buses[config.io.bus].fd;
    s->ports_.push_back(s->world_->bus(config.io.bus).attach(o));
    FakeIoNodeConfig ic = rig.io;
    ic.node_id = config.io.node_id;
    s->io_node_ = std::make_unique<FakeIoNode>(ic, *s->ports_.back());
    s->world_->add_participant(s->io_node_.get());
  }
  if (config.grippers.enabled) {
    s->add_fake_grippers(config, rig);
  }
  s->master_ = std::make_unique<CanOpenBus>(config, *s->world_);
  return s;
}

void CanOpenStack::add_fake_grippers(const CanOpenConfig& config, const VirtualRigConfig& rig) {
  const std::size_t nbus = config.buses.empty() ? 1 : config.buses.size();  // as create()
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const std::uint8_t b = config.gripper_bus(a);
    if (b >= nbus) {
      continue;  // invalid topology: open() refuses it with the config error
    }
    ChannelOptions o =
        FakeDrive::default_rx_filter(config.grippers.node_id(a), config.timing.master_node_id);
    o.fd = b < config.buses.size() && config.buses[b].fd;
    ports_.push_back(world_->bus(b).attach(o));
    FakeDriveConfig dc = rig.gripper;
    dc.node_id = config.grippers.node_id(a);
    dc.fd = o.fd;
    dc.initial_position_counts = rig.gripper_start_closed[a] ? config.grippers.drive.closed_counts()
                                                             : config.grippers.drive.open_counts();
    grippers_.push_back(std::make_unique<FakeDrive>(dc, *ports_.back()));
    world_->add_participant(grippers_.back().get());
  }
}

CanOpenStack::~CanOpenStack() {
  if (master_) {
    master_->close();
  }
}

FakeDrive* CanOpenStack::drive(std::size_t joint) noexcept {
  return joint < drives_.size() ? drives_[joint].get() : nullptr;
}

std::int64_t CanOpenStack::to_world(std::int64_t now_ns) noexcept {
  if (!world_) {
    return now_ns;
  }
  if (!synced_) {
    synced_ = true;
    offset_ns_ = now_ns - world_->now();
  }
  const std::int64_t t = now_ns - offset_ns_;
  world_->advance_to(t);
  return t;
}

BusStatus CanOpenStack::open() {
  synced_ = false;
  return master_->open();
}

void CanOpenStack::close() {
  master_->close();
}

BusStatus CanOpenStack::read_feedback(std::int64_t now_ns, Feedback& out) noexcept {
  const std::int64_t t = to_world(now_ns);
  const BusStatus s = master_->read_feedback(t, out);
  if (world_ && out.timestamp_ns != 0) {
    out.timestamp_ns += offset_ns_;
  }
  return s;
}

BusStatus CanOpenStack::write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept {
  const std::int64_t t = world_ ? now_ns - offset_ns_ : now_ns;
  return master_->write_setpoints(t, sp);
}

BusStatus CanOpenStack::request_power(kin::Arm arm, bool on) noexcept {
  return master_->request_power(arm, on);
}

BusStatus CanOpenStack::quick_stop(kin::Arm arm) noexcept {
  return master_->quick_stop(arm);
}

BusStatus CanOpenStack::disable_now(kin::Arm arm) noexcept {
  return master_->disable_now(arm);
}

BusStatus CanOpenStack::fault_reset() noexcept {
  return master_->fault_reset();
}

std::int32_t CanOpenStack::exchange_period_ticks() const noexcept {
  return master_->exchange_period_ticks();
}

const char* CanOpenStack::name() const noexcept {
  return kind_ == CanTransportKind::kVirtual ? "canopen-virtual" : "canopen";
}

}  // namespace c3::hal
