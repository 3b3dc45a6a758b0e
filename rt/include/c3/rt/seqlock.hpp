// Seqlock<T>: one writer publishes a value; any number of readers take consistent
// snapshots without ever blocking the writer. Used for the controller status (RT task ->
// control API) and the commanded joint state the IK task captures its clutch reference
// from.
//
// The value is stored as relaxed atomic 64-bit words, so a reader racing the writer reads
// a torn copy that it then discards (sequence check) without any formal data race (TSan
// clean, no UB).
// RT safety: store() is wait-free (for the single writer); load() retries while a write is
// in progress, so call it from non-RT threads or use try_load() (one attempt) on RT paths.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace c3::rt {

template <class T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>);
  static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;

 public:
  Seqlock() noexcept { store(T{}); }

  // Single writer.
  void store(const T& v) noexcept {
    std::array<std::uint64_t, kWords> buf{};
    std::memcpy(buf.data(), &v, sizeof(T));
    // Odd: write in progress. The acquire half of the RMW keeps the data stores below it;
    // release data stores make a reader that sees one of them also see the odd sequence
    // (no fences: ThreadSanitizer does not model them; on x86 these are plain moves).
    seq_.fetch_add(1, std::memory_order_acq_rel);
    for (std::size_t i = 0; i < kWords; ++i) {
      words_[i].store(buf[i], std::memory_order_release);
    }
    seq_.fetch_add(1, std::memory_order_release);
  }

  // One attempt; false if a write was in progress (out unchanged).
  bool try_load(T& out) const noexcept {
    const std::uint64_t s0 = seq_.load(std::memory_order_acquire);
    if ((s0 & 1U) != 0) {
      return false;
    }
    std::array<std::uint64_t, kWords> buf{};
    for (std::size_t i = 0; i < kWords; ++i) {
      // Acquire loads keep the sequence re-check below them.
      buf[i] = words_[i].load(std::memory_order_acquire);
    }
    if (seq_.load(std::memory_order_relaxed) != s0) {
      return false;
    }
    std::memcpy(static_cast<void*>(&out), buf.data(), sizeof(T));
    return true;
  }

  // Retries until consistent (the writer holds the line for a few hundred ns at most).
  T load() const noexcept {
    T out{};
    while (!try_load(out)) {
    }
    return out;
  }

 private:
  alignas(64) std::atomic<std::uint64_t> seq_{0};
  std::array<std::atomic<std::uint64_t>, kWords> words_{};
};

}  // namespace c3::rt
