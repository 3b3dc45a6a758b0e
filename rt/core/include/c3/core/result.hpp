// Errors are values. Every interface has its own status enum (`enum class XStatus`, with
// `kOk = 0` and one distinct value per failure); a function that also produces a value
// returns `Result<T, XStatus>`. No exceptions anywhere in the RT modules (ADR 0002).
//
// RT safety: Result is a trivially-copyable aggregate when T is; no allocation, no throw.
// Programming errors (calling value() on an error, an error constructed from kOk) are
// caught by C3_ASSERT in every build; in the RT core's latch mode value() then returns the
// default-constructed T and the RT task faults at its next tick (c3/core/assert.hpp).
#pragma once

#include <type_traits>
#include <utility>

#include "c3/core/assert.hpp"

namespace c3 {

template <class T, class E>
class [[nodiscard]] Result {
  static_assert(std::is_enum_v<E>, "error type must be a status enum");
  static_assert(std::is_default_constructible_v<T>, "T must be default-constructible");

 public:
  static constexpr E kOk = E{};  // by convention the zero enumerator means success

  constexpr Result(const T& value) noexcept : value_(value), error_(kOk) {}        // NOLINT
  constexpr Result(T&& value) noexcept : value_(std::move(value)), error_(kOk) {}  // NOLINT
  constexpr Result(E error) noexcept : value_(), error_(error) {                   // NOLINT
    // Use the value constructor for success; an error built from kOk would read as ok().
    (void)C3_ASSERT(error != kOk);  // the fallback is to keep it: nothing else to do here
  }

  [[nodiscard]] constexpr bool ok() const noexcept { return error_ == kOk; }
  constexpr explicit operator bool() const noexcept { return ok(); }
  [[nodiscard]] constexpr E error() const noexcept { return error_; }

  // On an error: the default-constructed T (fallback after a failed C3_ASSERT).
  [[nodiscard]] constexpr const T& value() const& noexcept {
    (void)C3_ASSERT(ok());  // value_ holds T{} on an error: that is the fallback
    return value_;
  }
  [[nodiscard]] constexpr T& value() & noexcept {
    (void)C3_ASSERT(ok());  // as above
    return value_;
  }
  [[nodiscard]] constexpr T value_or(const T& fallback) const noexcept {
    return ok() ? value_ : fallback;
  }

 private:
  T value_;
  E error_;
};

}  // namespace c3
