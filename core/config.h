// Typed configuration from YAML, validated once at the edge.
//
// Every config struct exposes one visitor,
//
//   template <class V> void visit(V& v) {
//     v("spring_preload", spring_preload, "spring torque at rest [N m]", Range{0.0, 5.0});
//     v("schedule", schedule, "reference schedule", OneOf{"random", "5s", "2.5s"});
//     v("noise", noise, "noise injected by the task");  // nested struct with its own visit()
//   }
//
// and the same visitor serves loading (YamlReader: fields absent from the file keep their
// default member initializer, unknown keys and out-of-range values are errors naming the
// file, the key, the value and what is allowed), emitting the resolved config (YamlEmitter)
// and documenting the fields (DocCollector).
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace valverl {

// A user's input is wrong: the message names the file, key, value and what is allowed.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Inclusive numeric bounds of a field.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
};

// The allowed values of a string field.
struct OneOf {
  OneOf(std::initializer_list<const char*> values) : values(values.begin(), values.end()) {}
  std::vector<std::string> values;
};

class YamlReader;

// A config struct is anything with a visit() template; it may add
// `void validate(const YamlReader&) const` for checks that span several fields.
template <class T>
struct is_config_struct {
  template <class U>
  static auto test(int) -> decltype(&U::template visit<struct ProbeVisitor>, std::true_type{});
  template <class U>
  static std::false_type test(...);
  static constexpr bool value = decltype(test<T>(0))::value;
};
template <class T, class = void>
struct has_validate : std::false_type {};
template <class T>
struct has_validate<
    T, std::void_t<decltype(std::declval<const T&>().validate(std::declval<const YamlReader&>()))>>
    : std::true_type {};

std::string format_range(const Range& r);
// The shortest text that reads back as the same double.
std::string shortest_repr(double x);
std::string format_one_of(const OneOf& o);

// Reads a YAML mapping into a config struct. Construct it on a node, call
// `value.visit(reader)`, then `reader.finish()` to reject keys nobody asked for.
class YamlReader {
 public:
  YamlReader(YAML::Node node, std::string file, std::string path = "");

  template <class T>
  void operator()(const char* key, T& value, const char* doc) {
    read(key, value, doc, nullptr, nullptr);
  }
  template <class T>
  void operator()(const char* key, T& value, const char* doc, const Range& range) {
    read(key, value, doc, &range, nullptr);
  }
  template <class T>
  void operator()(const char* key, T& value, const char* doc, const OneOf& one_of) {
    read(key, value, doc, nullptr, &one_of);
  }

  // Throws ConfigError for keys in the mapping that no field visited.
  void finish() const;

  // An error about `key` of this node, in the common format.
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;

  const std::string& file() const { return file_; }
  std::string key_path(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }

 private:
  template <class T>
  void read(const char* key, T& value, const char* doc, const Range* range, const OneOf* one_of);
  template <class T>
  void convert(const std::string& key, const YAML::Node& n, T& value, const Range* range,
               const OneOf* one_of);

  YAML::Node node_;
  std::string file_;
  std::string path_;
  std::set<std::string> visited_;
};

// Writes the values of a config struct to a YAML node (the resolved config of a run).
class YamlEmitter {
 public:
  YAML::Node node;

  template <class T, class... Constraint>
  void operator()(const char* key, const T& value, const char*, const Constraint&...) {
    if constexpr (is_config_struct<T>::value) {
      YamlEmitter child;
      const_cast<T&>(value).visit(child);
      node[key] = child.node;
    } else if constexpr (std::is_same_v<T, std::vector<double>> ||
                         std::is_same_v<T, std::vector<std::string>> ||
                         std::is_same_v<T, std::vector<int>>) {
      YAML::Node seq(YAML::NodeType::Sequence);
      for (const auto& x : value) seq.push_back(x);
      node[key] = seq;
    } else if constexpr (std::is_floating_point_v<T>) {
      node[key] = shortest_repr(value);  // 0.1, not 0.10000000000000001
    } else {
      node[key] = value;
    }
  }
};

// One line of documentation per field: key path, default value, constraint, doc. Nested
// config structs become dotted keys (`noise.output_std`); a YAML::Node field is a section
// parsed elsewhere (a plug-in's own mapping), documented by the plug-in.
class DocCollector {
 public:
  struct Row {
    std::string key;            // dotted path from the documented struct
    std::string default_value;  // YAML flow text of the default ("" for a section)
    std::string allowed;        // "[0, 1]", "{a, b}", "{true, false}" or "" (anything)
    std::string doc;
    bool section = false;  // a YAML::Node field: a mapping some plug-in reads
  };
  explicit DocCollector(std::string prefix = "") : prefix_(std::move(prefix)) {}
  std::vector<Row> rows;

  template <class T>
  void operator()(const char* key, const T& value, const char* doc) {
    add(key, value, doc, "");
  }
  template <class T>
  void operator()(const char* key, const T& value, const char* doc, const Range& r) {
    add(key, value, doc, format_range(r));
  }
  template <class T>
  void operator()(const char* key, const T& value, const char* doc, const OneOf& o) {
    add(key, value, doc, format_one_of(o));
  }

 private:
  template <class T>
  void add(const char* key, const T& value, const char* doc, std::string allowed) {
    const std::string path = prefix_.empty() ? key : prefix_ + "." + key;
    if constexpr (is_config_struct<T>::value) {
      DocCollector child(path);
      const_cast<T&>(value).visit(child);
      rows.insert(rows.end(), child.rows.begin(), child.rows.end());
    } else if constexpr (std::is_same_v<T, YAML::Node>) {
      rows.push_back({path, "", allowed, doc, true});
    } else {
      if constexpr (std::is_same_v<T, bool>) {
        if (allowed.empty()) allowed = "{true, false}";
      }
      YamlEmitter e;
      e("v", value, "");
      if constexpr (std::is_same_v<T, std::vector<double>>) {
        YAML::Node seq(YAML::NodeType::Sequence);  // 0.78, not 0.78000000000000003
        for (double x : value) seq.push_back(shortest_repr(x));
        e.node["v"] = seq;
      }
      YAML::Emitter out;
      out << YAML::Flow << e.node["v"];
      rows.push_back({path, out.c_str(), allowed, doc, false});
    }
  }
  std::string prefix_;
};

// The documentation of a config struct's fields, with `value`'s fields as the defaults;
// `prefix` goes before every key (`hardware` gives `hardware.port`).
template <class T>
std::vector<DocCollector::Row> document_config(T value, const std::string& prefix = "") {
  DocCollector d(prefix);
  value.visit(d);
  return d.rows;
}

// ---- loading entry points ---------------------------------------------------------------

// Parses YAML text; a syntax error becomes a ConfigError naming `file` and the line.
YAML::Node parse_yaml(const std::string& text, const std::string& file);
// A file's text; a missing or unreadable file is a ConfigError.
std::string read_text_file(const std::string& path);
// Reads and parses a file; a missing or unreadable file is a ConfigError. A top-level
// `base: OTHER.yaml` (a path relative to the file) is resolved: see with_base.
YAML::Node load_yaml_file(const std::string& path);

// A config file may start from another: `base: OTHER` takes OTHER's keys (its own base
// resolved first), then the file's over them, mappings merged key by key and anything else (a
// number, a list) replaced. So a variant is the keys it changes (envs/valves/valve1_vehicle.yaml
// is valve1.yaml on another supply). `load(OTHER, file)` reads the base, its base resolved;
// without a `base` key the tree is returned as it is.
using BaseLoader = std::function<YAML::Node(const std::string& base, const std::string& file)>;
YAML::Node with_base(const YAML::Node& root, const std::string& file, const BaseLoader& load);
// `over`'s keys over `base`'s, mappings merged recursively (both trees are left as they were).
YAML::Node merge_yaml(const YAML::Node& base, const YAML::Node& over);

// Applies `key.sub=value` overrides (the CLI's --set) to a YAML tree. The value is parsed
// as YAML, so numbers stay numbers and `[1, 2]` is a list.
void apply_overrides(YAML::Node& root, const std::vector<std::string>& assignments);

template <class T>
T read_config(const YAML::Node& node, const std::string& file, const std::string& path = "") {
  T value{};
  if (node && !node.IsNull() && !node.IsMap()) {
    throw ConfigError(file + ": " +
                      (path.empty() ? std::string("top level") : "key '" + path + "'") +
                      ": expected a mapping");
  }
  YamlReader reader(node, file, path);
  value.visit(reader);
  reader.finish();
  if constexpr (has_validate<T>::value) {
    value.validate(reader);
  }
  return value;
}

template <class T>
YAML::Node to_yaml(const T& value) {
  YamlEmitter e;
  const_cast<T&>(value).visit(e);
  return e.node;
}

std::string yaml_to_string(const YAML::Node& node);

// ---- YamlReader template bodies -----------------------------------------------------------

template <class T>
void YamlReader::read(const char* key, T& value, const char* doc, const Range* range,
                      const OneOf* one_of) {
  visited_.insert(key);
  if (!node_ || !node_.IsMap()) return;
  const YAML::Node n = node_[key];
  if (!n.IsDefined() || n.IsNull()) return;
  convert(key, n, value, range, one_of);
}

template <class T>
void YamlReader::convert(const std::string& key, const YAML::Node& n, T& value, const Range* range,
                         const OneOf* one_of) {
  auto scalar_text = [&]() -> std::string {
    if (!n.IsScalar())
      fail(key, "expected a single value, got a " + std::string(n.IsMap() ? "mapping" : "list"));
    return n.Scalar();
  };
  if constexpr (is_config_struct<T>::value) {
    if (!n.IsMap()) fail(key, "expected a mapping");
    YamlReader child(n, file_, key_path(key));
    value.visit(child);
    child.finish();
    if constexpr (has_validate<T>::value) {
      value.validate(child);
    }
  } else if constexpr (std::is_same_v<T, bool>) {
    const std::string s = scalar_text();
    bool b;
    if (!YAML::convert<bool>::decode(n, b))
      fail(key, "value '" + s + "' is not a boolean (true/false)");
    value = b;
  } else if constexpr (std::is_integral_v<T>) {
    const std::string s = scalar_text();
    long long x = 0;
    std::size_t used = 0;
    try {
      x = std::stoll(s, &used);
    } catch (...) {
      used = 0;
    }
    if (used != s.size() || s.empty()) fail(key, "value '" + s + "' is not an integer");
    if (range && (x < range->lo || x > range->hi))
      fail(key, "value " + s + " is out of range " + format_range(*range));
    value = static_cast<T>(x);
  } else if constexpr (std::is_floating_point_v<T>) {
    const std::string s = scalar_text();
    double x = 0.0;
    std::size_t used = 0;
    try {
      x = std::stod(s, &used);
    } catch (...) {
      used = 0;
    }
    if (used != s.size() || s.empty()) fail(key, "value '" + s + "' is not a number");
    if (range && !(x >= range->lo && x <= range->hi))
      fail(key, "value " + s + " is out of range " + format_range(*range));
    value = static_cast<T>(x);
  } else if constexpr (std::is_same_v<T, std::string>) {
    const std::string s = scalar_text();
    if (one_of) {
      bool ok = false;
      for (const auto& v : one_of->values) ok = ok || v == s;
      if (!ok) fail(key, "value '" + s + "' is not one of " + format_one_of(*one_of));
    }
    value = s;
  } else if constexpr (std::is_same_v<T, std::vector<double>> ||
                       std::is_same_v<T, std::vector<int>>) {
    if (!n.IsSequence()) fail(key, "expected a list of numbers");
    T out;
    for (std::size_t i = 0; i < n.size(); ++i) {
      typename T::value_type x{};
      convert(key + "[" + std::to_string(i) + "]", n[i], x, range, nullptr);
      out.push_back(x);
    }
    value = out;
  } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
    if (!n.IsSequence()) fail(key, "expected a list of strings");
    T out;
    for (std::size_t i = 0; i < n.size(); ++i) {
      std::string x;
      convert(key + "[" + std::to_string(i) + "]", n[i], x, nullptr, one_of);
      out.push_back(x);
    }
    value = out;
  } else if constexpr (std::is_same_v<T, YAML::Node>) {
    value = n;  // an opaque section handed to a plug-in that parses it itself
  } else {
    static_assert(sizeof(T) == 0, "unsupported config field type");
  }
}

}  // namespace valverl
