// Parameter declarations: one per configurable field, written once beside the config struct
// that owns it (ADR 0070). A declaration is the TOML key, its type, the unit the TOML value
// is written in, the scale from that unit to the field's (SI) unit, the allowed range, a
// doc line, the scope (deployed or offline) and the field it sets. The default is the
// struct's initialiser: it is never repeated here.
//
// From one table of declarations (a constexpr std::array<Param<S>, N> next to struct S):
//  - the struct's validate() checks every range with check_ranges() (below),
//  - the app's ConfigSchema binds the keys to a config file (firmware/app), checking each
//    value with the same in_range() before it is stored,
//  - --print-config and docs/config.md are printed.
// So the range a file is refused with IS the range validate() enforces, by construction.
//
// A table is a constexpr array of plain descriptors (string views, numbers, captureless
// function pointers): no object with state, so kin, which has no globals, can hold one.
//
// Units: a declaration's range is written in its TOML unit; field = TOML value x scale.
// Host code at start-up; in_range() and the accessors are RT-safe, check_ranges() is not
// (its error holds strings). No exceptions.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "c3/core/config_error.hpp"

namespace c3::params {

enum class Kind : std::uint8_t {
  kFloat,   // a number (TOML float or integer)
  kInt,     // a TOML integer
  kBool,    // true / false
  kFloats,  // a fixed-length array of numbers, each with the same scale and range
  kText,    // a string
  kTexts,   // an array of strings
};

// Deployed: read by a live controller. Offline: read only by the simulation report
// (report.*, sim.*); a live run neither validates nor applies them (ADR 0072).
enum class Scope : std::uint8_t { kDeployed, kOffline };

inline constexpr double kInf = std::numeric_limits<double>::infinity();
// Scales of the common TOML units to SI.
inline constexpr double kDeg = std::numbers::pi / 180.0;  // deg -> rad
inline constexpr double kMs = 1e-3;                       // ms -> s
inline constexpr double kMsToNs = 1e6;                    // ms -> ns
inline constexpr double kMilli = 1e-3;                    // mrad -> rad, mm -> m

// An interval in the declaration's TOML unit; either end open or closed.
struct Range {
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;
  bool hi_open = false;
};
constexpr Range any() {
  return {};
}
constexpr Range closed(double lo, double hi) {  // [lo, hi]
  return {lo, hi, false, false};
}
constexpr Range above(double lo, double hi) {  // (lo, hi]
  return {lo, hi, true, false};
}
constexpr Range below(double lo, double hi) {  // [lo, hi)
  return {lo, hi, false, true};
}

template <class S>
struct Param {
  std::string_view key;  // dotted TOML key
  Kind kind = Kind::kFloat;
  std::string_view unit;  // of the TOML value ("ms", "deg", ""); the field is SI
  double scale = 1.0;     // field value = TOML value x scale (> 0)
  Range range{};          // TOML unit
  std::string_view doc;
  Scope scope = Scope::kDeployed;
  std::size_t count = 1;  // elements of a kFloats array
  bool integral = false;  // the field holds integers: TOML x scale is rounded to nearest
  double (*get)(const S&, std::size_t) = nullptr;    // numeric and bool kinds
  void (*set)(S&, std::size_t, double) = nullptr;    // the value in the field's unit
  std::string* (*text)(S&) = nullptr;                // kText
  std::vector<std::string>* (*texts)(S&) = nullptr;  // kTexts

  [[nodiscard]] constexpr bool numeric() const {
    return kind == Kind::kFloat || kind == Kind::kInt || kind == Kind::kFloats;
  }
  // Fluent modifiers for the table.
  [[nodiscard]] constexpr Param scaled(double s) const {
    Param p = *this;
    p.scale = s;
    return p;
  }
  [[nodiscard]] constexpr Param offline() const {
    Param p = *this;
    p.scope = Scope::kOffline;
    return p;
  }
};

// --- field access through a member path (&A::b, &B::c, ...) ------------------------
namespace detail {

template <class T, class C>
C class_of(T C::*);

template <auto M, auto... Rest, class S>
constexpr auto& follow(S& s) {
  if constexpr (sizeof...(Rest) == 0) {
    return s.*M;
  } else {
    return follow<Rest...>(s.*M);
  }
}

template <class F>
constexpr std::size_t extent() {
  if constexpr (std::is_arithmetic_v<F>) {
    return 1;
  } else if constexpr (requires { std::tuple_size<F>::value; }) {
    return std::tuple_size<F>::value;
  } else if constexpr (requires { F::SizeAtCompileTime; }) {
    return static_cast<std::size_t>(F::SizeAtCompileTime);  // Eigen fixed vectors
  } else {
    return F::size();  // c3::Vec3
  }
}

// Element i of an array field (std::array: size_t; Eigen: its signed Index).
template <class F>
constexpr auto index(std::size_t i) {
  if constexpr (requires { typename F::Index; }) {
    return static_cast<typename F::Index>(i);
  } else {
    return i;
  }
}

template <class F>
constexpr double read(const F& f, std::size_t i) {
  if constexpr (std::is_arithmetic_v<F>) {
    (void)i;  // a scalar has one element
    return static_cast<double>(f);
  } else {
    return static_cast<double>(f[index<F>(i)]);
  }
}

// Integers: the loader has rounded v and checked it with in_range(), whose range fits T.
// A value T cannot hold (a caller setting a field in code) saturates instead of being the
// undefined float-to-integer conversion; reading the field back shows it.
template <class T>
void store(T& f, double v) {
  if constexpr (std::is_same_v<T, bool>) {
    f = v != 0.0;
  } else if constexpr (std::is_integral_v<T>) {
    constexpr auto kLo = static_cast<double>(std::numeric_limits<T>::lowest());
    constexpr auto kHi = static_cast<double>(std::numeric_limits<T>::max());
    if (!(v >= kLo)) {
      f = std::isnan(v) ? T{} : std::numeric_limits<T>::lowest();
    } else if (v >= kHi) {
      f = std::numeric_limits<T>::max();
    } else {
      f = static_cast<T>(v);
    }
  } else {
    f = static_cast<T>(v);
  }
}

template <class F>
void write(F& f, std::size_t i, double v) {
  if constexpr (std::is_arithmetic_v<F>) {
    (void)i;  // a scalar has one element
    store(f, v);
  } else {
    store(f[index<F>(i)], v);
  }
}

template <auto M, auto... Rest>
struct RootOf {
  using type = decltype(class_of(M));  // NOLINT(readability-identifier-naming): type-trait name
};
template <auto... Path>
using Root = typename RootOf<Path...>::type;

template <auto... Path>
using FieldOf = std::remove_cvref_t<decltype(follow<Path...>(std::declval<Root<Path...>&>()))>;

template <class F>
constexpr bool integral_elem() {
  if constexpr (std::is_arithmetic_v<F>) {
    return std::is_integral_v<F> && !std::is_same_v<F, bool>;
  } else {
    using E = std::remove_cvref_t<decltype(std::declval<F&>()[0])>;
    return std::is_integral_v<E>;
  }
}

// What every entry states; the caller says how the value is reached.
template <class S>
constexpr Param<S> head(std::string_view key, Kind kind, std::string_view unit, Range range,
                        std::string_view doc) {
  Param<S> p;
  p.key = key;
  p.kind = kind;
  p.unit = unit;
  p.range = range;
  p.doc = doc;
  return p;
}

template <auto... Path>
constexpr Param<Root<Path...>> make(std::string_view key, Kind kind, std::string_view unit,
                                    Range range, std::string_view doc) {
  using S = Root<Path...>;
  using F = FieldOf<Path...>;
  Param<S> p = head<S>(key, kind, unit, range, doc);
  p.count = extent<F>();
  p.integral = integral_elem<F>();
  p.get = [](const S& s, std::size_t i) { return read(follow<Path...>(s), i); };
  p.set = [](S& s, std::size_t i, double v) { write(follow<Path...>(s), i, v); };
  return p;
}

}  // namespace detail

// A number (TOML float or integer) for a floating-point or integer field.
template <auto... Path>
constexpr auto number(std::string_view key, std::string_view unit, Range range,
                      std::string_view doc) {
  return detail::make<Path...>(key, Kind::kFloat, unit, range, doc);
}
// A TOML integer for an integer field.
template <auto... Path>
constexpr auto integer(std::string_view key, std::string_view unit, Range range,
                       std::string_view doc) {
  static_assert(detail::integral_elem<detail::FieldOf<Path...>>());
  return detail::make<Path...>(key, Kind::kInt, unit, range, doc);
}
template <auto... Path>
constexpr auto flag(std::string_view key, std::string_view doc) {
  return detail::make<Path...>(key, Kind::kBool, "", any(), doc);
}
// A fixed-length array (std::array or a fixed Eigen vector) of numbers.
template <auto... Path>
constexpr auto numbers(std::string_view key, std::string_view unit, Range range,
                       std::string_view doc) {
  return detail::make<Path...>(key, Kind::kFloats, unit, range, doc);
}
template <auto... Path>
constexpr auto text(std::string_view key, std::string_view doc) {
  using S = detail::Root<Path...>;
  Param<S> p = detail::head<S>(key, Kind::kText, "", any(), doc);
  p.text = [](S& s) { return &detail::follow<Path...>(s); };
  return p;
}
template <auto... Path>
constexpr auto texts(std::string_view key, std::string_view doc) {
  using S = detail::Root<Path...>;
  Param<S> p = detail::head<S>(key, Kind::kTexts, "", any(), doc);
  p.texts = [](S& s) { return &detail::follow<Path...>(s); };
  return p;
}

// An array of numbers reached through accessors (e.g. element [a] of an array of boxes).
template <class S>
constexpr Param<S> numbers_at(std::string_view key, std::string_view unit, Range range,
                              std::string_view doc, std::size_t count,
                              double (*get)(const S&, std::size_t),
                              void (*set)(S&, std::size_t, double)) {
  Param<S> p = detail::head<S>(key, Kind::kFloats, unit, range, doc);
  p.count = count;
  p.get = get;
  p.set = set;
  return p;
}

// --- the one range check ------------------------------------------------------------

// A bound in the field's unit: scaled like a value, and rounded like one for integers.
template <class S>
double field_bound(const Param<S>& p, double b) {
  const double f = b * p.scale;
  return p.integral && std::isfinite(f) ? std::nearbyint(f) : f;
}
// A TOML value in the field's unit (what a loader stores).
template <class S>
double to_field(const Param<S>& p, double toml_value) {
  return field_bound(p, toml_value);
}
// True when `field_value` (the field's unit) lies in p's range: the check of the loader
// and of validate() alike. RT-safe.
template <class S>
bool in_range(const Param<S>& p, double field_value) {
  if (!std::isfinite(field_value)) {
    return false;
  }
  const double lo = field_bound(p, p.range.lo);
  const double hi = field_bound(p, p.range.hi);
  const bool lo_ok = p.range.lo_open ? field_value > lo : field_value >= lo;
  const bool hi_ok = p.range.hi_open ? field_value < hi : field_value <= hi;
  return lo_ok && hi_ok;
}

inline std::string format_number(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.12g", v);
  return b;
}
// "[0.1, 10]", "(0, 1]", "[1, inf)".
inline std::string format_range(const Range& r) {
  std::string s(r.lo_open ? "(" : "[");
  s.append(format_number(r.lo)).append(", ").append(format_number(r.hi));
  return s.append(r.hi_open ? ")" : "]");
}
// The reason for an out-of-range value `toml_value` (TOML unit) of element `i`.
template <class S>
std::string range_reason(const Param<S>& p, double toml_value, std::size_t i) {
  // Appends only: GCC 12 at -O3 reports a false -Wrestrict for `"literal" + std::string&&`.
  std::string s;
  if (p.kind == Kind::kFloats) {
    s.append("element ").append(std::to_string(i)).append(" = ");
  } else {
    s.append("value ");
  }
  s.append(format_number(toml_value)).append(" outside ").append(format_range(p.range));
  if (!p.unit.empty()) {
    s.append(" ").append(p.unit);
  }
  return s;
}

// validate()'s range stage: the first element of `s` outside its declared range.
template <class S, std::size_t N>
ConfigError check_ranges(const std::array<Param<S>, N>& table, const S& s) {
  for (const Param<S>& p : table) {
    if (!p.numeric()) {
      continue;
    }
    for (std::size_t i = 0; i < p.count; ++i) {
      const double v = p.get(s, i);
      if (!in_range(p, v)) {
        return ConfigError::bad(p.key, range_reason(p, v / p.scale, i));
      }
    }
  }
  return ConfigError::none();
}

// A key of `table`, for the hand-written cross-field checks: a key not declared there does
// not compile (the lookup runs off the end of the table in a constant expression).
template <class S, std::size_t N>
consteval std::string_view key(const std::array<Param<S>, N>& table, std::string_view k) {
  std::size_t i = 0;
  while (table[i].key != k) {
    ++i;
  }
  return table[i].key;
}

}  // namespace c3::params
