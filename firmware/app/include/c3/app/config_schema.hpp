// ConfigSchema: binds TOML keys to fields of the modules' plain config structs, so that
//  - every parameter has exactly one documented default (the struct's initialiser),
//  - a config file can set any of them, in the unit its key names (deg, mm, us, ...),
//  - a bad file is refused with the key, the line and the reason (unknown keys too:
//    a typo must not silently leave a default in place),
//  - `c3-teleop --print-config` and docs/config.md are generated from the same table.
//
// Host code (not RT): allocates, uses toml++ with exceptions. Used at start-up only.
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace toml {
inline namespace v3 {
class node;
}
}  // namespace toml

namespace c3::app {

struct ConfigError {
  std::string source;  // file name or "<string>"
  std::string key;     // dotted key, empty for a syntax error
  int line = 0;        // 1-based, 0 if unknown
  std::string reason;

  [[nodiscard]] std::string to_string() const;
};

class ConfigSchema {
 public:
  static constexpr double kInf = std::numeric_limits<double>::infinity();

  // A floating-point field. The TOML value is multiplied by `scale` to get the field's
  // unit (e.g. deg -> rad: scale = pi/180); [min, max] applies to the TOML value.
  ConfigSchema& number(std::string key, double* field, std::string unit, std::string doc,
                       double scale = 1.0, double min = -kInf, double max = kInf);
  // An integer field of any integral type, range-checked against [min, max] and the type.
  template <class I>
  ConfigSchema& integer(std::string key, I* field, std::string unit, std::string doc,
                        std::int64_t min = std::numeric_limits<std::int64_t>::min(),
                        std::int64_t max = std::numeric_limits<std::int64_t>::max());
  // An integer given through accessors (e.g. a key in us for a field in ns).
  ConfigSchema& integer_with(std::string key, std::string unit, std::string doc, std::int64_t min,
                             std::int64_t max, std::function<void(std::int64_t)> set,
                             std::function<std::int64_t()> get);
  ConfigSchema& boolean(std::string key, bool* field, std::string doc);
  ConfigSchema& text(std::string key, std::string* field, std::string doc);
  ConfigSchema& texts(std::string key, std::vector<std::string>* field, std::string doc);
  // A fixed-length array of numbers (field[0..n)), each scaled and range-checked.
  ConfigSchema& numbers(std::string key, double* field, std::size_t n, std::string unit,
                        std::string doc, double scale = 1.0, double min = -kInf, double max = kInf);
  // An enumeration given by name.
  template <class E>
  ConfigSchema& choice(std::string key, E* field, std::vector<std::pair<std::string, E>> options,
                       std::string doc);
  // Anything else (e.g. a list of polygons): `apply` returns an error reason or nothing;
  // `current` renders the field's current value as TOML.
  ConfigSchema& custom(std::string key, std::string type, std::string doc,
                       std::function<std::optional<std::string>(const toml::node&)> apply,
                       std::function<std::string()> current);

  // Struct-level checks, run after all keys are applied, in registration order. `check`
  // returns a reason on failure; `key` names the section it belongs to. A reason of the
  // form "KEY: why" (or "KEY/LEAF2/...: why") names the key it is about: the error then
  // carries that key (through alias() when the check speaks of a struct field) and the
  // line where the loaded file set it (or, if it did not, the line of another key of the
  // file that the reason mentions), so cross-field errors point at the file like any other.
  ConfigSchema& validator(std::string key, std::function<std::optional<std::string>()> check);
  // A struct-level name a check may use ("rt.feedback_timeout_s") for the key that sets it
  // ("rt.feedback_timeout_ms").
  ConfigSchema& alias(std::string struct_name, std::string key);
  // The error for a "KEY: why" reason from any later check (e.g. one that needs the command
  // line too), resolved against the last loaded file as for validators.
  [[nodiscard]] ConfigError error_for(const std::string& reason, std::string section = "") const;

  // Parse and apply. On error, fields may be partly applied: the caller must not start.
  [[nodiscard]] std::optional<ConfigError> load_file(const std::string& path);
  [[nodiscard]] std::optional<ConfigError> load_string(std::string_view text,
                                                       std::string source = "<string>");
  // Runs only the validators (for a run without a config file).
  [[nodiscard]] std::optional<ConfigError> validate() const;

  // The whole configuration as commented TOML with the current values (the defaults when
  // nothing was loaded): `c3-teleop --print-config`.
  [[nodiscard]] std::string to_toml() const;
  // A Markdown table of every key: key, type, unit, default, description.
  [[nodiscard]] std::string to_markdown() const;
  [[nodiscard]] std::size_t size() const { return entries_.size(); }

 private:
  struct Entry {
    std::string key;
    std::string type;
    std::string unit;
    std::string doc;
    std::function<std::optional<std::string>(const toml::node&)> apply;
    std::function<std::string()> current;
  };
  struct Validator {
    std::string key;
    std::function<std::optional<std::string>()> check;
  };

  ConfigSchema& add(Entry e);
  ConfigSchema& custom_choice(std::string key, const std::string& names, std::string doc,
                              std::function<std::optional<std::string>(const std::string&)> apply,
                              std::function<std::string()> current);
  [[nodiscard]] const Entry* find(std::string_view key) const;
  std::vector<Entry> entries_;
  std::vector<Validator> validators_;
  std::vector<std::pair<std::string, std::string>> aliases_;
  // The last loaded file: its name and the line of every key it set.
  std::string source_ = "<config>";
  std::vector<std::pair<std::string, int>> lines_;
};

template <class I>
ConfigSchema& ConfigSchema::integer(std::string key, I* field, std::string unit, std::string doc,
                                    std::int64_t min, std::int64_t max) {
  static_assert(std::is_integral_v<I> && !std::is_same_v<I, bool>);
  // Clip the accepted range to what I can hold.
  if constexpr (std::is_signed_v<I>) {
    min = std::max<std::int64_t>(min, static_cast<std::int64_t>(std::numeric_limits<I>::min()));
  } else {
    min = std::max<std::int64_t>(min, 0);
  }
  if constexpr (sizeof(I) < sizeof(std::int64_t) ||
                (std::is_signed_v<I> && sizeof(I) == sizeof(std::int64_t))) {
    max = std::min<std::int64_t>(max, static_cast<std::int64_t>(std::numeric_limits<I>::max()));
  }
  return integer_with(
      std::move(key), std::move(unit), std::move(doc), min, max,
      [field](std::int64_t v) { *field = static_cast<I>(v); },
      [field] { return static_cast<std::int64_t>(*field); });
}

template <class E>
ConfigSchema& ConfigSchema::choice(std::string key, E* field,
                                   std::vector<std::pair<std::string, E>> options,
                                   std::string doc) {
  std::string names;
  for (const auto& [n, v] : options) {
    names += (names.empty() ? "" : "|") + n;
  }
  auto apply_fn = [field, options](const std::string& s) -> std::optional<std::string> {
    for (const auto& [n, v] : options) {
      if (n == s) {
        *field = v;
        return std::nullopt;
      }
    }
    std::string allowed;
    for (const auto& [n, v] : options) {
      allowed += (allowed.empty() ? "" : ", ") + n;
    }
    return "'" + s + "' is not one of: " + allowed;
  };
  auto current_fn = [field, options]() -> std::string {
    for (const auto& [n, v] : options) {
      if (v == *field) {
        return "\"" + n + "\"";
      }
    }
    return "\"?\"";
  };
  return custom_choice(std::move(key), names, std::move(doc), std::move(apply_fn),
                       std::move(current_fn));
}

}  // namespace c3::app
