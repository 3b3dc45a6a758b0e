// Time on the RT side: int64 nanoseconds of CLOCK_MONOTONIC, and the timespec arithmetic
// the periodic executive needs for absolute-time sleeps.
// RT safety: all functions are RT-safe (clock_gettime is a vDSO call, no syscall, no lock).
#pragma once

#include <cstdint>
#include <ctime>

namespace c3::rt {

inline constexpr std::int64_t kNsPerSec = 1'000'000'000;

// CLOCK_MONOTONIC now, ns.
std::int64_t monotonic_ns() noexcept;

constexpr std::int64_t to_ns(const timespec& ts) noexcept {
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerSec + static_cast<std::int64_t>(ts.tv_nsec);
}

constexpr timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / kNsPerSec);
  ts.tv_nsec = static_cast<long>(ns % kNsPerSec);
  if (ts.tv_nsec < 0) {  // keep tv_nsec in [0, 1e9) for negative inputs
    ts.tv_nsec += kNsPerSec;
    ts.tv_sec -= 1;
  }
  return ts;
}

// ts + ns, normalised.
constexpr timespec add_ns(const timespec& ts, std::int64_t ns) noexcept {
  return to_timespec(to_ns(ts) + ns);
}

}  // namespace c3::rt
