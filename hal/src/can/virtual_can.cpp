#include "c3/hal/can/virtual_can.hpp"

#include <linux/can/error.h>

#include <algorithm>
#include <string>
#include <utility>

#include "c3/core/assert.hpp"

namespace c3::hal {

ConfigError VirtualBusConfig::validate() const noexcept {
  if (bitrate < 10'000 || bitrate > 1'000'000) {
    return ConfigError::bad("bitrate", "must be 10000..1000000 bit/s");
  }
  if (data_bitrate < bitrate || data_bitrate > 12'000'000) {
    return ConfigError::bad("data_bitrate", "must be bitrate..12000000 bit/s");
  }
  if (port_rx_capacity < 1 || port_rx_capacity > 65536) {
    return ConfigError::bad("port_rx_capacity", "must be 1..65536 frames");
  }
  if (port_tx_capacity < 1 || port_tx_capacity > 65536) {
    return ConfigError::bad("port_tx_capacity", "must be 1..65536 frames");
  }
  if (delayed_capacity > 65536) {
    return ConfigError::bad("delayed_capacity", "must be <= 65536 frames");
  }
  return ConfigError::none();
}

// --- port --------------------------------------------------------------------------------

VirtualCanPort::VirtualCanPort(VirtualCanBus& bus, VirtualCanWorld& world, std::size_t index,
                               const ChannelOptions& options, std::size_t rx_capacity,
                               std::size_t tx_capacity)
    : bus_(&bus),
      world_(&world),
      index_(index),
      options_(options),
      rx_(rx_capacity),
      tx_(tx_capacity) {}

VirtualCanPort::~VirtualCanPort() {
  if (bus_ != nullptr) {
    bus_->detach(this);
  }
}

const char* VirtualCanPort::name() const noexcept {
  return bus_ != nullptr ? bus_->name() : "detached";
}

bool VirtualCanPort::accepts(const CanFrame& f) const noexcept {
  if (f.is_error()) {
    return options_.receive_errors;
  }
  if (f.is_fd() && !options_.fd) {
    return false;  // SocketCAN does not hand FD frames to sockets without CAN_RAW_FD_FRAMES
  }
  if (options_.ids.empty()) {
    return true;
  }
  if (f.is_extended() || f.is_rtr()) {
    return false;  // exact filters are for 11-bit data frames
  }
  for (const std::uint32_t id : options_.ids) {
    if (id == f.id) {
      return true;
    }
  }
  return false;
}

void VirtualCanPort::push_rx(const CanFrame& f, std::int64_t t) noexcept {
  if (rx_count_ == rx_.size()) {
    ++rx_dropped_;
    return;
  }
  CanRxFrame& slot = rx_[(rx_head_ + rx_count_) % rx_.size()];
  slot.frame = f;
  slot.timestamp_ns = t;
  ++rx_count_;
}

CanIoResult VirtualCanPort::send(const CanFrame* frames, std::size_t n) noexcept {
  CanIoResult r;
  if (bus_ == nullptr) {
    r.status = CanStatus::kNotOpen;
    return r;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const CanFrame& f = frames[i];
    if (!is_valid(f) || f.is_error() || (f.is_fd() && !options_.fd)) {
      r.status = CanStatus::kInvalidArgument;
      return r;
    }
    if (bus_->bus_off_) {
      r.status = CanStatus::kBusOff;
      return r;
    }
    if (tx_full_ || tx_count_ == tx_.size()) {
      r.status = CanStatus::kTxFull;
      return r;
    }
    TxEntry& e = tx_[(tx_head_ + tx_count_) % tx_.size()];
    e.frame = f;
    e.queued_ns = world_->now();
    ++tx_count_;
    ++r.count;
  }
  return r;
}

CanIoResult VirtualCanPort::receive(CanRxFrame* out, std::size_t max) noexcept {
  CanIoResult r;
  if (bus_ == nullptr) {
    r.status = CanStatus::kNotOpen;
    return r;
  }
  while (r.count < max && rx_count_ > 0) {
    out[r.count++] = rx_[rx_head_];
    rx_head_ = (rx_head_ + 1) % rx_.size();
    --rx_count_;
  }
  return r;
}

void VirtualCanPort::wait_readable(std::int64_t timeout_ns) noexcept {
  // Simulated time: one step of the world (or less, if the timeout is shorter).
  if (rx_count_ > 0) {
    return;
  }
  const std::int64_t dt = std::min(timeout_ns, world_->step_ns());
  world_->advance_to(world_->now() + std::max<std::int64_t>(dt, 1));
}

// --- bus ---------------------------------------------------------------------------------

VirtualCanBus::VirtualCanBus(VirtualCanWorld& world, std::string name,
                             const VirtualBusConfig& config)
    : world_(&world), name_(std::move(name)), config_(config) {
  delayed_.reserve(config_.delayed_capacity);
}

VirtualCanBus::~VirtualCanBus() {
  for (VirtualCanPort* p : ports_) {
    if (p != nullptr) {
      p->bus_ = nullptr;
    }
  }
}

std::unique_ptr<VirtualCanPort> VirtualCanBus::attach(const ChannelOptions& options) {
  std::unique_ptr<VirtualCanPort> p(new VirtualCanPort(
      *this, *world_, ports_.size(), options, config_.port_rx_capacity, config_.port_tx_capacity));
  ports_.push_back(p.get());
  return p;
}

void VirtualCanBus::detach(const VirtualCanPort* p) noexcept {
  for (VirtualCanPort*& q : ports_) {
    if (q == p) {
      q = nullptr;
    }
  }
  if (in_flight_.active && in_flight_.port == p->index_) {
    in_flight_.port = ports_.size();  // still completes on the wire; no sender to skip
  }
}

bool VirtualCanBus::add_rule(const FaultRule& rule) noexcept {
  if (rule_count_ == kMaxRules) {
    return false;
  }
  rules_[rule_count_] = rule;
  rules_[rule_count_].matched = 0;
  rules_[rule_count_].applied = 0;
  ++rule_count_;
  return true;
}

void VirtualCanBus::set_bus_off(bool off) noexcept {
  if (off == bus_off_) {
    return;
  }
  bus_off_ = off;
  const std::int64_t t = world_->now();
  if (off) {
    for (VirtualCanPort* p : ports_) {
      if (p != nullptr) {
        stats_.discarded_bus_off += p->tx_count_;
        p->tx_count_ = 0;
      }
    }
    in_flight_.active = false;
    delayed_.clear();
    deliver(make_error_frame(CAN_ERR_BUSOFF), ports_.size(), t);
  } else {
    wire_free_ns_ = std::max(wire_free_ns_, t);
    deliver(make_error_frame(CAN_ERR_RESTARTED), ports_.size(), t);
  }
}

void VirtualCanBus::inject_error_frame(std::uint32_t class_bits,
                                       std::uint8_t controller_bits) noexcept {
  deliver(make_error_frame(class_bits, controller_bits), ports_.size(), world_->now());
}

bool VirtualCanBus::apply_rules(CanFrame& f, std::int64_t& delay_ns) noexcept {
  delay_ns = 0;
  for (std::size_t i = 0; i < rule_count_; ++i) {
    FaultRule& r = rules_[i];
    if (f.is_error() || ((f.id ^ r.id) & r.mask) != 0) {
      continue;
    }
    ++r.matched;
    if (r.matched <= r.skip || (r.count != 0 && r.applied >= r.count)) {
      continue;
    }
    ++r.applied;
    switch (r.action) {
      case FaultAction::kDrop: ++stats_.dropped_by_rule; return false;
      case FaultAction::kDelay:
        ++stats_.delayed;
        delay_ns += r.delay_ns;
        break;
      case FaultAction::kCorrupt:
        ++stats_.corrupted;
        if (r.corrupt_byte < f.data.size()) {
          f.data[r.corrupt_byte] ^= r.corrupt_xor;
        }
        if (r.corrupt_len >= 0) {
          f.len = static_cast<std::uint8_t>(std::min<int>(r.corrupt_len, 64));
        }
        break;
    }
  }
  return true;
}

void VirtualCanBus::deliver(const CanFrame& f, std::size_t from_port, std::int64_t t_ns) noexcept {
  for (std::size_t i = 0; i < ports_.size(); ++i) {
    VirtualCanPort* p = ports_[i];
    if (p != nullptr && i != from_port && p->accepts(f)) {
      p->push_rx(f, t_ns);
    }
  }
}

void VirtualCanBus::complete(InFlight& fl) noexcept {
  ++stats_.frames;
  std::int64_t delay = 0;
  if (!apply_rules(fl.frame, delay)) {
    return;
  }
  if (delay > 0) {
    if (delayed_.size() < delayed_.capacity()) {
      delayed_.push_back(Delayed{fl.frame, fl.port, fl.end_ns + delay});
    } else {
      ++stats_.dropped_by_rule;  // the delay line is full: the frame is lost, and counted
    }
    return;
  }
  deliver(fl.frame, fl.port, fl.end_ns);
}

void VirtualCanBus::advance_to(std::int64_t t_ns) noexcept {
  if (!bus_off_) {
    for (;;) {
      if (in_flight_.active) {
        if (in_flight_.end_ns > t_ns) {
          break;
        }
        in_flight_.active = false;
        wire_free_ns_ = in_flight_.end_ns;
        complete(in_flight_);
        continue;
      }
      // Arbitration among the ports' head frames that are ready when the wire frees up.
      std::int64_t earliest = INT64_MAX;
      for (VirtualCanPort* p : ports_) {
        if (p != nullptr && p->tx_count_ > 0) {
          earliest = std::min(earliest, p->tx_[p->tx_head_].queued_ns);
        }
      }
      if (earliest == INT64_MAX) {
        break;
      }
      const std::int64_t start = std::max(wire_free_ns_, earliest);
      if (start > t_ns) {
        break;
      }
      std::size_t winner = ports_.size();
      for (std::size_t i = 0; i < ports_.size(); ++i) {
        VirtualCanPort* p = ports_[i];
        if (p == nullptr || p->tx_count_ == 0 || p->tx_[p->tx_head_].queued_ns > start) {
          continue;
        }
        if (winner == ports_.size() ||
            p->tx_[p->tx_head_].frame.id < ports_[winner]->tx_[ports_[winner]->tx_head_].frame.id) {
          winner = i;
        }
      }
      if (!C3_ASSERT(winner < ports_.size())) {
        break;  // `earliest` came from a queued head frame, so one must win; else stop here
      }
      VirtualCanPort* w = ports_[winner];
      in_flight_.frame = w->tx_[w->tx_head_].frame;
      in_flight_.port = winner;
      w->tx_head_ = (w->tx_head_ + 1) % w->tx_.size();
      --w->tx_count_;
      const std::int64_t dur =
          config_.model_wire_time
              ? can_frame_time_ns(can_frame_bits(in_flight_.frame, config_.stuffing),
                                  config_.bitrate, config_.data_bitrate)
              : 0;
      stats_.busy_ns += dur;
      in_flight_.end_ns = start + dur;
      in_flight_.active = true;
    }
  }
  // Delayed frames whose time has come, oldest first (stable for equal times).
  std::size_t kept = 0;
  for (std::size_t i = 0; i < delayed_.size(); ++i) {
    if (delayed_[i].deliver_ns <= t_ns && !bus_off_) {
      deliver(delayed_[i].frame, delayed_[i].port, delayed_[i].deliver_ns);
    } else {
      delayed_[kept++] = delayed_[i];
    }
  }
  delayed_.resize(kept);
}

// --- world -------------------------------------------------------------------------------

VirtualCanWorld::VirtualCanWorld(std::size_t bus_count, const VirtualBusConfig& config,
                                 std::int64_t step_ns)
    : step_ns_(step_ns > 0 ? step_ns : 100'000) {
  for (std::size_t i = 0; i < bus_count; ++i) {
    buses_.push_back(std::make_unique<VirtualCanBus>(*this, "vcan" + std::to_string(i), config));
  }
}

void VirtualCanWorld::advance_to(std::int64_t t_ns) noexcept {
  if (advancing_) {
    return;  // a participant waited inside a step: time moves only from the outside
  }
  advancing_ = true;
  while (now_ < t_ns) {
    now_ = std::min(now_ + step_ns_, t_ns);
    for (auto& b : buses_) {
      b->advance_to(now_);
    }
    for (SimParticipant* p : participants_) {
      p->step(now_);
    }
  }
  advancing_ = false;
}

CanStatus VirtualCanWorld::open_channel(std::size_t bus, const ChannelOptions& options,
                                        std::unique_ptr<CanChannel>& out) {
  if (bus >= buses_.size()) {
    error_ = "virtual bus index out of range";
    return CanStatus::kNoDevice;
  }
  out = buses_[bus]->attach(options);
  return CanStatus::kOk;
}

}  // namespace c3::hal
