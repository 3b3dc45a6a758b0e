// ConfigError: why a configuration was refused. The one error type of every config
// struct's validate() and of the TOML loader (ADR 0070).
//
// `key` is the TOML key the error is about (the key a module declares in its parameter
// table, see params.hpp), `reason` says why. A loader that read the value from a file adds
// `source` (file name) and `line` (1-based; 0 when the file did not set the key).
//
// Start-up only, never on the RT path: it holds std::strings. No exceptions.
#pragma once

#include <string>
#include <string_view>
#include <utility>

namespace c3 {

struct [[nodiscard]] ConfigError {
  std::string key;     // dotted TOML key ("rt.period_ms"); empty for a syntax error
  std::string reason;  // empty together with key: no error
  std::string source;  // file name or "<string>"; empty when not from a file
  int line = 0;        // 1-based line in source, 0 if unknown

  [[nodiscard]] bool ok() const noexcept { return key.empty() && reason.empty(); }
  static ConfigError none() { return ConfigError{}; }
  static ConfigError bad(std::string_view k, std::string why) {
    ConfigError e;
    e.key = std::string(k);
    e.reason = std::move(why);
    return e;
  }
  // "key: reason" ("ok" when ok()).
  [[nodiscard]] std::string message() const {
    if (ok()) {
      return "ok";
    }
    return key.empty() ? reason : key + ": " + reason;
  }
  // "source:line: key 'key': reason": the form a file error is printed in.
  [[nodiscard]] std::string to_string() const {
    std::string out;
    if (!source.empty()) {
      out += source;
      if (line > 0) {
        out.append(":").append(std::to_string(line));  // no `"lit" + string&&` (GCC 12 -Wrestrict)
      }
      out += ": ";
    }
    if (!key.empty()) {
      out += "key '" + key + "': ";
    }
    return out + reason;
  }
};

}  // namespace c3
