#include "sim_io_command.hpp"

#include <cstddef>

namespace c3::teleop {
namespace {

std::uint8_t with(std::uint8_t byte, std::int32_t bit, bool on) {
  const auto mask = static_cast<std::uint8_t>(1U << bit);
  return on ? static_cast<std::uint8_t>(byte | mask) : static_cast<std::uint8_t>(byte & ~mask);
}

// One NAME STATE pair into `c`; false with the reason.
bool apply(const std::string& name, const std::string& state, const rt::SafetyIoConfig& io,
           SimIoChange& c, std::string* error) {
  auto wired = [&](std::int32_t bit, const char* key) {
    if (bit < 0) {
      *error = name + " is not wired (" + key + " = -1)";
      return false;
    }
    return true;
  };
  auto bad_state = [&](const char* states) {
    *error = name + " takes " + states + ", not '" + state + "'";
    return false;
  };
  if (name == "estop") {
    // Normally closed: a pressed button opens both channels.
    const bool a_closed = state == "released" || state == "b-open";
    const bool b_closed = state == "released" || state == "a-open";
    if (state != "pressed" && state != "released" && state != "a-open" && state != "b-open") {
      return bad_state("pressed, released, a-open or b-open");
    }
    c.inputs = with(with(c.inputs, io.estop_a_bit, a_closed), io.estop_b_bit, b_closed);
    return true;
  }
  if (name == "enable") {
    if (state != "held" && state != "released") {
      return bad_state("held or released");
    }
    if (!wired(io.enable_bit, "safety_io.enable_bit")) {
      return false;
    }
    c.inputs = with(c.inputs, io.enable_bit, state == "held");
    return true;
  }
  if (name == "door") {
    if (state != "open" && state != "closed") {
      return bad_state("open or closed");
    }
    if (!wired(io.door_bit, "safety_io.door_bit")) {
      return false;
    }
    c.inputs = with(c.inputs, io.door_bit, state == "closed");
    return true;
  }
  if (name == "reset") {
    if (state != "down" && state != "up") {
      return bad_state("down or up");
    }
    if (!wired(io.reset_bit, "safety_io.reset_bit")) {
      return false;
    }
    c.inputs = with(c.inputs, io.reset_bit, state == "down");
    return true;
  }
  if (name == "node") {
    if (state != "lost" && state != "ok") {
      return bad_state("lost or ok");
    }
    c.lost = state == "lost";
    return true;
  }
  *error = "unknown input '" + name + "' (estop, enable, door, reset, node)";
  return false;
}

}  // namespace

std::optional<SimIoChange> parse_sim_io(const std::vector<std::string>& words,
                                        const rt::SafetyIoConfig& io, std::uint8_t current,
                                        std::string* error) {
  if (words.size() < 3 || words.size() % 2 == 0) {
    *error =
        "usage: sim-io NAME STATE [NAME STATE ...] (estop pressed|released|a-open|b-open, "
        "enable held|released, door open|closed, reset down|up, node lost|ok)";
    return std::nullopt;
  }
  SimIoChange c;
  c.inputs = current;
  for (std::size_t i = 1; i + 1 < words.size(); i += 2) {
    if (!apply(words[i], words[i + 1], io, c, error)) {
      return std::nullopt;
    }
  }
  return c;
}

}  // namespace c3::teleop
