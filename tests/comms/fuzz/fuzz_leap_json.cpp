// libFuzzer target: the Leap v6 JSON parser and, for every frame it accepts, the validator.
// Invariants (a violation traps): the parser never reports more hands than it can hold;
// every hand the validator publishes passes the stateless field check; a frame repeated
// with the same timestamp is rejected.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "c3/comms/leap_json.hpp"
#include "c3/comms/validator.hpp"

using namespace c3::comms;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  ParsedMessage m;
  if (parse_leap_message(text, m) != ParseStatus::kOk || m.kind != MessageKind::kFrame) {
    return 0;
  }
  if (m.frame.hand_count > m.frame.hands.size()) {
    __builtin_trap();
  }
  FrameValidator v;
  HandFrame out;
  const Verdict first = v.validate(m.frame, 1'000'000, out);
  if (first.accepted) {
    if (FrameValidator::check_frame(out, v.config()) != RejectReason::kNone) {
      __builtin_trap();
    }
    HandFrame again;
    if (v.validate(m.frame, 2'000'000, again).accepted) {
      __builtin_trap();  // same source timestamp twice
    }
  }
  return 0;
}
