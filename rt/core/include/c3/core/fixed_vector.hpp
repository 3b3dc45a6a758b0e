// A vector with its capacity fixed at compile time and its storage inline: the
// container for results whose size varies but is bounded (IK candidates, zone vertices).
//
// RT safety: never allocates, never throws. push_back() on a full vector returns false and
// changes nothing. Indexing out of range, back() or pop_back() on an empty vector are
// programming errors (C3_ASSERT, on in every build): in the RT core's latch mode the call
// returns element 0 (a valid, unspecified element) or does nothing, and the RT task
// faults at its next tick (c3/core/assert.hpp).
#pragma once

#include <array>
#include <cstddef>
#include <type_traits>

#include "c3/core/assert.hpp"

namespace c3 {

template <class T, std::size_t N>
class FixedVector {
  static_assert(std::is_trivially_destructible_v<T>, "FixedVector holds plain data only");
  static_assert(std::is_default_constructible_v<T>);
  static_assert(N > 0, "the assert fallback returns element 0");

 public:
  // The standard container names, so that std algorithms and range-for see a container.
  using value_type = T;             // NOLINT(readability-identifier-naming)
  using iterator = T*;              // NOLINT(readability-identifier-naming)
  using const_iterator = const T*;  // NOLINT(readability-identifier-naming)

  static constexpr std::size_t capacity() noexcept { return N; }
  [[nodiscard]] constexpr std::size_t size() const noexcept { return size_; }
  [[nodiscard]] constexpr bool empty() const noexcept { return size_ == 0; }
  constexpr void clear() noexcept { size_ = 0; }

  // Returns false (and stores nothing) when full.
  [[nodiscard]] constexpr bool push_back(const T& v) noexcept {
    if (size_ == N) {
      return false;
    }
    data_[size_++] = v;
    return true;
  }

  constexpr void pop_back() noexcept {
    if (C3_ASSERT(size_ > 0)) {
      --size_;
    }
  }

  // Shrinks or grows (value-initialising new elements) up to capacity; returns false and
  // changes nothing if n > capacity.
  [[nodiscard]] constexpr bool resize(std::size_t n) noexcept {
    if (n > N) {
      return false;
    }
    for (std::size_t i = size_; i < n; ++i) {
      data_[i] = T{};
    }
    size_ = n;
    return true;
  }

  constexpr T& operator[](std::size_t i) noexcept { return data_[C3_ASSERT(i < size_) ? i : 0]; }
  constexpr const T& operator[](std::size_t i) const noexcept {
    return data_[C3_ASSERT(i < size_) ? i : 0];
  }
  constexpr T& back() noexcept { return data_[C3_ASSERT(size_ > 0) ? size_ - 1 : 0]; }
  constexpr const T& back() const noexcept { return data_[C3_ASSERT(size_ > 0) ? size_ - 1 : 0]; }

  constexpr T* begin() noexcept { return data_.data(); }
  constexpr T* end() noexcept { return data_.data() + size_; }
  constexpr const T* begin() const noexcept { return data_.data(); }
  constexpr const T* end() const noexcept { return data_.data() + size_; }
  constexpr T* data() noexcept { return data_.data(); }
  constexpr const T* data() const noexcept { return data_.data(); }

 private:
  std::array<T, N> data_{};
  std::size_t size_ = 0;
};

}  // namespace c3
