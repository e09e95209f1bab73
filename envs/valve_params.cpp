#include "envs/valve_params.h"

#include <filesystem>

#include "envs/embedded_valves.h"

namespace valverl {

std::vector<std::string> embedded_valve_names() {
  std::vector<std::string> names;
  for (const auto& kv : embedded_valves()) names.push_back(kv.first);
  return names;
}

namespace {
namespace fs = std::filesystem;

YAML::Node valve_yaml(const std::string& text, const std::string& source);

// A valve file's `base:`: a file beside it, else an embedded valve of that name (`base:
// valve1.yaml` in a file of one's own starts from the shipped valve 1, wherever the file is).
YAML::Node valve_base(const std::string& base, const std::string& file) {
  const fs::path beside = fs::path(file).parent_path() / base;
  if (fs::exists(beside)) return load_yaml_file(beside.string());
  const std::string name =
      fs::path(base).extension() == ".yaml" ? fs::path(base).stem().string() : base;
  const auto& table = embedded_valves();
  const auto it = table.find(name);
  if (it == table.end())
    throw ConfigError(file + ": key 'base': " + base +
                      " is neither a file beside it nor an embedded valve");
  return valve_yaml(it->second, "envs/valves/" + name + ".yaml");
}

YAML::Node valve_yaml(const std::string& text, const std::string& source) {
  return with_base(parse_yaml(text, source), source, valve_base);
}
}  // namespace

ValveParams parse_valve(const std::string& yaml_text, const std::string& source) {
  ValveParams v = read_config<ValveParams>(valve_yaml(yaml_text, source), source);
  v.source = source;
  return v;
}

ValveParams load_valve(const std::string& name_or_path) {
  const auto& table = embedded_valves();
  auto it = table.find(name_or_path);
  if (it != table.end()) return parse_valve(it->second, "envs/valves/" + name_or_path + ".yaml");
  if (std::filesystem::exists(name_or_path)) {
    return parse_valve(read_text_file(name_or_path), name_or_path);
  }
  std::string known;
  for (const auto& kv : table) known += (known.empty() ? "" : ", ") + kv.first;
  throw ConfigError("valve '" + name_or_path + "': neither an embedded valve (" + known +
                    ") nor an existing parameter file");
}

}  // namespace valverl
