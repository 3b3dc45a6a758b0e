#include "c3/comms/recording.hpp"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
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

namespace {

// The whole file, raw, up to max_bytes (a gzip file is much smaller than its content).
LoadStatus read_raw(const std::string& path, std::string& raw, std::string* error,
                    std::size_t max_bytes) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) {
    if (error != nullptr) {
      *error = path + ": " + (errno != 0 ? std::strerror(errno) : "cannot open");
    }
    return LoadStatus::kOpenFailed;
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
    (void)inflateReset(&z);  // another member (concatenated gzip files are one stream)
  }
  inflateEnd(&z);
  return st;
}

}  // namespace

LoadStatus read_lines(const std::string& path, std::vector<std::string>& lines, std::string* error,
                      std::size_t max_bytes) {
  lines.clear();
  std::string raw;
  if (const LoadStatus st = read_raw(path, raw, error, max_bytes); st != LoadStatus::kOk) {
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
  const LoadStatus ls = read_lines(path, lines, error, options.max_bytes);
  if (ls != LoadStatus::kOk) {
    return ls;
  }
  FrameValidator validator(options.validation);
  ParsedMessage msg;
  // The derived clock follows the recording's clock between consecutive frames, but not
  // through a clock jump: a frame the validator can only accept as a resync (its step from
  // the previous accepted frame is backwards, zero or beyond max_jump_us) comes
  // max_jump_us after it. A simulation then stays as long as the stream really is, and
  // the controller sees the jump as what it is on a live input: frames stop for longer
  // than any gap, then a new stream starts (ADR 0065).
  const std::int64_t jump_gap_ns = options.validation.max_jump_us * 1000;
  bool have_prev = false;
  std::int64_t prev_us = 0;  // source timestamp of the last accepted frame
  std::int64_t prev_ns = 0;  // its derived time
  std::int64_t span_ns = 0;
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
    // dt in (0, max_jump_us]: the recorded interval (saturating: timestamps are
    // arbitrary 64-bit input).
    std::int64_t dt_us = 0;
    const bool stepped = have_prev &&
                         !__builtin_sub_overflow(msg.frame.source_timestamp_us, prev_us, &dt_us) &&
                         dt_us > 0 && dt_us <= options.validation.max_jump_us;
    const std::int64_t t_ns =
        !have_prev ? options.start_ns : prev_ns + (stepped ? dt_us * 1000 : jump_gap_ns);
    HandFrame f;
    if (!validator.validate(msg.frame, t_ns, f).accepted) {
      continue;
    }
    if (have_prev) {
      span_ns += t_ns - prev_ns;
      if (stepped) {
        intervals.push_back(dt_us);
      } else {
        ++rec.stats.resyncs;
      }
    }
    have_prev = true;
    prev_us = f.source_timestamp_us;
    prev_ns = t_ns;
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
  rec.stats.span_ns = span_ns;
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
