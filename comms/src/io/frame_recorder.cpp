#include "c3/comms/frame_recorder.hpp"

#include <zlib.h>

#include <nlohmann/json.hpp>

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
  gzFile f = gzopen(path.c_str(), "wb6");
  if (f == nullptr) {
    if (error != nullptr) {
      *error = "cannot create " + path;
    }
    return false;
  }
  (void)gzbuffer(f, 1U << 16);
  gz_ = f;
  written_ = rejected_ = failed_ = 0;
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
      ++failed_;
      return;
    }
  } catch (...) {  // out of memory building the line: counted, the input goes on
    ++failed_;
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
  return rc == Z_OK;
}

}  // namespace c3::comms
