// The telemetry files of a run read back (c3-teleop --analyse): telemetry.csv, its -ik.csv
// and -events.csv, as TelemetryLogger writes them (rt/telemetry.hpp), into the same rows
// the logger drained. Columns are found by name, so files with columns appended later
// still read; a column a row needs that the header lacks, a short row, or a value that does
// not parse refuses the file with its path, line and column.
//
// What the CSVs do not carry comes back as its default: RtTelemetry's exec/wake times are
// read, IkTelemetry's exec_ns too; an event's source (rt or ik) is not kept. Times are ns
// since the logger's t0 (t_s * 1e9, rounded): the RT and IK rows share that clock.
//
// The files may come from someone else (--analyse of a folder handed over, ADR 0108): each
// must be a regular file (no symlink, FIFO or device) of at most kMaxTelemetryBytes; every
// time finite and within +-kMaxTelemetryTimeS; the RT rows in order (tick increasing, t_s
// not decreasing). Anything else is refused with its line, like a value that does not parse.
//
// Host code (allocates, reads files); never on the RT path.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "c3/rt/events.hpp"
#include "c3/rt/types.hpp"

namespace c3::teleop {

inline constexpr std::size_t kMaxTelemetryBytes = std::size_t{4} << 30;  // per file
inline constexpr double kMaxTelemetryTimeS = 1e7;                        // about 115 days

struct TelemetryFiles {
  std::vector<rt::RtTelemetry> rt;
  std::vector<rt::IkTelemetry> ik;
  std::vector<rt::Event> events;
};

// Reads the three files into `out` (replacing what it held). An error names the file, the
// line and the column: "telemetry.csv:12: column left_q_cmd3: not a number: 'x'".
std::optional<std::string> read_telemetry(const std::string& rt_csv, const std::string& ik_csv,
                                          const std::string& events_csv, TelemetryFiles& out);

}  // namespace c3::teleop
