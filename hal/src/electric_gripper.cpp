#include "c3/hal/electric_gripper.hpp"

#include <limits>
#include <string>

namespace c3::hal {

ConfigError ElectricGripperConfig::validate() const {
  if (ConfigError e = params::check_ranges(kElectricGripperParams, *this); !e.ok()) {
    return e;
  }
  if (!(closed_width_m < open_width_m)) {
    return ConfigError::bad(params::key(kElectricGripperParams, "gripper.closed_width_mm"),
                            "must be below gripper.open_width_mm (" +
                                params::format_number(open_width_m * 1e3) + " mm)");
  }
  // 0x607A / 0x6064 are I32, 0x6081 / 0x6083 U32: the open width and the profile must fit.
  constexpr double kMax = static_cast<double>(std::numeric_limits<std::int32_t>::max());
  if (open_width_m * counts_per_m >= kMax || speed_m_s * counts_per_m >= kMax ||
      accel_m_s2 * counts_per_m >= kMax) {
    return ConfigError::bad(params::key(kElectricGripperParams, "gripper.counts_per_mm"),
                            "the open width, speed or acceleration in counts exceeds the drive's "
                            "32-bit objects");
  }
  if (open_counts() - closed_counts() < 2) {
    return ConfigError::bad(params::key(kElectricGripperParams, "gripper.counts_per_mm"),
                            "the stroke (open - closed width) is less than 2 counts");
  }
  return {};
}

}  // namespace c3::hal
