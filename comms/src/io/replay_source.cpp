#include "c3/comms/replay_source.hpp"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>

#include "c3/comms/recording.hpp"

namespace c3::comms {

namespace {

// Offsets applied per loop to keep the replayed stream continuous and its tracks new.
constexpr std::int32_t kLoopIdOffset = 1000;

std::int32_t loop_id(std::int32_t id, std::uint64_t loop) {
  const std::int64_t shifted =
      static_cast<std::int64_t>(id) + static_cast<std::int64_t>(loop % 1'000'000) * kLoopIdOffset;
  return static_cast<std::int32_t>(shifted % 2'000'000'000);
}

ValidatorConfig paced(ValidatorConfig v, const ReplayConfig& r) {
  v.source_time_scale = r.fast ? 0.0 : r.speed;
  return v;
}

}  // namespace

ConfigError ReplayConfig::validate() const {
  return params::check_ranges(kReplayParams, *this);
}

ReplaySource::ReplaySource(std::string path, const ReplayConfig& config,
                           const ValidatorConfig& validation)
    : InputSource("replay:" + path, paced(validation, config)),
      path_(std::move(path)),
      cfg_(config) {}

ReplaySource::~ReplaySource() {
  stop();
}

bool ReplaySource::prepare(std::string* error) {
  if (const ConfigError bad = cfg_.validate(); !bad.ok()) {
    *error = bad.message();
    return false;
  }
  set_state(SourceState::kConnecting);
  std::string why;
  if (read_lines(path_, lines_, &why) != LoadStatus::kOk) {
    *error = why;
    return false;
  }
  update([](SourceStatus& s) { ++s.connects; });
  return true;
}

// Parses every line once (the file is small) and keeps the frames; counts the rest.
std::vector<FrameCandidate> ReplaySource::parse_lines() {
  std::vector<FrameCandidate> frames;
  frames.reserve(lines_.size());
  ParsedMessage msg;
  for (const std::string& line : lines_) {
    if (line.find_first_not_of(" \t") == std::string::npos) {
      continue;
    }
    update([](SourceStatus& s) { ++s.messages; });
    const ParseStatus ps = parse_leap_message(line, msg);
    if (ps != ParseStatus::kOk) {
      count_parse_error(ps);
      continue;
    }
    if (msg.kind == MessageKind::kVersion) {
      update([&](SourceStatus& s) {
        s.protocol_version = msg.version;
        s.service_version = msg.service_version;
      });
    } else if (msg.kind == MessageKind::kFrame) {
      frames.push_back(msg.frame);
    }
  }
  lines_.clear();
  return frames;
}

void ReplaySource::run(std::stop_token st) {
  const std::vector<FrameCandidate> frames = parse_lines();
  if (frames.empty()) {
    set_error(path_ + ": no frames");
    set_state(SourceState::kFailed);
    return;
  }
  set_state(SourceState::kStreaming);

  std::mutex mu;
  std::condition_variable_any cv;
  const std::int64_t first_us = frames.front().source_timestamp_us;
  const std::int64_t span_us = frames.back().source_timestamp_us - first_us;
  const std::int64_t id_span = frames.back().source_frame_id - frames.front().source_frame_id;
  // One typical interval between the last frame of a loop and the first of the next.
  const std::int64_t gap_us =
      frames.size() > 1 ? span_us / static_cast<std::int64_t>(frames.size() - 1) : 10'000;
  // Pacing: a frame is due at its stamp's distance from the anchor, the last frame that was
  // in step (its stamp at most max_jump_us after the anchor's) or accepted. A frame out of
  // step (a stamp far ahead or behind: the validator refuses it as a jump) is not waited
  // for and leaves the anchor alone, so one far-future stamp cannot hold the replay up and
  // the frames after it keep their timing (ADR 0110). A clock that really restarted is
  // anchored again by its resync frame, the first of it to be accepted.
  std::int64_t anchor_us = first_us;
  auto anchor_at = std::chrono::steady_clock::now();
  const std::int64_t max_step_us = validator_config().max_jump_us;
  constexpr std::int64_t kStarvedNs = 250'000'000;  // refused for this long: starved
  for (std::uint64_t loop = 0; !st.stop_requested(); ++loop) {
    const std::int64_t loop_us = static_cast<std::int64_t>(loop) * (span_us + gap_us);
    for (const FrameCandidate& f0 : frames) {
      if (st.stop_requested()) {
        return;
      }
      FrameCandidate f = f0;
      if (loop > 0) {
        f.source_timestamp_us += loop_us;
        f.source_frame_id += static_cast<std::int64_t>(loop) * (id_span + 1);
        for (std::size_t i = 0; i < f.hand_count; ++i) {
          f.hands[i].tracking_id = loop_id(f.hands[i].tracking_id, loop);
        }
      }
      const std::int64_t step_us = f.source_timestamp_us - anchor_us;
      const bool in_step = step_us >= 0 && step_us <= max_step_us;
      auto due = std::chrono::steady_clock::now();
      if (!cfg_.fast && in_step) {
        due = anchor_at + std::chrono::microseconds(
                              static_cast<std::int64_t>(static_cast<double>(step_us) / cfg_.speed));
        std::unique_lock<std::mutex> lock(mu);
        if (cv.wait_until(lock, st, due, [] { return false; }); st.stop_requested()) {
          return;
        }
      }
      const bool accepted = submit(f, monotonic_now_ns());
      if (in_step || accepted) {
        anchor_us = f.source_timestamp_us;
        anchor_at = due;
      }
      check_starved(monotonic_now_ns(), kStarvedNs);
    }
    update([](SourceStatus& s) { ++s.loops; });
    if (!cfg_.loop) {
      set_state(SourceState::kFinished);
      return;
    }
  }
}

}  // namespace c3::comms
