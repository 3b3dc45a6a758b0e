#include "c3/comms/frame_recorder.hpp"

#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

#include "c3/app/safe_file.hpp"

namespace c3::comms {
namespace {

using nlohmann::json;

json vec(const Vec3& v) {
  return json::array({v.x, v.y, v.z});
}

json hand_json(const CandidateHand& h) {
  json j = {{"id", h.tracking_id},
            {"palmPosition", vec(h.palm_position_mm)},
            {"palmVelocity", vec(h.palm_velocity_mm_s)},
            {"palmNormal", vec(h.palm_normal)},
            {"direction", vec(h.direction)},
            {"grabStrength", h.grab_strength},
            {"pinchStrength", h.pinch_strength},
            {"confidence", h.confidence}};
  if (h.type != HandType::kUntyped) {  // protocols v1 to v5 have none: leave it out again
    j["type"] = to_string(h.type);
  }
  return j;
}

}  // namespace

std::string candidate_line(const FrameCandidate& c, std::int64_t host_time_ns, const Verdict& v) {
  json hands = json::array();
  json pointables = json::array();
  bool fingers_known = false;
  for (std::size_t i = 0; i < c.hand_count && i < c.hands.size(); ++i) {
    const CandidateHand& h = c.hands[i];
    hands.push_back(hand_json(h));
    if (h.extended_fingers >= 0) {
      fingers_known = true;
      for (std::int32_t k = 0; k < h.extended_fingers && k < 64; ++k) {
        pointables.push_back({{"handId", h.tracking_id}, {"extended", true}});
      }
    }
  }
  json j = {{"id", c.source_frame_id}, {"timestamp", c.source_timestamp_us}, {"hands", hands}};
  if (fingers_known) {
    j["pointables"] = pointables;
  }
  j["c3"] = {{"host_ns", host_time_ns},
             {"accepted", v.accepted},
             {"reason", to_string(v.frame_reason)},
             {"hands_rejected", v.hands_rejected}};
  // Non-finite numbers (a corrupt frame the validator rejected) have no JSON form:
  // nlohmann writes them as null, which the parser refuses again (kWrongType).
  return j.dump();
}

FrameRecorder::~FrameRecorder() {
  (void)close();
}

bool FrameRecorder::open(const std::string& path, std::string* error) {
  (void)close();
  // A new file only (safe_file.hpp): a symlink or FIFO planted at the name is refused.
  std::string err;
  const int fd = app::create_new_file(path, &err);
  gzFile f = fd >= 0 ? gzdopen(fd, "wb6") : nullptr;
  if (f == nullptr) {
    if (fd >= 0) {
      ::close(fd);
      err = path + ": " + std::strerror(ENOMEM);
    }
    if (error != nullptr) {
      *error = "cannot create " + err;
    }
    return false;
  }
  (void)gzbuffer(f, 1U << 16);
  gz_ = f;
  path_ = path;
  first_error_.clear();
  said_ = false;
  written_ = rejected_ = 0;
  failed_.store(0, std::memory_order_relaxed);
  return true;
}

void FrameRecorder::write(const FrameCandidate& c, std::int64_t host_time_ns,
                          const Verdict& v) noexcept {
  if (gz_ == nullptr) {
    ++failed_;
    return;
  }
  try {
    std::string line = candidate_line(c, host_time_ns, v);
    line += '\n';
    const int n =
        gzwrite(static_cast<gzFile>(gz_), line.data(), static_cast<unsigned>(line.size()));
    if (n != static_cast<int>(line.size())) {
      note_failure();
      return;
    }
  } catch (...) {  // out of memory building the line: counted, the input goes on
    note_failure("out of memory");
    return;
  }
  ++written_;
  if (!v.accepted) {
    ++rejected_;
  }
}

bool FrameRecorder::close() noexcept {
  if (gz_ == nullptr) {
    return true;
  }
  const int rc = gzclose(static_cast<gzFile>(gz_));
  gz_ = nullptr;
  if (rc != Z_OK && !said_) {
    note_failure(rc == Z_ERRNO ? std::strerror(errno) : "cannot complete the gzip stream");
    --failed_;  // the file, not a frame
  }
  return rc == Z_OK;
}

void FrameRecorder::note_failure(const char* why) noexcept {
  ++failed_;
  if (said_) {
    return;
  }
  said_ = true;
  // errno is the failed write's when zlib says Z_ERRNO (it writes only when its buffer fills).
  const int e = errno;
  int zerr = Z_OK;
  const char* text = why;
  if (text == nullptr && gz_ != nullptr) {
    const char* z = gzerror(static_cast<gzFile>(gz_), &zerr);
    text = zerr == Z_ERRNO ? std::strerror(e) : z;
  }
  text = text != nullptr ? text : "write failed";
  std::fprintf(stderr, "frames: cannot write %s: %s (frames are lost from here on)\n",
               path_.c_str(), text);
  try {
    first_error_ = "cannot write " + path_ + ": " + text;
  } catch (...) {  // out of memory: said on stderr above; failed() still counts
  }
}

}  // namespace c3::comms
