// report.html (issue 12 item 4): the report's run played back in the operator page's own 3D
// view and charts (ui/scene.js, ui/charts.js, unchanged) with a timeline to scrub, beside
// the report's plots and its main figures. One self-contained file: the page's style and
// scripts, three.js (ui.three_js_file) and the data inline, the plots by relative name (the
// PNGs next to it), so it opens from the disk (file://) with no server.
//
//   report_frames(cfg, rt, ik)   the scene at every 1/ui.rate_hz of the run's time, made by
//                                the live page's SceneTracker from the recorded rows.
//   write_report_html(...)       DIR/report.html from the model, those frames, report.json
//                                and the plots.
//
// The data (in <script type="application/json" id="c3-report">; the page's contract is
// docs/operator.md, "The page's data"): {"model": M, "frames": [{"scene": S, "state": name,
// "t_s": s}, ...], "title": text}. Numbers are rounded to 1e-4 of their unit (0.1 mm in
// positions, 1e-4 deg and s): what the page draws, at a third of the file's size.
//
// Host code (allocates, writes a file), never on the RT path.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "c3/rt/types.hpp"

#include "teleop_config.hpp"

namespace c3::teleop {

// The frames of a run from its rows (each kind in its own time order), fed to a
// SceneTracker in the order the run made them: an IK row before the RT rows at or after its
// frame's time (a frame goes through the IK before the tick that takes its target). The
// logger hands them over a drain at a time, every RT row before every IK row, and a tap fed
// so would pair each tick with targets up to a drain old and miss most pipeline latencies.
nlohmann::json report_frames(const TeleopConfig& cfg, const std::vector<rt::RtTelemetry>& rt,
                             const std::vector<rt::IkTelemetry>& ik);

struct ReportHtml {
  std::string dir;                 // the report's directory: DIR/report.html
  nlohmann::json report;           // report.json's content (the summary table)
  nlohmann::json frames;           // report_frames()
  std::vector<std::string> plots;  // the PNGs written into DIR, by name
};

// Writes DIR/report.html. `warnings` gets what the page lacks but runs without (three.js not
// readable: no 3D view). Returns the error if the file cannot be written.
std::optional<std::string> write_report_html(const TeleopConfig& cfg, const ReportHtml& in,
                                             std::vector<std::string>& warnings);

}  // namespace c3::teleop
