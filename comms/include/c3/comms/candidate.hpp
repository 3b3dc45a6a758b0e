// FrameCandidate: one tracker frame as a parser produced it, before validation. Every
// input (Leap JSON, UDP datagram, shared memory) fills one of these; the FrameValidator
// (validator.hpp) turns it into a HandFrame or rejects it.
//
// Units: as HandFrame (mm, mm/s, unit vectors, 0..1), source time in the tracker's us.
// Values are doubles so that a value out of float range is still seen as out of range.
// RT safety: plain data, safe anywhere.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "c3/comms/hand_frame.hpp"
#include "c3/comms/sizes.hpp"
#include "c3/core/config.hpp"
#include "c3/kin/robot.hpp"

namespace c3::comms {

// kUnknown: the source named a type that is neither left nor right (rejected).
// kUntyped: the source names no type at all (Leap protocols v1 to v5): the validator infers
// it (validator_stages::infer_types).
enum class HandType : std::uint8_t { kLeft = 0, kRight = 1, kUnknown = 2, kUntyped = 3 };

const char* to_string(HandType t) noexcept;  // "left" / "right" / "unknown" / "untyped"

struct CandidateHand {
  HandType type = HandType::kUnknown;
  std::int32_t tracking_id = -1;
  Vec3 palm_position_mm{};
  Vec3 palm_velocity_mm_s{};
  Vec3 palm_normal{};
  Vec3 direction{};
  double grab_strength = 0.0;
  double pinch_strength = 0.0;
  double confidence = 1.0;
  std::int32_t extended_fingers = -1;  // -1: unknown (no finger data in the message)
  // An upstream validator's acquisition epoch (shared memory from a bridge), 0 if none:
  // when it changes, the hand is treated as re-acquired.
  std::uint32_t acquisition_hint = 0;
};

// A validated HandFrame's hand in slot `slot` (kin::Hand index) as a candidate again:
// for re-validation (FrameValidator::check_frame), re-encoding (UDP sender) and
// re-publishing (shared memory). acquisition_hint carries the hand's acquisition epoch.
inline CandidateHand candidate_from_sample(const HandSample& s, std::size_t slot) noexcept {
  CandidateHand c;
  c.type = slot == kin::index(kin::Hand::kLeft) ? HandType::kLeft : HandType::kRight;
  c.tracking_id = s.tracking_id;
  c.palm_position_mm = s.palm_position_mm;
  c.palm_velocity_mm_s = s.palm_velocity_mm_s;
  c.palm_normal = s.palm_normal;
  c.direction = s.direction;
  c.grab_strength = static_cast<double>(s.grab_strength);
  c.pinch_strength = static_cast<double>(s.pinch_strength);
  c.confidence = static_cast<double>(s.confidence);
  c.extended_fingers = s.extended_fingers;
  c.acquisition_hint = s.acquisition;
  return c;
}

struct FrameCandidate {
  std::int64_t source_timestamp_us = 0;  // tracker clock
  std::int64_t source_frame_id = 0;      // tracker frame id
  std::uint8_t hand_count = 0;           // valid entries in hands
  std::array<CandidateHand, comms::kMaxCandidateHands> hands{};
};

}  // namespace c3::comms
