// Errors are values. Every interface has its own status enum (`enum class XStatus`, with
// `kOk = 0` and one distinct value per failure); a function that also produces a value
// returns `Result<T, XStatus>`. No exceptions anywhere in the RT modules (ADR 0002).
//
// RT safety: Result is a trivially-copyable aggregate when T is; no allocation, no throw.
// Programming errors (calling value() on an error) are caught by assert in debug builds.
#pragma once

#include <cassert>
#include <type_traits>
#include <utility>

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
    assert(error != kOk && "use the value constructor for success");
  }

  [[nodiscard]] constexpr bool ok() const noexcept { return error_ == kOk; }
  constexpr explicit operator bool() const noexcept { return ok(); }
  [[nodiscard]] constexpr E error() const noexcept { return error_; }

  [[nodiscard]] constexpr const T& value() const& noexcept {
    assert(ok());
    return value_;
  }
  [[nodiscard]] constexpr T& value() & noexcept {
    assert(ok());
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
