#include "c3/comms/recording.hpp"

#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <optional>

#include "c3/app/safe_file.hpp"
#include "c3/kin/robot.hpp"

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

namespace {

// The whole file, raw, up to max_bytes (a gzip file is much smaller than its content). Only
// a regular file (safe_file.hpp): a FIFO would block the open, /dev/zero fill the memory.
LoadStatus read_raw(const std::string& path, std::string& raw, std::string* error,
                    std::size_t max_bytes, bool follow_links) {
  std::string err;
  const std::optional<app::RegularFile> rf = app::open_regular_file(
      path, SIZE_MAX, &err, follow_links ? app::Links::kFollow : app::Links::kRefuse);
  if (!rf) {
    if (error != nullptr) {
      *error = err;
    }
    return LoadStatus::kOpenFailed;
  }
  std::FILE* f = rf->size <= max_bytes ? ::fdopen(rf->fd, "rb") : nullptr;
  if (f == nullptr) {
    ::close(rf->fd);
    if (error != nullptr) {
      *error = path + ": larger than " + std::to_string(max_bytes) + " bytes";
    }
    return rf->size <= max_bytes ? LoadStatus::kOpenFailed : LoadStatus::kTooLarge;
  }
  std::vector<char> buf(1U << 16);
  for (;;) {
    const std::size_t n = std::fread(buf.data(), 1, buf.size(), f);
    raw.append(buf.data(), n);
    if (raw.size() > max_bytes) {
      std::fclose(f);
      if (error != nullptr) {
        *error = path + ": larger than " + std::to_string(max_bytes) + " bytes";
      }
      return LoadStatus::kTooLarge;
    }
    if (n < buf.size()) {
      break;
    }
  }
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) {
    if (error != nullptr) {
      *error = path + ": read error";
    }
    return LoadStatus::kReadFailed;
  }
  return LoadStatus::kOk;
}

bool is_gzip(const std::string& raw, std::size_t at) {
  return raw.size() >= at + 2 && static_cast<unsigned char>(raw[at]) == 0x1F &&
         static_cast<unsigned char>(raw[at + 1]) == 0x8B;
}

// Inflates every gzip member of raw into data. Anything after the last member that is not
// another member is an error: trailing bytes are not part of the recording, and zlib's
// gzread() would skip them silently.
LoadStatus gunzip(const std::string& path, const std::string& raw, std::string& data,
                  std::string* error, std::size_t max_bytes) {
  auto fail = [&](LoadStatus st, const std::string& why) {
    if (error != nullptr) {
      *error = path + ": " + why;
    }
    return st;
  };
  z_stream z{};
  if (inflateInit2(&z, 15 + 16) != Z_OK) {  // 15 + 16: a gzip wrapper, not zlib
    return fail(LoadStatus::kReadFailed, "zlib initialisation failed");
  }
  std::vector<char> out(1U << 16);
  std::size_t at = 0;
  LoadStatus st = LoadStatus::kOk;
  while (st == LoadStatus::kOk) {
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(raw.data() + at));
    z.avail_in = static_cast<uInt>(raw.size() - at);
    int rc = Z_OK;
    do {
      z.next_out = reinterpret_cast<Bytef*>(out.data());
      z.avail_out = static_cast<uInt>(out.size());
      rc = inflate(&z, Z_NO_FLUSH);
      data.append(out.data(), out.size() - z.avail_out);
      if (data.size() > max_bytes) {
        st = fail(LoadStatus::kTooLarge, "larger than " + std::to_string(max_bytes) + " bytes");
        break;
      }
    } while (rc == Z_OK && (z.avail_in > 0 || z.avail_out == 0));
    if (st != LoadStatus::kOk) {
      break;
    }
    if (rc != Z_STREAM_END) {
      st = fail(LoadStatus::kReadFailed, "truncated or corrupt gzip data");
      break;
    }
    at = raw.size() - z.avail_in;
    if (at == raw.size()) {
      break;  // the last member ended at the end of the file
    }
    if (!is_gzip(raw, at)) {
      st = fail(LoadStatus::kReadFailed,
                std::to_string(raw.size() - at) + " bytes of trailing data after the gzip stream");
      break;
    }
    // Another member (concatenated gzip files are one stream). inflateReset fails only on
    // a stream zlib never initialised, which inflateInit2 above rules out.
    (void)inflateReset(&z);
  }
  inflateEnd(&z);
  return st;
}

}  // namespace

LoadStatus read_lines(const std::string& path, std::vector<std::string>& lines, std::string* error,
                      std::size_t max_bytes, bool follow_links) {
  lines.clear();
  std::string raw;
  if (const LoadStatus st = read_raw(path, raw, error, max_bytes, follow_links);
      st != LoadStatus::kOk) {
    return st;
  }
  std::string data;
  if (is_gzip(raw, 0)) {
    if (const LoadStatus st = gunzip(path, raw, data, error, max_bytes); st != LoadStatus::kOk) {
      return st;
    }
  } else {
    data = std::move(raw);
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

namespace {

// Counts a non-empty line by what it is; true for a frame message (then in msg.frame).
bool frame_line(const std::string& line, ParsedMessage& msg, Recording& rec) {
  ++rec.stats.lines;
  const ParseStatus ps = parse_leap_message(line, msg);
  if (ps != ParseStatus::kOk) {
    ++rec.parse_errors[static_cast<std::size_t>(ps)];
    ++rec.stats.parse_errors;
    return false;
  }
  if (msg.kind == MessageKind::kVersion) {
    ++rec.stats.version_messages;
    return false;
  }
  if (msg.kind != MessageKind::kFrame) {
    ++rec.stats.other_messages;
    return false;
  }
  ++rec.stats.frame_messages;
  return true;
}

// The derived clock follows the recording's clock between consecutive frames, but not
// through a clock jump: a frame the validator can only accept as a resync (its step from
// the previous accepted frame is backwards, zero or beyond max_jump_us) comes
// max_jump_us after it. A simulation then stays as long as the stream really is, and
// the controller sees the jump as what it is on a live input: frames stop for longer
// than any gap, then a new stream starts (ADR 0065).
class DerivedClock {
 public:
  DerivedClock(std::int64_t start_ns, std::int64_t max_jump_us)
      : start_ns_(start_ns), max_jump_us_(max_jump_us), jump_gap_ns_(max_jump_us * 1000) {}

  // The derived time of a frame with this source timestamp.
  std::int64_t time_of(std::int64_t source_us) {
    // dt in (0, max_jump_us]: the recorded interval (saturating: timestamps are
    // arbitrary 64-bit input).
    dt_us_ = 0;
    stepped_ = have_prev_ && !__builtin_sub_overflow(source_us, prev_us_, &dt_us_) && dt_us_ > 0 &&
               dt_us_ <= max_jump_us_;
    return !have_prev_ ? start_ns_ : prev_ns_ + (stepped_ ? dt_us_ * 1000 : jump_gap_ns_);
  }

  // The frame last passed to time_of() was accepted at t_ns.
  void accepted(std::int64_t source_us, std::int64_t t_ns, RecordingStats& stats) {
    if (have_prev_) {
      span_ns_ += t_ns - prev_ns_;
      if (stepped_) {
        intervals_.push_back(dt_us_);
      } else {
        ++stats.resyncs;
      }
    }
    have_prev_ = true;
    prev_us_ = source_us;
    prev_ns_ = t_ns;
  }

  // Span and interval statistics of the accepted frames.
  void finish(RecordingStats& stats) const {
    stats.span_ns = span_ns_;
    if (!intervals_.empty()) {
      std::vector<std::int64_t> sorted = intervals_;
      std::sort(sorted.begin(), sorted.end());
      stats.interval_min_us = sorted.front();
      stats.interval_max_us = sorted.back();
      stats.interval_median_us = sorted[sorted.size() / 2];
    }
  }

 private:
  std::int64_t start_ns_;
  std::int64_t max_jump_us_;
  std::int64_t jump_gap_ns_;
  bool have_prev_ = false;
  std::int64_t prev_us_ = 0;  // source timestamp of the last accepted frame
  std::int64_t prev_ns_ = 0;  // its derived time
  std::int64_t span_ns_ = 0;
  std::int64_t dt_us_ = 0;  // of the frame last passed to time_of()
  bool stepped_ = false;
  std::vector<std::int64_t> intervals_;
};

void count_hands(const HandFrame& f, RecordingStats& stats) {
  const bool l = f.hand(kin::Hand::kLeft).present;
  const bool r = f.hand(kin::Hand::kRight).present;
  stats.frames_with_left += l ? 1 : 0;
  stats.frames_with_right += r ? 1 : 0;
  stats.frames_with_both += (l && r) ? 1 : 0;
}

// Parses and validates every line into rec (frames, counters, statistics).
void replay_lines(const std::vector<std::string>& lines, const LoadOptions& options,
                  Recording& rec) {
  FrameValidator validator(options.validation);
  ParsedMessage msg;
  DerivedClock clock(options.start_ns, options.validation.max_jump_us);
  for (const std::string& line : lines) {
    if (line.find_first_not_of(" \t") == std::string::npos || !frame_line(line, msg, rec)) {
      continue;
    }
    const std::int64_t t_ns = clock.time_of(msg.frame.source_timestamp_us);
    HandFrame f;
    if (!validator.validate(msg.frame, t_ns, f).accepted) {
      continue;
    }
    clock.accepted(f.source_timestamp_us, t_ns, rec.stats);
    count_hands(f, rec.stats);
    rec.frames.push_back(f);
    if (options.max_frames != 0 && rec.frames.size() >= options.max_frames) {
      break;
    }
  }
  rec.validation = validator.counters();
  rec.stats.frames_accepted = rec.frames.size();
  clock.finish(rec.stats);
}

}  // namespace

c3::Result<Recording, LoadStatus> load_recording(const std::string& path,
                                                 const LoadOptions& options, std::string* error) {
  Recording rec;
  rec.path = path;
  if (const ConfigError bad = options.validation.validate(); !bad.ok()) {
    if (error != nullptr) {
      *error = bad.message();
    }
    return LoadStatus::kBadConfig;
  }
  std::vector<std::string> lines;
  const LoadStatus ls = read_lines(path, lines, error, options.max_bytes, options.follow_links);
  if (ls != LoadStatus::kOk) {
    return ls;
  }
  replay_lines(lines, options, rec);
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
  return rec;
}

}  // namespace c3::comms
