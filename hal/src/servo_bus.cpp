#include "c3/hal/servo_bus.hpp"

namespace c3::hal {

const char* to_string(BusStatus s) noexcept {
  switch (s) {
    case BusStatus::kOk: return "ok";
    case BusStatus::kNotOpen: return "not_open";
    case BusStatus::kInvalidArgument: return "invalid_argument";
    case BusStatus::kTimeout: return "timeout";
    case BusStatus::kTxOverrun: return "tx_overrun";
    case BusStatus::kIoError: return "io_error";
    case BusStatus::kFault: return "fault";
    case BusStatus::kUnsupported: return "unsupported";
  }
  return "unknown";
}

const char* to_string(PowerState s) noexcept {
  switch (s) {
    case PowerState::kOff: return "off";
    case PowerState::kEnabling: return "enabling";
    case PowerState::kOn: return "on";
    case PowerState::kDisabling: return "disabling";
    case PowerState::kFault: return "fault";
  }
  return "unknown";
}

}  // namespace c3::hal
