#include "session_record.hpp"

#include <chrono>
#include <fstream>
#include <system_error>

#include "status_json.hpp"

namespace c3::teleop {

namespace fs = std::filesystem;

bool SessionRecord::open(const std::string& dir, nlohmann::json what,
                         const std::string& config_toml, std::string* error) {
  dir_ = dir;
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) {
    *error = "--record " + dir + ": " + ec.message();
    return false;
  }
  if (!frames_.open((dir_ / "frames.v6.jsonl.gz").string(), error)) {
    return false;
  }
  {
    std::ofstream cfg(dir_ / "config.toml");
    cfg << "# c3-teleop configuration of this recorded session\n" << config_toml;
    if (!cfg) {
      *error = "cannot write " + (dir_ / "config.toml").string();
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
  const fs::path p = dir_ / "session.json";
  std::ofstream out(p);
  out << session_.dump(2) << "\n";
  if (!out) {
    *error = "cannot write " + p.string();
    return false;
  }
  return true;
}

nlohmann::json plan_limits_json(const rt::PlanLimitCounts& p) {
  return {{"segments", p.segments},           {"stretched", p.stretched},
          {"catch_ups", p.catch_ups},         {"unsynchronised", p.unsynchronised},
          {"accel_limited", p.accel_limited}, {"vel_limited", p.vel_limited}};
}

rt::PlanLimitCounts plan_limits_from_json(const nlohmann::json& j) {
  rt::PlanLimitCounts p;
  p.segments = j.value("segments", std::uint64_t{0});
  p.stretched = j.value("stretched", std::uint64_t{0});
  p.catch_ups = j.value("catch_ups", std::uint64_t{0});
  p.unsynchronised = j.value("unsynchronised", std::uint64_t{0});
  p.accel_limited = j.value("accel_limited", p.accel_limited);
  p.vel_limited = j.value("vel_limited", p.vel_limited);
  return p;
}

}  // namespace c3::teleop
