// C3_ASSERT: a programming-error check that stays on in every build (NDEBUG or not), and
// on the RT path ends in a safe stop instead of an abort (ADR 0075).
//
//   if (!C3_ASSERT(i < n)) { return fallback; }   // the call site's safe fallback
//
// C3_ASSERT(cond) evaluates cond exactly once (side effects are kept in every build) and
// is a bool: true when it holds. When it does not hold, the site (file, line, expression:
// static strings) is recorded in a process-wide lock-free latch, and then:
//  - default mode (no RT core armed): the site is written to stderr with write(2) and the
//    process aborts, as assert() would in a debug build;
//  - latch mode (an RT core is running: a Controller exists, ScopedAssertLatch): nothing
//    else; C3_ASSERT returns false, the call site takes its fallback, and the RT task takes
//    the latch at a fixed point of its next tick and enters Fault (FaultReason::kAssert:
//    quick stop, servos off, the site in status and events).
// The first failure since the latch was last taken is kept (its site); later ones only
// count, so a repeating failure cannot overwrite the one that started it.
//
// RT safety: the check and the latch are lock-free, allocation-free and noexcept (atomics
// only); the default mode's write(2) + abort() is the end of the process. Asserts are for
// programming errors only (ADR 0002): inputs, hardware and bus conditions are statuses.
#pragma once

#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <cstring>

namespace c3 {

// Where a C3_ASSERT failed. Pointers to string literals (never freed, never copied).
struct AssertSite {
  const char* file = nullptr;
  int line = 0;
  const char* expr = nullptr;
  [[nodiscard]] bool empty() const noexcept { return file == nullptr; }
};

namespace assert_detail {

// Latch states: the first failure claims it (kWriting), fills the site, publishes it.
inline constexpr int kEmpty = 0;
inline constexpr int kWriting = 1;
inline constexpr int kFull = 2;

struct Latch {
  std::atomic<int> state{kEmpty};
  std::atomic<const char*> file{nullptr};
  std::atomic<int> line{0};
  std::atomic<const char*> expr{nullptr};
  std::atomic<std::uint64_t> failures{0};  // every failure, in every mode, ever
  std::atomic<int> armed{0};               // > 0: latch mode (ScopedAssertLatch count)
};

inline Latch& latch() noexcept {
  static Latch l;  // constant-initialised: no guard, no allocation
  return l;
}

inline void write_all(const char* s) noexcept {
  std::size_t n = std::strlen(s);
  while (n > 0) {
    const ssize_t w = ::write(STDERR_FILENO, s, n);
    if (w <= 0) {
      return;  // stderr closed or broken: nothing left to tell, abort anyway
    }
    s += w;
    n -= static_cast<std::size_t>(w);
  }
}

inline void write_site_and_abort(const char* file, int line, const char* expr) noexcept {
  // No printf: it may allocate or lock; the line number is formatted by hand.
  char num[16];
  std::size_t i = sizeof num;
  num[--i] = '\0';
  unsigned v = line < 0 ? 0U : static_cast<unsigned>(line);
  do {
    num[--i] = static_cast<char>('0' + v % 10U);
    v /= 10U;
  } while (v != 0U && i > 0);
  write_all("C3_ASSERT failed: ");
  write_all(file);
  write_all(":");
  write_all(num + i);
  write_all(": ");
  write_all(expr);
  write_all("\n");
  std::abort();
}

// The failure path (never inlined into the caller's hot path). Always returns false.
[[gnu::cold, gnu::noinline]] inline bool fail(const char* file, int line,
                                              const char* expr) noexcept {
  Latch& l = latch();
  l.failures.fetch_add(1, std::memory_order_relaxed);
  int expected = kEmpty;
  if (l.state.compare_exchange_strong(expected, kWriting, std::memory_order_acquire,
                                      std::memory_order_relaxed)) {
    l.file.store(file, std::memory_order_relaxed);
    l.line.store(line, std::memory_order_relaxed);
    l.expr.store(expr, std::memory_order_relaxed);
    l.state.store(kFull, std::memory_order_release);
  }
  if (l.armed.load(std::memory_order_acquire) <= 0) {
    write_site_and_abort(file, line, expr);
  }
  return false;
}

}  // namespace assert_detail

// Latch mode while at least one of these is alive (the RT core holds one from its
// construction on). Non-RT (construction and destruction only).
class ScopedAssertLatch {
 public:
  ScopedAssertLatch() noexcept {
    assert_detail::latch().armed.fetch_add(1, std::memory_order_acq_rel);
  }
  ~ScopedAssertLatch() { assert_detail::latch().armed.fetch_sub(1, std::memory_order_acq_rel); }
  ScopedAssertLatch(const ScopedAssertLatch&) = delete;
  ScopedAssertLatch& operator=(const ScopedAssertLatch&) = delete;
};

[[nodiscard]] inline bool assert_latch_armed() noexcept {
  return assert_detail::latch().armed.load(std::memory_order_acquire) > 0;
}

// Takes the latched site (true, `out` filled, latch empty again) or returns false when no
// failure was latched since the last take. RT-safe: the RT task calls it once per tick.
[[nodiscard]] inline bool take_assert(AssertSite& out) noexcept {
  assert_detail::Latch& l = assert_detail::latch();
  if (l.state.load(std::memory_order_acquire) != assert_detail::kFull) {
    return false;
  }
  out.file = l.file.load(std::memory_order_relaxed);
  out.line = l.line.load(std::memory_order_relaxed);
  out.expr = l.expr.load(std::memory_order_relaxed);
  l.state.store(assert_detail::kEmpty, std::memory_order_release);
  return true;
}

// Failures since the process started (all modes; for status and tests).
[[nodiscard]] inline std::uint64_t assert_failures() noexcept {
  return assert_detail::latch().failures.load(std::memory_order_relaxed);
}

}  // namespace c3

// Deliberately not tied to NDEBUG. `cond` is evaluated once, in every build.
#define C3_ASSERT(cond) \
  (static_cast<bool>(cond) ? true : ::c3::assert_detail::fail(__FILE__, __LINE__, #cond))
