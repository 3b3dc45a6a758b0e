// Warnings for an operator: an arm configuration near one of the C3's three singularities
// or near the end of a joint's range. Nothing here stops anything (the supervisor does
// that); it says, in status and telemetry, why an arm is about to slow down or lose
// orientation, before it does.
//
//   wrist     |sin q5|                      below the DLS wrist threshold (dls.hpp: where the
//                                           undamped inverse would need J4 beyond its speed)
//   elbow     |cos q3|                      below the DLS elbow threshold (reach > 97 %)
//   shoulder  r_wc / (a1 + a2 + d4)         below the DLS shoulder threshold
//   limit Jn  q_n within margin of [q_min_n, q_max_n]
//   cone      the palm tilted beyond mapping.tilt_max_deg (set by the IK step, not here)
//
// Units: rad. RT safety: arm_warnings() is noexcept, allocation-free, no I/O (pure).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "c3/kin/c3_model.hpp"
#include "c3/kin/dls.hpp"

namespace c3::kin {

enum WarningBit : std::uint8_t {
  kWarnWrist = 1U << 0,
  kWarnElbow = 1U << 1,
  kWarnShoulder = 1U << 2,
  kWarnCone = 1U << 3,  // the palm tilted beyond the cone: orientation bounded (mapping.hpp)
};

struct WarningThresholds {
  double wrist = 0.0;         // |sin q5| below this: near the wrist singularity
  double elbow = 0.0;         // |cos q3|
  double shoulder = 0.0;      // r_wc / (a1 + a2 + d4)
  double limit_margin = 0.0;  // rad: closer than this to a range end
};

// The singularity thresholds of the DLS (the same physical argument) and a range margin.
WarningThresholds warning_thresholds(const ArmModel& m, const DlsConfig& dls,
                                     double limit_margin) noexcept;

struct ArmWarnings {
  std::uint8_t singular = 0;    // WarningBit set
  std::uint8_t near_limit = 0;  // bit j: joint j+1 within the margin of its range end
  [[nodiscard]] bool any() const noexcept { return singular != 0 || near_limit != 0; }
  // Packed for telemetry and atomics: singular | near_limit << 8.
  [[nodiscard]] std::uint16_t packed() const noexcept {
    return static_cast<std::uint16_t>(singular | (near_limit << 8U));
  }
  static ArmWarnings unpack(std::uint16_t p) noexcept {
    return ArmWarnings{static_cast<std::uint8_t>(p & 0xFFU), static_cast<std::uint8_t>(p >> 8U)};
  }
};

ArmWarnings arm_warnings(const ArmModel& m, const JointArray& q,
                         const WarningThresholds& t) noexcept;

// "wrist", "elbow", "shoulder", "cone" for a single WarningBit; "" otherwise.
const char* to_string(WarningBit b) noexcept;

// Every WarningBit, in the order names are listed.
inline constexpr std::array<WarningBit, 4> kWarningBits{kWarnWrist, kWarnElbow, kWarnShoulder,
                                                        kWarnCone};
// The name of joint j's near-limit warning (j1..j6).
inline constexpr std::array<const char*, kJointsPerArm> kNearLimitNames{"j1", "j2", "j3",
                                                                        "j4", "j5", "j6"};

// Calls f(const char* name) for each warning set in w: the WarningBits in kWarningBits'
// order, then the joints near a range end. The one list of names every output uses.
template <typename F>
void for_each_warning(const ArmWarnings& w, F&& f) {
  for (const WarningBit b : kWarningBits) {
    if ((w.singular & b) != 0) {
      f(to_string(b));
    }
  }
  for (std::size_t j = 0; j < kJointsPerArm; ++j) {
    if ((w.near_limit & (1U << j)) != 0) {
      f(kNearLimitNames[j]);
    }
  }
}

// The warnings as names joined by '+' ("wrist+cone+j5"; "" for none) into buf (always
// terminated, truncated to n - 1 characters). Returns the length written.
std::size_t format_warnings(const ArmWarnings& w, char* buf, std::size_t n) noexcept;

// The inverse of format_warnings: "wrist+cone+j5" (or "") into `out`. False, and `out`
// untouched, on a name that is not a warning's.
bool parse_warnings(std::string_view names, ArmWarnings& out) noexcept;

}  // namespace c3::kin
