#include "sim_io_command.hpp"

#include <array>
#include <cstddef>

namespace c3::teleop {
namespace {

std::uint8_t with(std::uint8_t byte, std::int32_t bit, bool on) {
  const auto mask = static_cast<std::uint8_t>(1U << bit);
  return on ? static_cast<std::uint8_t>(byte | mask) : static_cast<std::uint8_t>(byte & ~mask);
}

// A one-bit input: its name, its key, and the states that read 1 and 0.
struct Contact {
  const char* name;
  std::int32_t rt::SafetyIoConfig::*bit;
  const char* key;
  const char* one;
  const char* zero;
};
constexpr std::array<Contact, 3> kContacts{{
    {"enable", &rt::SafetyIoConfig::enable_bit, "safety_io.enable_bit", "held", "released"},
    {"door", &rt::SafetyIoConfig::door_bit, "safety_io.door_bit", "closed", "open"},
    {"reset", &rt::SafetyIoConfig::reset_bit, "safety_io.reset_bit", "down", "up"},
}};

// The e-stop: normally closed, so a pressed button opens both channels.
bool apply_estop(const std::string& state, const rt::SafetyIoConfig& io, SimIoChange& c,
                 std::string* error) {
  if (state != "pressed" && state != "released" && state != "a-open" && state != "b-open") {
    *error = "estop takes pressed, released, a-open or b-open, not '" + state + "'";
    return false;
  }
  const bool a_closed = state == "released" || state == "b-open";
  const bool b_closed = state == "released" || state == "a-open";
  c.inputs = with(with(c.inputs, io.estop_a_bit, a_closed), io.estop_b_bit, b_closed);
  return true;
}

// One NAME STATE pair into `c`; false with the reason.
bool apply(const std::string& name, const std::string& state, const rt::SafetyIoConfig& io,
           SimIoChange& c, std::string* error) {
  if (name == "estop") {
    return apply_estop(state, io, c, error);
  }
  if (name == "node") {
    if (state != "lost" && state != "ok") {
      *error = "node takes lost or ok, not '" + state + "'";
      return false;
    }
    c.lost = state == "lost";
    return true;
  }
  for (const Contact& k : kContacts) {
    if (name != k.name) {
      continue;
    }
    if (state != k.one && state != k.zero) {
      *error = name + " takes " + k.one + " or " + k.zero + ", not '" + state + "'";
      return false;
    }
    const std::int32_t bit = io.*k.bit;
    if (bit < 0) {
      *error = name + " is not wired (" + k.key + " = -1)";
      return false;
    }
    c.inputs = with(c.inputs, bit, state == k.one);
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
