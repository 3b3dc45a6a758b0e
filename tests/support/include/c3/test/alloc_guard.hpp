// Allocation guard for tests (after Drake's LimitMalloc): fails the test when anything
// allocates on the calling thread inside a guarded scope.
//
// How allocations are seen:
//  - plain builds: this library replaces the global operator new/delete (every form) and
//    the malloc family (malloc, calloc, realloc, free, memalign, posix_memalign,
//    aligned_alloc, valloc, pvalloc), forwarding to glibc's __libc_* allocator;
//  - ASan/TSan builds: the sanitizer owns malloc and operator new, so the guard installs
//    the sanitizer's malloc hook instead, which sees every allocation of both.
// Counting is per thread: another thread allocating does not trip this thread's guard.
// With EIGEN_RUNTIME_NO_MALLOC the guard also forbids Eigen's heap use, so a dynamic Eigen
// matrix asserts at the offending line in debug builds (counting catches it in NDEBUG).
//
// Usage:
//   { c3::test::NoAllocGuard g; rt_step(); }      // ADD_FAILURE on allocation
//   c3::test::AllocCounter c; work(); c.count();   // count only (for the guard's own tests)
#pragma once

#include <cstddef>
#include <cstdint>

namespace c3::test {

struct AllocStats {
  std::uint64_t count = 0;    // allocations seen on this thread while armed
  std::uint64_t bytes = 0;    // bytes requested
  std::size_t last_size = 0;  // size of the most recent one, a hint to find it
};

// Counts allocations on the calling thread from construction until count() is read or the
// object is destroyed. Nests: an inner counter does not reset an outer one.
class AllocCounter {
 public:
  explicit AllocCounter(bool forbid_eigen = true) noexcept;
  ~AllocCounter();
  AllocCounter(const AllocCounter&) = delete;
  AllocCounter& operator=(const AllocCounter&) = delete;

  [[nodiscard]] AllocStats stats() const noexcept;
  [[nodiscard]] std::uint64_t count() const noexcept { return stats().count; }

 private:
  AllocStats base_{};
  bool forbid_eigen_;
  bool eigen_was_allowed_ = true;
};

// Where a guard was created. (std::source_location is not usable with clang 14 on
// libstdc++ 12; the builtins are, on both compilers.)
struct SourceLoc {
  const char* file = __builtin_FILE();
  int line = __builtin_LINE();
};

// An AllocCounter that reports a GoogleTest failure at its construction site if anything
// allocated by the time it is destroyed.
class NoAllocGuard {
 public:
  explicit NoAllocGuard(SourceLoc where = {__builtin_FILE(), __builtin_LINE()}) noexcept;
  ~NoAllocGuard();
  NoAllocGuard(const NoAllocGuard&) = delete;
  NoAllocGuard& operator=(const NoAllocGuard&) = delete;

  [[nodiscard]] std::uint64_t count() const noexcept { return counter_.count(); }

 private:
  SourceLoc where_;
  AllocCounter counter_;
};

// Which mechanism is in use: "interpose" (replaced malloc/new) or "sanitizer-hook".
const char* alloc_guard_mechanism() noexcept;

}  // namespace c3::test
