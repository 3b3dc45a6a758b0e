// Leap v6 recordings (.v6.jsonl, one service message per line, optionally gzip-compressed:
// .gz files are read directly through zlib) and the synchronous loader for deterministic
// batch simulation.
//
// load_recording() parses and validates every line with the same parser and validator as
// the live sources and gives the accepted frames with timestamp_ns derived from the
// recording's own clock: the first frame at start_ns, every later one at the previous
// accepted frame's time plus the recorded interval, so a simulation feeds each frame at
// its recorded time in simulated time. A clock jump that the validator follows as a resync
// (a step backwards or longer than max_jump_us) does not carry the derived clock with it:
// the resynced frame comes max_jump_us after the previous one (one gap: the controller
// sees input loss, the hands are re-acquired), so simulated time stays bounded by the
// number of frames (ADR 0065).
//
// Host only (target c3_comms_io). Errors are values; nothing throws out of these.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "c3/comms/hand_frame.hpp"
#include "c3/comms/leap_json.hpp"
#include "c3/comms/validator.hpp"
#include "c3/core/result.hpp"

namespace c3::comms {

enum class [[nodiscard]] LoadStatus : std::uint8_t{
    kOk = 0,
    kOpenFailed,  // the file cannot be opened
    kReadFailed,  // read or decompression error (truncated .gz, bytes after the gzip stream)
    kTooLarge,    // more than LoadOptions::max_bytes after decompression
    kNoFrames,    // no line produced an accepted frame
    kBadConfig,   // LoadOptions::validation failed its validate()
};

const char* to_string(LoadStatus s) noexcept;

// Reads a text file (plain or gzip) into lines, without their line ends. error receives a
// message naming the file and the cause. Only a regular file is read (a FIFO or a device is
// kOpenFailed); a symlink as the file is followed unless !follow_links.
LoadStatus read_lines(const std::string& path, std::vector<std::string>& lines,
                      std::string* error = nullptr, std::size_t max_bytes = 512U << 20,
                      bool follow_links = true);

struct LoadOptions {
  ValidatorConfig validation{};
  std::int64_t start_ns = 0;           // timestamp_ns of the first frame
  std::size_t max_frames = 0;          // stop after this many accepted frames (0: all)
  std::size_t max_bytes = 512U << 20;  // refuse bigger files (decompressed)
  // A symlink as the file is followed (a file the user named) unless false (a file in a
  // folder from someone else, ADR 0108). Either way only a regular file is read: a FIFO or
  // a device is refused before anything blocks or fills memory.
  bool follow_links = true;
};

struct RecordingStats {
  std::size_t lines = 0;           // non-empty lines
  std::size_t frame_messages = 0;  // lines that parsed as frames
  std::size_t version_messages = 0;
  std::size_t other_messages = 0;  // events and unknown objects (ignored)
  std::size_t parse_errors = 0;
  std::size_t frames_accepted = 0;
  std::size_t frames_with_left = 0;
  std::size_t frames_with_right = 0;
  std::size_t frames_with_both = 0;
  std::size_t resyncs = 0;              // accepted frames that followed a clock jump
  std::int64_t first_timestamp_us = 0;  // source clock (a jump makes last - first meaningless)
  std::int64_t last_timestamp_us = 0;
  std::int64_t span_ns = 0;          // derived time from the first to the last accepted frame
  std::int64_t interval_min_us = 0;  // over accepted frames, resyncs excluded
  std::int64_t interval_median_us = 0;
  std::int64_t interval_max_us = 0;
  [[nodiscard]] double duration_s() const noexcept { return static_cast<double>(span_ns) * 1e-9; }
};

struct Recording {
  std::string path;
  std::vector<HandFrame> frames;  // accepted frames, in order; sequence 1..N
  ParseCounters parse_errors{};   // per ParseStatus
  ValidatorCounters validation{};
  RecordingStats stats{};
};

// Loads, parses and validates a whole recording. error (if given) receives a message on
// failure. Lines that fail to parse or validate are counted and skipped.
c3::Result<Recording, LoadStatus> load_recording(const std::string& path,
                                                 const LoadOptions& options = {},
                                                 std::string* error = nullptr);

}  // namespace c3::comms
