#include "core/config.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace valverl {

namespace {
std::string number(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}
}  // namespace

std::string shortest_repr(double x) {
  char buf[32];
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  return buf;
}

std::string format_range(const Range& r) {
  const bool lo = std::isfinite(r.lo), hi = std::isfinite(r.hi);
  if (lo && hi) return "[" + number(r.lo) + ", " + number(r.hi) + "]";
  if (lo) return ">= " + number(r.lo);
  if (hi) return "<= " + number(r.hi);
  return "any number";
}

std::string format_one_of(const OneOf& o) {
  std::string s = "{";
  for (std::size_t i = 0; i < o.values.size(); ++i) s += (i ? ", " : "") + o.values[i];
  return s + "}";
}

YamlReader::YamlReader(YAML::Node node, std::string file, std::string path)
    : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {}

void YamlReader::fail(const std::string& key, const std::string& what) const {
  throw ConfigError(file_ + ": key '" + key_path(key) + "': " + what);
}

void YamlReader::finish() const {
  if (!node_ || !node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string key = kv.first.as<std::string>();
    if (!visited_.count(key)) {
      std::string known;
      for (const auto& k : visited_) known += (known.empty() ? "" : ", ") + k;
      fail(key, "unknown key (known keys here: " + known + ")");
    }
  }
}

YAML::Node parse_yaml(const std::string& text, const std::string& file) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(file + ": malformed YAML at line " + std::to_string(e.mark.line + 1) +
                      ", column " + std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
}

YAML::Node merge_yaml(const YAML::Node& base, const YAML::Node& over) {
  if (!base || !base.IsMap() || !over || !over.IsMap()) return YAML::Clone(over);
  YAML::Node out = YAML::Clone(base);
  for (const auto& kv : over) {
    const std::string key = kv.first.as<std::string>();
    const YAML::Node& mine = static_cast<const YAML::Node&>(out)[key];
    out[key] = mine && mine.IsMap() && kv.second.IsMap() ? merge_yaml(mine, kv.second)
                                                         : YAML::Clone(kv.second);
  }
  return out;
}

namespace {
// How deep bases may nest: deeper is a cycle (a.yaml based on b.yaml based on a.yaml).
constexpr int kMaxBaseDepth = 16;
thread_local int g_base_depth = 0;
}  // namespace

YAML::Node with_base(const YAML::Node& root, const std::string& file, const BaseLoader& load) {
  if (!root || !root.IsMap() || !root["base"]) return root;
  const YAML::Node b = root["base"];
  if (!b.IsScalar() || b.Scalar().empty())
    throw ConfigError(file + ": key 'base': expected the name of the file this one starts from");
  if (g_base_depth >= kMaxBaseDepth)
    throw ConfigError(file + ": key 'base': more than " + std::to_string(kMaxBaseDepth) +
                      " files deep (does a base name this file again?)");
  struct Deeper {  // one level while the base loads, however it ends
    Deeper() { ++g_base_depth; }
    ~Deeper() { --g_base_depth; }
  };
  YAML::Node base;
  {
    const Deeper deeper;
    base = load(b.Scalar(), file);
  }
  if (base && !base.IsNull() && !base.IsMap())
    throw ConfigError(file + ": key 'base': " + b.Scalar() + " is not a mapping of keys");
  YAML::Node own = YAML::Clone(root);
  own.remove("base");
  return merge_yaml(base, own);
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the file");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

YAML::Node load_yaml_file(const std::string& path) {
  return with_base(parse_yaml(read_text_file(path), path), path,
                   [](const std::string& base, const std::string& file) {
                     const std::filesystem::path p =
                         std::filesystem::path(file).parent_path() / base;
                     if (!std::filesystem::exists(p))
                       throw ConfigError(file + ": key 'base': " + p.string() + " does not exist");
                     return load_yaml_file(p.string());
                   });
}

void apply_overrides(YAML::Node& root, const std::vector<std::string>& assignments) {
  for (const auto& a : assignments) {
    const auto eq = a.find('=');
    if (eq == std::string::npos || eq == 0)
      throw ConfigError("--set '" + a + "': expected key.path=value");
    const std::string path = a.substr(0, eq);
    const YAML::Node value = parse_yaml(a.substr(eq + 1), "--set " + path);
    if (!root || !root.IsMap()) root = YAML::Node(YAML::NodeType::Map);
    // yaml-cpp's operator[] returns handles that share the tree, so walking by
    // reassignment would rebind; collect the chain and assign at the leaf.
    std::vector<std::string> keys;
    std::stringstream ss(path);
    for (std::string k; std::getline(ss, k, '.');) keys.push_back(k);
    std::vector<YAML::Node> chain{root};
    for (std::size_t i = 0; i + 1 < keys.size(); ++i) {
      YAML::Node next = chain.back()[keys[i]];
      if (!next.IsDefined() || next.IsNull()) {
        chain.back()[keys[i]] = YAML::Node(YAML::NodeType::Map);
        next = chain.back()[keys[i]];
      } else if (!next.IsMap()) {
        throw ConfigError("--set '" + a + "': '" + keys[i] + "' is not a mapping");
      }
      chain.push_back(next);
    }
    chain.back()[keys.back()] = value;
  }
}

std::string yaml_to_string(const YAML::Node& node) {
  YAML::Emitter out;
  out << node;
  return std::string(out.c_str()) + "\n";
}

}  // namespace valverl
