// ReplaySource: plays a .v6.jsonl(.gz) recording through the same parser and validator as
// the live client, at the recorded timing (optionally sped up) or as fast as possible,
// once or in a loop. Each loop continues the source clock, frame ids and tracking ids
// (ids + loops * 1000), so the validator sees a continuous stream in which the hands are
// re-acquired at the start of every loop (the clutch re-captures; no jump).
//
// For deterministic batch simulation use load_recording() (recording.hpp) instead: the
// mailbox here keeps only the newest frame.
//
// Host only (target c3_comms_io).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "c3/comms/input_source.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"

namespace c3::comms {

struct ReplayConfig {
  bool loop = false;
  // Recorded timing divided by speed (2 = twice as fast). Ignored when fast is set.
  double speed = 1.0;
  // As fast as possible (host timestamps are then the publish times). The validator's
  // source-clock check is off for it (it is faster than real time by request): for tests
  // and bridges, never for driving arms.
  bool fast = false;
  // The ranges of kReplayParams.
  [[nodiscard]] ConfigError validate() const;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kReplayParams{
    params::flag<&ReplayConfig::loop>("input.replay.loop", "replay: start again at the end"),
    params::number<&ReplayConfig::speed>("input.replay.speed", "", params::closed(0.01, 100.0), "replay: recorded timing divided by this"),
    params::flag<&ReplayConfig::fast>("input.replay.fast", "replay: as fast as possible"),
};
// clang-format on

// The validator runs with source_time_scale = speed (0 when fast): a replay at speed 2 is
// meant to run its source clock twice as fast as real time.
class ReplaySource final : public InputSource {
 public:
  ReplaySource(std::string path, const ReplayConfig& config, const ValidatorConfig& validation);
  ~ReplaySource() override;

 protected:
  bool prepare(std::string* error) override;
  void run(std::stop_token st) override;

 private:
  std::vector<FrameCandidate> parse_lines();

  std::string path_;
  ReplayConfig cfg_;
  std::vector<std::string> lines_;
};

}  // namespace c3::comms
