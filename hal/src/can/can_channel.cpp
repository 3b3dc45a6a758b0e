#include "c3/hal/can/can_channel.hpp"

namespace c3::hal {

const char* to_string(CanStatus s) noexcept {
  switch (s) {
    case CanStatus::kOk: return "ok";
    case CanStatus::kUnsupported: return "unsupported";
    case CanStatus::kNoDevice: return "no_device";
    case CanStatus::kPermission: return "permission";
    case CanStatus::kInvalidArgument: return "invalid_argument";
    case CanStatus::kTxFull: return "tx_full";
    case CanStatus::kBusOff: return "bus_off";
    case CanStatus::kIoError: return "io_error";
    case CanStatus::kNotOpen: return "not_open";
  }
  return "unknown";
}

}  // namespace c3::hal
