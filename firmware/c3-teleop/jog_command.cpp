#include "jog_command.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <string_view>

namespace c3::teleop {

namespace {

constexpr const char* kUsage =
    "usage: jog left|right joint N SPEED | jog left|right base|tool x|y|z|rx|ry|rz SPEED | "
    "jog left|right base|tool VX VY VZ WX WY WZ (N 1..6; speeds are fractions in [-1, 1])";

// A finite number in [-1, 1], the whole word.
bool fraction(const std::string& w, double& out) {
  const char* end = w.data() + w.size();
  const char* b = w.data();
  if (b != end && *b == '+') {
    ++b;  // "+1" reads as 1 (std::from_chars takes no '+')
    if (b != end && *b == '-') {
      return false;  // "+-1" is no number: from_chars alone would read it as -1
    }
  }
  const auto [p, ec] = std::from_chars(b, end, out);
  return ec == std::errc{} && p == end && std::isfinite(out) && std::abs(out) <= 1.0;
}

int axis_index(std::string_view a) {
  constexpr std::array<std::string_view, 6> kAxes{"x", "y", "z", "rx", "ry", "rz"};
  for (std::size_t i = 0; i < kAxes.size(); ++i) {
    if (a == kAxes[i]) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

}  // namespace

std::optional<rt::JogRequest> parse_jog(const std::vector<std::string>& w, std::string* error) {
  auto fail = [&]() -> std::optional<rt::JogRequest> {
    if (error != nullptr) {
      *error = kUsage;
    }
    return std::nullopt;
  };
  if (w.size() < 5 || w[0] != "jog" || (w[1] != "left" && w[1] != "right")) {
    return fail();
  }
  rt::JogRequest r;
  r.arm = w[1] == "left" ? 0 : 1;
  double speed = 0.0;
  if (w[2] == "joint") {
    const int n = w[3].size() == 1 ? w[3][0] - '0' : 0;
    if (w.size() != 5 || n < 1 || n > 6 || !fraction(w[4], speed)) {
      return fail();
    }
    r.frame = rt::JogFrame::kJoint;
    r.axis[static_cast<std::size_t>(n - 1)] = speed;
    return r;
  }
  if (w[2] != "base" && w[2] != "tool") {
    return fail();
  }
  r.frame = w[2] == "base" ? rt::JogFrame::kBase : rt::JogFrame::kTool;
  if (w.size() == 5) {
    const int i = axis_index(w[3]);
    if (i < 0 || !fraction(w[4], speed)) {
      return fail();
    }
    r.axis[static_cast<std::size_t>(i)] = speed;
    return r;
  }
  if (w.size() != 9) {
    return fail();
  }
  for (std::size_t i = 0; i < 6; ++i) {
    if (!fraction(w[3 + i], r.axis[i])) {
      return fail();
    }
  }
  return r;
}

}  // namespace c3::teleop
