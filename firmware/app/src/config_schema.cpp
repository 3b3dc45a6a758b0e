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

int line_of(const toml::node& n) {
  return static_cast<int>(n.source().begin.line);
}

}  // namespace

std::string ConfigError::to_string() const {
  std::ostringstream os;
  os << source;
  if (line > 0) {
    os << ":" << line;
  }
  os << ": ";
  if (!key.empty()) {
    os << "key '" << key << "': ";
  }
  os << reason;
  return os.str();
}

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

ConfigSchema& ConfigSchema::number(std::string key, double* field, std::string unit,
                                   std::string doc, double scale, double min, double max) {
  auto apply = [field, scale, min, max](const toml::node& n) -> std::optional<std::string> {
    auto v = as_number(n);
    if (!v) {
      return "expected a number";
    }
    if (!std::isfinite(*v)) {
      return "must be finite";
    }
    if (*v < min || *v > max) {
      return "value " + fmt_double(*v) + " outside [" + fmt_double(min) + ", " + fmt_double(max) +
             "]";
    }
    *field = *v * scale;
    return std::nullopt;
  };
  auto current = [field, scale] { return fmt_double(*field / scale); };
  return add({std::move(key), "float", std::move(unit), std::move(doc), apply, current});
}

ConfigSchema& ConfigSchema::integer_with(std::string key, std::string unit, std::string doc,
                                         std::int64_t min, std::int64_t max,
                                         std::function<void(std::int64_t)> set,
                                         std::function<std::int64_t()> get) {
  auto apply = [set, min, max](const toml::node& n) -> std::optional<std::string> {
    auto v = n.value_exact<std::int64_t>();
    if (!v) {
      return "expected an integer";
    }
    if (*v < min || *v > max) {
      return "value " + std::to_string(*v) + " outside [" + std::to_string(min) + ", " +
             std::to_string(max) + "]";
    }
    set(*v);
    return std::nullopt;
  };
  auto current = [get] { return std::to_string(get()); };
  return add({std::move(key), "integer", std::move(unit), std::move(doc), apply, current});
}

ConfigSchema& ConfigSchema::boolean(std::string key, bool* field, std::string doc) {
  auto apply = [field](const toml::node& n) -> std::optional<std::string> {
    auto v = n.value_exact<bool>();
    if (!v) {
      return "expected true or false";
    }
    *field = *v;
    return std::nullopt;
  };
  auto current = [field] { return std::string(*field ? "true" : "false"); };
  return add({std::move(key), "bool", "", std::move(doc), apply, current});
}

ConfigSchema& ConfigSchema::text(std::string key, std::string* field, std::string doc) {
  auto apply = [field](const toml::node& n) -> std::optional<std::string> {
    auto v = n.value_exact<std::string>();
    if (!v) {
      return "expected a string";
    }
    *field = *v;
    return std::nullopt;
  };
  auto current = [field] { return quote(*field); };
  return add({std::move(key), "string", "", std::move(doc), apply, current});
}

ConfigSchema& ConfigSchema::texts(std::string key, std::vector<std::string>* field,
                                  std::string doc) {
  auto apply = [field](const toml::node& node) -> std::optional<std::string> {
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
  auto current = [field] {
    std::string s = "[";
    for (std::size_t i = 0; i < field->size(); ++i) {
      s += (i ? ", " : "") + quote((*field)[i]);
    }
    return s + "]";
  };
  return add({std::move(key), "string[]", "", std::move(doc), apply, current});
}

ConfigSchema& ConfigSchema::numbers(std::string key, double* field, std::size_t n, std::string unit,
                                    std::string doc, double scale, double min, double max) {
  auto apply = [field, n, scale, min, max](const toml::node& node) -> std::optional<std::string> {
    const toml::array* arr = node.as_array();
    if (arr == nullptr || arr->size() != n) {
      return "expected an array of " + std::to_string(n) + " numbers";
    }
    std::vector<double> tmp(n);
    for (std::size_t i = 0; i < n; ++i) {
      auto v = as_number(*arr->get(i));
      if (!v || !std::isfinite(*v)) {
        return "element " + std::to_string(i) + " is not a finite number";
      }
      if (*v < min || *v > max) {
        return "element " + std::to_string(i) + " = " + fmt_double(*v) + " outside [" +
               fmt_double(min) + ", " + fmt_double(max) + "]";
      }
      tmp[i] = *v * scale;
    }
    std::copy(tmp.begin(), tmp.end(), field);  // all or nothing
    return std::nullopt;
  };
  auto current = [field, n, scale] {
    std::string s = "[";
    for (std::size_t i = 0; i < n; ++i) {
      s += (i ? ", " : "") + fmt_double(field[i] / scale);
    }
    return s + "]";
  };
  return add({std::move(key), "float[" + std::to_string(n) + "]", std::move(unit), std::move(doc),
              apply, current});
}

ConfigSchema& ConfigSchema::custom_choice(
    std::string key, const std::string& names, std::string doc,
    std::function<std::optional<std::string>(const std::string&)> apply,
    std::function<std::string()> current) {
  auto apply_node = [apply](const toml::node& n) -> std::optional<std::string> {
    auto v = n.value_exact<std::string>();
    if (!v) {
      return "expected a string";
    }
    return apply(*v);
  };
  return add({std::move(key), names, "", std::move(doc), apply_node, std::move(current)});
}

ConfigSchema& ConfigSchema::custom(
    std::string key, std::string type, std::string doc,
    std::function<std::optional<std::string>(const toml::node&)> apply,
    std::function<std::string()> current) {
  return add(
      {std::move(key), std::move(type), "", std::move(doc), std::move(apply), std::move(current)});
}

ConfigSchema& ConfigSchema::validator(std::string key,
                                      std::function<std::optional<std::string>()> check) {
  validators_.push_back({std::move(key), std::move(check)});
  return *this;
}

ConfigSchema& ConfigSchema::alias(std::string struct_name, std::string key) {
  aliases_.emplace_back(std::move(struct_name), std::move(key));
  return *this;
}

ConfigError ConfigSchema::error_for(const std::string& reason, std::string section) const {
  ConfigError e{source_, std::move(section), 0, reason};
  // "a.b.c: why" or "a.b.c/d/e: why": the keys named, in order.
  const auto colon = reason.find(": ");
  if (colon == std::string::npos || colon == 0) {
    return e;
  }
  const std::string head = reason.substr(0, colon);
  if (head.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_./[]") != std::string::npos ||
      head.find('.') == std::string::npos) {
    return e;
  }
  std::vector<std::string> named;
  std::string first = head.substr(0, head.find('/'));
  const std::string prefix = first.substr(0, first.rfind('.') + 1);
  named.push_back(first);
  for (std::size_t at = head.find('/'); at != std::string::npos;) {
    const std::size_t next = head.find('/', at + 1);
    const std::string leaf = head.substr(at + 1, next == std::string::npos ? next : next - at - 1);
    named.push_back(leaf.find('.') == std::string::npos ? prefix + leaf : leaf);
    at = next;
  }
  auto real = [this](const std::string& k) {
    for (const auto& [from, to] : aliases_) {
      if (from == k) {
        return to;
      }
    }
    return k;
  };
  auto line_in_file = [this](const std::string& k) {
    for (const auto& [key, line] : lines_) {
      if (key == k) {
        return line;
      }
    }
    return 0;
  };
  for (std::string& k : named) {
    k = real(k);
  }
  if (find(named.front()) == nullptr) {
    return e;  // not a key of this schema: keep the message as it is
  }
  e.key = named.front();
  e.reason = reason.substr(colon + 2);
  if (named.size() > 1) {
    std::string also;
    for (std::size_t i = 1; i < named.size(); ++i) {
      also += (i > 1 ? ", " : "") + named[i];
    }
    e.reason += " (with " + also + ")";
  }
  for (const std::string& k : named) {
    if (const int line = line_in_file(k); line > 0) {
      e.line = line;
      return e;
    }
  }
  // The key itself kept its default: point at a key of the file the reason speaks of.
  for (const auto& [key, line] : lines_) {
    const std::string leaf = key.substr(key.rfind('.') + 1);
    if (reason.find(key) != std::string::npos ||
        (key.rfind(prefix, 0) == 0 && reason.find(leaf, colon) != std::string::npos)) {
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
    return ConfigError{path, "", 0,
                       std::string("cannot open the file") +
                           (err != 0 ? std::string(": ") + std::strerror(err) : std::string())};
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return load_string(ss.str(), path);
}

std::optional<ConfigError> ConfigSchema::load_string(std::string_view text, std::string source) {
  source_ = source;
  lines_.clear();
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    return ConfigError{source, "", static_cast<int>(e.source().begin.line),
                       std::string(e.description())};
  }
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
            lines_.emplace_back(key, line_of(node));
            if (auto reason = e->apply(node)) {
              err = ConfigError{source, key, line_of(node), *reason};
            }
            continue;
          }
          if (const toml::table* sub = node.as_table()) {
            walk(*sub, key);
            continue;
          }
          err = ConfigError{source, key, line_of(node), "unknown key"};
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
    if (auto reason = v.check()) {
      return error_for(*reason, v.key);
    }
  }
  return std::nullopt;
}

std::string ConfigSchema::to_toml() const {
  // Group keys by section (stable), so a section header never appears twice.
  std::vector<const Entry*> sorted;
  for (const auto& e : entries_) {
    sorted.push_back(&e);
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
    os << "\n" << leaf << " = " << e.current() << "\n";
  }
  return os.str();
}

std::string ConfigSchema::to_markdown() const {
  std::ostringstream os;
  os << "| key | type | unit | default | meaning |\n|---|---|---|---|---|\n";
  for (const auto& e : entries_) {
    std::string cur(1, '`');  // (not "`" + s: GCC 12 -O3 warns -Wrestrict on it, a false positive)
    cur += e.current();
    cur += '`';
    if (cur.size() > 62) {
      cur = "long: see `--print-config`";
    }
    std::string doc;  // a '|' in the text would end the Markdown cell
    for (char ch : e.doc) {
      doc += ch == '|' ? std::string("\\|") : std::string(1, ch);
    }
    os << "| `" << e.key << "` | " << e.type << " | " << e.unit << " | " << cur << " | " << doc
       << " |\n";
  }
  return os.str();
}

}  // namespace c3::app
