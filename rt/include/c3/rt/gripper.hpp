// The grippers (issue 10 item 3, ADR 0101): one per arm, closed and opened by the hand that
// drives the arm, or by a command (c3-ctl grip open|close).
//
// Two pure stages:
//   GripDecider  (IK task, per hand frame) turns the hand's grab strength (or pinch
//                strength, gripper.input) into a level, open or closed, with hysteresis
//                (close at >= close_above, open at <= open_below, between: no change) and a
//                minimum dwell (the strength must stay past a threshold for dwell_s of frame
//                time), so tracker noise cannot chatter the valve. GripHands runs one per
//                arm on the hand that drives it and puts the level into ArmTarget::grip.
//   Grippers     (RT task, every tick) holds each gripper's command. While its arm
//                follows the hand in Teleop, a change of the hand's level applies; the first
//                level the hand shows after the arm began to follow is only the baseline,
//                so engaging or re-clutching never moves the jaws (a re-clutch with an open
//                hand must not drop the part). A command applies at once and stands until
//                the hand's level next changes. It writes the pneumatic valves' output bits
//                (0x6200:01, 1 = close) and Setpoints::grip_close, which an electric
//                gripper's drive takes as a set-point (gripper.kind, ADR 0103).
//
// A gripper keeps its command through every stop and Fault: an e-stop must not drop what
// it holds (docs/safety.md). Nothing opens or closes one in ServoOff or Fault: a command is
// refused there (Controller), and a hand drives it only while its arm follows.
//
// Units: s, ns; strengths 0..1. RT safety: every member is noexcept, allocation-free and
// does no I/O.
#pragma once

#include <array>
#include <cstdint>

#include "c3/comms/hand_frame.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/hal/electric_gripper.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/kin/mapping.hpp"
#include "c3/kin/robot.hpp"

namespace c3::rt {

enum class GripInput : std::uint8_t { kGrab = 0, kPinch };  // which strength drives it
// What closes the jaws: a valve on the I/O node (ADR 0101) or a CiA 402 drive (ADR 0103).
enum class GripKind : std::uint8_t { kPneumatic = 0, kElectric };

struct GripperConfig {
  bool enabled = false;  // the arms carry grippers and the controller drives them
  GripInput input = GripInput::kGrab;
  double close_above = 0.8;              // strength at or above which the hand means "closed"
  double open_below = 0.3;               // strength at or below which it means "open"
  double dwell_s = 0.1;                  // a new level must hold this long (frame time) to count
  GripKind kind = GripKind::kPneumatic;  // gripper.kind, bound by the app (a name)
  // Output bits of the I/O node's 0x6200:01 driving each arm's valve (-1: none, e.g. a
  // test cell without the node). Pneumatic only.
  std::int32_t left_valve_bit = 3;
  std::int32_t right_valve_bit = 4;
  // The electric gripper's drive (gripper.kind = "electric"; kElectricGripperParams).
  hal::ElectricGripperConfig electric;
  // The valve bit of arm a's gripper; -1 for none, and for every electric gripper (it has
  // no valve: Setpoints::grip_close reaches its drive).
  [[nodiscard]] std::int32_t valve_bit(std::size_t arm) const noexcept {
    if (kind == GripKind::kElectric) {
      return -1;
    }
    return arm == 0 ? left_valve_bit : right_valve_bit;
  }

  // The ranges of kGripperParams, open_below < close_above, the two valves on different
  // bits (pneumatic), the electric drive's parameters (electric).
  [[nodiscard]] ConfigError validate() const noexcept;
};

// One parameter per line: a table (ADR 0085). gripper.input is bound by the app (a name).
// clang-format off
inline constexpr std::array kGripperParams{
    params::flag<&GripperConfig::enabled>("gripper.enabled", "each arm carries a gripper: the hand (or c3-ctl grip) opens and closes it"),
    params::number<&GripperConfig::close_above>("gripper.close_above", "", params::closed(0.0, 1.0), "hand strength at or above which the gripper closes"),
    params::number<&GripperConfig::open_below>("gripper.open_below", "", params::closed(0.0, 1.0), "hand strength at or below which the gripper opens (below close_above: the band between is hysteresis)"),
    params::number<&GripperConfig::dwell_s>("gripper.dwell_ms", "ms", params::closed(0.0, 2000.0), "the strength must stay past a threshold this long (frame time) before the gripper changes").scaled(params::kMs),
    params::integer<&GripperConfig::left_valve_bit>("gripper.left_valve_bit", "bit", params::closed(-1, 7), "output bit of the I/O node (0x6200:01) of the left arm's valve, 1 = close (-1: none)"),
    params::integer<&GripperConfig::right_valve_bit>("gripper.right_valve_bit", "bit", params::closed(-1, 7), "output bit of the right arm's valve, 1 = close (-1: none)"),
};
// clang-format on

enum class GripLevel : std::uint8_t { kUnknown = 0, kOpen, kClosed };
const char* to_string(GripLevel g) noexcept;  // "unknown", "open", "closed"
const char* to_string(GripKind k) noexcept;   // "pneumatic", "electric"

// Who set a gripper's command last.
enum class GripSource : std::uint8_t { kNone = 0, kHand, kCommand };
const char* to_string(GripSource s) noexcept;  // "none", "hand", "command"

// Hysteresis and dwell on one hand's strength.
class GripDecider {
 public:
  explicit GripDecider(const GripperConfig& cfg) noexcept : cfg_(cfg) {}
  // One usable sample at frame time t_ns; the level it has settled on (kUnknown until the
  // first level held for dwell_s). A non-finite strength changes nothing.
  GripLevel update(double strength, std::int64_t t_ns) noexcept;
  // The hand left (or a new track began): its level is unknown again.
  void reset() noexcept;
  [[nodiscard]] GripLevel level() const noexcept { return level_; }

 private:
  GripperConfig cfg_;
  GripLevel level_ = GripLevel::kUnknown;
  GripLevel pending_ = GripLevel::kUnknown;  // the level the strength points to, not held yet
  std::int64_t pending_since_ns_ = 0;
};

// The IK task's gripper stage for both arms: each arm's decider runs on the hand that
// drives that arm (mapping.mode), reset when the hand is unusable (absent, below
// min_confidence, not finite) or its track starts anew (tracking id, acquisition epoch).
class GripHands {
 public:
  GripHands(const GripperConfig& cfg, kin::MapMode mode, float min_confidence) noexcept;
  // The level of each arm's hand in this frame (kUnknown with gripper.enabled false).
  [[nodiscard]] std::array<GripLevel, kin::kArms> update(const comms::HandFrame& f) noexcept;

 private:
  bool enabled_;
  GripInput input_;
  kin::MapMode mode_;
  float min_confidence_;
  std::array<GripDecider, kin::kArms> decider_;
  std::array<std::uint32_t, kin::kArms> acquisition_{};
  std::array<std::int32_t, kin::kArms> tracking_id_{-1, -1};
};

// One gripper as the RT task sees it (status, telemetry).
struct GripperView {
  bool closed = false;  // commanded closed (the valve energised)
  GripSource source = GripSource::kNone;
  std::uint64_t closes = 0;  // open -> closed changes, by hand or command
  std::uint64_t opens = 0;
  hal::GripperSample measured{};  // what the bus reports of the jaws
};

// The RT task's gripper stage: each gripper's command, its valve bits and its feedback.
class Grippers {
 public:
  explicit Grippers(const GripperConfig& cfg) noexcept : cfg_(cfg) {}
  [[nodiscard]] bool enabled() const noexcept { return cfg_.enabled; }
  // Arm a follows its hand this tick and its newest target carries `hand`: a known level
  // that differs from this arm's hand's last one applies; the first known level since the
  // arm began to follow is only recorded. True when the gripper's command changed.
  bool follow_hand(std::size_t a, GripLevel hand) noexcept;
  // Arm a does not follow its hand this tick: the hand's next known level is a new baseline.
  void not_following(std::size_t a) noexcept { hand_applied_[a] = GripLevel::kUnknown; }
  // A grip command for arm a (the Controller decided it may). True when it changed.
  bool command(std::size_t a, bool close) noexcept;
  // The jaws as the bus last reported them. An electric gripper's first valid sample sets
  // its command (closed at or beyond half way): a drive that holds a part at start is
  // known closed, so that `grip open` opens it; its jaws do not move for this.
  void sense(const hal::Feedback& fb) noexcept;
  // The valve bits of 0x6200:01 for this tick (none with gripper.enabled false).
  [[nodiscard]] std::uint8_t valves() const noexcept;
  // Setpoints::grip_close for this tick.
  [[nodiscard]] std::array<bool, kin::kArms> close_commands() const noexcept;
  [[nodiscard]] const GripperView& view(std::size_t a) const noexcept { return view_[a]; }
  // kArm*Bit of the grippers the bus senses and does not trust now (an electric gripper's
  // drive lost, faulted or not enabled): a grip command for them is refused.
  [[nodiscard]] std::uint8_t unavailable() const noexcept;

 private:
  bool set(std::size_t a, bool close, GripSource src) noexcept;

  GripperConfig cfg_;
  std::array<GripperView, kin::kArms> view_{};
  std::array<GripLevel, kin::kArms> hand_applied_{};
  std::array<bool, kin::kArms> adopted_{};  // electric: the jaws' state taken as the command
};

}  // namespace c3::rt
