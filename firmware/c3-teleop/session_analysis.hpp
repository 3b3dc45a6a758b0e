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

// The limits on what --analyse reads (ADR 0108): a session folder may come from someone
// else, so every file is a regular file (no symlink, FIFO or device) of bounded size.
inline constexpr std::size_t kMaxSessionJsonBytes = 16U << 20;
inline constexpr std::size_t kMaxConfigBytes = 4U << 20;
// The grid (on_tick_grid) holds at most this many periods per recorded RT row, plus
// kGridSlack: more means the time jumps (or the configuration's period is not the
// session's), and the grid would take memory out of proportion to the rows.
inline constexpr std::int64_t kGridPeriodsPerRow = 4;
inline constexpr std::int64_t kGridSlack = 100'000;

// DIR/config.toml, the configuration the session ran with; nullopt with *error set when it
// is missing or not a regular file: an analysis with the defaults in place of the session's
// limits would report violations the session never had, so there is no fallback (give
// --config FILE). A DIR without a regular session.json is that error first.
std::optional<std::string> session_config_file(const std::string& dir, std::string* error);

struct RecordedSession {
  nlohmann::json session;         // session.json
  TelemetryFiles tel;             // as recorded (rt: every row the logger wrote)
  bool finished = false;          // the session ended cleanly: its counters are in session.json
  rt::ControllerStatus status{};  // the counters the report uses
  std::array<rt::PlanLimitCounts, kin::kArms> plan{};  // the interpolator's plan limits
  // What session.json says the session was (checked: each of the right type).
  std::string bus;
  std::string input;  // the input's spec
  std::int64_t started_unix_s = 0;
  std::string frames_file;  // the frames file's path, inside DIR
};

// session.json and the three telemetry files of DIR. Every field session.json has must be of
// the type --record writes, and its file names plain names inside DIR; every file a regular
// file (telemetry_reader.hpp). An error names the file and the field (or line and column):
// "DIR/session.json: field plan_limits.left: an object is expected, not number (3)".
std::optional<std::string> load_session(const std::string& dir, RecordedSession& out);

// Holes in a run's RT rows.
struct GridHoles {
  std::uint64_t ticks_lost = 0;        // rows missing by tick number (logger ring full)
  std::uint64_t releases_skipped = 0;  // periods without a row between consecutive ticks
};

// Whether the rows fit on a grid of `period_ns` (rows in time order, as the reader makes
// sure): at most kGridPeriodsPerRow periods per row plus kGridSlack. The error says why not.
std::optional<std::string> check_tick_grid(const std::vector<rt::RtTelemetry>& rows,
                                           std::int64_t period_ns);

// The rows on the period grid from the first row's time: row i at t0 + i * period_ns, each
// hole filled with the row before it. `holes` says how much was filled. Rows that fail
// check_tick_grid give an empty grid (never an allocation out of proportion to the rows).
std::vector<rt::RtTelemetry> on_tick_grid(const std::vector<rt::RtTelemetry>& rows,
                                          std::int64_t period_ns, GridHoles& holes);

}  // namespace c3::teleop
