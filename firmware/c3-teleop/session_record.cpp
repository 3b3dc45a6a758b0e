#include "session_record.hpp"

#include <chrono>
#include <fstream>
#include <system_error>

#include "status_json.hpp"

namespace c3::teleop {

namespace fs = std::filesystem;

bool SessionRecord::open(const std::string& dir, nlohmann::json what, std::string* error) {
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
  session_ = std::move(what);
  session_["started_unix_s"] = std::chrono::duration_cast<std::chrono::seconds>(
                                   std::chrono::system_clock::now().time_since_epoch())
                                   .count();
  session_["frames_file"] = "frames.v6.jsonl.gz";
  session_["telemetry"] = "telemetry.csv";
  session_["finished"] = false;
  return write_json(error);
}

void SessionRecord::attach(comms::InputSource& source) {
  source.set_candidate_observer([this](const comms::FrameCandidate& c, std::int64_t host_ns,
                                       const comms::Verdict& v) { frames_.write(c, host_ns, v); });
}

bool SessionRecord::finish(const rt::ControllerStatus& st, const comms::SourceStatus& input,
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

}  // namespace c3::teleop
