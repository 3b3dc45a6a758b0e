// Configuration of the CANopen CiA 402 servo bus: topology (buses, node id per joint),
// exchange timing, encoder scaling per joint, boot, power and monitoring timeouts, the
// bus-load limit and the candump log. Plain structs with documented defaults; validate()
// names the offending key and the reason. make_default_canopen_config() is the documented
// default topology: one 1 Mbit/s classic CAN bus per arm (can0 = left arm nodes 1..6,
// can1 = right arm nodes 1..6), SYNC every 25 RT ticks (2.5 ms, 400 Hz), 64.5 % worst-case
// load per bus (docs/canopen.md).
//
// Units: SI unless the name says otherwise (_ns, _ms, _counts, _ticks); bit/s for rates.
// RT safety: the structs are non-RT (std::string, std::vector); the scaling functions are
// RT-safe (pure, noexcept).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "c3/core/config.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/hal/electric_gripper.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

// Joint angle <-> drive position counts:
//   counts = zero_offset_counts + direction * q_rad * counts_per_rev * gear_ratio / (2 pi)
struct JointScaling {
  double counts_per_rev = 131072.0;     // encoder counts per motor revolution (17-bit)
  double gear_ratio = 100.0;            // motor revolutions per joint revolution (> 0)
  std::int64_t zero_offset_counts = 0;  // drive position at Epson q = 0
  int direction = 1;                    // +1: counts grow with q; -1: they fall

  [[nodiscard]] double counts_per_rad() const noexcept;
  [[nodiscard]] ConfigError validate() const noexcept;
};

// RT-safe. False (and counts unchanged) when q is not finite or the result leaves int32.
[[nodiscard]] bool joint_to_counts(const JointScaling& s, double q_rad,
                                   std::int32_t& counts) noexcept;
// RT-safe.
[[nodiscard]] double counts_to_joint(const JointScaling& s, std::int64_t counts) noexcept;

struct CanBusConfig {
  std::string interface = "can0";          // SocketCAN interface (the virtual transport ignores it)
  std::uint32_t bitrate = 1'000'000;       // nominal bit rate, bit/s (set with `ip link`)
  bool fd = false;                         // PDOs as CAN FD frames with bit-rate switch
  std::uint32_t data_bitrate = 5'000'000;  // CAN FD data phase, bit/s (fd only)
};

struct JointBinding {
  std::uint8_t bus = 0;      // index into CanOpenConfig::buses
  std::uint8_t node_id = 1;  // CANopen node id, 1..127, unique per bus
  JointScaling scaling;
};

struct CanOpenTiming {
  std::int64_t rt_period_ns = cfg::kRtPeriodNs;             // the RT tick the bus is called at
  std::int32_t sync_period_ticks = hal::kBusExchangeTicks;  // SYNC + PDO exchange every N ticks
  bool sync_counter = false;  // SYNC carries a 1-byte counter (0x1019 = 240 on the drives)
  // A TPDO is on time when it arrives within this fraction of the SYNC period after its
  // SYNC (SocketCAN receive timestamps; the virtual bus stamps delivery times).
  double tpdo_deadline_fraction = 0.8;
  // Consecutive SYNC cycles without an on-time TPDO from a node before
  // kFaultFeedbackMissing: 2 cycles = 5 ms at the default period.
  std::int32_t tpdo_miss_limit = 2;
  std::uint16_t drive_heartbeat_ms = 20;    // 0x1017 written to every drive
  std::uint16_t heartbeat_timeout_ms = 50;  // master: a drive heartbeat older than this is lost
  std::uint16_t master_heartbeat_ms = 20;   // master heartbeat producer period (0: off)
  std::uint8_t master_node_id = 127;        // node id of the master's heartbeat
  // 0x1016:01 written to every drive: the drive faults when the master's heartbeat is
  // missing this long (0: not configured; requires master_heartbeat_ms > 0).
  std::uint16_t drive_master_timeout_ms = 100;

  [[nodiscard]] std::int64_t sync_period_ns() const noexcept {
    return rt_period_ns * sync_period_ticks;
  }
};

struct CanOpenBootConfig {
  std::int64_t bootup_timeout_ns = 3'000'000'000;    // all boot-ups after NMT reset comm
  std::int64_t sdo_timeout_ns = 100'000'000;         // one SDO request / response
  std::int32_t sdo_retries = 2;                      // extra attempts after a timeout
  std::int64_t mode_check_timeout_ns = 500'000'000;  // 0x6061 must read 8 (CSP) within this
  std::int64_t start_timeout_ns = 1'000'000'000;     // NMT start -> operational + first TPDO
  bool check_device_type = true;                     // 0x1000 low word must be 402
};

struct CanOpenPowerConfig {
  // Each CiA 402 transition of servo on/off (0x06, 0x07, 0x0F; 0x07, 0x06) must show in
  // the statusword within this, else kFaultPowerTimeout (and the arm is quick-stopped).
  std::int64_t step_timeout_ns = 200'000'000;
  // Quick stop (ServoBus::quick_stop and the HAL's own fault reaction): 0x0002 to every
  // drive of the arm in a moving state, until it reports Quick stop active at standstill
  // (standstill_samples consecutive on-time TPDOs whose position changed at most
  // standstill_velocity_rad_s x the SYNC period) or Switch on disabled (0x605A options
  // 0..4 go there by themselves); then 0x0000 (disable voltage). A drive still moving
  // quick_stop_timeout_ns after the quick stop began gets kFaultPowerTimeout and 0x0000
  // anyway.
  std::int64_t quick_stop_timeout_ns = 2'000'000'000;
  double standstill_velocity_rad_s = 0.01;  // joint speed below which a drive stands still
  std::int32_t standstill_samples = 2;      // consecutive on-time samples at standstill
};

struct CanOpenMonitorConfig {
  // kFaultFeedbackFrozen when a node's position stays bit-identical for this many SYNC
  // cycles while its target moved by more than frozen_min_motion_rad in total (0: off).
  std::int32_t frozen_cycles = 20;
  double frozen_min_motion_rad = 0.005;
  // A drive's warning bit (statusword bit 7) sets kFaultWarning (informational).
  bool report_warnings = true;
};

// The cell's CiA 401 safety I/O node (issue 10, ADR 0100): on when the app's
// safety_io.enabled is. Its TPDO1 carries the digital inputs (0x6000:01) on every SYNC, its
// RPDO1 the outputs (0x6200:01); its heartbeat is guarded like a drive's, and on an error
// (the master's heartbeat lost) it switches every output off (0x6206/0x6207).
struct CanOpenIoNodeConfig {
  bool enabled = false;
  std::uint8_t bus = 0;       // index into CanOpenConfig::buses
  std::uint8_t node_id = 20;  // unique on its bus, not a drive's or the master's
};

// The electric grippers (ADR 0103): on when the app's gripper.enabled is and gripper.kind
// is "electric". Arm a's gripper is a CiA 402 drive in profile position mode (0x6060 = 1)
// on the bus of the arm's first joint, booted and supervised like a drive but enabled at
// boot and never switched by the arms' power, stops or faults: it keeps its command.
// A gripper's PDOs need not travel at every SYNC (its jaws take tenths of a second, and the
// default topology has no room for 2 more frames per cycle): its TPDO1 comes every this
// many SYNCs (transmission type), its RPDO1 at the same rate and at once when the command
// changes. Feedback-missing counts in these longer cycles.
inline constexpr std::int32_t kGripperPdoEverySyncs = 4;

struct CanOpenGripperConfig {
  bool enabled = false;
  std::uint8_t left_node_id =
      7;  // unique on its bus: not a drive's, the I/O node's or the master's
  std::uint8_t right_node_id = 7;
  ElectricGripperConfig drive;  // widths, scaling, profile and force (gripper.* keys)
  [[nodiscard]] std::uint8_t node_id(std::size_t arm) const noexcept {
    return arm == 0 ? left_node_id : right_node_id;
  }
};

struct CandumpLogConfig {
  std::string path;                   // candump -L log of every frame; empty: no log
  std::size_t ring_capacity = 16384;  // frames buffered between the RT path and the writer
};

struct CanOpenConfig {
  std::vector<CanBusConfig> buses;                // 1..hal::kMaxCanBuses
  std::array<JointBinding, kin::kJoints> joints;  // joint j (Epson order, arm-major)
  bool torque_feedback = true;  // TPDO1 = statusword + position + torque (8 bytes) vs 6 bytes
  CanOpenTiming timing;
  CanOpenBootConfig boot;
  CanOpenPowerConfig power;
  CanOpenMonitorConfig monitor;
  CandumpLogConfig log;
  CanOpenIoNodeConfig io;
  CanOpenGripperConfig grippers;
  double bus_load_limit = 0.70;  // open() refuses a topology above this worst-case load

  // The ranges of kCanOpenParams, then the topology (buses, joints: set in code, named by
  // their fields), the SYNC period the drives can be given, and the timeouts against it.
  [[nodiscard]] ConfigError validate() const;
  // The bus arm a's electric gripper is on: that of the arm's first joint.
  [[nodiscard]] std::uint8_t gripper_bus(std::size_t arm) const noexcept {
    return joints[arm * kin::kJointsPerArm].bus;
  }
};

// The CANopen master's parameters. bus.exchange_period_ticks is the one exchange period of
// every bus: the app copies it into the SimBus too (ADR 0071).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kCanOpenParams{
    params::number<&CanOpenConfig::bus_load_limit>("canopen.bus_load_limit", "", params::closed(0.05, 1.0), "refuse to start above this worst-case bus load"),
    params::integer<&CanOpenConfig::timing, &CanOpenTiming::sync_period_ticks>("bus.exchange_period_ticks", "ticks", params::closed(1, 1000), "setpoints are exchanged with the drives every N RT ticks (CANopen: SYNC + PDOs; the SimBus models the same exchange, ADR 0086)"),
    params::integer<&CanOpenConfig::timing, &CanOpenTiming::heartbeat_timeout_ms>("canopen.heartbeat_timeout_ms", "ms", params::closed(1, 60000), "a drive heartbeat older than this is lost"),
    params::integer<&CanOpenConfig::timing, &CanOpenTiming::tpdo_miss_limit>("canopen.tpdo_miss_limit", "cycles", params::closed(1, 100), "SYNC cycles without an on-time TPDO before a fault"),
    params::number<&CanOpenConfig::timing, &CanOpenTiming::tpdo_deadline_fraction>("canopen.tpdo_deadline_fraction", "", params::closed(0.05, 1.0), "a TPDO is on time within this fraction of the SYNC period after its SYNC"),
    params::integer<&CanOpenConfig::timing, &CanOpenTiming::drive_master_timeout_ms>("canopen.drive_master_timeout_ms", "ms", params::closed(0, 60000), "0x1016: a drive faults when the master's heartbeat is missing this long (0: off)"),
    params::integer<&CanOpenConfig::monitor, &CanOpenMonitorConfig::frozen_cycles>("canopen.frozen_cycles", "cycles", params::closed(0, 10000), "feedback bit-identical this many SYNC cycles while the target moves: fault (0: off)"),
    params::integer<&CanOpenConfig::io, &CanOpenIoNodeConfig::node_id>("canopen.io_node_id", "", params::closed(1, 127), "node id of the CiA 401 safety I/O node (used with safety_io.enabled)"),
    params::integer<&CanOpenConfig::io, &CanOpenIoNodeConfig::bus>("canopen.io_bus", "", params::closed(0, 3), "bus of the safety I/O node: an index into the buses (0: can0)"),
    params::integer<&CanOpenConfig::grippers, &CanOpenGripperConfig::left_node_id>("canopen.gripper_left_node_id", "", params::closed(1, 127), "node id of the left arm's electric gripper drive, on the left arm's bus (used with gripper.kind = \"electric\")"),
    params::integer<&CanOpenConfig::grippers, &CanOpenGripperConfig::right_node_id>("canopen.gripper_right_node_id", "", params::closed(1, 127), "node id of the right arm's electric gripper drive, on the right arm's bus"),
    params::number<&CanOpenConfig::power, &CanOpenPowerConfig::step_timeout_ns>("canopen.power_step_timeout_ms", "ms", params::closed(1.0, 60000.0), "each CiA 402 power transition must show in the statusword within this").scaled(params::kMsToNs),
};
// clang-format on

// The default topology: buses can0 (left arm, joints 0..5 = nodes 1..6) and can1 (right
// arm, joints 6..11 = nodes 1..6), 1 Mbit/s classic CAN, SYNC every kBusExchangeTicks.
CanOpenConfig make_default_canopen_config();

}  // namespace c3::hal
