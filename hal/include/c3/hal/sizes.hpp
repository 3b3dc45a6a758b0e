// HAL sizes: CAN buses, per-tick frame batches, and the default setpoint exchange period.
//
// Units: counts unless the name says otherwise. RT safety: constants only; safe anywhere.
#pragma once

#include <cstddef>
#include <cstdint>

namespace c3::hal {

// --- CAN -----------------------------------------------------------------------------
inline constexpr std::size_t kMaxCanBuses = 4;
inline constexpr std::size_t kCanRxBatch = 64;  // frames drained per RT tick and bus
inline constexpr std::size_t kCanTxBatch = 32;

// The servo bus exchanges setpoints every kBusExchangeTicks RT ticks (see docs/canopen.md:
// 12 axes cannot be updated at 10 kHz on CAN); 25 ticks = 2.5 ms = 400 Hz.
inline constexpr std::int32_t kBusExchangeTicks = 25;

}  // namespace c3::hal
