// The simulation report (README's main job, seed Chapter 5): a recording through the whole
// controller with SimBus in deterministic simulated time (SimDriver: the live code path,
// faster than real time), then the seed's measures for each arm, for the commanded
// setpoints (what the seed measured) and for the simulated plant:
//   position error per axis, orientation error (roll/pitch/yaw), latency per frame
//   (Fig. 5.1), the joints (5.9-5.14), and the x-axis frequency response with its -3 dB
//   bandwidth from a sine sweep (5.15);
// plus an independent safety audit (violations), the supervisor's interventions and the
// input rejections. Writes report.json, report.md, report.html (the run played back in the
// operator page's view: report_html.hpp), CSVs and PNG plots into the directory.
//
// Host code, not RT.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "teleop_config.hpp"

namespace c3::teleop {

struct SimReportRequest {
  std::string recording;      // .v6.jsonl or .v6.jsonl.gz
  std::string report_dir;     // created if missing
  std::string telemetry_csv;  // optional: the RT core's telemetry CSV for this run
  std::string plot_script;    // scripts/plot_report.py; empty: no plots
};

struct SimReportResult {
  int exit_code = 0;                  // 0 ok; see main.cpp for the others
  std::string message;                // one line for the console
  std::vector<std::string> warnings;  // what the report lacks but stands without (report.html)
  std::uint64_t violations = 0;
  bool ended_in_fault = false;
};

// The report's goals, on the commanded setpoints of each driven arm (the worst axis or
// angle for position and orientation) and on the x-axis bandwidth. report.json states each
// as met or not under "goals"; the keys name these limits.
struct ReportGoals {
  double position_mean_max_mm = 2.0;      // position_mean_le_2mm
  double position_max_max_mm = 10.0;      // position_max_le_10mm
  double orientation_mean_max_deg = 2.0;  // orientation_mean_le_2deg
  double latency_mean_max_ms = 10.0;      // latency_mean_le_10ms
  double latency_max_max_ms = 25.0;       // latency_max_le_25ms
  double bandwidth_min_rad_s = 30.0;      // bandwidth_ge_30rad_s
  double catch_up_ratio_max = 1.2;        // catch_up_le_1.2x_bound (total time / total bound)
  double overshoot_max_mm = 2.0;          // overshoot_le_2mm (commanded, every frame)
};
inline constexpr ReportGoals kReportGoals{};

SimReportResult run_sim_report(const TeleopConfig& cfg, const SimReportRequest& req);

// c3-teleop --analyse DIR (issue 10 item 4): the same report of a live session recorded
// with --record DIR, from its telemetry (session_analysis.hpp): the commanded figures from
// the setpoints the controller sent, the plant figures from the drives' measured feedback
// (q_act), the independent audit on every recorded tick. Written into DIR. Exit codes as
// run_sim_report's: 3 a file missing or malformed (named, with its line), 4 the session
// ended in Fault, 5 violations, 6 nothing to evaluate.
struct AnalyseRequest {
  std::string session_dir;
  std::string plot_script;  // empty: no plots
  std::string config_file;  // the configuration `cfg` came from, named in the report
};
SimReportResult run_session_analysis(const TeleopConfig& cfg, const AnalyseRequest& req);

}  // namespace c3::teleop
