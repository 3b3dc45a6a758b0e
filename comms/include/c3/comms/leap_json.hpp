// Parser for the Leap Motion service's WebSocket JSON messages (protocol v6, the subset
// docs/inputs.md lists), shared by the live client, the replay of .v6.jsonl recordings and
// c3-leap-replay. Built on nlohmann-json.
//
// A frame becomes a FrameCandidate: per hand id, palmPosition, palmVelocity, palmNormal,
// direction (required), type (optional: protocols v1 to v5 have none, HandType::kUntyped),
// grabStrength, pinchStrength, confidence (optional: 0, 0, 1 when absent), and the count of
// extended fingers from the optional pointables.
// Every other field (interactionBox, stabilizedPalmPosition, r/s/t, sphere*, gestures...)
// is optional and ignored. Values are not range-checked here: the FrameValidator does that.
//
// Host only (target c3_comms_io): allocates, may use exceptions inside; every function
// here returns a status and never lets an exception out.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "c3/comms/candidate.hpp"
#include "c3/comms/sizes.hpp"

namespace c3::comms {

enum class [[nodiscard]] ParseStatus : std::uint8_t{
    kOk = 0,
    kTooLarge,      // longer than the size limit
    kNotJson,       // not valid JSON
    kNotObject,     // valid JSON but not an object
    kMissingField,  // a required field is absent
    kWrongType,     // a field has the wrong JSON type or array length
    kOutOfRange,    // an integer does not fit (ids, timestamps)
    kTooManyHands,  // more hands than comms::kMaxCandidateHands
    kCount};
inline constexpr std::size_t kParseStatusCount = static_cast<std::size_t>(ParseStatus::kCount);

const char* to_string(ParseStatus s) noexcept;

enum class MessageKind : std::uint8_t {
  kFrame,    // a tracking frame (frame is filled)
  kVersion,  // the service's first message: {"serviceVersion": "...", "version": 6}
  kEvent,    // {"event": {...}} (device events); ignored by the sources
  kOther,    // any other object (ignored)
};

struct ParsedMessage {
  MessageKind kind = MessageKind::kOther;
  FrameCandidate frame{};       // kFrame
  std::int64_t version = 0;     // kVersion
  std::string service_version;  // kVersion (may be empty: older services omit it)
};

inline constexpr std::size_t kDefaultMaxMessageBytes = 1U << 20;

// Parses one message (one line of a recording, or one WebSocket text message).
ParseStatus parse_leap_message(std::string_view text, ParsedMessage& out,
                               std::size_t max_bytes = kDefaultMaxMessageBytes) noexcept;

// Per-reason parse error counts.
using ParseCounters = std::array<std::uint64_t, kParseStatusCount>;

}  // namespace c3::comms
