#include "session_analysis.hpp"

#include <filesystem>
#include <fstream>

#include "session_record.hpp"
#include "status_json.hpp"

namespace c3::teleop {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The counters of the status session.json kept at the end (status_json.cpp's names).
rt::ControllerStatus status_from_json(const json& s) {
  rt::ControllerStatus st;
  for (int v = 0; v < 5; ++v) {
    if (s.value("state", std::string()) == rt::to_string(static_cast<rt::State>(v))) {
      st.state = static_cast<rt::State>(v);
    }
  }
  const json c = s.value("counters", json::object());
  st.stop_requests = c.value("stop_requests", std::uint64_t{0});
  st.stale_events = c.value("stale_events", std::uint64_t{0});
  st.hand_lost_events = c.value("hand_lost_events", std::uint64_t{0});
  st.rt_telemetry_dropped = c.value("rt_telemetry_dropped", std::uint64_t{0});
  st.ik_telemetry_dropped = c.value("ik_telemetry_dropped", std::uint64_t{0});
  const char* arms[2] = {"left", "right"};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const json inter = s.value("arms", json::object())
                           .value(arms[a], json::object())
                           .value("interventions", json::object());
    for (std::size_t b = 0; b < kInterventionKeys.size(); ++b) {
      st.interventions[a][b] = inter.value(kInterventionKeys[b], std::uint64_t{0});
    }
  }
  return st;
}

std::optional<std::string> read_session_json(const fs::path& p, json& out) {
  std::ifstream in(p);
  if (!in) {
    return "cannot read " + p.string() + " (not a directory written by --record?)";
  }
  out = json::parse(in, nullptr, false);
  if (out.is_discarded() || !out.is_object()) {
    return p.string() + ": not a JSON object";
  }
  return std::nullopt;
}

}  // namespace

std::string session_config_file(const std::string& dir) {
  const fs::path p = fs::path(dir) / "config.toml";
  std::error_code ec;
  return fs::is_regular_file(p, ec) ? p.string() : std::string();
}

std::optional<std::string> load_session(const std::string& dir, RecordedSession& out) {
  const fs::path d(dir);
  if (auto e = read_session_json(d / "session.json", out.session)) {
    return e;
  }
  const std::string csv =
      (d / out.session.value("telemetry", std::string("telemetry.csv"))).string();
  const std::string stem = (fs::path(csv).parent_path() / fs::path(csv).stem()).string();
  if (auto e = read_telemetry(csv, stem + "-ik.csv", stem + "-events.csv", out.tel)) {
    return e;
  }
  out.finished = out.session.value("finished", false);
  if (out.finished) {
    out.status = status_from_json(out.session.value("status", json::object()));
    const json plan = out.session.value("plan_limits", json::object());
    out.plan[0] = plan_limits_from_json(plan.value("left", json::object()));
    out.plan[1] = plan_limits_from_json(plan.value("right", json::object()));
  }
  return std::nullopt;
}

std::vector<rt::RtTelemetry> on_tick_grid(const std::vector<rt::RtTelemetry>& rows,
                                          std::int64_t period_ns, GridHoles& holes) {
  holes = GridHoles{};
  std::vector<rt::RtTelemetry> grid;
  if (rows.empty() || period_ns <= 0) {
    return grid;
  }
  const std::int64_t t0 = rows.front().t_ns;
  grid.reserve(static_cast<std::size_t>((rows.back().t_ns - t0) / period_ns) + 1);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const rt::RtTelemetry& r = rows[i];
    // The row's place: its release time on the grid (half a period of rounding).
    const std::int64_t slot = (r.t_ns - t0 + period_ns / 2) / period_ns;
    if (i > 0) {
      const std::int64_t dtick = r.tick - rows[i - 1].tick;
      const std::int64_t empty = slot - static_cast<std::int64_t>(grid.size());
      holes.ticks_lost += dtick > 1 ? static_cast<std::uint64_t>(dtick - 1) : 0U;
      holes.releases_skipped += empty > 0 && dtick == 1 ? static_cast<std::uint64_t>(empty) : 0U;
    }
    while (static_cast<std::int64_t>(grid.size()) < slot) {
      rt::RtTelemetry held = grid.back();
      held.t_ns = t0 + static_cast<std::int64_t>(grid.size()) * period_ns;
      grid.push_back(held);
    }
    if (static_cast<std::int64_t>(grid.size()) == slot) {
      grid.push_back(r);
      grid.back().t_ns = t0 + slot * period_ns;
    }
  }
  return grid;
}

}  // namespace c3::teleop
