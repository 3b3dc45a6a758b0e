// A fake CiA 401 generic I/O node: the cell's safety I/O as the CANopen master meets it, on
// the virtual bus beside the fake drives (CanOpenStack's virtual rig), for tests and the
// in-process simulation. Its inputs are what a test (or `c3-ctl sim-io`) sets.
//
// It implements:
//  - NMT slave (boot-up, pre-operational, operational, stopped, reset node / reset comm),
//    heartbeat producer (0x1017) and consumer (0x1016:01, for the master's heartbeat);
//  - an SDO server, expedited transfers, with CiA 301 abort codes;
//  - TPDO1 carrying the digital inputs 0x6000:01 (transmission type 1..240: every nth
//    SYNC; 254/255: on change) and RPDO1 carrying the outputs 0x6200:01 (applied on
//    receipt, or at the next SYNC for types 0..240). The mappings are fixed: a mapping
//    write other than those entries is refused (not mappable);
//  - outputs on error (0x6206:01 mode mask, 0x6207:01 values): applied when the master's
//    heartbeat is lost, with an EMCY 0x8130.
//
// Object dictionary: 0x1000 (0x000F0191: CiA 401, digital in and out), 0x1016, 0x1017,
// 0x1400, 0x1600, 0x1800, 0x1A00, 0x6000:01 (read only), 0x6200:01, 0x6206:01, 0x6207:01.
//
// RT safety: step() does not allocate or block. Threading: one thread steps the node;
// set_inputs() and set_silent() may be called from any thread (atomics).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "c3/hal/can/can_channel.hpp"
#include "c3/hal/can/virtual_can.hpp"
#include "c3/hal/canopen/protocol.hpp"

namespace c3::hal {

struct FakeIoNodeConfig {
  std::uint8_t node_id = 20;
  std::int64_t boot_delay_ns = 20'000'000;
  std::int64_t reset_comm_delay_ns = 2'000'000;
  std::uint8_t initial_inputs = 0;
};

struct FakeIoNodeCounters {
  std::uint64_t syncs = 0;
  std::uint64_t tpdos = 0;
  std::uint64_t rpdos = 0;
  std::uint64_t sdo_requests = 0;
  std::uint64_t sdo_aborts = 0;
  std::uint64_t heartbeats = 0;
  std::uint64_t emcy = 0;
};

class FakeIoNode final : public SimParticipant {
 public:
  // The channel must outlive the node. It boots on its first step().
  FakeIoNode(const FakeIoNodeConfig& config, CanChannel& channel) noexcept;

  void step(std::int64_t now_ns) noexcept override;

  // --- the wiring (any thread) ---------------------------------------------------------
  void set_inputs(std::uint8_t bits) noexcept { inputs_.store(bits, std::memory_order_relaxed); }
  [[nodiscard]] std::uint8_t inputs() const noexcept {
    return inputs_.load(std::memory_order_relaxed);
  }
  void set_silent(bool on) noexcept { silent_.store(on, std::memory_order_relaxed); }
  [[nodiscard]] std::uint8_t outputs() const noexcept {
    return outputs_.load(std::memory_order_relaxed);
  }

  // --- observation (the stepping thread) -----------------------------------------------
  [[nodiscard]] std::uint8_t node_id() const noexcept { return cfg_.node_id; }
  [[nodiscard]] co::NmtState nmt_state() const noexcept { return nmt_; }
  [[nodiscard]] std::uint8_t tpdo_type() const noexcept { return tpdo_type_; }
  [[nodiscard]] const FakeIoNodeCounters& counters() const noexcept { return counters_; }

  // NMT, SYNC, RPDO1, SDO request and the master's heartbeat: an exact receive filter.
  static ChannelOptions default_rx_filter(std::uint8_t node_id, std::uint8_t master_node_id);

 private:
  void reset_communication() noexcept;
  void handle(const CanFrame& f, std::int64_t now_ns) noexcept;
  void handle_nmt(const CanFrame& f, std::int64_t now_ns) noexcept;
  void handle_sdo(const CanFrame& f) noexcept;
  void handle_sync() noexcept;
  void send_tpdo() noexcept;
  void send(const CanFrame& f) noexcept;
  void run_heartbeats(std::int64_t now_ns) noexcept;
  std::uint32_t read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                            std::uint8_t& size) const noexcept;
  std::uint32_t write_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value) noexcept;

  FakeIoNodeConfig cfg_;
  CanChannel* ch_;
  std::array<CanRxFrame, 64> rx_{};
  bool started_ = false;
  bool booted_ = false;
  std::int64_t boot_at_ns_ = 0;
  co::NmtState nmt_ = co::NmtState::kBootUp;
  std::int64_t next_heartbeat_ns_ = 0;
  std::int64_t master_heartbeat_ns_ = -1;
  bool consumer_tripped_ = false;
  // communication objects
  std::uint16_t heartbeat_ms_ = 0;
  std::uint32_t consumer_heartbeat_ = 0;
  std::uint32_t rpdo_cob_ = 0;
  std::uint8_t rpdo_type_ = 255;
  std::uint8_t rpdo_count_ = 1;
  std::uint32_t tpdo_cob_ = 0;
  std::uint8_t tpdo_type_ = 255;
  std::uint8_t tpdo_count_ = 1;
  std::uint8_t sync_countdown_ = 0;
  bool rpdo_pending_ = false;
  std::uint8_t rpdo_value_ = 0;
  // I/O objects
  std::atomic<std::uint8_t> inputs_{0};
  std::atomic<std::uint8_t> outputs_{0};
  std::atomic<bool> silent_{false};
  std::uint8_t error_mode_ = 0;
  std::uint8_t error_value_ = 0;
  std::uint8_t last_sent_inputs_ = 0;
  bool sent_any_ = false;
  FakeIoNodeCounters counters_;
};

}  // namespace c3::hal
