#include "c3/rt/gripper.hpp"

#include <cmath>
#include <string>

#include "c3/rt/ik_step.hpp"

namespace c3::rt {

ConfigError GripperConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kGripperParams, *this); !e.ok()) {
    return e;
  }
  if (!(open_below < close_above)) {
    // Equal thresholds would be no hysteresis: a strength at the threshold would flip it.
    return ConfigError::bad("gripper.open_below", "must be below gripper.close_above (" +
                                                      std::to_string(close_above) + ")");
  }
  // The electric keys' ranges always (as every declared key's), the rest of the drive's
  // checks only where it is used.
  if (ConfigError e = params::check_ranges(hal::kElectricGripperParams, electric); !e.ok()) {
    return e;
  }
  if (kind == GripKind::kElectric) {
    return electric.validate();  // (no valves)
  }
  if (left_valve_bit >= 0 && left_valve_bit == right_valve_bit) {
    return ConfigError::bad("gripper.right_valve_bit",
                            "bit " + std::to_string(right_valve_bit) +
                                " is already gripper.left_valve_bit: one valve per gripper");
  }
  return ConfigError::none();
}

const char* to_string(GripLevel g) noexcept {
  switch (g) {
    case GripLevel::kUnknown: return "unknown";
    case GripLevel::kOpen: return "open";
    case GripLevel::kClosed: return "closed";
  }
  return "?";
}

const char* to_string(GripKind k) noexcept {
  switch (k) {
    case GripKind::kPneumatic: return "pneumatic";
    case GripKind::kElectric: return "electric";
  }
  return "?";
}

const char* to_string(GripSource s) noexcept {
  switch (s) {
    case GripSource::kNone: return "none";
    case GripSource::kHand: return "hand";
    case GripSource::kCommand: return "command";
  }
  return "?";
}

GripLevel GripDecider::update(double strength, std::int64_t t_ns) noexcept {
  if (!std::isfinite(strength)) {
    return level_;
  }
  GripLevel want = GripLevel::kUnknown;  // inside the band: no new level
  if (strength >= cfg_.close_above) {
    want = GripLevel::kClosed;
  } else if (strength <= cfg_.open_below) {
    want = GripLevel::kOpen;
  }
  if (want == GripLevel::kUnknown || want == level_) {
    // The dwell restarts: a level must hold without a break to count.
    pending_ = GripLevel::kUnknown;
    return level_;
  }
  if (pending_ != want) {
    pending_ = want;
    pending_since_ns_ = t_ns;
  }
  if (static_cast<double>(t_ns - pending_since_ns_) * 1e-9 >= cfg_.dwell_s) {
    level_ = want;
    pending_ = GripLevel::kUnknown;
  }
  return level_;
}

void GripDecider::reset() noexcept {
  level_ = GripLevel::kUnknown;
  pending_ = GripLevel::kUnknown;
}

GripHands::GripHands(const GripperConfig& cfg, kin::MapMode mode, float min_confidence) noexcept
    : enabled_(cfg.enabled),
      input_(cfg.input),
      mode_(mode),
      min_confidence_(min_confidence),
      decider_{GripDecider(cfg), GripDecider(cfg)} {}

std::array<GripLevel, kin::kArms> GripHands::update(const comms::HandFrame& f) noexcept {
  std::array<GripLevel, kin::kArms> out{};
  if (!enabled_) {
    return out;
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const comms::HandSample& hs =
        f.hands[kin::index(kin::hand_for_arm(mode_, static_cast<kin::Arm>(a)))];
    const bool usable = usable_sample(hs, min_confidence_);
    if (!usable || hs.acquisition != acquisition_[a] || hs.tracking_id != tracking_id_[a]) {
      // A hand that left, or one whose track began anew (the IK step's clutch rule), says
      // nothing of the last one's grip.
      decider_[a].reset();
      acquisition_[a] = hs.acquisition;
      tracking_id_[a] = hs.tracking_id;
      if (!usable) {
        continue;
      }
    }
    const auto s =
        static_cast<double>(input_ == GripInput::kGrab ? hs.grab_strength : hs.pinch_strength);
    out[a] = decider_[a].update(s, f.timestamp_ns);
  }
  return out;
}

bool Grippers::set(std::size_t a, bool close, GripSource src) noexcept {
  GripperView& v = view_[a];
  v.source = src;
  if (v.closed == close) {
    return false;
  }
  v.closed = close;
  ++(close ? v.closes : v.opens);
  return true;
}

bool Grippers::follow_hand(std::size_t a, GripLevel hand) noexcept {
  if (!cfg_.enabled || hand == GripLevel::kUnknown || hand == hand_applied_[a]) {
    return false;
  }
  if (hand_applied_[a] == GripLevel::kUnknown) {
    // The first level since the arm began to follow is the baseline: a clutch (or a
    // re-clutch with the hand open) never moves the jaws, only a change of the hand does.
    hand_applied_[a] = hand;
    return false;
  }
  hand_applied_[a] = hand;
  return set(a, hand == GripLevel::kClosed, GripSource::kHand);
}

bool Grippers::command(std::size_t a, bool close) noexcept {
  return cfg_.enabled && set(a, close, GripSource::kCommand);
}

void Grippers::sense(const hal::Feedback& fb) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    view_[a].measured = fb.grip[a];
    const hal::GripperSample& g = fb.grip[a];
    if (cfg_.enabled && cfg_.kind == GripKind::kElectric && !adopted_[a] && g.present && g.valid) {
      // Not a change by anyone (no close or open counted): what the drive already holds.
      adopted_[a] = true;
      view_[a].closed = g.closed_fraction >= 0.5;
    }
  }
}

std::uint8_t Grippers::unavailable() const noexcept {
  std::uint8_t m = 0;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const hal::GripperSample& g = view_[a].measured;
    if (cfg_.enabled && g.present && !g.valid) {
      m = static_cast<std::uint8_t>(m | (1U << a));
    }
  }
  return m;
}

std::uint8_t Grippers::valves() const noexcept {
  std::uint8_t b = 0;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const std::int32_t bit = cfg_.valve_bit(a);
    if (cfg_.enabled && view_[a].closed && bit >= 0) {
      b = static_cast<std::uint8_t>(b | (1U << bit));
    }
  }
  return b;
}

std::array<bool, kin::kArms> Grippers::close_commands() const noexcept {
  return {cfg_.enabled && view_[0].closed, cfg_.enabled && view_[1].closed};
}

}  // namespace c3::rt
