// --record DIR (issue 10 item 4): a live session kept so that it can be replayed and
// analysed. DIR gets
//   frames.v6.jsonl.gz   every frame the validator saw, rejected ones flagged (FrameRecorder):
//                        `--input replay:DIR/frames.v6.jsonl.gz` plays it back
//   telemetry.csv, telemetry-ik.csv, telemetry-events.csv   the RT and IK telemetry, events
//   session.json         what ran (input, bus, config file, start time) and, at the end, the
//                        frames recorded and rejected, the final state, the counters and
//                        the interpolator's plan limits per arm
//   config.toml          the configuration the session ran with, every key (--print-config)
// `c3-teleop --analyse DIR` reads them back (session_analysis.hpp).
// Host code on the program's threads (the frames on the input thread); never on the RT path.
#pragma once

#include <array>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "c3/comms/frame_recorder.hpp"
#include "c3/comms/input_source.hpp"
#include "c3/rt/controller.hpp"

namespace c3::teleop {

class SessionRecord {
 public:
  // Creates DIR (and its parents) and the frames file, and writes session.json with
  // `what` (input, bus, config, ...) and config.toml. DIR must be new or an empty directory:
  // an existing session is never overwritten (ADR 0108); every file is created new
  // (O_EXCL | O_NOFOLLOW). False with a message naming the path.
  bool open(const std::string& dir, nlohmann::json what, const std::string& config_toml,
            std::string* error);
  // Records every candidate `source` validates; before source.start().
  void attach(comms::InputSource& source);
  // Where the telemetry CSV goes (its -ik and -events files beside it; open them with
  // LoggerOptions::create_new).
  [[nodiscard]] std::string telemetry_csv() const { return (dir_ / "telemetry.csv").string(); }
  [[nodiscard]] const std::filesystem::path& dir() const { return dir_; }
  // Frames that could not be written so far; any thread may ask (the status reply).
  [[nodiscard]] std::uint64_t frame_write_failures() const { return frames_.failed(); }
  // After the input thread has stopped: closes the frames file and completes session.json.
  // False (with the message) if the frames file could not be completed.
  bool finish(const rt::ControllerStatus& st, const comms::SourceStatus& input,
              const std::array<rt::PlanLimitCounts, kin::kArms>& plan, std::string* error);

 private:
  bool write_json(std::string* error) const;

  std::filesystem::path dir_;
  nlohmann::json session_;
  comms::FrameRecorder frames_;
};

// session.json's "plan_limits" of one arm (read back, with its types checked, by
// session_analysis.cpp).
nlohmann::json plan_limits_json(const rt::PlanLimitCounts& p);

}  // namespace c3::teleop
