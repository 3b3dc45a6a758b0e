// See alloc_guard.hpp. This file is linked into every test binary as an OBJECT library so
// that its malloc/new definitions always take part in the link.
#include "c3/test/alloc_guard.hpp"

#include <cerrno>
#include <cstdlib>
#include <new>

#include <gtest/gtest.h>

#ifdef EIGEN_RUNTIME_NO_MALLOC
#include <Eigen/Core>
#endif

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define C3_GUARD_SANITIZER 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__) || defined(C3_ASAN) || \
    defined(C3_TSAN)
#ifndef C3_GUARD_SANITIZER
#define C3_GUARD_SANITIZER 1
#endif
#endif

#ifdef C3_GUARD_SANITIZER
// From <sanitizer/allocator_interface.h> (shipped with clang, not with g++; the function
// is in both compilers' sanitizer runtimes).
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*,
                                                                             std::size_t),
                                                         void (*free_hook)(const volatile void*));
#endif

namespace {

// Per-thread running totals. initial-exec: static TLS, no allocation on first access
// (a dynamic TLS access could itself call malloc and recurse).
struct ThreadTotals {
  std::uint64_t count;
  std::uint64_t bytes;
  std::size_t last_size;
};
__attribute__((tls_model("initial-exec"))) thread_local ThreadTotals t_totals{0, 0, 0};

inline void note_allocation(std::size_t size) noexcept {
  ThreadTotals& t = t_totals;
  ++t.count;
  t.bytes += size;
  t.last_size = size;
}

}  // namespace

#ifdef C3_GUARD_SANITIZER

namespace {
void sanitizer_malloc_hook(const volatile void* /*ptr*/, std::size_t size) {
  note_allocation(size);
}
void sanitizer_free_hook(const volatile void* /*ptr*/) {}

[[gnu::constructor]] void install_hooks() {
  __sanitizer_install_malloc_and_free_hooks(sanitizer_malloc_hook, sanitizer_free_hook);
}
}  // namespace

const char* c3::test::alloc_guard_mechanism() noexcept {
  return "sanitizer-hook";
}

#else  // plain build: interpose the allocator

extern "C" {
void* __libc_malloc(std::size_t size);  // NOLINT(bugprone-reserved-identifier)
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void __libc_free(void* p);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void* __libc_valloc(std::size_t size);
void* __libc_pvalloc(std::size_t size);

void* malloc(std::size_t size) {
  note_allocation(size);
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  note_allocation(n * size);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  note_allocation(size);
  return __libc_realloc(p, size);
}
void free(void* p) {
  __libc_free(p);
}
void* memalign(std::size_t alignment, std::size_t size) {
  note_allocation(size);
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  note_allocation(size);
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) {
    return EINVAL;
  }
  note_allocation(size);
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) {
    return ENOMEM;
  }
  *out = p;
  return 0;
}
void* valloc(std::size_t size) {
  note_allocation(size);
  return __libc_valloc(size);
}
void* pvalloc(std::size_t size) {
  note_allocation(size);
  return __libc_pvalloc(size);
}
}  // extern "C"

// Global operator new/delete, every form; they count through malloc/memalign above.
namespace {
void* new_impl(std::size_t size) {
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p == nullptr) {
    throw std::bad_alloc();
  }
  return p;
}
void* new_aligned_impl(std::size_t size, std::align_val_t al) {
  const auto a = static_cast<std::size_t>(al);
  void* p = nullptr;
  if (posix_memalign(&p, a < sizeof(void*) ? sizeof(void*) : a, size == 0 ? 1 : size) != 0) {
    throw std::bad_alloc();
  }
  return p;
}
}  // namespace

void* operator new(std::size_t n) {
  return new_impl(n);
}
void* operator new[](std::size_t n) {
  return new_impl(n);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  return std::malloc(n ? n : 1);
}
void* operator new(std::size_t n, std::align_val_t a) {
  return new_aligned_impl(n, a);
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return new_aligned_impl(n, a);
}
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  try {
    return new_aligned_impl(n, a);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  try {
    return new_aligned_impl(n, a);
  } catch (...) {
    return nullptr;
  }
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  std::free(p);
}

const char* c3::test::alloc_guard_mechanism() noexcept {
  return "interpose";
}

#endif  // C3_GUARD_SANITIZER

namespace c3::test {

AllocCounter::AllocCounter(bool forbid_eigen) noexcept : forbid_eigen_(forbid_eigen) {
#ifdef EIGEN_RUNTIME_NO_MALLOC
  if (forbid_eigen_) {
    eigen_was_allowed_ = Eigen::internal::is_malloc_allowed();
    Eigen::internal::set_is_malloc_allowed(false);
  }
#endif
  const ThreadTotals& t = t_totals;
  base_ = AllocStats{t.count, t.bytes, 0};
}

AllocCounter::~AllocCounter() {
#ifdef EIGEN_RUNTIME_NO_MALLOC
  if (forbid_eigen_) {
    Eigen::internal::set_is_malloc_allowed(eigen_was_allowed_);
  }
#endif
}

AllocStats AllocCounter::stats() const noexcept {
  const ThreadTotals& t = t_totals;
  AllocStats s{t.count - base_.count, t.bytes - base_.bytes, 0};
  // The size of the most recent allocation is the best hint available without a log.
  s.last_size = s.count > 0 ? t.last_size : 0;
  return s;
}

NoAllocGuard::NoAllocGuard(SourceLoc where) noexcept : where_(where) {}

NoAllocGuard::~NoAllocGuard() {
  const AllocStats s = counter_.stats();  // read before gtest allocates for its message
  if (s.count != 0) {
    ADD_FAILURE_AT(where_.file, where_.line)
        << s.count << " heap allocation(s), " << s.bytes
        << " bytes, inside a no-allocation scope (last one " << s.last_size
        << " bytes; guard mechanism: " << alloc_guard_mechanism() << ")";
  }
}

}  // namespace c3::test
