// HandFrame: one validated tracker frame as the controller sees it. Plain data, copied
// by value through the frame mailbox (seqlock) and across processes (POSIX shm), so it
// must stay trivially copyable and free of pointers.
//
// Frame of reference: the tracker's device frame (Leap Motion: right-handed, origin at
// the top centre of the device, +x right, +y up, +z toward the user).
// Units: positions mm, velocities mm/s (the tracker's units, named in the fields);
// directions are unit vectors; strengths and confidence 0..1; time ns on CLOCK_MONOTONIC.
// RT safety: plain data, safe anywhere.
#pragma once

#include <array>
#include <cstdint>
#include <type_traits>

#include "c3/core/config.hpp"
#include "c3/core/vec3.hpp"
#include "c3/kin/robot.hpp"

namespace c3::comms {

struct HandSample {
  bool present = false;
  std::int32_t tracking_id = -1;      // tracker's id; changes when a hand is re-acquired
  Vec3 palm_position_mm{};            // device frame
  Vec3 palm_velocity_mm_s{};          // device frame, tracker-filtered
  Vec3 palm_normal{0.0, -1.0, 0.0};   // unit, out of the palm (down when the palm faces down)
  Vec3 direction{0.0, 0.0, -1.0};     // unit, palm centre toward the fingers
  float grab_strength = 0.0F;         // 0 open .. 1 fist
  float pinch_strength = 0.0F;        // 0 .. 1
  float confidence = 0.0F;            // 0 .. 1
  std::uint8_t extended_fingers = 0;  // count of extended fingers, 0..5 (0 if unknown)
  // Acquisition epoch, set by the validator: 0 = never seen; it increases whenever this
  // hand's track starts anew (new tracking id, left/right swap, stream gap or reconnect),
  // so a consumer that skips frames still sees that the clutch must re-capture.
  std::uint32_t acquisition = 0;
};

struct HandFrame {
  std::int64_t timestamp_ns = 0;         // CLOCK_MONOTONIC of the host when the frame was taken
  std::int64_t source_timestamp_us = 0;  // tracker's own clock (Leap: us, arbitrary epoch)
  std::uint64_t sequence = 0;            // strictly increasing per source
  std::int64_t source_frame_id = 0;      // tracker's frame id (may skip)
  std::array<HandSample, kin::kHands> hands{};  // [0] left hand, [1] right hand

  const HandSample& hand(kin::Hand h) const { return hands[kin::index(h)]; }
  HandSample& hand(kin::Hand h) { return hands[kin::index(h)]; }
};

static_assert(std::is_trivially_copyable_v<HandFrame>, "HandFrame crosses process boundaries");

const char* to_string(kin::Hand h) noexcept;  // "left" / "right"

}  // namespace c3::comms
