#include "c3/rt/safety_io.hpp"

#include <cmath>
#include <string>

namespace c3::rt {
namespace {

bool bit(std::uint8_t byte, std::int32_t b) noexcept {
  return b >= 0 && ((byte >> b) & 1U) != 0U;
}

// A wired input's level; `unwired` when the bit is -1.
bool level(std::uint8_t byte, std::int32_t b, bool unwired) noexcept {
  return b < 0 ? unwired : bit(byte, b);
}

std::uint8_t set_bit(std::uint8_t byte, std::int32_t b, bool on) noexcept {
  return on && b >= 0 ? static_cast<std::uint8_t>(byte | (1U << b)) : byte;
}

}  // namespace

ConfigError SafetyIoConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kSafetyIoParams, *this); !e.ok()) {
    return e;
  }
  // Each input bit once: a shared bit would let one contact stand for two safeguards.
  const std::array<std::pair<const char*, std::int32_t>, 5> in{
      {{"safety_io.estop_a_bit", estop_a_bit},
       {"safety_io.estop_b_bit", estop_b_bit},
       {"safety_io.enable_bit", enable_bit},
       {"safety_io.reset_bit", reset_bit},
       {"safety_io.door_bit", door_bit}}};
  const std::array<std::pair<const char*, std::int32_t>, 3> out{
      {{"safety_io.servo_lamp_bit", servo_lamp_bit},
       {"safety_io.teleop_lamp_bit", teleop_lamp_bit},
       {"safety_io.fault_lamp_bit", fault_lamp_bit}}};
  auto distinct = [](const auto& list) -> ConfigError {
    for (std::size_t i = 0; i < list.size(); ++i) {
      for (std::size_t k = 0; k < i; ++k) {
        if (list[i].second >= 0 && list[i].second == list[k].second) {
          return ConfigError::bad(list[i].first, "bit " + std::to_string(list[i].second) +
                                                     " is already " + list[k].first);
        }
      }
    }
    return ConfigError::none();
  };
  if (ConfigError e = distinct(in); !e.ok()) {
    return e;
  }
  return distinct(out);
}

std::uint8_t healthy_inputs(const SafetyIoConfig& c) noexcept {
  std::uint8_t b = 0;
  b = set_bit(b, c.estop_a_bit, true);
  b = set_bit(b, c.estop_b_bit, true);
  b = set_bit(b, c.enable_bit, true);
  return set_bit(b, c.door_bit, true);
}

SafetyIoMonitor::SafetyIoMonitor(const SafetyIoConfig& cfg) noexcept
    : cfg_(cfg), discrepancy_ns_(std::llround(cfg.discrepancy_s * 1e9)) {}

SafetyIoView SafetyIoMonitor::update(const hal::SafetyIoSample& s, std::int64_t now_ns) noexcept {
  SafetyIoView v;
  if (!cfg_.enabled) {
    return v;
  }
  v.monitored = true;
  if (!s.present || !s.valid) {
    // Nothing is known: the inputs are not trusted, the reset button cannot be pressed,
    // and the discrepancy timer does not run on stale levels.
    v.lost = true;
    v.discrepancy = discrepancy_;
    v.enabled = false;
    v.door_closed = false;
    disagree_ = false;
    reset_was_down_ = true;
    return v;
  }
  v.inputs = s.inputs;
  const bool a = bit(s.inputs, cfg_.estop_a_bit);
  const bool b = bit(s.inputs, cfg_.estop_b_bit);
  // Either channel open is an e-stop at once; the discrepancy check only decides whether
  // the circuit can be trusted afterwards.
  v.estop = !a || !b;
  if (a != b) {
    if (!disagree_) {
      disagree_ = true;
      disagree_since_ns_ = now_ns;
    }
    if (now_ns - disagree_since_ns_ > discrepancy_ns_) {
      discrepancy_ = true;
    }
  } else {
    disagree_ = false;
    // Both channels seen open together: the circuit switched as one again (ISO 13849
    // practice: a discrepancy clears only after both channels have been cycled).
    if (!a && !b) {
      discrepancy_ = false;
    }
  }
  v.discrepancy = discrepancy_;
  v.enabled = level(s.inputs, cfg_.enable_bit, true);
  v.door_closed = level(s.inputs, cfg_.door_bit, true);
  const bool reset_down = level(s.inputs, cfg_.reset_bit, false);
  v.reset_edge = reset_down && !reset_was_down_;
  reset_was_down_ = reset_down;
  return v;
}

std::uint8_t SafetyIoMonitor::lamps(bool servo_on, bool teleop, bool fault) const noexcept {
  std::uint8_t out = 0;
  out = set_bit(out, cfg_.servo_lamp_bit, servo_on);
  out = set_bit(out, cfg_.teleop_lamp_bit, teleop);
  return set_bit(out, cfg_.fault_lamp_bit, fault);
}

}  // namespace c3::rt
