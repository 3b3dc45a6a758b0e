// The control channel's jog line (docs/operator.md, "Jog"):
//   jog ARM joint N SPEED          joint N (1..6) at SPEED, a fraction in [-1, 1] of the
//                                  jog joint speed
//   jog ARM base|tool AXIS SPEED   one Cartesian axis (x, y, z, rx, ry, rz) at SPEED, a
//                                  fraction of jog.tcp_speed_mm_s / jog.angular_speed_deg_s
//   jog ARM base|tool VX VY VZ WX WY WZ   the whole twist, each a fraction in [-1, 1]
// ARM is left or right. The client repeats the line while the operator holds the button
// (c3-ctl jog ... --hold S); the RT task stops the arm jog.timeout_ms after the last one.
//
// Host code (the control thread). Errors: nullopt with the usage in `error`.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "c3/rt/jog.hpp"

namespace c3::teleop {

std::optional<rt::JogRequest> parse_jog(const std::vector<std::string>& words, std::string* error);

}  // namespace c3::teleop
