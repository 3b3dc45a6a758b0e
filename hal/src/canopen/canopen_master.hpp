// Internal to CanOpenBus (not installed): the master's state and its two halves.
//
//   MasterState     what boot builds and the cyclic exchange runs on: the config, the
//                   node and bus tables, the channels, the derived timing, the candump log.
//   CyclicExchange  the RT half (canopen_cyclic.cpp): read_feedback, write_setpoints, the
//                   power state machine, quick stop, fault reset. Never allocates, locks,
//                   blocks, logs or touches a string; errors are BusStatus values and
//                   latched BusFault bits.
//   BootSequence    the host half (canopen_boot.cpp): open() (NMT, SDO configuration,
//                   first feedback) and close(). Blocks, allocates, formats the operator's
//                   messages into the BootReport.
//
// The seam: boot fills MasterState and then calls CyclicExchange::start(); from then on
// only the RT task touches MasterState, until close() (which drives the cyclic exchange
// itself to bring the drives down while the RT task no longer calls the bus).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "c3/core/config.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/hal/can/can_channel.hpp"
#include "c3/hal/can/candump_log.hpp"
#include "c3/hal/canopen/canopen_bus.hpp"
#include "c3/hal/canopen/config.hpp"
#include "c3/hal/canopen/protocol.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal::canopen_internal {

constexpr std::size_t kMaxRxBatchesPerRead = 4;  // 4 x kCanRxBatch frames per bus and tick
// The first cyclic call drains what queued up since open() (heartbeats only: no SYNC was
// sent), bounded by the kernel's default receive buffer (~555 frames) with a margin.
constexpr std::size_t kMaxRxBatchesAtStart = 64;
// SYNC, the drives' RPDOs, the I/O node's, the grippers', the master heartbeat.
constexpr std::size_t kMaxTxPerBus = 1 + kin::kJoints + 1 + kin::kArms + 1;
constexpr std::int64_t kMs = 1'000'000;
// Node ids occupy the low 7 bits of a predefined-connection-set COB-ID (CiA 301).
constexpr std::uint32_t kNodeIdMask = 0x7FU;
constexpr std::size_t kNodeIdSlots = 128;
// The SYNC counter runs 1..240 (CiA 301, 0x1019).
constexpr std::uint8_t kSyncCounterMax = 240;

// kDisableNow: stop category 0, 0x0000 to every drive of the arm (disable_now()).
enum class Intent : std::uint8_t { kOff = 0, kOn, kQuickStop, kDisableNow };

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
  co::Cia402State state = co::Cia402State::kUnknown;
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
  co::NmtState nmt = co::NmtState::kBootUp;
  // EMCY
  std::uint16_t emcy_code = 0;
  // command
  std::uint16_t cw = 0;
  std::int32_t target = 0;
  bool follow = false;  // the target follows the setpoints
  // quick stop (see CyclicExchange::step_power)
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
  c3::FixedVector<std::uint8_t, kin::kJoints> joints;     // joints on this bus
  std::array<std::int8_t, kNodeIdSlots> joint_of_node{};  // node id -> joint, -1 none
  std::array<CanFrame, kMaxTxPerBus> tx{};
  std::array<CanRxFrame, hal::kCanRxBatch> rx{};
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

inline bool is_faulted(co::Cia402State s) noexcept {
  return s == co::Cia402State::kFault || s == co::Cia402State::kFaultReactionActive;
}

inline bool is_moving_state(co::Cia402State s) noexcept {
  return s == co::Cia402State::kOperationEnabled || s == co::Cia402State::kQuickStopActive;
}

// The CiA 401 safety I/O node (cfg.io): what the cyclic exchange knows of it.
struct IoNode {
  bool enabled = false;
  std::uint8_t bus = 0;
  std::uint8_t id = 0;
  std::uint8_t inputs = 0;   // 0x6000:01, from its TPDO1
  std::uint8_t outputs = 0;  // 0x6200:01, in its RPDO1 at each exchange
  std::int64_t hb_ns = 0;
  co::NmtState nmt = co::NmtState::kBootUp;
  std::int64_t last_tpdo_ns = 0;
  bool got_on_time = false;  // an on-time TPDO in the current SYNC cycle
  std::int32_t misses = 0;   // consecutive cycles without one
  bool heard = false;        // a TPDO since boot
  std::uint64_t tpdo_rx = 0;
  std::uint64_t malformed = 0;
  std::uint64_t emcy_rx = 0;
  // For the SDO helpers of boot, which address a node by bus and id.
  [[nodiscard]] Node as_node() const noexcept {
    Node n;
    n.bus = bus;
    n.id = id;
    n.cob_tpdo = co::kCobTpdo[0] + id;
    n.cob_rpdo = co::kCobRpdo[0] + id;
    return n;
  }
};

// An electric gripper (cfg.grippers, ADR 0103): a CiA 402 drive in profile position mode.
// Its power follows only its own state (enabled from the first exchange on, whatever the
// arms do); Setpoints::grip_close becomes a set-point at the open or the closed width.
struct GripNode {
  bool enabled = false;
  std::uint8_t arm = 0;
  std::uint8_t bus = 0;
  std::uint8_t id = 0;
  std::uint32_t cob_tpdo = 0;
  std::uint32_t cob_rpdo = 0;
  // feedback
  std::uint16_t sw = 0;
  co::Cia402State state = co::Cia402State::kUnknown;
  std::int64_t state_since_ns = 0;
  std::int32_t pos = 0;
  std::int64_t last_tpdo_ns = 0;
  bool got_on_time = false;  // an on-time TPDO in the current SYNC cycle
  std::int32_t misses = 0;   // consecutive cycles without one
  bool heard = false;        // a TPDO since boot
  std::int64_t hb_ns = 0;
  co::NmtState nmt = co::NmtState::kBootUp;
  std::uint16_t emcy_code = 0;
  // command
  std::uint16_t cw = 0;
  std::int32_t target = 0;    // 0x607A in its RPDO1
  std::uint16_t sent_cw = 0;  // the RPDO1 last sent: a change goes out at once
  std::int32_t sent_target = 0;
  bool have_command = false;      // enabled once: issued_close holds the jaws' state then
  bool want_close = false;        // the newest Setpoints::grip_close
  bool issued_close = false;      // what the newest set-point asked for
  bool pending = false;           // bit 4 set, until the drive acknowledges (bit 12)
  bool await_ack_low = false;     // bit 4 cleared, until the drive clears bit 12
  bool reissue = false;           // the drive was out of operation enabled: command it again
  std::int64_t set_point_ns = 0;  // when the pending set-point went out
  std::uint32_t faults = 0;       // latched BusFault bits (the gripper's own)
  // counters
  std::uint64_t set_points = 0;
  std::uint64_t tpdo_rx = 0;
  std::uint64_t tpdo_missed = 0;
  std::uint64_t emcy_rx = 0;
  std::uint64_t malformed = 0;
  // For the SDO helpers of boot, which address a node by bus and id.
  [[nodiscard]] Node as_node() const noexcept {
    Node n;
    n.bus = bus;
    n.id = id;
    n.cob_tpdo = cob_tpdo;
    n.cob_rpdo = cob_rpdo;
    return n;
  }
};

struct MasterState {
  MasterState(const CanOpenConfig& c, CanTransport& t) : cfg(c), transport(t) {}

  CanOpenConfig cfg;
  CanTransport& transport;
  bool open = false;
  std::array<Node, kin::kJoints> nodes{};
  IoNode io{};
  std::array<GripNode, kin::kArms> grips{};
  std::array<Bus, hal::kMaxCanBuses> buses{};
  std::size_t bus_count = 0;
  // derived timing (set by boot from cfg.timing)
  std::int64_t sync_period_ns = 0;
  std::int64_t deadline_ns = 0;
  std::int64_t hb_timeout_ns = 0;
  std::int64_t master_hb_ns = 0;
  CandumpLog log;

  // RT-safe. A full log ring drops the frame and counts it (CandumpLog::dropped()), which
  // diagnostics report: the log is a record, never a reason to stall the exchange.
  void log_frame(std::size_t b, std::int64_t t, const CanFrame& f) noexcept;
  // The electric gripper with node id `id` on bus b, or nullptr. RT-safe.
  [[nodiscard]] GripNode* grip_at(std::size_t b, std::uint32_t id) noexcept {
    for (GripNode& g : grips) {
      if (g.enabled && g.bus == b && g.id == id) {
        return &g;
      }
    }
    return nullptr;
  }
  // The latched faults of arm a's nodes and of the buses they sit on. RT-safe.
  [[nodiscard]] std::uint32_t arm_faults(std::size_t a) const noexcept;
  // True on the ticks at which SYNC and the RPDOs go out (every sync_period_ticks).
  [[nodiscard]] bool is_exchange_tick(std::uint64_t ticks) const noexcept {
    return ticks % static_cast<std::uint64_t>(cfg.timing.sync_period_ticks) == 0;
  }
};

// The RT half. All members are RT-safe (noexcept, no allocation, no lock, no block).
class CyclicExchange {
 public:
  explicit CyclicExchange(MasterState& m) noexcept : m_(m) {}

  // Called by boot once the nodes are operational and their first feedback is in
  // MasterState: every arm off, setpoints := actual positions, counters from zero.
  void start() noexcept;

  BusStatus read_feedback(std::int64_t now, Feedback& out) noexcept;
  BusStatus write_setpoints(std::int64_t now, const Setpoints& sp) noexcept;
  BusStatus request_power(kin::Arm arm, bool on) noexcept;
  BusStatus quick_stop(kin::Arm arm) noexcept;
  BusStatus disable_now(kin::Arm arm) noexcept;
  BusStatus request_fault_reset() noexcept;

  // For close(): every arm's intent becomes off, except a quick stop, which is finished.
  // Returns whether a quick stop is running.
  bool begin_shutdown() noexcept;

  [[nodiscard]] std::uint64_t ticks() const noexcept { return ticks_; }
  [[nodiscard]] std::uint64_t exchanges() const noexcept { return exchanges_; }

 private:
  // read_feedback stages
  BusStatus drain_bus(std::size_t b) noexcept;
  void dispatch(std::size_t b, const CanRxFrame& rx) noexcept;
  void on_error_frame(Bus& bus, const CanFrame& f) noexcept;
  void on_tpdo(Bus& bus, Node& n, const CanRxFrame& rx) noexcept;
  void on_emcy(Node& n, const CanFrame& f) noexcept;
  void on_heartbeat(Node& n, const CanRxFrame& rx) noexcept;
  // A frame of the safety I/O node (TPDO1 inputs, heartbeat, EMCY).
  void on_io_frame(Bus& bus, const CanRxFrame& rx) noexcept;
  // A frame of an electric gripper (TPDO1 statusword + position, heartbeat, EMCY).
  void on_grip_frame(Bus& bus, GripNode& g, const CanRxFrame& rx) noexcept;
  void on_grip_tpdo(Bus& bus, GripNode& g, const CanRxFrame& rx) noexcept;
  void close_grip_cycles() noexcept;
  void reset_grip_faults(std::int64_t now, bool phase_start) noexcept;
  void fill_grips(Feedback& out) const noexcept;
  void start_supervision(std::int64_t now) noexcept;
  void supervise_heartbeats(std::int64_t now) noexcept;
  void close_cycle() noexcept;
  void process_reset(std::int64_t now) noexcept;
  void fill(Feedback& out) const noexcept;
  // power state machine
  void step_power(std::int64_t now) noexcept;
  void step_arm_power(std::size_t a, std::int64_t now) noexcept;
  // The grippers' own power state machine and set-point handshake (never the arms').
  void step_grip(GripNode& g, std::int64_t now) noexcept;
  std::uint16_t grip_set_point_cw(GripNode& g, std::int64_t now) noexcept;
  std::uint16_t node_controlword(Node& n, const ArmState& arm, std::int64_t now) noexcept;
  std::uint16_t enable_cw(Node& n, std::int64_t since, std::int64_t now) noexcept;
  std::uint16_t disable_cw(Node& n, std::int64_t since, std::int64_t now) noexcept;
  void begin_quick_stop(std::size_t a, std::int64_t now) noexcept;
  std::uint16_t quick_stop_cw(Node& n, const ArmState& arm, std::int64_t now) noexcept;
  // kOk and the arm's index, or kNotOpen / kInvalidArgument (request_power, quick_stop).
  BusStatus command_arm(kin::Arm arm, std::size_t& a) const noexcept;
  // write_setpoints stages
  BusStatus send_exchange(std::size_t b, std::int64_t now) noexcept;

  MasterState& m_;
  std::array<ArmState, kin::kArms> arms_{};
  bool started_ = false;  // first cyclic call seen
  std::array<std::int32_t, kin::kJoints> sp_counts_{};
  std::array<bool, kin::kArms> sp_active_{};
  std::uint64_t ticks_ = 0;
  std::uint64_t exchanges_ = 0;
  std::uint64_t sample_seq_ = 0;
  std::int64_t last_now_ = 0;
  // fault reset
  bool reset_requested_ = false;
  int reset_phase_ = 0;
  std::int64_t reset_started_ns_ = 0;
};

// Which nodes a boot step has heard from: the drives by joint, and the safety I/O node.
struct NodeMarks {
  std::array<bool, kin::kJoints> joint{};
  bool io = false;
  std::array<bool, kin::kArms> grip{};
  void clear() noexcept {
    joint.fill(false);
    io = false;
    grip.fill(false);
  }
};

// The host half: open() and close(). Not RT-safe (blocks on the transport, allocates).
class BootSequence {
 public:
  BootSequence(MasterState& m, CyclicExchange& cyclic) noexcept : m_(m), cyclic_(cyclic) {}

  BusStatus open();
  void close();
  [[nodiscard]] const BootReport& report() const noexcept { return report_; }

 private:
  struct SdoOutcome {
    bool ok = false;
    std::uint32_t value = 0;
    std::uint32_t abort = 0;
    bool timeout = false;
    bool unsupported = false;
  };

  // open() stages, in order
  BusStatus check_config();
  void derive_timing();
  void build_topology();
  BusStatus open_channels();
  BusStatus open_log();
  BusStatus reset_and_await_bootup(NodeMarks& ok);
  BusStatus configure_nodes();
  BusStatus start_and_await_operational(NodeMarks& ok);
  BusStatus await_first_feedback(NodeMarks& ok);
  void finish(std::int64_t t0);

  // configure_nodes stages, per node
  BusStatus configure_node(const Node& n, co::InterpolationPeriod ip);
  bool check_device_type(const Node& n, BusStatus& st);
  bool configure_timing(const Node& n, co::InterpolationPeriod ip, BusStatus& st);
  bool map_rpdo1(const Node& n, BusStatus& st);
  bool map_tpdo1(const Node& n, bool torque, BusStatus& st, std::uint8_t every = 1);
  bool disable_other_pdos(const Node& n, BusStatus& st);
  BusStatus await_mode(const Node& n, std::int8_t mode, const char* name);
  // An electric gripper: CiA 402 device type, its heartbeat, profile position with the
  // profile and the force of cfg.grippers.drive, RPDO1 = controlword + target, TPDO1 =
  // statusword + position on every SYNC. No consumer of the master's heartbeat (ADR 0103).
  BusStatus configure_grip_node(const GripNode& g);
  // The safety I/O node (cfg.io): CiA 401 device type, heartbeats, TPDO1 = inputs on every
  // SYNC, RPDO1 = outputs, outputs off on an error.
  BusStatus configure_io_node();

  // service-channel I/O
  BusStatus fail(BusStatus status, const char* step, int bus, int node, std::string message);
  [[nodiscard]] const char* iface(std::size_t b) const;
  bool service_send(std::size_t b, const CanFrame& f);
  template <class F>
  void service_poll(std::size_t b, F&& on_frame);
  void boot_wait(std::size_t b, std::int64_t deadline);
  template <class OnFrame>
  bool wait_all(std::int64_t deadline, OnFrame&& on_frame, const NodeMarks& ok);
  [[nodiscard]] bool all_marked(const NodeMarks& ok) const noexcept;
  BusStatus await_heartbeats(co::NmtState want, std::int64_t timeout_ns, const char* step,
                             const char* heard, const char* after, NodeMarks& ok);
  void record_heartbeat(std::size_t b, const CanRxFrame& rx, co::NmtState want, NodeMarks& ok);
  void record_first_tpdo(std::size_t b, const CanRxFrame& rx, NodeMarks& ok);
  [[nodiscard]] std::string missing_nodes(const NodeMarks& ok) const;
  bool sdo_response(std::uint8_t node, const CanRxFrame& rx, std::uint16_t index, std::uint8_t sub,
                    bool upload, std::size_t b, SdoOutcome& out);
  SdoOutcome sdo(std::size_t b, std::uint8_t node, const CanFrame& request, std::uint16_t index,
                 std::uint8_t sub, bool upload);
  BusStatus sdo_fail(const Node& n, const char* what, std::uint16_t index, std::uint8_t sub,
                     const SdoOutcome& o);
  bool write(const Node& n, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
             std::uint8_t size, BusStatus& st, bool missing_ok = false);
  bool read(const Node& n, std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
            BusStatus& st);
  // close() stages
  void bring_drives_down();
  void release_drives();

  MasterState& m_;
  CyclicExchange& cyclic_;
  BootReport report_;
};

}  // namespace c3::hal::canopen_internal
