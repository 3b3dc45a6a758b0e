// Frames whose every field is a function of their sequence number, so that a reader can
// tell a torn read (fields of two different writes) from a whole one.
#pragma once

#include <cstdint>

#include "c3/comms/hand_frame.hpp"
#include "c3/kin/robot.hpp"

namespace c3::comms::test {

inline HandFrame make_checked_frame(std::uint64_t seq) {
  HandFrame f;
  f.sequence = seq;
  const auto s = static_cast<std::int64_t>(seq);
  f.timestamp_ns = s * 1000 + 17;
  f.source_timestamp_us = s * 3 + 1;
  f.source_frame_id = s ^ 0x5555;
  for (std::size_t h = 0; h < kin::kHands; ++h) {
    HandSample& x = f.hands[h];
    const double base = static_cast<double>(seq % 500) + static_cast<double>(h) * 0.5;  // in range
    x.present = (seq + h) % 3 != 0;
    x.tracking_id = static_cast<std::int32_t>(seq % 1000000) + static_cast<std::int32_t>(h);
    for (std::size_t k = 0; k < 3; ++k) {
      x.palm_position_mm[k] = base + static_cast<double>(k);
      x.palm_velocity_mm_s[k] = -base - static_cast<double>(k);
    }
    x.palm_normal = {0.0, -1.0, 0.0};
    x.direction = {0.0, 0.0, -1.0};
    x.grab_strength = static_cast<float>(seq % 7) / 7.0F;
    x.pinch_strength = static_cast<float>(seq % 5) / 5.0F;
    x.confidence = 1.0F;
    x.extended_fingers = static_cast<std::uint8_t>(seq % 6);
    x.acquisition = static_cast<std::uint32_t>(seq) + static_cast<std::uint32_t>(h);
  }
  return f;
}

// True if every field matches what make_checked_frame(f.sequence) wrote.
inline bool is_consistent(const HandFrame& f) {
  const HandFrame e = make_checked_frame(f.sequence);
  if (f.timestamp_ns != e.timestamp_ns || f.source_timestamp_us != e.source_timestamp_us ||
      f.source_frame_id != e.source_frame_id) {
    return false;
  }
  for (std::size_t h = 0; h < kin::kHands; ++h) {
    const HandSample& a = f.hands[h];
    const HandSample& b = e.hands[h];
    if (a.present != b.present || a.tracking_id != b.tracking_id ||
        a.palm_position_mm != b.palm_position_mm || a.palm_velocity_mm_s != b.palm_velocity_mm_s ||
        a.palm_normal != b.palm_normal || a.direction != b.direction ||
        a.grab_strength != b.grab_strength || a.pinch_strength != b.pinch_strength ||
        a.confidence != b.confidence || a.extended_fingers != b.extended_fingers ||
        a.acquisition != b.acquisition) {
      return false;
    }
  }
  return true;
}

}  // namespace c3::comms::test
