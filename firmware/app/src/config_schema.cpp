#include "c3/app/config_schema.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <sstream>

namespace c3::app {
namespace {

std::string fmt_double(double v) {
  std::ostringstream os;
  os << std::setprecision(12) << v;
  std::string s = os.str();
  // TOML floats need a decimal point or exponent to stay floats.
  if (s.find_first_of(".eEn") == std::string::npos) {
    s += ".0";
  }
  return s;
}

std::optional<double> as_number(const toml::node& n) {
  if (auto f = n.value_exact<double>()) {
    return *f;
  }
  if (auto i = n.value_exact<std::int64_t>()) {
    return static_cast<double>(*i);
  }
  return std::nullopt;
}

std::string quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
    }
    out += c;
  }
  return out + "\"";
}

int node_line(const toml::node& n) {
  return static_cast<int>(n.source().begin.line);
}

}  // namespace

ConfigSchema& ConfigSchema::add(Entry e) {
  entries_.push_back(std::move(e));
  return *this;
}

const ConfigSchema::Entry* ConfigSchema::find(std::string_view key) const {
  for (const auto& e : entries_) {
    if (e.key == key) {
      return &e;
    }
  }
  return nullptr;
}

ConfigSchema::Entry ConfigSchema::number_entry(NumberBinding b) {
  // One element: a TOML number (an integer where the key takes integers), finite, in range.
  auto element = [b](const toml::node& n, double& field_value) -> std::optional<std::string> {
    std::optional<double> v;
    if (b.integer_key) {
      if (auto i = n.value_exact<std::int64_t>()) {
        v = static_cast<double>(*i);
      } else {
        return "expected an integer";
      }
    } else {
      v = as_number(n);
      if (!v) {
        return "expected a number";
      }
    }
    if (!std::isfinite(*v)) {
      return "must be finite";
    }
    field_value = b.to_field(*v);
    if (!b.in_range(field_value)) {
      return "";  // the caller words it with its element index
    }
    return std::nullopt;
  };
  auto apply = [b, element](const toml::node& node) -> std::optional<std::string> {
    if (!b.array) {
      double f = 0.0;
      if (auto why = element(node, f)) {
        return why->empty() ? b.range_reason(*node.value<double>(), 0) : *why;
      }
      b.set(0, f);
      return std::nullopt;
    }
    const toml::array* arr = node.as_array();
    if (arr == nullptr || arr->size() != b.count) {
      return "expected an array of " + std::to_string(b.count) + " numbers";
    }
    std::vector<double> tmp(b.count);
    for (std::size_t i = 0; i < b.count; ++i) {
      if (auto why = element(*arr->get(i), tmp[i])) {
        return why->empty() ? b.range_reason(*arr->get(i)->value<double>(), i)
                            : "element " + std::to_string(i) + ": " + *why;
      }
    }
    for (std::size_t i = 0; i < b.count; ++i) {
      b.set(i, tmp[i]);  // all or nothing
    }
    return std::nullopt;
  };
  auto current = [b]() -> std::string {
    auto one = [&b](std::size_t i) {
      const double v = b.get(i) / b.scale;
      return b.integer_key ? std::to_string(std::llround(v)) : fmt_double(v);
    };
    if (!b.array) {
      return one(0);
    }
    std::string s = "[";
    for (std::size_t i = 0; i < b.count; ++i) {
      s += (i ? ", " : "") + one(i);
    }
    return s + "]";
  };
  Entry e;
  e.type = b.integer_key ? "integer" : "float";
  e.apply = apply;
  e.current = current;
  return e;
}

ConfigSchema::Entry ConfigSchema::bool_entry(std::function<bool()> get,
                                             std::function<void(bool)> set) {
  Entry e;
  e.type = "bool";
  e.apply = [set](const toml::node& n) -> std::optional<std::string> {
    auto v = n.value_exact<bool>();
    if (!v) {
      return "expected true or false";
    }
    set(*v);
    return std::nullopt;
  };
  e.current = [get] { return std::string(get() ? "true" : "false"); };
  return e;
}

ConfigSchema::Entry ConfigSchema::text_entry(std::string* field) {
  Entry e;
  e.type = "string";
  e.apply = [field](const toml::node& n) -> std::optional<std::string> {
    auto v = n.value_exact<std::string>();
    if (!v) {
      return "expected a string";
    }
    *field = *v;
    return std::nullopt;
  };
  e.current = [field] { return quote(*field); };
  return e;
}

ConfigSchema::Entry ConfigSchema::texts_entry(std::vector<std::string>* field) {
  Entry e;
  e.type = "string[]";
  e.apply = [field](const toml::node& node) -> std::optional<std::string> {
    const toml::array* arr = node.as_array();
    if (arr == nullptr) {
      return "expected an array of strings";
    }
    std::vector<std::string> tmp;
    for (std::size_t i = 0; i < arr->size(); ++i) {
      auto v = arr->get(i)->value_exact<std::string>();
      if (!v) {
        return "element " + std::to_string(i) + " is not a string";
      }
      tmp.push_back(*v);
    }
    *field = std::move(tmp);
    return std::nullopt;
  };
  e.current = [field] {
    std::string s = "[";
    for (std::size_t i = 0; i < field->size(); ++i) {
      s += (i ? ", " : "") + quote((*field)[i]);
    }
    return s + "]";
  };
  return e;
}

ConfigSchema& ConfigSchema::custom_choice(
    std::string key, const std::string& names, std::string doc,
    std::function<std::optional<std::string>(const std::string&)> apply,
    std::function<std::string()> current, Scope scope) {
  auto apply_node = [apply](const toml::node& n) -> std::optional<std::string> {
    auto v = n.value_exact<std::string>();
    if (!v) {
      return "expected a string";
    }
    return apply(*v);
  };
  return add(
      {std::move(key), names, "", "", std::move(doc), scope, apply_node, std::move(current)});
}

ConfigSchema& ConfigSchema::custom(
    std::string key, std::string type, std::string doc,
    std::function<std::optional<std::string>(const toml::node&)> apply,
    std::function<std::string()> current, Scope scope) {
  return add({std::move(key), std::move(type), "", "", std::move(doc), scope, std::move(apply),
              std::move(current)});
}

ConfigSchema& ConfigSchema::validator(std::function<ConfigError()> check, Scope scope) {
  validators_.push_back({std::move(check), scope});
  return *this;
}

std::vector<std::string> ConfigSchema::keys() const {
  std::vector<std::string> out;
  for (const auto& e : entries_) {
    out.push_back(e.key);
  }
  return out;
}

int ConfigSchema::line_of(std::string_view k) const {
  for (const auto& [key, line] : lines_) {
    if (key == k) {
      return line;
    }
  }
  return 0;
}

ConfigError ConfigSchema::resolve(ConfigError e) const {
  e.source = source_;
  e.line = 0;
  if (const int line = line_of(e.key); line > 0) {
    e.line = line;
    return e;
  }
  // The key kept its default: point at a key of the file that the reason speaks of (the
  // other key of a cross-field check), or at one of the same section that it names.
  const std::string prefix = e.key.substr(0, e.key.rfind('.') + 1);
  for (const auto& [key, line] : lines_) {
    const std::string leaf = key.substr(key.rfind('.') + 1);
    if (e.reason.find(key) != std::string::npos || (!prefix.empty() && key.rfind(prefix, 0) == 0 &&
                                                    e.reason.find(leaf) != std::string::npos)) {
      e.line = line;
      e.reason += " (" + key + " is set here)";
      return e;
    }
  }
  return e;
}

std::optional<ConfigError> ConfigSchema::load_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    const int err = errno;
    ConfigError e;
    e.source = path;
    e.reason = std::string("cannot open the file") +
               (err != 0 ? std::string(": ") + std::strerror(err) : std::string());
    return e;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return load_string(ss.str(), path);
}

std::optional<ConfigError> ConfigSchema::load_string(std::string_view text, std::string source) {
  source_ = source;
  lines_.clear();
  warnings_.clear();
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    ConfigError err;
    err.source = source;
    err.line = static_cast<int>(e.source().begin.line);
    err.reason = std::string(e.description());
    return err;
  }
  auto fail = [&source](const std::string& key, int line, std::string reason) {
    ConfigError err = ConfigError::bad(key, std::move(reason));
    err.source = source;
    err.line = line;
    return err;
  };
  // Walk every leaf; a table is descended into unless a binding takes the whole node.
  std::optional<ConfigError> err;
  std::function<void(const toml::table&, const std::string&)> walk =
      [&](const toml::table& t, const std::string& prefix) {
        for (const auto& [k, node] : t) {
          if (err) {
            return;
          }
          const std::string key =
              prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
          if (const Entry* e = find(key)) {
            lines_.emplace_back(key, node_line(node));
            if (e->scope == Scope::kOffline && !offline_) {
              warnings_.push_back(source + ":" + std::to_string(node_line(node)) + ": key '" + key +
                                  "' is offline (simulation only): ignored by this run");
              continue;
            }
            if (auto reason = e->apply(node)) {
              err = fail(key, node_line(node), *reason);
            }
            continue;
          }
          if (const toml::table* sub = node.as_table()) {
            walk(*sub, key);
            continue;
          }
          err = fail(key, node_line(node), "unknown key");
        }
      };
  walk(root, "");
  if (err) {
    return err;
  }
  return validate();
}

std::optional<ConfigError> ConfigSchema::validate() const {
  for (const auto& v : validators_) {
    if (v.scope == Scope::kOffline && !offline_) {
      continue;
    }
    if (ConfigError e = v.check(); !e.ok()) {
      return resolve(std::move(e));
    }
  }
  return std::nullopt;
}

std::string ConfigSchema::to_toml(Scope scope) const {
  // Group keys by section (stable), so a section header never appears twice.
  std::vector<const Entry*> sorted;
  for (const auto& e : entries_) {
    if (e.scope == scope) {
      sorted.push_back(&e);
    }
  }
  auto section_of = [](const Entry* e) {
    const auto dot = e->key.rfind('.');
    return dot == std::string::npos ? std::string() : e->key.substr(0, dot);
  };
  std::stable_sort(sorted.begin(), sorted.end(),
                   [&](const Entry* a, const Entry* b) { return section_of(a) < section_of(b); });
  std::ostringstream os;
  std::string section;
  for (const Entry* ep : sorted) {
    const Entry& e = *ep;
    const auto dot = e.key.rfind('.');
    const std::string sec = dot == std::string::npos ? "" : e.key.substr(0, dot);
    const std::string leaf = dot == std::string::npos ? e.key : e.key.substr(dot + 1);
    if (sec != section) {
      os << "\n[" << sec << "]\n";
      section = sec;
    }
    os << "# " << e.doc;
    if (!e.unit.empty()) {
      os << " [" << e.unit << "]";
    }
    if (!e.range.empty()) {
      os << ", range " << e.range;
    }
    os << "\n" << leaf << " = " << e.current() << "\n";
  }
  return os.str();
}

std::string ConfigSchema::to_markdown() const {
  std::ostringstream os;
  for (const Scope scope : {Scope::kDeployed, Scope::kOffline}) {
    if (scope == Scope::kOffline) {
      os << "\n## Offline keys (simulated drives only)\n\n"
         << "Read by `--bus sim` (the SimBus plant, `sim.*`) and `--report` (`report.*`), and "
            "by the virtual CANopen rig (`sim.start_*`). A run on real or mock drives ignores "
            "them with a warning, so a simulation-only value can never stop a deployed "
            "controller from starting.\n\n";
    }
    os << "| key | type | unit | range | default | meaning |\n|---|---|---|---|---|---|\n";
    for (const auto& e : entries_) {
      if (e.scope != scope) {
        continue;
      }
      std::string cur(1,
                      '`');  // (not "`" + s: GCC 12 -O3 warns -Wrestrict on it, a false positive)
      cur += e.current();
      cur += '`';
      if (cur.size() > 62) {
        cur = "long: see `--print-config`";
      }
      std::string doc;  // a '|' in the text would end the Markdown cell
      for (char ch : e.doc) {
        doc += ch == '|' ? std::string("\\|") : std::string(1, ch);
      }
      os << "| `" << e.key << "` | " << e.type << " | " << e.unit << " | " << e.range << " | "
         << cur << " | " << doc << " |\n";
    }
  }
  return os.str();
}

}  // namespace c3::app
