// In-process virtual CAN: many nodes on several buses, deterministic, in simulated time,
// with injectable loss, delay, corruption, transmit-queue overrun and bus-off. It stands in
// for SocketCAN where the kernel has none (this build machine) and makes fault tests exact.
//
// Model (docs/canopen.md, "Virtual bus"):
//  - Each port is a CAN controller with a FIFO transmit queue (port_tx_capacity frames;
//    a full queue fails send() with kTxFull, like ENOBUFS) and a receive queue
//    (port_rx_capacity frames; overflow drops and counts, like SO_RXQ_OVFL).
//  - The wire: when it is idle, the lowest id among the ports' head frames wins
//    arbitration (ties: lower port index); a frame occupies the wire for its length at the
//    bus bit rate (can_timing.hpp), and is delivered to every other port whose filter
//    accepts it at the end of that time, stamped with that time. With
//    model_wire_time = false frames take no time (delivered when the world next advances).
//  - Fault rules act on a frame as it leaves the wire: drop it, delay its delivery, or
//    corrupt it (flip a byte, change its length).
//  - Bus-off: queued frames are discarded, sends fail with kBusOff, ports that asked for
//    error frames get CAN_ERR_BUSOFF; recovery delivers CAN_ERR_RESTARTED.
//
// The world owns the buses and the clock, and steps the simulated participants (fake
// drives) after the buses each step; it is the CanTransport of tests, benchmarks and the
// virtual rig. Order inside advance_to(t), per step: every bus delivers what finished by
// the step's time, then every participant steps at that time (and may send).
//
// Threading: not thread-safe. One thread drives the world, the participants and the
// master (a simulation is a single deterministic thread).
// RT safety: port send/receive and VirtualCanWorld::advance_to() do not allocate (all
// queues are sized at construction/attach); attach(), add_rule() beyond capacity and
// construction are non-RT.
// Units: ns of simulated time, bit/s.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "c3/core/config_error.hpp"
#include "c3/hal/can/can_channel.hpp"
#include "c3/hal/can/can_timing.hpp"

namespace c3::hal {

struct VirtualBusConfig {
  std::uint32_t bitrate = 1'000'000;         // nominal bit rate, bit/s
  std::uint32_t data_bitrate = 5'000'000;    // CAN FD data phase with BRS, bit/s
  bool model_wire_time = true;               // serialise frames with arbitration (see above)
  Stuffing stuffing = Stuffing::kWorstCase;  // stuff bits in the frame durations
  std::size_t port_rx_capacity = 555;        // frames (the kernel default rcvbuf holds ~555)
  std::size_t port_tx_capacity = 64;         // frames queued per port before kTxFull
  std::size_t delayed_capacity = 1024;       // frames held by delay rules at once

  // nullptr when valid, else "key: reason".
  // Not from a config file (a test rig): the key is the field's name.
  [[nodiscard]] ConfigError validate() const noexcept;
};

enum class FaultAction : std::uint8_t {
  kDrop = 0,  // the frame never reaches any receiver
  kDelay,     // delivered delay_ns after it left the wire
  kCorrupt,   // data[corrupt_byte] ^= corrupt_xor; len = corrupt_len if >= 0
};

struct FaultRule {
  std::uint32_t id = 0;  // matches frames with (frame.id & mask) == (id & mask)
  std::uint32_t mask = kCanSffMask;
  FaultAction action = FaultAction::kDrop;
  std::int64_t delay_ns = 0;  // kDelay
  std::uint32_t skip = 0;     // let this many matching frames through first
  std::uint32_t count = 0;    // act on this many matching frames, 0 = all
  std::uint8_t corrupt_byte = 0;
  std::uint8_t corrupt_xor = 0xFF;
  int corrupt_len = -1;  // new length (>= 0), or unchanged (-1)
  // runtime state
  std::uint32_t matched = 0;
  std::uint32_t applied = 0;
};

struct VirtualBusStats {
  std::uint64_t frames = 0;           // frames that left the wire
  std::uint64_t dropped_by_rule = 0;  // kDrop rules
  std::uint64_t delayed = 0;
  std::uint64_t corrupted = 0;
  std::uint64_t discarded_bus_off = 0;  // queued frames lost when the bus went off
  std::int64_t busy_ns = 0;             // wire time used (model_wire_time)
};

class VirtualCanBus;
class VirtualCanWorld;

class VirtualCanPort final : public CanChannel {
 public:
  ~VirtualCanPort() override;

  CanIoResult send(const CanFrame* frames, std::size_t n) noexcept override;
  CanIoResult receive(CanRxFrame* out, std::size_t max) noexcept override;
  [[nodiscard]] std::uint64_t rx_dropped() const noexcept override { return rx_dropped_; }
  void wait_readable(std::int64_t timeout_ns) noexcept override;
  [[nodiscard]] const char* name() const noexcept override;

  // Fault injection: while set, send() fails with kTxFull (ENOBUFS) and queues nothing.
  void set_tx_full(bool full) noexcept { tx_full_ = full; }
  [[nodiscard]] std::size_t rx_pending() const noexcept { return rx_count_; }

 private:
  friend class VirtualCanBus;
  VirtualCanPort(VirtualCanBus& bus, VirtualCanWorld& world, std::size_t index,
                 const ChannelOptions& options, std::size_t rx_capacity, std::size_t tx_capacity);

  [[nodiscard]] bool accepts(const CanFrame& f) const noexcept;
  void push_rx(const CanFrame& f, std::int64_t t) noexcept;

  struct TxEntry {
    CanFrame frame;
    std::int64_t queued_ns;
  };

  VirtualCanBus* bus_;
  VirtualCanWorld* world_;
  std::size_t index_;
  ChannelOptions options_;
  std::vector<CanRxFrame> rx_;  // ring, sized at attach
  std::size_t rx_head_ = 0;
  std::size_t rx_count_ = 0;
  std::uint64_t rx_dropped_ = 0;
  std::vector<TxEntry> tx_;  // ring, sized at attach
  std::size_t tx_head_ = 0;
  std::size_t tx_count_ = 0;
  bool tx_full_ = false;
};

class VirtualCanBus {
 public:
  VirtualCanBus(VirtualCanWorld& world, std::string name, const VirtualBusConfig& config);
  VirtualCanBus(const VirtualCanBus&) = delete;
  VirtualCanBus& operator=(const VirtualCanBus&) = delete;
  ~VirtualCanBus();

  // Non-RT. A new port (node) on this bus; the bus must outlive it.
  std::unique_ptr<VirtualCanPort> attach(const ChannelOptions& options);

  // Fault injection (between steps). add_rule returns false when 16 rules are active.
  bool add_rule(const FaultRule& rule) noexcept;
  void clear_rules() noexcept { rule_count_ = 0; }
  [[nodiscard]] const FaultRule& rule(std::size_t i) const noexcept { return rules_[i]; }
  void set_bus_off(bool off) noexcept;
  // Delivers a controller error frame to the ports that receive errors (e.g. error passive).
  void inject_error_frame(std::uint32_t class_bits, std::uint8_t controller_bits) noexcept;

  // Delivers everything that completes on the wire by t_ns (called by the world).
  void advance_to(std::int64_t t_ns) noexcept;

  // Ports in attach order (nullptr once destroyed), for fault injection in tests.
  [[nodiscard]] std::size_t port_count() const noexcept { return ports_.size(); }
  VirtualCanPort* port(std::size_t i) noexcept { return i < ports_.size() ? ports_[i] : nullptr; }

  [[nodiscard]] const VirtualBusStats& stats() const noexcept { return stats_; }
  [[nodiscard]] const VirtualBusConfig& config() const noexcept { return config_; }
  [[nodiscard]] const char* name() const noexcept { return name_.c_str(); }

 private:
  friend class VirtualCanPort;
  static constexpr std::size_t kMaxRules = 16;

  struct InFlight {
    CanFrame frame;
    std::size_t port = 0;
    std::int64_t end_ns = 0;
    bool active = false;
  };
  struct Delayed {
    CanFrame frame;
    std::size_t port;
    std::int64_t deliver_ns;
  };

  void detach(const VirtualCanPort* p) noexcept;
  // Applies the rules; returns false when the frame is dropped, sets delay.
  bool apply_rules(CanFrame& f, std::int64_t& delay_ns) noexcept;
  void deliver(const CanFrame& f, std::size_t from_port, std::int64_t t_ns) noexcept;
  void complete(InFlight& fl) noexcept;

  VirtualCanWorld* world_;
  std::string name_;
  VirtualBusConfig config_;
  std::vector<VirtualCanPort*> ports_;  // index = port index; nullptr after detach
  InFlight in_flight_;
  std::int64_t wire_free_ns_ = 0;
  std::vector<Delayed> delayed_;  // capacity fixed at construction
  FaultRule rules_[kMaxRules];
  std::size_t rule_count_ = 0;
  bool bus_off_ = false;
  VirtualBusStats stats_;
};

// A simulated node stepped by the world (fake drives).
class SimParticipant {
 public:
  SimParticipant() = default;
  SimParticipant(const SimParticipant&) = delete;
  SimParticipant& operator=(const SimParticipant&) = delete;
  virtual ~SimParticipant() = default;
  virtual void step(std::int64_t now_ns) noexcept = 0;
};

class VirtualCanWorld final : public CanTransport {
 public:
  // bus_count buses named "vcan0".. with one configuration; step_ns is the granularity of
  // advance_to() and of the boot sequence's waits (default: the RT tick).
  VirtualCanWorld(std::size_t bus_count, const VirtualBusConfig& config = {},
                  std::int64_t step_ns = 100'000);

  VirtualCanBus& bus(std::size_t i) noexcept { return *buses_[i]; }

  // Non-RT. Participants are stepped in the order added; they must outlive the world's use.
  void add_participant(SimParticipant* p) { participants_.push_back(p); }

  // Advances simulated time to t_ns in steps of at most step_ns (no-op if t_ns <= now).
  void advance_to(std::int64_t t_ns) noexcept;
  // One step (what a boot-sequence wait does).
  void advance_step() noexcept { advance_to(now_ + step_ns_); }
  [[nodiscard]] std::int64_t now() const noexcept { return now_; }
  [[nodiscard]] std::int64_t step_ns() const noexcept { return step_ns_; }

  // CanTransport
  CanStatus open_channel(std::size_t bus, const ChannelOptions& options,
                         std::unique_ptr<CanChannel>& out) override;
  std::int64_t now_ns() override { return now_; }
  void wait_until(std::int64_t t_ns) override { advance_to(t_ns); }
  std::int64_t realtime_offset_ns() override { return 0; }
  [[nodiscard]] const char* error_text() const noexcept override { return error_; }

 private:
  std::vector<std::unique_ptr<VirtualCanBus>> buses_;
  std::vector<SimParticipant*> participants_;
  std::int64_t now_ = 0;
  std::int64_t step_ns_;
  bool advancing_ = false;
  const char* error_ = "";
};

}  // namespace c3::hal
