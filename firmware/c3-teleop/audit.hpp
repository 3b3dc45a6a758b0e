// SafetyAudit: an independent check of the commanded setpoints of a run, for the report's
// `violations`. It does not reuse the supervisor's code: its own joint-limit arithmetic,
// its own point-in-polygon test, kin's FK (the supervisor has its own link FK, ADR 0043)
// and its own segment-segment distance. A violation is a setpoint the supervisor should
// never have let out: outside Epson's joint ranges, faster or more accelerated than the
// caps, inside a forbidden zone, closer to the other arm than the minimum distance, a link
// point outside the cell box, or a tool tip faster than the TCP cap (a hard limit since
// ADR 0060, checked here from consecutive setpoints with kin's FK). A measured value
// (q_act, the gripper's measured position) that is not finite is a violation too
// (measured_not_finite), on every row: a report must not read as clean when it could not see the
// plant (ADR 0108).
//
// Host code (report generation), not RT.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <utility>

#include "c3/rt/controller.hpp"
#include "c3/rt/types.hpp"

namespace c3::teleop {

class SafetyAudit {
 public:
  explicit SafetyAudit(const rt::ControllerConfig& cfg);

  // Feed every RT telemetry row in order (one per tick).
  void add(const rt::RtTelemetry& row);
  // A hole in the rows (ticks missing): the next row has no predecessor to take speed and
  // acceleration from.
  void restart() { have1_ = have2_ = have_tip_ = false; }

  // Violations by kind ("joint_range", "joint_velocity", "joint_acceleration", "zone",
  // "arm_distance", "cell_box", "tcp_speed", "measured_not_finite"); every kind is present,
  // zero when clean.
  [[nodiscard]] const std::map<std::string, std::uint64_t>& violations() const { return v_; }
  [[nodiscard]] std::uint64_t total() const;
  [[nodiscard]] std::uint64_t ticks_checked() const { return checked_; }
  [[nodiscard]] double min_distance_m() const { return min_distance_; }
  // First violation, for the report ("" if none).
  [[nodiscard]] const std::string& first() const { return first_; }

 private:
  void flag(const char* kind, const rt::RtTelemetry& row, std::size_t arm, int joint);
  void check_measured(const rt::RtTelemetry& row);

  rt::ControllerConfig cfg_;
  double dt_;
  std::array<double, 6> vcap_{};
  std::array<double, 6> acap_{};
  std::map<std::string, std::uint64_t> v_;
  std::uint64_t checked_ = 0;
  double min_distance_ = 1e9;
  std::string first_;
  bool have1_ = false;
  bool have2_ = false;
  rt::RtTelemetry prev1_{};
  rt::RtTelemetry prev2_{};
  std::array<std::array<double, 3>, 2> prev_tip_{};
  bool have_tip_ = false;
};

// Closest points of segments [p0, p1] and [q0, q1] (Ericson, Real-Time Collision Detection,
// 5.1.9), the audit's own: it shares no code with the supervisor. The operator page's
// closest pair uses it too. Units: those of the points.
using SegmentPoint = std::array<double, 3>;
std::pair<SegmentPoint, SegmentPoint> segment_closest_points(const SegmentPoint& p0,
                                                             const SegmentPoint& p1,
                                                             const SegmentPoint& q0,
                                                             const SegmentPoint& q1);

}  // namespace c3::teleop
