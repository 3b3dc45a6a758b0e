#include "session_record.hpp"

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>

#include "c3/app/safe_file.hpp"

#include "status_json.hpp"

namespace c3::teleop {

namespace fs = std::filesystem;

bool SessionRecord::open(const std::string& dir, nlohmann::json what,
                         const std::string& config_toml, std::string* error) {
  dir_ = dir;
  // A new folder, or an empty one: a session is never written over another (ADR 0108), and
  // every file is created new (O_EXCL | O_NOFOLLOW), so nothing planted there is followed.
  if (auto e = app::make_empty_dir(dir)) {
    *error = "--record " + *e;
    return false;
  }
  if (!frames_.open((dir_ / "frames.v6.jsonl.gz").string(), error)) {
    return false;
  }
  {
    const std::string p = (dir_ / "config.toml").string();
    const std::string text = "# c3-teleop configuration of this recorded session\n" + config_toml;
    std::FILE* f = app::fopen_new(p, error);
    if (f == nullptr) {
      *error = "cannot write " + *error;
      return false;
    }
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    const int err = errno;
    if (std::fclose(f) != 0 || !ok) {
      *error = "cannot write " + p + ": " + std::strerror(ok ? errno : err);
      return false;
    }
  }
  session_ = std::move(what);
  session_["started_unix_s"] = std::chrono::duration_cast<std::chrono::seconds>(
                                   std::chrono::system_clock::now().time_since_epoch())
                                   .count();
  session_["frames_file"] = "frames.v6.jsonl.gz";
  session_["config"] = "config.toml";
  session_["telemetry"] = "telemetry.csv";
  session_["finished"] = false;
  return write_json(error);
}

void SessionRecord::attach(comms::InputSource& source) {
  source.set_candidate_observer([this](const comms::FrameCandidate& c, std::int64_t host_ns,
                                       const comms::Verdict& v) { frames_.write(c, host_ns, v); });
}

bool SessionRecord::finish(const rt::ControllerStatus& st, const comms::SourceStatus& input,
                           const std::array<rt::PlanLimitCounts, kin::kArms>& plan,
                           std::string* error) {
  const bool closed = frames_.close();
  session_["finished"] = true;
  session_["frames"] = {{"recorded", frames_.written()},
                        {"rejected", frames_.rejected()},
                        {"write_failures", frames_.failed()},
                        {"complete", closed && frames_.failed() == 0}};
  if (!frames_.first_error().empty()) {
    session_["frames"]["first_write_error"] = frames_.first_error();
  }
  session_["final_state"] = rt::to_string(st.state);
  session_["status"] = status_json(st);
  session_["input"] = input_status_json(input);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    session_["plan_limits"][a == 0 ? "left" : "right"] = plan_limits_json(plan[a]);
  }
  if (!write_json(error)) {
    return false;
  }
  if (!closed || frames_.failed() != 0) {
    *error = "--record: " + std::to_string(frames_.failed()) + " frames could not be written to " +
             (dir_ / "frames.v6.jsonl.gz").string();
    return false;
  }
  return true;
}

bool SessionRecord::write_json(std::string* error) const {
  // Replaced whole (a temporary renamed over it): a full disk leaves the session.json of the
  // start, complete, never a truncated one.
  if (auto e = app::replace_file((dir_ / "session.json").string(), session_.dump(2) + "\n")) {
    *error = "cannot write " + *e;
    return false;
  }
  return true;
}

nlohmann::json plan_limits_json(const rt::PlanLimitCounts& p) {
  return {{"segments", p.segments},           {"stretched", p.stretched},
          {"catch_ups", p.catch_ups},         {"unsynchronised", p.unsynchronised},
          {"accel_limited", p.accel_limited}, {"vel_limited", p.vel_limited}};
}

}  // namespace c3::teleop
