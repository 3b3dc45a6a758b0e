#include "session_analysis.hpp"

#include <unistd.h>

#include <cstdint>
#include <filesystem>

#include "c3/app/safe_file.hpp"

#include "session_record.hpp"
#include "status_json.hpp"

namespace c3::teleop {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// session.json's fields read with their types checked: a session folder may come from
// someone else, and nlohmann's unchecked accessors throw (type_error) on a wrong type. The
// first error sticks and names the file and the field; later reads give the default.
class Fields {
 public:
  explicit Fields(std::string file) : file_(std::move(file)) {}

  // o[key] if it is an object; an empty object if it is missing.
  const json& object(const json& o, const std::string& where, const char* key) {
    static const json kEmpty = json::object();
    const json* v = find(o, key);
    if (v == nullptr) {
      return kEmpty;
    }
    if (!v->is_object()) {
      fail(where + key, "an object", *v);
      return kEmpty;
    }
    return *v;
  }

  std::string text(const json& o, const std::string& where, const char* key, std::string def) {
    const json* v = find(o, key);
    if (v == nullptr) {
      return def;
    }
    if (!v->is_string()) {
      fail(where + key, "a string", *v);
      return def;
    }
    return v->get<std::string>();
  }

  bool boolean(const json& o, const std::string& where, const char* key, bool def) {
    const json* v = find(o, key);
    if (v == nullptr) {
      return def;
    }
    if (!v->is_boolean()) {
      fail(where + key, "true or false", *v);
      return def;
    }
    return v->get<bool>();
  }

  std::uint64_t count(const json& o, const std::string& where, const char* key) {
    const json* v = find(o, key);
    if (v == nullptr) {
      return 0;
    }
    if (!v->is_number_unsigned()) {
      fail(where + key, "a count (an integer >= 0)", *v);
      return 0;
    }
    return v->get<std::uint64_t>();
  }

  std::int64_t integer(const json& o, const std::string& where, const char* key) {
    const json* v = find(o, key);
    if (v == nullptr) {
      return 0;
    }
    if (!v->is_number_integer() ||
        (v->is_number_unsigned() &&
         v->get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX))) {
      fail(where + key, "an integer", *v);
      return 0;
    }
    return v->get<std::int64_t>();
  }

  // A list of 6 counts (per joint).
  std::array<std::uint64_t, 6> counts6(const json& o, const std::string& where, const char* key) {
    std::array<std::uint64_t, 6> out{};
    const json* v = find(o, key);
    if (v == nullptr) {
      return out;
    }
    if (!v->is_array() || v->size() != out.size()) {
      fail(where + key, "a list of 6 counts", *v);
      return out;
    }
    for (std::size_t j = 0; j < out.size(); ++j) {
      if (!(*v)[j].is_number_unsigned()) {
        fail(where + key + "[" + std::to_string(j) + "]", "a count (an integer >= 0)", (*v)[j]);
        return out;
      }
      out[j] = (*v)[j].get<std::uint64_t>();
    }
    return out;
  }

  // A file name session.json gives: a plain name inside DIR (never a path elsewhere).
  std::string file_name(const json& o, const char* key, const char* def) {
    std::string name = text(o, "", key, def);
    if (!error_ && !app::is_plain_file_name(name)) {
      error_ = file_ + ": field " + key + ": '" + name.substr(0, 200) +
               "' is not a plain file name: the session's files are read only from its folder";
      name = def;
    }
    return name;
  }

  [[nodiscard]] const std::optional<std::string>& error() const { return error_; }

 private:
  static const json* find(const json& o, const char* key) {
    const auto it = o.find(key);
    return it == o.end() ? nullptr : &*it;
  }

  void fail(const std::string& field, const char* want, const json& got) {
    if (error_) {
      return;
    }
    std::string shown = got.dump();
    if (shown.size() > 60) {
      shown = shown.substr(0, 57) + "...";
    }
    error_ = file_ + ": field " + field + ": " + want + " is expected, not " + got.type_name() +
             " (" + shown + ")";
  }

  std::string file_;
  std::optional<std::string> error_;
};

// The counters of the status session.json kept at the end (status_json.cpp's names).
rt::ControllerStatus status_from_json(Fields& f, const json& s) {
  rt::ControllerStatus st;
  const std::string state = f.text(s, "status.", "state", std::string());
  for (int v = 0; v < 5; ++v) {
    if (state == rt::to_string(static_cast<rt::State>(v))) {
      st.state = static_cast<rt::State>(v);
    }
  }
  const json& c = f.object(s, "status.", "counters");
  const std::string w = "status.counters.";
  st.stop_requests = f.count(c, w, "stop_requests");
  st.stale_events = f.count(c, w, "stale_events");
  st.hand_lost_events = f.count(c, w, "hand_lost_events");
  st.rt_telemetry_dropped = f.count(c, w, "rt_telemetry_dropped");
  st.ik_telemetry_dropped = f.count(c, w, "ik_telemetry_dropped");
  const char* arms[2] = {"left", "right"};
  const json& arms_j = f.object(s, "status.", "arms");
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const std::string wa = std::string("status.arms.") + arms[a] + ".";
    const json& arm = f.object(arms_j, "status.arms.", arms[a]);
    const json& inter = f.object(arm, wa, "interventions");
    for (std::size_t b = 0; b < kInterventionKeys.size(); ++b) {
      st.interventions[a][b] = f.count(inter, wa + "interventions.", kInterventionKeys[b]);
    }
  }
  return st;
}

// session.json's "plan_limits" of one arm (session_record.cpp's plan_limits_json); missing
// keys read as 0.
rt::PlanLimitCounts plan_limits_from_json(Fields& f, const json& plan, const char* arm) {
  const json& j = f.object(plan, "plan_limits.", arm);
  const std::string w = std::string("plan_limits.") + arm + ".";
  rt::PlanLimitCounts p;
  p.segments = f.count(j, w, "segments");
  p.stretched = f.count(j, w, "stretched");
  p.catch_ups = f.count(j, w, "catch_ups");
  p.unsynchronised = f.count(j, w, "unsynchronised");
  p.accel_limited = f.counts6(j, w, "accel_limited");
  p.vel_limited = f.counts6(j, w, "vel_limited");
  return p;
}

std::optional<std::string> read_session_json(const fs::path& p, json& out) {
  std::string err;
  const std::optional<std::string> text =
      app::read_regular_file(p.string(), kMaxSessionJsonBytes, &err);
  if (!text) {
    return "cannot read " + err + " (not a directory written by --record?)";
  }
  out = json::parse(*text, nullptr, false);
  if (out.is_discarded()) {
    // Parsed again for the position of the error (nlohmann says it only by exception).
    try {
      const json again = json::parse(*text);
      (void)again;
    } catch (const json::parse_error& e) {
      return p.string() + ": not JSON: " + e.what();
    }
    return p.string() + ": not JSON";
  }
  if (!out.is_object()) {
    return p.string() + ": not a JSON object";
  }
  return std::nullopt;
}

}  // namespace

std::optional<std::string> session_config_file(const std::string& dir, std::string* error) {
  // A folder that is not a session at all says so first (its config is not the point).
  const std::string sj = (fs::path(dir) / "session.json").string();
  if (const auto f = app::open_regular_file(sj, kMaxSessionJsonBytes, error)) {
    ::close(f->fd);
  } else {
    *error += " (not a directory written by --record?)";
    return std::nullopt;
  }
  const std::string p = (fs::path(dir) / "config.toml").string();
  const std::optional<app::RegularFile> f = app::open_regular_file(p, kMaxConfigBytes, error);
  if (!f) {
    *error +=
        " (the session's configuration: without it the report would use the defaults "
        "in place of the session's limits; give --config FILE)";
    return std::nullopt;
  }
  ::close(f->fd);
  return p;
}

std::optional<std::string> load_session(const std::string& dir, RecordedSession& out) {
  const fs::path d(dir);
  const fs::path sj = d / "session.json";
  if (auto e = read_session_json(sj, out.session)) {
    return e;
  }
  Fields f(sj.string());
  const json& s = out.session;
  const std::string telemetry = f.file_name(s, "telemetry", "telemetry.csv");
  out.frames_file = (d / f.file_name(s, "frames_file", "frames.v6.jsonl.gz")).string();
  out.bus = f.text(s, "", "bus", std::string());
  // At the end the input's spec is inside its final status.
  out.input = s.contains("input") && s["input"].is_object()
                  ? f.text(s["input"], "input.", "spec", std::string())
                  : f.text(s, "", "input", std::string());
  out.started_unix_s = f.integer(s, "", "started_unix_s");
  out.finished = f.boolean(s, "", "finished", false);
  if (out.finished) {
    out.status = status_from_json(f, f.object(s, "", "status"));
    const json& plan = f.object(s, "", "plan_limits");
    out.plan[0] = plan_limits_from_json(f, plan, "left");
    out.plan[1] = plan_limits_from_json(f, plan, "right");
  }
  if (f.error()) {
    return f.error();
  }
  const fs::path stem = d / fs::path(telemetry).stem();
  return read_telemetry((d / telemetry).string(), stem.string() + "-ik.csv",
                        stem.string() + "-events.csv", out.tel);
}

std::optional<std::string> check_tick_grid(const std::vector<rt::RtTelemetry>& rows,
                                           std::int64_t period_ns) {
  if (rows.empty() || period_ns <= 0) {
    return std::nullopt;
  }
  // The reader bounds every time to +-kMaxTelemetryTimeS: the span cannot overflow.
  const std::int64_t periods = (rows.back().t_ns - rows.front().t_ns) / period_ns;
  const std::int64_t n = static_cast<std::int64_t>(rows.size());
  if (periods < 0) {
    return "the RT rows are not in time order";
  }
  if (periods > n * kGridPeriodsPerRow + kGridSlack) {
    return "the RT rows span " + std::to_string(periods) + " periods of " +
           std::to_string(period_ns) + " ns but there are only " + std::to_string(n) +
           " of them: the time jumps, or the configuration's rt.period_ms is not the "
           "session's";
  }
  return std::nullopt;
}

std::vector<rt::RtTelemetry> on_tick_grid(const std::vector<rt::RtTelemetry>& rows,
                                          std::int64_t period_ns, GridHoles& holes) {
  holes = GridHoles{};
  std::vector<rt::RtTelemetry> grid;
  if (rows.empty() || period_ns <= 0 || check_tick_grid(rows, period_ns)) {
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
