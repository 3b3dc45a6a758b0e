// What the operator page draws (issue 12): the cell's model, once, and the scene at every
// status push. Both come from the kin model the supervisor checks with, so the page shows
// the capsules the supervisor keeps apart, not a picture of its own.
//
//   scene_model(cfg)   the arms' mounts, capsule radii, safe boxes and the cell box (world,
//                      m), the forbidden zones (deg), joint ranges and speed caps.
//   SceneTracker       a LoggerTap (chained before any other, e.g. DDS): keeps the newest
//                      RT row, the newest IK row and each arm's pipeline latency, and makes
//                      the scene JSON from them on the UI server's thread.
//
// The JSON: docs/operator.md, "The page's data". Units: m, deg, deg/s, mm, ms (in the keys).
// Host code (allocates); the tap runs on the logger's thread, scene() on the UI thread,
// under one mutex that the RT task never sees. Errors: none (no data: nulls).
#pragma once

#include <array>
#include <cstdint>
#include <mutex>
#include <nlohmann/json.hpp>

#include "c3/kin/cell.hpp"
#include "c3/rt/supervisor.hpp"
#include "c3/rt/telemetry.hpp"

#include "teleop_config.hpp"

namespace c3::teleop {

// The static part: {"arms": {"left": {...}, "right": {...}}, "cell_box_world", ...}.
nlohmann::json scene_model(const TeleopConfig& cfg);

class SceneTracker {
 public:
  explicit SceneTracker(const TeleopConfig& cfg);

  // The tap to give the logger; the records go on to `next` (may be empty) afterwards.
  rt::LoggerTap tap(const rt::LoggerTap& next) noexcept;

  // {"t_s", "arms": {"left": {...}, "right": {...}}, "closest"}.
  [[nodiscard]] nlohmann::json scene() const;

 private:
  static void on_rt(void* ctx, const rt::RtTelemetry& row);
  static void on_ik(void* ctx, const rt::IkTelemetry& row);
  static void on_event(void* ctx, const rt::Event& e, bool from_ik);

  // The IK rows whose targets the RT task may still take: matched by target_seq to time
  // the pipeline (frame time -> taken + its segment).
  static constexpr std::size_t kIkHistory = 64;

  kin::CellModel cell_;      // the IK's: targets and the TCP
  rt::SafetyConfig safety_;  // the supervisor's: mounts, link points, capsule radii
  double period_s_ = 0.0;
  rt::LoggerTap next_{};

  mutable std::mutex m_;
  bool have_rt_ = false;
  rt::RtTelemetry rt_{};
  bool have_ik_ = false;
  rt::IkTelemetry ik_{};
  std::array<rt::IkTelemetry, kIkHistory> history_{};
  std::size_t history_next_ = 0;
  std::array<double, kin::kArms> latency_ms_{-1.0, -1.0};  // < 0: none yet
  // The targets the RT task took in Teleop lately, and when: the IK rows of a batch come
  // after its RT rows, so a take waits here for its row.
  struct Take {
    std::uint64_t seq = 0;
    std::int64_t t_ns = 0;
  };
  static constexpr std::size_t kTakes = 16;
  std::array<Take, kTakes> takes_{};
  std::size_t takes_next_ = 0;
  // Sets the arms' latency when `t` took `k`'s target (under m_).
  void time_pipeline(const rt::IkTelemetry& k, const Take& t) noexcept;
};

}  // namespace c3::teleop
