// FrameRecorder: the frames of a live session as the validator saw them (issue 10 item 4),
// written as a Leap v6 recording (.v6.jsonl.gz) that `--input replay:` plays back.
//
// One line per FrameCandidate, accepted or rejected, in the order the validator took them:
//   {"id", "timestamp" (the tracker's us), "hands": [{"id", "type", "palmPosition",
//    "palmVelocity", "palmNormal", "direction", "grabStrength", "pinchStrength",
//    "confidence"}], "pointables" (extended fingers, when the source knew them),
//    "c3": {"host_ns", "accepted", "reason", "hands_rejected"}}
// Every number is written so that it reads back to the same double (nlohmann-json's
// shortest round-trip form): a replay of the file gives the validator the same candidates.
// The "c3" object is ignored by the parser (it ignores unknown fields): it flags what the
// live validator rejected and when each frame arrived (CLOCK_MONOTONIC, ns).
//
// Host only (target c3_comms_io): the input thread calls write() (zlib buffers the file;
// no RT path). Errors are values: a failed write is counted, never thrown; the first one is
// also said at once, once, on stderr with the path and the errno text (first_error()), so
// that a full disk is known when it happens, not at the end of the session.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "c3/comms/candidate.hpp"
#include "c3/comms/validator.hpp"

namespace c3::comms {

// The line for one candidate (without the line end).
std::string candidate_line(const FrameCandidate& c, std::int64_t host_time_ns, const Verdict& v);

class FrameRecorder {
 public:
  FrameRecorder() = default;
  FrameRecorder(const FrameRecorder&) = delete;
  FrameRecorder& operator=(const FrameRecorder&) = delete;
  ~FrameRecorder();

  // Creates the gzip file, which must be new (O_EXCL | O_NOFOLLOW: a file, symlink or FIFO
  // already at the path is refused, never written through); false with a message naming it.
  bool open(const std::string& path, std::string* error);
  // One line; counted as written or failed.
  void write(const FrameCandidate& c, std::int64_t host_time_ns, const Verdict& v) noexcept;
  // Flushes and closes; false if the file could not be completed.
  bool close() noexcept;

  [[nodiscard]] std::uint64_t written() const noexcept { return written_; }
  [[nodiscard]] std::uint64_t rejected() const noexcept { return rejected_; }
  // Any thread may ask (the live status reply).
  [[nodiscard]] std::uint64_t failed() const noexcept {
    return failed_.load(std::memory_order_relaxed);
  }
  // The first failure ("cannot write DIR/frames.v6.jsonl.gz: No space left on device"), ""
  // while none. Read after the input thread has stopped.
  [[nodiscard]] const std::string& first_error() const noexcept { return first_error_; }

 private:
  void note_failure(const char* why = nullptr) noexcept;

  void* gz_ = nullptr;  // gzFile
  std::string path_;
  std::string first_error_;
  bool said_ = false;  // the first failure was said on stderr
  std::uint64_t written_ = 0;
  std::uint64_t rejected_ = 0;            // of those written, frames the validator rejected
  std::atomic<std::uint64_t> failed_{0};  // written by the input thread only
};

}  // namespace c3::comms
