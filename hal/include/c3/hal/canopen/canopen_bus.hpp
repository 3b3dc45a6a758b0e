// CanOpenBus: the ServoBus of the real robot. A CANopen master for CiA 402 drives in cyclic
// synchronous position mode, on one CanTransport (SocketCAN or the virtual bus).
//
// open() (non-RT, blocks; on the bus service thread or before the RT task starts):
//   validate the config -> bus-load check (refuse above bus_load_limit) -> open a cyclic
//   channel (TPDO1, EMCY, heartbeat ids + error frames) and a service channel per bus ->
//   NMT reset communication -> wait for every node's boot-up -> per node by SDO: check
//   0x1000 (CiA 402), 0x1017 heartbeat, 0x1016 consumer of the master's heartbeat,
//   0x6060 = 8 and wait for 0x6061 = 8, 0x60C2 = SYNC period, RPDO1 = controlword +
//   target, TPDO1 = statusword + position (+ torque) on every SYNC, PDOs 2..4 disabled ->
//   NMT start -> wait for operational heartbeats -> one SYNC, wait for every node's TPDO1
//   (first feedback; targets := actual positions) -> close the service channels.
//   boot_report() says what failed and where.
//
// Cyclic (RT task, every tick; never allocates, locks or blocks):
//   read_feedback(now)   drain the cyclic channels (TPDO, EMCY, heartbeat, error frames),
//                        supervise heartbeats, count rx overflow; on an exchange tick also
//                        close the SYNC cycle (missing/late TPDOs, frozen feedback) and
//                        step the power state machine; fill Feedback.
//   write_setpoints(now) validate and convert the setpoints; on an exchange tick (every
//                        sync_period_ticks calls, the first call included) send SYNC then
//                        one RPDO per node (controlword + target) and, when due, the
//                        master heartbeat, in one batch per bus.
// Electric grippers (config grippers, ADR 0103): one more CiA 402 node per arm, booted in
// profile position mode (0x6060 = 1, 0x6081/0x6083/0x6084, 0x6072, no 0x1016), enabled from
// the first exchange and never switched by the arms' power, stops or faults; a change of
// Setpoints::grip_close is a set-point (bit 4 + 5, statusword bit 12 acknowledge); its
// PDOs every kGripperPdoEverySyncs SYNCs; its faults only in Feedback::grip and
// diagnostics().grippers, never in Feedback::faults.
// Setpoints reach the drives one SYNC period after they are sent (synchronous RPDO, acted
// on at the next SYNC); feedback is sampled by the drives at SYNC.
//
// Faults (docs/canopen.md has the table with bounds): each condition latches a BusFault
// bit, per joint (joint_faults) and bus-wide (faults). The bits in kCanOpenStopFaults make
// the HAL itself quick-stop every drive of the affected arm(s) and report
// PowerState::kFault until fault_reset(); kFaultBusError, kFaultProtocol and kFaultWarning
// are reported only.
//
// Quick stop (quick_stop() or a stop fault), per drive: controlword 0x0002 while it is in
// a moving state (operation enabled, or quick stop active before standstill), until it
// reports quick stop active at standstill (power.standstill_*) or switch on disabled (the
// 0x605A option of the drive), then 0x0000. A drive still moving power.quick_stop_timeout_ns
// after the quick stop began latches kFaultPowerTimeout and gets 0x0000 anyway. Until the
// sequence is complete request_power(false) changes nothing and request_power(true) is
// refused (kFault); never 0x0007/0x0006 on the way (ServoBus contract).
//
// Time: now_ns must be the transport's clock (CLOCK_MONOTONIC for SocketCAN, the world's
// clock for the virtual bus).
// Threading: the cyclic functions, request_power, quick_stop, fault_reset and diagnostics
// are called from one thread (the RT task); open()/close() from another while the RT task
// does not call the bus.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "c3/core/config.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/hal/can/can_channel.hpp"
#include "c3/hal/canopen/config.hpp"
#include "c3/hal/canopen/protocol.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

// The faults the HAL reacts to by quick-stopping the arm (see the file comment).
inline constexpr std::uint32_t kCanOpenStopFaults =
    kFaultDrive | kFaultEmergency | kFaultHeartbeatLost | kFaultFeedbackMissing |
    kFaultFollowingError | kFaultBusOff | kFaultTxOverrun | kFaultRxOverflow |
    kFaultFeedbackFrozen | kFaultPowerTimeout;

// What open() did, or where it failed.
struct BootReport {
  BusStatus status = BusStatus::kNotOpen;
  const char* step = "";    // "config", "bus load", "channels", "log", "boot-up", "sdo", ...
  int bus = -1;             // bus index, -1 when not bus-specific
  int node = -1;            // node id, -1 when not node-specific
  std::uint16_t index = 0;  // SDO object of a failed SDO step
  std::uint8_t sub = 0;
  std::uint32_t abort_code = 0;  // SDO abort code, 0 if none
  std::string message;           // a complete sentence for the operator
  std::int64_t duration_ns = 0;  // transport time open() took
  std::uint32_t sdo_transfers = 0;
};

struct CanOpenNodeDiag {
  std::uint8_t bus = 0;
  std::uint8_t node_id = 0;
  co::Cia402State state = co::Cia402State::kUnknown;
  co::NmtState nmt = co::NmtState::kBootUp;
  std::uint16_t statusword = 0;
  std::uint16_t controlword = 0;
  std::int32_t position_counts = 0;
  std::int32_t target_counts = 0;
  std::int16_t torque_permille = 0;
  std::uint16_t last_emcy_code = 0;
  std::uint32_t faults = 0;  // latched BusFault bits of this node
  std::uint64_t tpdo_received = 0;
  std::uint64_t tpdo_late = 0;    // arrived after the deadline
  std::uint64_t tpdo_missed = 0;  // SYNC cycles without an on-time TPDO
  std::uint64_t emcy_received = 0;
  std::uint64_t malformed = 0;  // frames from this node that did not decode
  std::int64_t last_tpdo_ns = 0;
  std::int64_t last_heartbeat_ns = 0;
};

struct CanOpenBusDiag {
  std::uint64_t syncs_sent = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_received = 0;
  std::uint64_t tx_overruns = 0;  // sends refused by a full queue (ENOBUFS)
  std::uint64_t rx_dropped = 0;   // receive-queue drops reported by the channel
  std::uint64_t error_frames = 0;
  std::uint64_t unexpected = 0;  // frames with an id the master does not handle
  bool bus_off = false;
  std::uint32_t faults = 0;  // latched bus-level BusFault bits
};

// The safety I/O node (CanOpenConfig::io), as the master last heard it.
struct CanOpenIoNodeDiag {
  bool enabled = false;
  std::uint8_t bus = 0;
  std::uint8_t node_id = 0;
  co::NmtState nmt = co::NmtState::kBootUp;
  std::uint8_t inputs = 0;
  std::uint8_t outputs = 0;
  std::uint64_t tpdo_received = 0;
  std::uint64_t malformed = 0;  // frames from it that did not decode (counted, dropped)
  std::uint64_t emcy_received = 0;
  std::int64_t last_tpdo_ns = 0;
  std::int64_t last_heartbeat_ns = 0;
};

// An electric gripper's drive (CanOpenConfig::grippers, ADR 0103), as the master last
// heard it. Its faults are its own: reported here and in Feedback::grip, never an arm stop.
struct CanOpenGripperDiag {
  bool enabled = false;
  std::uint8_t bus = 0;
  std::uint8_t node_id = 0;
  co::Cia402State state = co::Cia402State::kUnknown;
  co::NmtState nmt = co::NmtState::kBootUp;
  std::uint16_t statusword = 0;
  std::uint16_t controlword = 0;
  std::int32_t position_counts = 0;
  std::int32_t target_counts = 0;
  std::uint16_t last_emcy_code = 0;
  std::uint32_t faults = 0;      // latched BusFault bits of this node
  std::uint64_t set_points = 0;  // profile position set-points issued
  std::uint64_t tpdo_received = 0;
  std::uint64_t tpdo_missed = 0;  // SYNC cycles without an on-time TPDO
  std::uint64_t emcy_received = 0;
  std::uint64_t malformed = 0;
  std::int64_t last_tpdo_ns = 0;
  std::int64_t last_heartbeat_ns = 0;
};

struct CanOpenDiagnostics {
  std::array<CanOpenNodeDiag, kin::kJoints> nodes{};  // index = joint
  CanOpenIoNodeDiag io{};
  std::array<CanOpenGripperDiag, kin::kArms> grippers{};  // index = arm
  c3::FixedVector<CanOpenBusDiag, hal::kMaxCanBuses> buses;
  std::uint64_t ticks = 0;      // write_setpoints calls
  std::uint64_t exchanges = 0;  // SYNC cycles
  std::uint64_t log_dropped = 0;
  std::uint64_t log_written = 0;
};

class CanOpenBus final : public ServoBus {
 public:
  // The transport must outlive the bus. The config is copied; open() validates it.
  CanOpenBus(const CanOpenConfig& config, CanTransport& transport);
  ~CanOpenBus() override;

  BusStatus open() override;
  void close() override;

  BusStatus read_feedback(std::int64_t now_ns, Feedback& out) noexcept override;
  BusStatus write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept override;
  BusStatus request_power(kin::Arm arm, bool on) noexcept override;
  BusStatus quick_stop(kin::Arm arm) noexcept override;
  BusStatus disable_now(kin::Arm arm) noexcept override;
  BusStatus fault_reset() noexcept override;
  [[nodiscard]] std::int32_t exchange_period_ticks() const noexcept override;
  [[nodiscard]] const char* name() const noexcept override { return "canopen"; }

  [[nodiscard]] bool is_open() const noexcept;
  [[nodiscard]] const BootReport& boot_report() const noexcept;
  [[nodiscard]] const CanOpenConfig& config() const noexcept;
  // RT-safe snapshot (call from the RT thread, or while it does not call the bus).
  void diagnostics(CanOpenDiagnostics& out) const noexcept;
  // Path of the candump log ("" when not logging).
  [[nodiscard]] const std::string& log_path() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace c3::hal
