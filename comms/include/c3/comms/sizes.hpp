// Hand-input sizes.
//
// Units: counts unless the name says otherwise. RT safety: constants only; safe anywhere.
#pragma once

#include <cstddef>
#include <cstdint>

namespace c3::comms {

// --- Hand input ----------------------------------------------------------------------
// Hands one tracker frame may carry into validation (more is a malformed frame); two of
// them can be used (left, right), the rest exist so that "two hands of one type" is seen.
inline constexpr std::size_t kMaxCandidateHands = 4;

}  // namespace c3::comms
