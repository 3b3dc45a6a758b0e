// FrameSource: where the IK task gets hand frames from. Implemented by the in-process
// mailbox and by the POSIX shared-memory mailbox reader (comms), and by test doubles.
//
// RT safety: wait_next() is called by the IK task (SCHED_FIFO). Implementations must not
// allocate, throw or take a lock; blocking is allowed only inside wait_next() itself, for
// at most timeout_ns (e.g. a futex wait on the mailbox sequence number).
#pragma once

#include <cstdint>

#include "c3/comms/hand_frame.hpp"

namespace c3::comms {

enum class [[nodiscard]] WaitStatus : std::uint8_t{
    kOk = 0,   // out holds a frame with sequence > after_seq (the newest one)
    kTimeout,  // nothing newer within timeout_ns
    kClosed,   // the source is gone (writer exited, shm unmapped); stop waiting
    kCorrupt,  // the shared region failed its magic/version/size check
};

const char* to_string(WaitStatus s) noexcept;

class FrameSource {
 public:
  FrameSource() = default;
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;
  virtual ~FrameSource() = default;

  // Waits until a frame newer than after_seq is available, up to timeout_ns (0: poll),
  // and copies the newest one into out. Frames in between may be skipped: the caller
  // counts skips from the sequence numbers.
  virtual WaitStatus wait_next(std::uint64_t after_seq, std::int64_t timeout_ns,
                               HandFrame& out) noexcept = 0;
};

}  // namespace c3::comms
