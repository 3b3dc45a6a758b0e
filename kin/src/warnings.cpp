#include "c3/kin/warnings.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "c3/kin/jacobian.hpp"

namespace c3::kin {

WarningThresholds warning_thresholds(const ArmModel& m, const DlsConfig& dls,
                                     double limit_margin) noexcept {
  const DlsTuning t = dls_tuning(m, dls);
  return WarningThresholds{t.m0_wrist, t.m0_elbow, t.m0_shoulder, limit_margin};
}

ArmWarnings arm_warnings(const ArmModel& m, const JointArray& q,
                         const WarningThresholds& t) noexcept {
  ArmWarnings w;
  const SingularityMeasures s = singularity_measures(m, q);
  const auto bit = [](bool on, WarningBit b) { return on ? static_cast<unsigned>(b) : 0U; };
  w.singular = static_cast<std::uint8_t>(bit(s.wrist < t.wrist, kWarnWrist) |
                                         bit(s.elbow < t.elbow, kWarnElbow) |
                                         bit(s.shoulder < t.shoulder, kWarnShoulder));
  for (std::size_t j = 0; j < kJointsPerArm; ++j) {
    const bool near = !(q[j] - m.limits.q_min[j] > t.limit_margin) ||
                      !(m.limits.q_max[j] - q[j] > t.limit_margin);
    w.near_limit = static_cast<std::uint8_t>(w.near_limit | (near ? 1U << j : 0U));
  }
  return w;
}

std::size_t format_warnings(const ArmWarnings& w, char* buf, std::size_t n) noexcept {
  if (n == 0) {
    return 0;
  }
  buf[0] = '\0';
  std::size_t len = 0;
  for_each_warning(w, [&](const char* name) {
    const int k = std::snprintf(buf + len, n - len, "%s%s", len == 0 ? "" : "+", name);
    if (k > 0) {
      len = std::min(n - 1, len + static_cast<std::size_t>(k));
    }
  });
  return len;
}

bool parse_warnings(std::string_view names, ArmWarnings& out) noexcept {
  ArmWarnings w;
  while (!names.empty()) {
    const std::size_t plus = names.find('+');
    const std::string_view name = names.substr(0, plus);
    bool known = false;
    for (const WarningBit b : kWarningBits) {
      if (name == to_string(b)) {
        w.singular = static_cast<std::uint8_t>(w.singular | b);
        known = true;
      }
    }
    for (std::size_t j = 0; j < kJointsPerArm; ++j) {
      if (name == kNearLimitNames[j]) {
        w.near_limit = static_cast<std::uint8_t>(w.near_limit | (1U << j));
        known = true;
      }
    }
    if (!known) {
      return false;
    }
    if (plus == std::string_view::npos) {
      break;
    }
    names = names.substr(plus + 1);
    if (names.empty()) {  // "wrist+": a name is missing
      return false;
    }
  }
  out = w;
  return true;
}

const char* to_string(WarningBit b) noexcept {
  switch (b) {
    case kWarnWrist: return "wrist";
    case kWarnElbow: return "elbow";
    case kWarnShoulder: return "shoulder";
    case kWarnCone: return "cone";
  }
  return "";
}

}  // namespace c3::kin
