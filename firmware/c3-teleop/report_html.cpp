#include "report_html.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <initializer_list>
#include <string_view>

#include "c3/app/safe_file.hpp"
#include "c3/rt/telemetry.hpp"

#include "ui_assets.hpp"
#include "ui_scene.hpp"
#include "ui_server.hpp"

namespace c3::teleop {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kRound = 1e4;  // numbers kept to 1e-4 of their unit (0.1 mm in metres)

// Every floating-point number in j to 1e-4 of its unit: nlohmann writes the shortest text
// that reads back the same, so 0.1235 takes 6 characters where the full double takes 19.
void round_numbers(json& j) {
  if (j.is_number_float()) {
    j = std::round(j.get<double>() * kRound) / kRound + 0.0;  // + 0.0: no "-0.0"
  } else if (j.is_structured()) {
    for (json& x : j) {
      round_numbers(x);
    }
  }
}

std::string_view asset(std::string_view name) {
  for (const auto& [file, text] : kUiAssets) {
    if (file == name) {
      return text;
    }
  }
  return {};
}

std::string html_escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

// A script's text inline: "</script" (any case) would end the element early. In JS it can
// only stand in a string, a regular expression, a template or a comment, where "<\/" means
// the same.
std::string script_element(std::string_view text) {
  std::string out = "<script>\n";
  out.reserve(text.size() + 32);
  for (std::size_t i = 0; i < text.size(); ++i) {
    out += text[i];
    if (text[i] == '<' && i + 7 < text.size() && text[i + 1] == '/') {
      std::string word(text.substr(i + 2, 6));
      std::transform(word.begin(), word.end(), word.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (word == "script") {
        out += '\\';
      }
    }
  }
  out += "\n</script>\n";
  return out;
}

// The data element's text: '<' appears in JSON only inside strings, where \u003c is the same
// character and neither "</script" nor "<!--" can end or change the element.
std::string json_for_html(const json& j) {
  const std::string s = j.dump();
  std::string out;
  out.reserve(s.size() + 64);
  for (const char c : s) {
    if (c == '<') {
      out += "\\u003c";
    } else {
      out += c;
    }
  }
  return out;
}

std::string num(const json& v, int digits = 2) {
  if (!v.is_number()) {
    return "—";
  }
  char b[64];
  std::snprintf(b, sizeof(b), "%.*f", digits, v.get<double>());
  return b;
}

// The worst axis (or angle) of an error block's statistic, as report.md states it.
json worst(const json& block, const char* key, const char* stat) {
  if (!block.contains(key)) {
    return nullptr;
  }
  double w = 0.0;
  for (const json& axis : block[key]) {
    w = std::max(w, axis.value(stat, 0.0));
  }
  return w;
}

std::string row(std::string_view k, std::initializer_list<std::string> cells) {
  std::string r = "<tr><td>" + html_escape(k) + "</td>";
  for (const std::string& c : cells) {
    r += "<td>" + html_escape(c) + "</td>";
  }
  return r + "</tr>\n";
}

// The goals met, and the names of those that are not (nested per arm as in report.json).
std::string goals_text(const json& goals) {
  int met = 0;
  int all = 0;
  std::string missed;
  for (auto it = goals.begin(); it != goals.end(); ++it) {
    const bool arm = it.value().is_object();
    const json flat = arm ? it.value() : json{{it.key(), it.value()}};
    for (auto g = flat.begin(); g != flat.end(); ++g) {
      ++all;
      if (g.value() == true) {
        ++met;
      } else {
        missed += (missed.empty() ? "" : ", ") + (arm ? it.key() + " " : "") + g.key();
      }
    }
  }
  return std::to_string(met) + " of " + std::to_string(all) + " met" +
         (missed.empty() ? "" : "; not met: " + missed);
}

std::string run_table(const json& r) {
  std::uint64_t violations = 0;
  for (const json& v : r.value("violations", json::object())) {
    violations += v.is_number_unsigned() ? v.get<std::uint64_t>() : 0;
  }
  const bool live = r.contains("session");
  const json& audit = r.value("audit", json::object());
  std::string t = "<table class=\"c3-summary\">\n";
  t += row("source", {r.value("source", std::string("?"))});
  t += row(live ? "session" : "recording",
           {live ? r["session"].value("dir", std::string()) : r.value("recording", std::string())});
  t += row("mapping mode", {r.value("mode", std::string("?"))});
  t += row("hand frames", {std::to_string(r.value("frames", std::uint64_t{0})) + " over " +
                           num(r.value("duration_s", json())) + " s"});
  t += row("RT ticks",
           {std::to_string(r.value(live ? "ticks" : "simulated_ticks", std::uint64_t{0})) + " of " +
            std::to_string(r.value("rt_period_us", std::int64_t{0})) + " us"});
  t += row("final state", {r.value("final_state", std::string("?"))});
  t += row("safety violations (independent audit)", {std::to_string(violations)});
  t += row("closest approach between the arms [mm]",
           {num(audit.contains("min_arm_distance_m")
                    ? json(audit["min_arm_distance_m"].get<double>() * 1e3)
                    : json(),
                1)});
  if (r.contains("bandwidth_rad_s")) {
    t += row("x-axis bandwidth, commanded [rad/s]", {num(r["bandwidth_rad_s"], 1)});
  }
  t += row("goals (commanded setpoints)", {goals_text(r.value("goals", json::object()))});
  return t + "</table>\n";
}

// One arm's column: "—" where the arm was not driven.
std::array<std::string, 7> arm_cells(const json& arm) {
  const json& c = arm.value("commanded", json::object());
  const json& p = arm.value("plant", json::object());
  const json& lat = c.value("latency_ms", json::object());
  const auto pair = [](const json& a, const json& b) { return num(a) + " / " + num(b); };
  return {arm.value("driven_by", std::string("?")),
          std::to_string(arm.value("frames_evaluated", std::uint64_t{0})),
          pair(worst(c, "position_error_mm", "mean"), worst(c, "position_error_mm", "max")),
          num(worst(c, "orientation_error_deg", "mean")),
          num(lat.value("mean", json())) + " / " + num(lat.value("p95", json())) + " / " +
              num(lat.value("max", json())),
          pair(worst(p, "position_error_mm", "mean"), worst(p, "position_error_mm", "max")),
          num(p.value("latency_ms", json::object()).value("mean", json()))};
}

std::string arms_table(const json& r) {
  static constexpr const char* kRows[7] = {"driven by",
                                           "frames evaluated",
                                           "commanded position error mean / max [mm] (worst axis)",
                                           "commanded orientation error mean [deg] (worst angle)",
                                           "commanded latency mean / p95 / max [ms]",
                                           "plant position error mean / max [mm] (worst axis)",
                                           "plant latency mean [ms]"};
  const std::array<std::string, 7> left = arm_cells(r.value("left", json::object()));
  const std::array<std::string, 7> right = arm_cells(r.value("right", json::object()));
  std::string t =
      "<table class=\"c3-summary\">\n<tr><th></th><th>left arm</th><th>right arm</th></tr>\n";
  for (std::size_t i = 0; i < left.size(); ++i) {
    t += row(kRows[i], {left[i], right[i]});
  }
  return t + "</table>\n";
}

std::string plots_html(const std::vector<std::string>& plots) {
  if (plots.empty()) {
    return "<p>No plots in this report (--no-plots, or scripts/plot_report.py could not run: "
           "report.json says why under plot_error).</p>\n";
  }
  std::string s;
  for (const std::string& p : plots) {
    const std::string name = html_escape(p);
    s += "<figure><img src=\"" + name + "\" alt=\"" + name + "\" loading=\"lazy\"><figcaption>" +
         name + "</figcaption></figure>\n";
  }
  return s;
}

// The page's own style beside the operator page's: the timeline bar, the tables, the plots.
constexpr std::string_view kReportCss = R"(
#player { position: sticky; top: 0; z-index: 5; display: flex; align-items: center; gap: 12px;
          padding: 8px 16px; background: #e8ebef; border-bottom: 1px solid #cfd4da; }
#timeline { flex: 1; }
#t { font: 13px monospace; min-width: 15em; }
.c3-summary { max-width: 1000px; margin-bottom: 14px; }
.c3-summary th { text-align: left; padding: 2px 4px; }
.report-warning { color: #c62828; font-weight: 600; }
#plots figure { margin: 8px 0 16px; } #plots img { max-width: 100%; display: block; }
#plots figcaption { font-size: 12px; color: #666; }
)";

std::string head(const std::string& title) {
  return "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
         html_escape(title) + "</title>\n<link rel=\"icon\" href=\"data:,\">\n<style>\n" +
         std::string(asset("style.css")) + std::string(kReportCss) + "</style>\n</head>\n";
}

// The skeleton: the ids scene.js (#scene, #scene-note) and charts.js (#zones, #charts)
// draw into, and player.js's timeline (#timeline, #play, #speed, #t, #state).
std::string body(const std::string& title, const ReportHtml& in, double rate_hz,
                 const std::vector<std::string>& warnings) {
  std::string warn;
  for (const std::string& w : warnings) {
    warn += "<p class=\"report-warning\">" + html_escape(w) + "</p>\n";
  }
  return "<body>\n<header><h1>" + html_escape(title) +
         "</h1><span id=\"state\">?</span><span id=\"t\"></span><span id=\"link\">" +
         std::to_string(in.frames.size()) + " frames at " + num(rate_hz, 0) +
         " Hz (ui.rate_hz)</span></header>\n"
         "<div id=\"player\"><button id=\"play\" type=\"button\">play</button>"
         "<select id=\"speed\" title=\"playback speed\"><option value=\"0.25\">0.25x</option>"
         "<option value=\"0.5\">0.5x</option><option value=\"1\" selected>1x</option>"
         "<option value=\"2\">2x</option><option value=\"4\">4x</option></select>"
         "<input type=\"range\" id=\"timeline\" min=\"0\" max=\"0\" value=\"0\" step=\"1\" "
         "aria-label=\"time\"></div>\n<main>\n"
         "<section id=\"view\" class=\"wide\"><h2>cell (commanded solid, measured ghost)</h2>" +
         warn +
         "<div id=\"scene\"></div><div id=\"scene-note\"></div></section>\n"
         "<section id=\"zones\" class=\"wide\"><h2>forbidden zones: (q1, q2) and (q2, q3), each "
         "arm with its trail</h2></section>\n"
         "<section id=\"charts\" class=\"wide\"><h2>tracking and joint speeds, up to the time "
         "shown</h2></section>\n"
         "<section id=\"summary\" class=\"wide\"><h2>main figures (report.json; report.md has "
         "them all)</h2>\n" +
         run_table(in.report) + arms_table(in.report) +
         "</section>\n<section id=\"plots\" class=\"wide\"><h2>plots</h2>\n" +
         plots_html(in.plots) + "</section>\n</main>\n";
}

}  // namespace

json report_frames(const TeleopConfig& cfg, const std::vector<rt::RtTelemetry>& rt,
                   const std::vector<rt::IkTelemetry>& ik) {
  json frames = json::array();
  if (rt.empty()) {
    return frames;
  }
  SceneTracker tracker(cfg);
  const rt::LoggerTap tap = tracker.tap({});
  const double step_ns = 1e9 / cfg.ui.rate_hz;
  const std::int64_t t0 = rt.front().t_ns;
  double due_ns = 0.0;  // the next sample, from t0
  std::size_t next_ik = 0;
  for (const rt::RtTelemetry& r : rt) {
    for (; next_ik < ik.size() && ik[next_ik].frame_time_ns <= r.t_ns; ++next_ik) {
      tap.ik(tap.ctx, ik[next_ik]);
    }
    tap.rt(tap.ctx, r);
    const double since_t0 = static_cast<double>(r.t_ns - t0);
    if (since_t0 < due_ns) {
      continue;
    }
    // The next sample after this row's time, however far a gap in the rows went.
    due_ns = (std::floor(since_t0 / step_ns) + 1.0) * step_ns;
    json s = tracker.scene();
    round_numbers(s);
    frames.push_back({{"scene", std::move(s)},
                      {"state", rt::to_string(r.state)},
                      {"t_s", std::round(static_cast<double>(r.t_ns) * 1e-9 * kRound) / kRound}});
  }
  return frames;
}

std::optional<std::string> write_report_html(const TeleopConfig& cfg, const ReportHtml& in,
                                             std::vector<std::string>& warnings) {
  const std::string three = read_three_js(cfg.ui.three_js_file, warnings);
  const bool live = in.report.contains("session");
  const std::string title = std::string(live ? "Session report: " : "Simulation report: ") +
                            (live ? in.report["session"].value("dir", std::string())
                                  : in.report.value("recording", std::string()));
  const json model = [&] {
    json m = scene_model(cfg);
    round_numbers(m);
    return m;
  }();
  std::string page = head(title) + body(title, in, cfg.ui.rate_hz, warnings);
  if (!three.empty()) {
    page += script_element(three);
  }
  for (const char* name : {"player.js", "scene.js", "charts.js"}) {
    page += script_element(asset(name));
  }
  page += "<script type=\"application/json\" id=\"c3-report\">" +
          json_for_html({{"title", title}, {"model", model}, {"frames", in.frames}}) +
          "</script>\n</body>\n</html>\n";
  const fs::path path = fs::path(in.dir) / "report.html";
  // Replaced, never written through (safe_file.hpp): the folder may be someone else's.
  if (auto e = app::replace_file(path.string(), page)) {
    return "cannot write " + *e;
  }
  return std::nullopt;
}

}  // namespace c3::teleop
