// SpscRing: fixed-capacity, lock-free single-producer/single-consumer queue. The hand-off
// between the IK and RT tasks (JointTarget), from the control API to the RT task
// (commands) and from both tasks to the non-RT logger (telemetry, events).
//
// Contract: exactly one producer thread calls try_push(); exactly one consumer thread
// calls try_pop()/size(). push on a full ring returns false, stores nothing and counts a
// drop (the producer never blocks or overwrites: the consumer sees a gap, not a torn
// record). Element type: trivially copyable, copied by value.
// RT safety: wait-free on both sides; no allocation (storage is inline); noexcept.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "c3/core/config.hpp"

namespace c3::rt {

inline constexpr std::size_t kCacheLine = 64;

template <class T, std::size_t N>
class SpscRing {
  static_assert(cfg::is_pow2(N), "capacity must be a power of two");
  static_assert(std::is_trivially_copyable_v<T>, "ring elements are copied by value");

 public:
  static constexpr std::size_t capacity() noexcept { return N; }

  // Producer side. False (and one counted drop) when full.
  bool try_push(const T& v) noexcept {
    const std::uint64_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_cache_ >= N) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (h - tail_cache_ >= N) {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[h & (N - 1)] = v;
    head_.store(h + 1, std::memory_order_release);
    return true;
  }

  // Consumer side. False when empty.
  bool try_pop(T& out) noexcept {
    const std::uint64_t t = tail_.load(std::memory_order_relaxed);
    if (t == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (t == head_cache_) {
        return false;
      }
    }
    out = slots_[t & (N - 1)];
    tail_.store(t + 1, std::memory_order_release);
    return true;
  }

  // Consumer side: pops everything, keeps only the newest element. Returns how many were
  // popped (0: out unchanged).
  std::size_t pop_latest(T& out) noexcept {
    std::size_t n = 0;
    while (try_pop(out)) {
      ++n;
    }
    return n;
  }

  // Either side; approximate while the other side runs.
  [[nodiscard]] std::size_t size() const noexcept {
    return static_cast<std::size_t>(head_.load(std::memory_order_acquire) -
                                    tail_.load(std::memory_order_acquire));
  }
  [[nodiscard]] std::uint64_t dropped() const noexcept {
    return dropped_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t pushed() const noexcept {
    return head_.load(std::memory_order_relaxed);
  }

 private:
  alignas(kCacheLine) std::atomic<std::uint64_t> head_{0};  // written by the producer
  std::uint64_t tail_cache_ = 0;                            // producer's view of tail_
  std::atomic<std::uint64_t> dropped_{0};
  alignas(kCacheLine) std::atomic<std::uint64_t> tail_{0};  // written by the consumer
  std::uint64_t head_cache_ = 0;                            // consumer's view of head_
  alignas(kCacheLine) std::array<T, N> slots_{};
};

}  // namespace c3::rt
