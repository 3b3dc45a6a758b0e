#include "c3/comms/recording.hpp"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace c3::comms {

const char* to_string(LoadStatus s) noexcept {
  switch (s) {
    case LoadStatus::kOk: return "ok";
    case LoadStatus::kOpenFailed: return "cannot open";
    case LoadStatus::kReadFailed: return "read error";
    case LoadStatus::kTooLarge: return "too large";
    case LoadStatus::kNoFrames: return "no valid frames";
    case LoadStatus::kBadConfig: return "bad validation config";
  }
  return "unknown";
}

LoadStatus read_lines(const std::string& path, std::vector<std::string>& lines, std::string* error,
                      std::size_t max_bytes) {
  lines.clear();
  // gzopen reads plain files transparently, so one path serves .jsonl and .jsonl.gz.
  gzFile f = gzopen(path.c_str(), "rb");
  if (f == nullptr) {
    if (error != nullptr) {
      *error = path + ": " + (errno != 0 ? std::strerror(errno) : "cannot open");
    }
    return LoadStatus::kOpenFailed;
  }
  std::string data;
  std::vector<char> buf(1U << 16);
  for (;;) {
    const int n = gzread(f, buf.data(), static_cast<unsigned>(buf.size()));
    if (n < 0) {
      int zerr = 0;
      const char* msg = gzerror(f, &zerr);
      if (error != nullptr) {
        *error = path + ": " + (msg != nullptr ? msg : "read error");
      }
      gzclose(f);
      return LoadStatus::kReadFailed;
    }
    if (n == 0) {
      break;
    }
    data.append(buf.data(), static_cast<std::size_t>(n));
    if (data.size() > max_bytes) {
      if (error != nullptr) {
        *error = path + ": larger than " + std::to_string(max_bytes) + " bytes";
      }
      gzclose(f);
      return LoadStatus::kTooLarge;
    }
  }
  // A truncated gzip stream reads as EOF with Z_BUF_ERROR pending.
  int zerr = Z_OK;
  gzerror(f, &zerr);
  gzclose(f);
  if (zerr != Z_OK && zerr != Z_STREAM_END) {
    if (error != nullptr) {
      *error = path + ": truncated or corrupt gzip data";
    }
    return LoadStatus::kReadFailed;
  }
  std::size_t pos = 0;
  while (pos < data.size()) {
    std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) {
      end = data.size();
    }
    std::size_t stop = end;
    if (stop > pos && data[stop - 1] == '\r') {
      --stop;
    }
    lines.emplace_back(data, pos, stop - pos);
    pos = end + 1;
  }
  return LoadStatus::kOk;
}

c3::Result<Recording, LoadStatus> load_recording(const std::string& path,
                                                 const LoadOptions& options, std::string* error) {
  Recording rec;
  rec.path = path;
  if (const char* bad = options.validation.validate(); bad != nullptr) {
    if (error != nullptr) {
      *error = bad;
    }
    return LoadStatus::kBadConfig;
  }
  std::vector<std::string> lines;
  const LoadStatus ls = read_lines(path, lines, error, options.max_bytes);
  if (ls != LoadStatus::kOk) {
    return ls;
  }
  FrameValidator validator(options.validation);
  ParsedMessage msg;
  bool have_first = false;
  std::int64_t first_us = 0;
  std::vector<std::int64_t> intervals;
  for (const std::string& line : lines) {
    if (line.find_first_not_of(" \t") == std::string::npos) {
      continue;
    }
    ++rec.stats.lines;
    const ParseStatus ps = parse_leap_message(line, msg);
    if (ps != ParseStatus::kOk) {
      ++rec.parse_errors[static_cast<std::size_t>(ps)];
      ++rec.stats.parse_errors;
      continue;
    }
    if (msg.kind == MessageKind::kVersion) {
      ++rec.stats.version_messages;
      continue;
    }
    if (msg.kind != MessageKind::kFrame) {
      ++rec.stats.other_messages;
      continue;
    }
    ++rec.stats.frame_messages;
    if (!have_first) {
      have_first = true;
      first_us = msg.frame.source_timestamp_us;
    }
    // Derived host time; frames before the first one (clock went back) are rejected by
    // the validator on their source timestamp before this matters.
    const std::int64_t t_ns = options.start_ns + (msg.frame.source_timestamp_us - first_us) * 1000;
    HandFrame f;
    if (!validator.validate(msg.frame, t_ns, f).accepted) {
      continue;
    }
    if (!rec.frames.empty()) {
      intervals.push_back(f.source_timestamp_us - rec.frames.back().source_timestamp_us);
    }
    const bool l = f.hand(cfg::Hand::kLeft).present;
    const bool r = f.hand(cfg::Hand::kRight).present;
    rec.stats.frames_with_left += l ? 1 : 0;
    rec.stats.frames_with_right += r ? 1 : 0;
    rec.stats.frames_with_both += (l && r) ? 1 : 0;
    rec.frames.push_back(f);
    if (options.max_frames != 0 && rec.frames.size() >= options.max_frames) {
      break;
    }
  }
  rec.validation = validator.counters();
  rec.stats.frames_accepted = rec.frames.size();
  if (rec.frames.empty()) {
    if (error != nullptr) {
      *error = path + ": no valid frames (" + std::to_string(rec.stats.lines) + " lines, " +
               std::to_string(rec.stats.parse_errors) + " parse errors, " +
               std::to_string(rec.validation.frames_rejected) + " frames rejected)";
    }
    return LoadStatus::kNoFrames;
  }
  rec.stats.first_timestamp_us = rec.frames.front().source_timestamp_us;
  rec.stats.last_timestamp_us = rec.frames.back().source_timestamp_us;
  if (!intervals.empty()) {
    std::vector<std::int64_t> sorted = intervals;
    std::sort(sorted.begin(), sorted.end());
    rec.stats.interval_min_us = sorted.front();
    rec.stats.interval_max_us = sorted.back();
    rec.stats.interval_median_us = sorted[sorted.size() / 2];
  }
  return rec;
}

}  // namespace c3::comms
