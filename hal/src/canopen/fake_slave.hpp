// Internal to the fake CANopen nodes (FakeDrive, FakeIoNode): the CiA 301 slave rules they
// share, so that each node only says what it does with a frame, not when it may.
// RT-safe: pure, noexcept.
#pragma once

#include <cstdint>

#include "c3/hal/can/can_frame.hpp"
#include "c3/hal/canopen/protocol.hpp"

namespace c3::hal::fake_slave {

// What a slave in NMT state `nmt` does with a frame of identifier `id` (CiA 301): NMT and
// the consumed heartbeat (0x1016:01, `consumer`) always; nothing else while stopped; its
// SDO requests from pre-operational on; SYNC (`sync_id`) and PDOs only when operational.
enum class Frame : std::uint8_t { kIgnore, kNmt, kConsumedHeartbeat, kSdo, kSync, kPdo };

constexpr Frame classify(std::uint32_t id, std::uint8_t node_id, std::uint32_t consumer,
                         co::NmtState nmt, std::uint32_t sync_id) noexcept {
  if (id == co::kCobNmt) {
    return Frame::kNmt;
  }
  const std::uint32_t consumer_node = (consumer >> 16U) & 0x7FU;
  if (consumer_node != 0 && id == co::kCobHeartbeat + consumer_node) {
    return Frame::kConsumedHeartbeat;
  }
  if (nmt == co::NmtState::kStopped) {
    return Frame::kIgnore;
  }
  if (id == co::kCobSdoRx + node_id) {
    return Frame::kSdo;
  }
  if (nmt != co::NmtState::kOperational) {
    return Frame::kIgnore;
  }
  return id == sync_id ? Frame::kSync : Frame::kPdo;
}

// The NMT command of frame f when it addresses this node (node 0: every node).
inline bool nmt_command(const CanFrame& f, std::uint8_t node_id, co::NmtCommand& cmd) noexcept {
  const auto m = co::decode_nmt(f);
  if (!m.ok() || (m.value().node != 0 && m.value().node != node_id)) {
    return false;
  }
  cmd = m.value().command;
  return true;
}

// Start, stop and enter pre-operational move `nmt` (true); a reset is the node's to do
// (false: nmt unchanged).
inline bool nmt_state_change(co::NmtCommand c, co::NmtState& nmt) noexcept {
  switch (c) {
    case co::NmtCommand::kStart: nmt = co::NmtState::kOperational; return true;
    case co::NmtCommand::kStop: nmt = co::NmtState::kStopped; return true;
    case co::NmtCommand::kEnterPreOperational: nmt = co::NmtState::kPreOperational; return true;
    case co::NmtCommand::kResetNode:
    case co::NmtCommand::kResetCommunication: return false;
  }
  return false;
}

// The producer heartbeat (0x1017, ms; 0: off): true when one is due at now_ns, and the next
// is scheduled one period on (or a period from now after a stall).
inline bool heartbeat_due(std::int64_t now_ns, std::uint16_t period_ms,
                          std::int64_t& next_ns) noexcept {
  if (period_ms == 0 || now_ns < next_ns) {
    return false;
  }
  const std::int64_t period_ns = static_cast<std::int64_t>(period_ms) * 1'000'000;
  next_ns += period_ns;
  if (next_ns <= now_ns) {
    next_ns = now_ns + period_ns;
  }
  return true;
}

// The consumer heartbeat (0x1016:01, node << 16 | ms): true once when the consumed node,
// once heard (last_ns >= 0), has been silent longer than its time; `tripped` latches it
// until the next heartbeat clears it.
inline bool consumer_timed_out(std::int64_t now_ns, std::uint32_t consumer, std::int64_t last_ns,
                               bool& tripped) noexcept {
  const std::uint32_t ms = consumer & 0xFFFFU;
  if (ms == 0 || last_ns < 0 || tripped ||
      now_ns - last_ns <= static_cast<std::int64_t>(ms) * 1'000'000) {
    return false;
  }
  tripped = true;
  return true;
}

}  // namespace c3::hal::fake_slave
