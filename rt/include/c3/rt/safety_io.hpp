// The cell's safety inputs (issue 10, ADR 0100): what the RT task makes of the I/O node's
// input byte every tick, and the lamps it drives. A pure stage: SafetyIoMonitor::update()
// turns one hal::SafetyIoSample into a SafetyIoView; the Controller reacts to the view
// (docs/safety.md, "Safety inputs"):
//   e-stop (either channel open)      -> Fault (kEstopInput): the e-stop's stop category
//   channels disagree > discrepancy   -> Fault (kEstopDiscrepancy), latched until both
//                                        channels have been seen open together
//   node lost (no valid sample)       -> Fault (kSafetyIoLost)
//   enabling switch released, or      -> category 2 controlled stop (Teleop -> Stopping, a
//   the door / light curtain open        move-home or jog stops); no motion starts
//   reset button (rising edge)        -> a reset, accepted only once every input is healthy
//                                        (node there, e-stop released, no discrepancy,
//                                        door closed)
//
// Wiring convention (a node's polarity object 0x6002 can invert any bit to meet it): e-stop
// channels are normally closed (1 = not pressed, so a broken wire stops), the enabling
// switch reads 1 in its middle position only (released and fully pressed both read 0), the
// door reads 1 when closed, the reset button 1 while pressed. A bit of -1 is not wired:
// that input then never stops (enabling, door) or never resets (reset).
//
// Units: s, ns. RT safety: update() and the accessors are noexcept, allocation-free, no I/O.
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/hal/servo_bus.hpp"

namespace c3::rt {

struct SafetyIoConfig {
  bool enabled = false;  // the bus has an I/O node and the controller acts on it
  // Input bits of 0x6000:01 (0..7; -1: not wired).
  std::int32_t estop_a_bit = 0;  // e-stop channel A (normally closed)
  std::int32_t estop_b_bit = 1;  // e-stop channel B (normally closed)
  std::int32_t enable_bit = 2;   // three-position enabling switch, middle position
  std::int32_t reset_bit = 3;    // reset button
  std::int32_t door_bit = 4;     // door switch / light curtain (1: closed, clear)
  // Output bits of 0x6200:01 (0..7; -1: no lamp).
  std::int32_t servo_lamp_bit = 0;   // lit while an arm is powered
  std::int32_t teleop_lamp_bit = 1;  // lit in Teleop
  std::int32_t fault_lamp_bit = 2;   // lit in Fault
  // The two e-stop channels may disagree this long (contacts do not open at the same
  // instant); longer is a discrepancy fault.
  double discrepancy_s = 0.05;

  // The ranges of kSafetyIoParams, then: the e-stop channels wired, no input bit used
  // twice, no output bit used twice.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kSafetyIoParams{
    params::flag<&SafetyIoConfig::enabled>("safety_io.enabled", "act on the cell's safety I/O node: e-stop, enabling switch, door, reset; lamps"),
    params::integer<&SafetyIoConfig::estop_a_bit>("safety_io.estop_a_bit", "bit", params::closed(0, 7), "input bit of e-stop channel A (normally closed: 1 = not pressed)"),
    params::integer<&SafetyIoConfig::estop_b_bit>("safety_io.estop_b_bit", "bit", params::closed(0, 7), "input bit of e-stop channel B (normally closed)"),
    params::integer<&SafetyIoConfig::enable_bit>("safety_io.enable_bit", "bit", params::closed(-1, 7), "input bit of the three-position enabling switch, 1 in its middle position only (-1: not wired)"),
    params::integer<&SafetyIoConfig::reset_bit>("safety_io.reset_bit", "bit", params::closed(-1, 7), "input bit of the reset button, 1 while pressed (-1: not wired)"),
    params::integer<&SafetyIoConfig::door_bit>("safety_io.door_bit", "bit", params::closed(-1, 7), "input bit of the door switch or light curtain, 1 when closed (-1: not wired)"),
    params::integer<&SafetyIoConfig::servo_lamp_bit>("safety_io.servo_lamp_bit", "bit", params::closed(-1, 7), "output bit of the servo-on lamp (-1: none)"),
    params::integer<&SafetyIoConfig::teleop_lamp_bit>("safety_io.teleop_lamp_bit", "bit", params::closed(-1, 7), "output bit of the teleop lamp (-1: none)"),
    params::integer<&SafetyIoConfig::fault_lamp_bit>("safety_io.fault_lamp_bit", "bit", params::closed(-1, 7), "output bit of the fault lamp (-1: none)"),
    params::number<&SafetyIoConfig::discrepancy_s>("safety_io.discrepancy_ms", "ms", params::closed(1.0, 1000.0), "the two e-stop channels may disagree this long before a discrepancy fault").scaled(params::kMs),
};
// clang-format on

// One tick's reading of the safety inputs. With safety_io.enabled false every field reads
// "healthy, enabled, closed" and nothing is monitored.
struct SafetyIoView {
  bool monitored = false;    // safety_io.enabled
  bool lost = false;         // monitored and no valid sample from the node
  bool estop = false;        // a channel is open (not while lost: that is its own fault)
  bool discrepancy = false;  // latched: the channels disagreed longer than discrepancy_s
  bool enabled = true;       // enabling switch in its middle position (or not wired)
  bool door_closed = true;   // door closed, light curtain clear (or not wired)
  bool reset_edge = false;   // the reset button went down this tick
  std::uint8_t inputs = 0;   // the raw byte of the newest valid sample

  // Motion may start and continue: every input healthy and the enabling switch held.
  [[nodiscard]] bool permits_motion() const noexcept { return healthy() && enabled; }
  // Every input healthy, so a reset may be accepted: the node there, the e-stop released on
  // both channels without a discrepancy, the door closed. (The enabling switch is not one:
  // released is its rest position.)
  [[nodiscard]] bool healthy() const noexcept {
    return !lost && !estop && !discrepancy && door_closed;
  }
};

// The input byte of a healthy cell at rest: e-stop released on both channels, the enabling
// switch held in its middle position, the door closed, the reset button up. What a
// simulated I/O node starts with.
[[nodiscard]] std::uint8_t healthy_inputs(const SafetyIoConfig& c) noexcept;

class SafetyIoMonitor {
 public:
  explicit SafetyIoMonitor(const SafetyIoConfig& cfg) noexcept;
  // This tick's view from the bus's newest sample.
  [[nodiscard]] SafetyIoView update(const hal::SafetyIoSample& s, std::int64_t now_ns) noexcept;
  // The lamp bits of 0x6200:01 for this tick.
  [[nodiscard]] std::uint8_t lamps(bool servo_on, bool teleop, bool fault) const noexcept;

 private:
  SafetyIoConfig cfg_;
  std::int64_t discrepancy_ns_;  // safety_io.discrepancy_ms, in whole ns
  bool disagree_ = false;        // the channels disagree since disagree_since_ns_
  std::int64_t disagree_since_ns_ = 0;
  bool discrepancy_ = false;
  bool reset_was_down_ = true;  // a button held at start-up is not a press
};

}  // namespace c3::rt
