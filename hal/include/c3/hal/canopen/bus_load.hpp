// Bus load of a CANopen topology, computed from the configuration alone (no bus touched):
// per bus and SYNC cycle, the cyclic frames (SYNC, one RPDO and one TPDO per node), and the
// heartbeats of the drives and the master averaged over the cycle, in bits with no
// stuffing and with worst-case stuffing (can_timing.hpp), and the load that gives.
//
//   load (average)  = worst-case bits per cycle, heartbeats averaged / bits per cycle
//   peak cycle      = the cycle in which every heartbeat also falls (must fit in the cycle)
//
// open() refuses a configuration whose average worst-case load exceeds bus_load_limit on
// any bus, or whose peak cycle does not fit in the SYNC period. `c3-teleop --bus canopen
// --bus-load` prints format_bus_load().
//
// RT safety: non-RT (formatting allocates); compute_bus_load() itself does not allocate.
#pragma once

#include <cstdint>
#include <string>

#include "c3/core/config.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/hal/canopen/config.hpp"
#include "c3/hal/sizes.hpp"

namespace c3::hal {

struct FrameClassLoad {
  double frames_per_cycle = 0.0;  // heartbeats: average per cycle
  std::uint32_t payload_bytes = 0;
  std::uint32_t bits_nominal = 0;  // one frame, no stuffing (CAN FD: nominal + data bits)
  std::uint32_t bits_worst = 0;    // one frame, worst-case stuffing
  double time_worst_us = 0.0;      // one frame on the wire, worst case
};

struct BusLoad {
  std::uint8_t bus = 0;
  std::uint32_t bitrate = 0;
  std::uint32_t data_bitrate = 0;  // 0 for classic CAN
  bool fd = false;
  std::uint32_t nodes = 0;
  double cycle_us = 0.0;  // SYNC period
  FrameClassLoad sync, rpdo, tpdo, heartbeat;
  FrameClassLoad io;    // the safety I/O node's TPDO1 + RPDO1 (1 byte each), on its bus only
  FrameClassLoad grip;  // the electric grippers' RPDO1 + TPDO1 (6 bytes each, every
                        // kGripperPdoEverySyncs SYNCs on average), on their bus
  double frames_per_cycle = 0.0;  // all frames (heartbeats averaged)
  double bits_per_cycle_nominal = 0.0;
  double bits_per_cycle_worst = 0.0;
  double busy_us_nominal = 0.0;      // wire time per cycle, no stuffing
  double busy_us_worst = 0.0;        // wire time per cycle, worst case (heartbeats averaged)
  double peak_cycle_us_worst = 0.0;  // worst case with every heartbeat in the same cycle
  double load_nominal = 0.0;         // fraction of the cycle
  double load_worst = 0.0;           // fraction of the cycle (the figure the limit applies to)
  double peak_cycle_load = 0.0;      // peak_cycle_us_worst / cycle_us
};

struct BusLoadReport {
  c3::FixedVector<BusLoad, hal::kMaxCanBuses> buses;
  double max_load_worst = 0.0;
  double limit = 0.0;
  bool within_limit = false;  // every bus within the limit and every peak cycle <= 100 %
};

// The configuration should be valid (validate()); invalid bus indices are skipped.
BusLoadReport compute_bus_load(const CanOpenConfig& config) noexcept;

// A printable table, one block per bus, ending with a verdict line.
std::string format_bus_load(const BusLoadReport& report, const CanOpenConfig& config);

}  // namespace c3::hal
