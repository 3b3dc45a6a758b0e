// The newest-frame mailbox: a single-slot seqlock holding one HandFrame, written by one
// input thread and read by the IK task, which sleeps on the sequence word (futex) until a
// frame newer than the one it has arrives. Older frames are overwritten, never queued:
// the controller always works on the newest pose and counts skips from HandFrame::sequence.
//
// SeqlockSlot is the shared layout (also placed in POSIX shared memory, shm_mailbox.hpp);
// FrameMailbox is the in-process mailbox and a FrameSource.
//
// Concurrency: exactly one writer per slot; any number of readers. The payload is copied
// as 64-bit atomic words, stored with release and loaded with acquire (a seqlock without
// fences, after Boehm, "Can seqlocks get along with programming language memory
// models?"), so it is data-race free under the C++ memory model and understood by
// ThreadSanitizer; on x86 every one of these is a plain move.
// RT safety: read and wait paths never allocate, lock or throw; wait_next() blocks only
// in futex(FUTEX_WAIT_BITSET) up to its deadline. A reader that finds a write in progress
// sleeps on the futex instead of spinning, so a preempted writer cannot be starved by a
// higher-priority reader on the same CPU. publish() is wait-free apart from one
// futex(FUTEX_WAKE) syscall.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "c3/comms/frame_source.hpp"
#include "c3/comms/hand_frame.hpp"

namespace c3::comms {

struct SeqlockSlot {
  static constexpr std::size_t kWords = (sizeof(HandFrame) + 7) / 8;

  // Even: stable; odd: a write is in progress. Also the futex word. 32 bits because a
  // futex is 32 bits; it wraps harmlessly (readers compare for equality only).
  alignas(64) std::atomic<std::uint32_t> seq{0};
  std::atomic<std::uint32_t> closed{0};  // 1: the writer has gone for good
  std::atomic<std::uint64_t> published{0};
  alignas(64) std::array<std::atomic<std::uint64_t>, kWords> words{};
};

static_assert(std::atomic<std::uint32_t>::is_always_lock_free &&
                  std::atomic<std::uint64_t>::is_always_lock_free,
              "the seqlock needs lock-free atomics (also across processes)");
static_assert(sizeof(std::atomic<std::uint32_t>) == 4, "futex word must be 32 bits");

namespace seqlock {

// Writer: stores f and wakes every waiter. shared = the slot is in shared memory.
void store(SeqlockSlot& slot, const HandFrame& f, bool shared) noexcept;

// Reader: one attempt. Returns true and fills out if a complete, untorn frame was read
// (and at least one was ever published); seq_seen receives the sequence word it saw
// (odd when a write was in progress).
bool try_load(const SeqlockSlot& slot, HandFrame& out, std::uint32_t& seq_seen) noexcept;

// The FrameSource wait on a slot (see frame_source.hpp). A frame is newer when its
// HandFrame::sequence > after_seq.
WaitStatus wait_next(const SeqlockSlot& slot, std::uint64_t after_seq, std::int64_t timeout_ns,
                     HandFrame& out, bool shared) noexcept;

// Marks the slot closed and wakes every waiter.
void close(SeqlockSlot& slot, bool shared) noexcept;

}  // namespace seqlock

// CLOCK_MONOTONIC now, ns (comms cannot depend on c3_rt, which depends on it).
std::int64_t monotonic_now_ns() noexcept;

// In-process newest-frame mailbox.
class FrameMailbox final : public FrameSource {
 public:
  FrameMailbox() = default;

  // Writer side (one thread). Copies f in; frames must carry increasing sequence numbers.
  void publish(const HandFrame& f) noexcept { seqlock::store(slot_, f, false); }
  // No more frames will come: waiters return kClosed (after reading any newer frame).
  void close() noexcept { seqlock::close(slot_, false); }
  // Allows publishing again after close() (a restarted source).
  void reopen() noexcept { slot_.closed.store(0, std::memory_order_release); }

  // Reader side (any thread; RT-safe).
  WaitStatus wait_next(std::uint64_t after_seq, std::int64_t timeout_ns,
                       HandFrame& out) noexcept override {
    return seqlock::wait_next(slot_, after_seq, timeout_ns, out, false);
  }
  // Newest frame without waiting; false if none was ever published.
  bool read_latest(HandFrame& out) const noexcept;
  [[nodiscard]] std::uint64_t published() const noexcept {
    return slot_.published.load(std::memory_order_relaxed);
  }
  [[nodiscard]] bool closed() const noexcept {
    return slot_.closed.load(std::memory_order_acquire) != 0;
  }

 private:
  SeqlockSlot slot_{};
};

}  // namespace c3::comms
