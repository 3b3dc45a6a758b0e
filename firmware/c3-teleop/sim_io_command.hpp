// The control channel's sim-io line (docs/operator.md, "Safety inputs"): sets the inputs of
// the simulated safety I/O node (--bus sim with safety_io.enabled), as a test or a trainee
// would work the real buttons:
//   sim-io NAME STATE [NAME STATE ...]
//     estop  pressed | released | a-open | b-open   (one channel only: a discrepancy)
//     enable held | released                        (the enabling switch's middle position)
//     door   open | closed
//     reset  down | up
//     node   lost | ok                              (the node goes silent, or comes back)
// The bits are those of the safety_io.*_bit keys; unwired inputs cannot be set.
//
// Host code (the control thread). Errors: nullopt with the reason in `error`.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "c3/rt/safety_io.hpp"

namespace c3::teleop {

struct SimIoChange {
  std::uint8_t inputs = 0;   // the node's new input byte
  std::optional<bool> lost;  // node lost|ok, when named
};

// `current` is the node's input byte now; words[0] is "sim-io".
std::optional<SimIoChange> parse_sim_io(const std::vector<std::string>& words,
                                        const rt::SafetyIoConfig& io, std::uint8_t current,
                                        std::string* error);

}  // namespace c3::teleop
