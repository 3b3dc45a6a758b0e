// An electric gripper (ADR 0103): a CiA 402 drive in profile position mode whose position
// is the jaws' width. Its parameters (gripper.* keys, used with gripper.kind = "electric")
// and the RT-safe conversions between widths, encoder counts and the closed fraction that
// Feedback::grip reports. The CANopen master (canopen/config.hpp) and the SimBus both read
// it, so the wire and the simulation move the jaws alike.
//
// Units: SI inside (m, m/s, m/s^2, fraction of rated torque); the TOML keys are in mm and %.
// Counts grow with the width: counts = width_m * counts_per_m (position actual 0x6064).
// RT safety: the conversions are pure and noexcept; validate() is not (its error holds
// strings).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"

namespace c3::hal {

struct ElectricGripperConfig {
  double open_width_m = 0.080;   // the jaws' width when open
  double closed_width_m = 0.0;   // the width commanded to close (on a part: where it stops)
  double counts_per_m = 1.0e6;   // the drive's position counts per m of width (1 per um)
  double speed_m_s = 0.100;      // profile velocity 0x6081
  double accel_m_s2 = 1.0;       // profile acceleration and deceleration 0x6083 / 0x6084
  double force_fraction = 0.30;  // max torque 0x6072: the grip force, of the rated torque

  // The ranges of kElectricGripperParams, closed below open, and every width, the speed
  // and the acceleration representable in the drive's 32-bit objects.
  [[nodiscard]] ConfigError validate() const;

  [[nodiscard]] std::int32_t width_counts(double width_m) const noexcept {
    return static_cast<std::int32_t>(std::lround(width_m * counts_per_m));
  }
  [[nodiscard]] std::int32_t open_counts() const noexcept { return width_counts(open_width_m); }
  [[nodiscard]] std::int32_t closed_counts() const noexcept { return width_counts(closed_width_m); }
  // 0 at the open width .. 1 at the closed width, clamped (a jaw beyond either end reads
  // as that end).
  [[nodiscard]] double closed_fraction(std::int32_t position_counts) const noexcept {
    const double span = static_cast<double>(open_counts()) - static_cast<double>(closed_counts());
    if (!(span > 0.0)) {
      return 0.0;
    }
    const double f = (static_cast<double>(open_counts()) - position_counts) / span;
    return std::clamp(f, 0.0, 1.0);
  }
  [[nodiscard]] std::uint32_t speed_counts_s() const noexcept {
    return static_cast<std::uint32_t>(std::lround(speed_m_s * counts_per_m));
  }
  [[nodiscard]] std::uint32_t accel_counts_s2() const noexcept {
    return static_cast<std::uint32_t>(std::lround(accel_m_s2 * counts_per_m));
  }
  // 0x6072 is per mille of the rated torque.
  [[nodiscard]] std::uint16_t max_torque_permille() const noexcept {
    return static_cast<std::uint16_t>(std::lround(force_fraction * 1000.0));
  }
  // Open to closed at the profile speed (the acceleration ramps neglected).
  [[nodiscard]] double stroke_s() const noexcept {
    return (open_width_m - closed_width_m) / speed_m_s;
  }
};

inline constexpr double kPercent = 1e-2;     // % -> fraction
inline constexpr double kCountsPerMm = 1e3;  // counts/mm -> counts/m

// One parameter per line: a table (ADR 0085). Read with gripper.kind = "electric".
// clang-format off
inline constexpr std::array kElectricGripperParams{
    params::number<&ElectricGripperConfig::open_width_m>("gripper.open_width_mm", "mm", params::above(0.0, 1000.0), "electric gripper: the jaws' width when open (the target of an open command)").scaled(params::kMilli),
    params::number<&ElectricGripperConfig::closed_width_m>("gripper.closed_width_mm", "mm", params::closed(0.0, 1000.0), "electric gripper: the width commanded to close (below the open width; on a part the jaws stop at the part)").scaled(params::kMilli),
    params::number<&ElectricGripperConfig::counts_per_m>("gripper.counts_per_mm", "counts/mm", params::above(0.0, 1.0e7), "electric gripper: the drive's position counts (0x6064, 0x607A) per mm of width").scaled(kCountsPerMm),
    params::number<&ElectricGripperConfig::speed_m_s>("gripper.speed_mm_s", "mm/s", params::above(0.0, 1000.0), "electric gripper: profile velocity 0x6081 of the jaws").scaled(params::kMilli),
    params::number<&ElectricGripperConfig::accel_m_s2>("gripper.accel_mm_s2", "mm/s^2", params::above(0.0, 100000.0), "electric gripper: profile acceleration and deceleration 0x6083 / 0x6084").scaled(params::kMilli),
    params::number<&ElectricGripperConfig::force_fraction>("gripper.force_percent", "%", params::above(0.0, 100.0), "electric gripper: the grip force as max torque 0x6072, in % of the drive's rated torque").scaled(kPercent),
};
// clang-format on

}  // namespace c3::hal
