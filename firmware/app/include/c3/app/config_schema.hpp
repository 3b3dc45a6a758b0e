// ConfigSchema: binds the modules' parameter tables (c3/core/params.hpp) to a TOML file, so
//  - every parameter has exactly one documented default (the struct's initialiser) and one
//    declaration (key, unit, range, doc: beside the module's config struct),
//  - a config file can set any of them, in the unit its key names (deg, mm, ms, ...),
//  - a value is range-checked with params::in_range(), the very check of the module's
//    validate(), before it is stored,
//  - a bad file is refused with the key, the line and the reason (unknown keys too: a typo
//    must not silently leave a default in place),
//  - `c3-teleop --print-config` and docs/config.md are generated from the same tables.
//
// Offline keys (report.*, sim.*: the simulation only) are kept apart (ADR 0072): with
// offline(false) (a live run on real or mock drives) a file's offline keys are neither
// applied nor validated, and each one set gives a warning instead.
//
// Host code (not RT): allocates, uses toml++ with exceptions. Used at start-up only.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"

namespace toml {
inline namespace v3 {
class node;
}
}  // namespace toml

namespace c3::app {

class ConfigSchema {
 public:
  using Scope = params::Scope;

  // Every declaration of `table`, bound to `target` (kept by reference: keep it alive and
  // in place).
  template <class S, std::size_t N>
  ConfigSchema& bind(const std::array<params::Param<S>, N>& table, S& target);
  // An enumeration given by name.
  template <class E>
  ConfigSchema& choice(std::string key, E* field, std::vector<std::pair<std::string, E>> options,
                       std::string doc, Scope scope = Scope::kDeployed);
  // Anything else (e.g. a list of polygons): `apply` returns an error reason or nothing;
  // `current` renders the field's current value as TOML.
  ConfigSchema& custom(std::string key, std::string type, std::string doc,
                       std::function<std::optional<std::string>(const toml::node&)> apply,
                       std::function<std::string()> current, Scope scope = Scope::kDeployed);

  // Struct-level checks (a module's validate()), run after all keys are applied, in
  // registration order; an offline one only when offline keys are on. The error names its
  // key; the schema adds the file and the line where the file set that key (or, if it
  // did not, the line of another key of the file the reason mentions).
  ConfigSchema& validator(std::function<ConfigError()> check, Scope scope = Scope::kDeployed);
  // Whether offline keys are applied and validated (default: yes).
  ConfigSchema& offline(bool on) {
    offline_ = on;
    return *this;
  }
  // `e` with the source and line of the last loaded file (as for validators).
  [[nodiscard]] ConfigError resolve(ConfigError e) const;
  // The line where the last loaded file set `key`, 0 if it did not.
  [[nodiscard]] int line_of(std::string_view key) const;

  // Parse and apply. On error, fields may be partly applied: the caller must not start.
  [[nodiscard]] std::optional<ConfigError> load_file(const std::string& path);
  [[nodiscard]] std::optional<ConfigError> load_string(std::string_view text,
                                                       std::string source = "<string>");
  // Runs only the validators (for a run without a config file).
  [[nodiscard]] std::optional<ConfigError> validate() const;
  // One line per offline key the last loaded file set while offline keys were off.
  [[nodiscard]] const std::vector<std::string>& warnings() const { return warnings_; }

  // The configuration of `scope` as commented TOML with the current values (the defaults
  // when nothing was loaded): `c3-teleop --print-config` prints the deployed keys.
  [[nodiscard]] std::string to_toml(Scope scope = Scope::kDeployed) const;
  // Markdown tables of every key (deployed, then offline): key, type, unit, range,
  // default, description.
  [[nodiscard]] std::string to_markdown() const;
  [[nodiscard]] std::size_t size() const { return entries_.size(); }
  // Every key, in registration order.
  [[nodiscard]] std::vector<std::string> keys() const;

 private:
  struct Entry {
    std::string key;
    std::string type;
    std::string unit;
    std::string range;  // "" when none
    std::string doc;
    Scope scope = Scope::kDeployed;
    std::function<std::optional<std::string>(const toml::node&)> apply;
    std::function<std::string()> current;
  };
  struct Validator {
    std::function<ConfigError()> check;
    Scope scope;
  };
  // Bindings of one declaration by kind (config_schema.cpp). They call params::to_field()
  // and params::in_range() for every number.
  struct NumberBinding {
    std::function<double(std::size_t)> get;
    std::function<void(std::size_t, double)> set;
    std::function<bool(double)> in_range;    // field units
    std::function<double(double)> to_field;  // TOML -> field units
    double scale;
    std::size_t count;
    bool integer_key;  // a TOML integer is required
    bool array;
    std::function<std::string(double, std::size_t)> range_reason;
  };
  Entry number_entry(NumberBinding b);
  Entry bool_entry(std::function<bool()> get, std::function<void(bool)> set);
  Entry text_entry(std::string* field);
  Entry texts_entry(std::vector<std::string>* field);

  ConfigSchema& add(Entry e);
  ConfigSchema& custom_choice(std::string key, const std::string& names, std::string doc,
                              std::function<std::optional<std::string>(const std::string&)> apply,
                              std::function<std::string()> current, Scope scope);
  [[nodiscard]] const Entry* find(std::string_view key) const;
  std::vector<Entry> entries_;
  std::vector<Validator> validators_;
  bool offline_ = true;
  // The last loaded file: its name and the line of every key it set.
  std::string source_ = "<config>";
  std::vector<std::pair<std::string, int>> lines_;
  std::vector<std::string> warnings_;
};

template <class S, std::size_t N>
ConfigSchema& ConfigSchema::bind(const std::array<params::Param<S>, N>& table, S& target) {
  using params::Kind;
  for (const params::Param<S>& p : table) {
    const params::Param<S>* d = &p;  // the table is constexpr: static storage
    Entry e;
    if (p.numeric()) {
      e = number_entry(NumberBinding{
          [d, &target](std::size_t i) { return d->get(target, i); },
          [d, &target](std::size_t i, double v) { d->set(target, i, v); },
          [d](double v) { return params::in_range(*d, v); },
          [d](double v) { return params::to_field(*d, v); },
          p.scale,
          p.count,
          p.kind == Kind::kInt,
          p.kind == Kind::kFloats,
          [d](double v, std::size_t i) { return params::range_reason(*d, v, i); },
      });
      if (p.kind == Kind::kFloats) {
        e.type = "float[" + std::to_string(p.count) + "]";
      }
      const bool bounded = p.range.lo != -params::kInf || p.range.hi != params::kInf;
      e.range = bounded ? params::format_range(p.range) : "";
    } else if (p.kind == Kind::kBool) {
      e = bool_entry([d, &target] { return d->get(target, 0) != 0.0; },
                     [d, &target](bool v) { d->set(target, 0, v ? 1.0 : 0.0); });
    } else if (p.kind == Kind::kText) {
      e = text_entry(p.text(target));
    } else {
      e = texts_entry(p.texts(target));
    }
    e.key = std::string(p.key);
    e.unit = std::string(p.unit);
    e.doc = std::string(p.doc);
    e.scope = p.scope;
    add(std::move(e));
  }
  return *this;
}

// key and doc are moved into custom_choice(); clang-tidy 14 does not see the move
// through the template. NOLINTBEGIN(performance-unnecessary-value-param)
template <class E>
ConfigSchema& ConfigSchema::choice(std::string key, E* field,
                                   std::vector<std::pair<std::string, E>> options, std::string doc,
                                   Scope scope) {
  // NOLINTEND(performance-unnecessary-value-param)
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
                       std::move(current_fn), scope);
}

}  // namespace c3::app
