#include "c3/comms/mailbox.hpp"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstddef>
#include <cstring>
#include <ctime>

#include "c3/kin/robot.hpp"

namespace c3::comms {

namespace {

constexpr std::int64_t kNsPerSec = 1'000'000'000;

// Waits while *word == expected, until woken or the absolute CLOCK_MONOTONIC deadline.
void futex_wait_until(const std::atomic<std::uint32_t>* word, std::uint32_t expected,
                      std::int64_t deadline_ns, bool shared) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerSec);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerSec);
  const int op = FUTEX_WAIT_BITSET | (shared ? 0 : FUTEX_PRIVATE_FLAG);
  // Result ignored on purpose: woken, EAGAIN (value changed), ETIMEDOUT and EINTR all
  // send the caller back to re-read the slot and its deadline.
  (void)syscall(SYS_futex, static_cast<const void*>(word), op, expected, &ts, nullptr,
                FUTEX_BITSET_MATCH_ANY);
}

void futex_wake_all(const std::atomic<std::uint32_t>* word, bool shared) noexcept {
  const int op = FUTEX_WAKE | (shared ? 0 : FUTEX_PRIVATE_FLAG);
  // Result ignored on purpose: the number of woken waiters does not matter (none is
  // fine), and the only errors (EFAULT, EINVAL) would be a bad word address, which the
  // mailbox's own slot rules out.
  (void)syscall(SYS_futex, static_cast<const void*>(word), op, INT_MAX, nullptr, nullptr, 0);
}

enum class Load : std::uint8_t { kFrame, kEmpty, kBusy, kTorn };

Load load_once(const SeqlockSlot& slot, HandFrame& out, std::uint32_t& seq_seen) noexcept {
  const std::uint32_t s1 = slot.seq.load(std::memory_order_acquire);
  seq_seen = s1;
  if ((s1 & 1U) != 0) {
    return Load::kBusy;
  }
  // Acquire loads: if any word comes from a newer write, that write's odd sequence store
  // happens-before the re-read below, which then differs from s1 (no fences needed; on
  // x86 these are plain loads).
  std::array<std::uint64_t, SeqlockSlot::kWords> buf;
  for (std::size_t i = 0; i < SeqlockSlot::kWords; ++i) {
    buf[i] = slot.words[i].load(std::memory_order_acquire);
  }
  const std::uint64_t pub = slot.published.load(std::memory_order_acquire);
  const std::uint32_t s2 = slot.seq.load(std::memory_order_relaxed);
  if (s1 != s2) {
    seq_seen = s2;
    return Load::kTorn;
  }
  if (pub == 0) {
    return Load::kEmpty;
  }
  // The bytes may come from another process: make every bool a valid bool before the
  // object representation becomes a HandFrame (any other byte pattern is a valid value).
  auto* bytes = reinterpret_cast<unsigned char*>(buf.data());
  for (std::size_t h = 0; h < kin::kHands; ++h) {
    unsigned char& p =
        bytes[offsetof(HandFrame, hands) + h * sizeof(HandSample) + offsetof(HandSample, present)];
    p = p != 0 ? 1 : 0;
  }
  std::memcpy(static_cast<void*>(&out), buf.data(), sizeof(HandFrame));  // trivially copyable
  return Load::kFrame;
}

}  // namespace

std::int64_t monotonic_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerSec + static_cast<std::int64_t>(ts.tv_nsec);
}

namespace seqlock {

void store(SeqlockSlot& slot, const HandFrame& f, bool shared) noexcept {
  std::array<std::uint64_t, SeqlockSlot::kWords> buf{};
  std::memcpy(buf.data(), &f, sizeof(HandFrame));
  const std::uint32_t s = slot.seq.load(std::memory_order_relaxed);
  slot.seq.store(s + 1, std::memory_order_relaxed);
  // Release stores: each word carries "the sequence is odd" to a reader that sees it.
  for (std::size_t i = 0; i < SeqlockSlot::kWords; ++i) {
    slot.words[i].store(buf[i], std::memory_order_release);
  }
  slot.published.store(slot.published.load(std::memory_order_relaxed) + 1,
                       std::memory_order_release);
  slot.seq.store(s + 2, std::memory_order_release);
  futex_wake_all(&slot.seq, shared);
}

bool try_load(const SeqlockSlot& slot, HandFrame& out, std::uint32_t& seq_seen) noexcept {
  return load_once(slot, out, seq_seen) == Load::kFrame;
}

WaitStatus wait_next(const SeqlockSlot& slot, std::uint64_t after_seq, std::int64_t timeout_ns,
                     HandFrame& out, bool shared) noexcept {
  const std::int64_t deadline = timeout_ns > 0 ? monotonic_now_ns() + timeout_ns : 0;
  int torn_retries = 0;
  for (;;) {
    std::uint32_t seen = 0;
    HandFrame f;
    const Load r = load_once(slot, f, seen);
    if (r == Load::kFrame && f.sequence > after_seq) {
      out = f;
      return WaitStatus::kOk;
    }
    // A torn read means a newer frame was just completed or is being written: read again
    // at once, but a bounded number of times, then sleep on the word like a busy slot.
    if (r == Load::kTorn && (seen & 1U) == 0 && ++torn_retries < 64) {
      continue;
    }
    if (slot.closed.load(std::memory_order_acquire) != 0) {
      return WaitStatus::kClosed;
    }
    if (timeout_ns <= 0 || monotonic_now_ns() >= deadline) {
      return WaitStatus::kTimeout;
    }
    futex_wait_until(&slot.seq, seen, deadline, shared);
  }
}

void close(SeqlockSlot& slot, bool shared) noexcept {
  slot.closed.store(1, std::memory_order_release);
  // Move the word (staying even) so that a reader about to sleep on it returns at once.
  slot.seq.fetch_add(2, std::memory_order_acq_rel);
  futex_wake_all(&slot.seq, shared);
}

}  // namespace seqlock

bool FrameMailbox::read_latest(HandFrame& out) const noexcept {
  for (int attempt = 0; attempt < 64; ++attempt) {
    std::uint32_t seen = 0;
    HandFrame f;
    const Load r = load_once(slot_, f, seen);
    if (r == Load::kFrame) {
      out = f;
      return true;
    }
    if (r == Load::kEmpty) {
      return false;
    }
  }
  return false;  // a writer kept the slot busy; the caller asks again later
}

}  // namespace c3::comms
