#include "gripper_report.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "c3/kin/robot.hpp"

namespace c3::teleop {
namespace {

using nlohmann::json;

constexpr const char* kArm[] = {"left", "right"};

double seconds(std::int64_t ns) {
  return static_cast<double>(ns) * 1e-9;
}

// The time the command of `arm` was closed, from consecutive rows (any decimation).
double closed_time_s(const std::vector<rt::RtTelemetry>& rows, std::size_t arm) {
  double s = 0.0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (rows[i - 1].grip_closed[arm]) {
      s += seconds(rows[i].t_ns - rows[i - 1].t_ns);
    }
  }
  return s;
}

// After each change of the command, the time until the sensed jaws reached its end (1 for
// closed, 0 for open), if they did before the next change.
json jaws_json(const std::vector<rt::RtTelemetry>& rows, std::size_t arm) {
  const bool sensed = std::any_of(rows.begin(), rows.end(), [arm](const rt::RtTelemetry& r) {
    return r.grip_measured[arm] >= 0.0F;
  });
  if (!sensed) {
    return {{"sensed", false}};
  }
  std::vector<double> took;
  bool waiting = false;
  std::int64_t since = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const rt::RtTelemetry& r = rows[i];
    if (r.grip_closed[arm] != rows[i - 1].grip_closed[arm]) {
      waiting = true;
      since = r.t_ns;
    }
    const float end = r.grip_closed[arm] ? 1.0F : 0.0F;
    if (waiting && r.grip_measured[arm] == end) {
      took.push_back(seconds(r.t_ns - since));
      waiting = false;
    }
  }
  json j = {{"sensed", true}, {"arrived", took.size()}};
  if (!took.empty()) {
    double sum = 0.0;
    for (double t : took) {
      sum += t;
    }
    j["mean_s"] = sum / static_cast<double>(took.size());
    j["max_s"] = *std::max_element(took.begin(), took.end());
  }
  return j;
}

json arm_json(const std::vector<rt::RtTelemetry>& rows, const std::vector<rt::Event>& events,
              std::size_t arm) {
  std::uint64_t closes = 0;
  std::uint64_t opens = 0;
  std::uint64_t by_hand = 0;
  std::uint64_t by_command = 0;
  std::vector<std::int64_t> at;
  for (const rt::Event& e : events) {
    if (e.kind != rt::EventKind::kGrip || e.arm != arm) {
      continue;
    }
    ++(e.value != 0.0 ? closes : opens);
    ++(static_cast<rt::GripSource>(static_cast<int>(e.limit)) == rt::GripSource::kHand
           ? by_hand
           : by_command);
    at.push_back(e.t_ns);
  }
  json j = {{"closes", closes},
            {"opens", opens},
            {"by_hand", by_hand},
            {"by_command", by_command},
            {"closed_s", closed_time_s(rows, arm)},
            {"min_change_interval_s", nullptr},
            {"jaws", jaws_json(rows, arm)}};
  for (std::size_t i = 1; i < at.size(); ++i) {
    const double dt = seconds(at[i] - at[i - 1]);
    if (j["min_change_interval_s"].is_null() || dt < j["min_change_interval_s"].get<double>()) {
      j["min_change_interval_s"] = dt;
    }
  }
  return j;
}

std::string ms(const json& v) {
  if (!v.is_number()) {
    return "-";
  }
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(0);
  o << v.get<double>() * 1e3 << " ms";
  return o.str();
}

}  // namespace

json grippers_json(bool enabled, const std::vector<rt::RtTelemetry>& rows,
                   const std::vector<rt::Event>& events) {
  json j = {{"enabled", enabled}};
  if (!enabled) {
    return j;
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    j[kArm[a]] = arm_json(rows, events, a);
  }
  return j;
}

void md_grippers(const json& g, std::ostringstream& md) {
  if (!g.value("enabled", false)) {
    return;
  }
  md << "\n## Grippers\n\n"
     << "| arm | closes | opens | by hand | by command | closed | shortest between changes | "
        "jaws arrive (mean / max) |\n"
     << "|---|---|---|---|---|---|---|---|\n";
  for (const char* arm : kArm) {
    const json& a = g[arm];
    const json& jaws = a["jaws"];
    const std::string arrive =
        jaws.value("sensed", false)
            ? (jaws.contains("mean_s") ? ms(jaws["mean_s"]) + " / " + ms(jaws["max_s"]) : "-")
            : "not sensed";
    md << "| " << arm << " | " << a["closes"].get<std::uint64_t>() << " | "
       << a["opens"].get<std::uint64_t>() << " | " << a["by_hand"].get<std::uint64_t>() << " | "
       << a["by_command"].get<std::uint64_t>() << " | " << ms(a["closed_s"]) << " | "
       << ms(a["min_change_interval_s"]) << " | " << arrive << " |\n";
  }
}

}  // namespace c3::teleop
