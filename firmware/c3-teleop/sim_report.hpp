// The simulation report (README's main job, seed Chapter 5): a recording through the whole
// controller with SimBus in deterministic simulated time (SimDriver: the live code path,
// faster than real time), then the seed's measures for each arm, for the commanded
// setpoints (what the seed measured) and for the simulated plant:
//   position error per axis, orientation error (roll/pitch/yaw), latency per frame
//   (Fig. 5.1), the joints (5.9-5.14), and the x-axis frequency response with its -3 dB
//   bandwidth from a sine sweep (5.15);
// plus an independent safety audit (violations), the supervisor's interventions and the
// input rejections. Writes report.json, report.md, CSVs and PNG plots into the directory.
//
// Host code, not RT.
#pragma once

#include <string>

#include "teleop_config.hpp"

namespace c3::teleop {

struct SimReportRequest {
  std::string recording;      // .v6.jsonl or .v6.jsonl.gz
  std::string report_dir;     // created if missing
  std::string telemetry_csv;  // optional: the RT core's telemetry CSV for this run
  std::string plot_script;    // scripts/plot_report.py; empty: no plots
};

struct SimReportResult {
  int exit_code = 0;    // 0 ok; see main.cpp for the others
  std::string message;  // one line for the console
  std::uint64_t violations = 0;
  bool ended_in_fault = false;
};

SimReportResult run_sim_report(const TeleopConfig& cfg, const SimReportRequest& req);

}  // namespace c3::teleop
