// A recorded live session read back for its report (c3-teleop --analyse DIR; the files
// session_record.hpp writes): session.json, the telemetry CSVs (telemetry_reader.hpp) and
// the RT rows put on the tick grid the report's figures expect.
//
// The live RT rows carry each tick's planned release time. Rows the logger lost (its ring
// was full) show as a jump in the tick number; releases the executive skipped (a slip) as
// a jump in time with consecutive ticks. The grid holds the previous row over both holes,
// so that the figures stay aligned with the frames' times; both are counted and reported.
//
// Host code (allocates, reads files). Units: ns, s.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "c3/rt/controller.hpp"

#include "telemetry_reader.hpp"

namespace c3::teleop {

// DIR/config.toml when DIR has one, else "" (the defaults).
std::string session_config_file(const std::string& dir);

struct RecordedSession {
  nlohmann::json session;         // session.json
  TelemetryFiles tel;             // as recorded (rt: every row the logger wrote)
  bool finished = false;          // the session ended cleanly: its counters are in session.json
  rt::ControllerStatus status{};  // the counters the report uses
  std::array<rt::PlanLimitCounts, kin::kArms> plan{};  // the interpolator's plan limits
};

// session.json and the three telemetry files of DIR. An error names the file (and line).
std::optional<std::string> load_session(const std::string& dir, RecordedSession& out);

// Holes in a run's RT rows.
struct GridHoles {
  std::uint64_t ticks_lost = 0;        // rows missing by tick number (logger ring full)
  std::uint64_t releases_skipped = 0;  // periods without a row between consecutive ticks
};

// The rows on the period grid from the first row's time: row i at t0 + i * period_ns, each
// hole filled with the row before it. `holes` says how much was filled.
std::vector<rt::RtTelemetry> on_tick_grid(const std::vector<rt::RtTelemetry>& rows,
                                          std::int64_t period_ns, GridHoles& holes);

}  // namespace c3::teleop
