#include "envs/valve_params.h"

#include <filesystem>

#include "envs/embedded_valves.h"

namespace valverl {

std::vector<std::string> embedded_valve_names() {
  std::vector<std::string> names;
  for (const auto& kv : embedded_valves()) names.push_back(kv.first);
  return names;
}

ValveParams parse_valve(const std::string& yaml_text, const std::string& source) {
  ValveParams v = read_config<ValveParams>(parse_yaml(yaml_text, source), source);
  v.source = source;
  return v;
}

ValveParams load_valve(const std::string& name_or_path) {
  const auto& table = embedded_valves();
  auto it = table.find(name_or_path);
  if (it != table.end()) return parse_valve(it->second, "envs/valves/" + name_or_path + ".yaml");
  if (std::filesystem::exists(name_or_path)) {
    ValveParams v = read_config<ValveParams>(load_yaml_file(name_or_path), name_or_path);
    v.source = name_or_path;
    return v;
  }
  std::string known;
  for (const auto& kv : table) known += (known.empty() ? "" : ", ") + kv.first;
  throw ConfigError("valve '" + name_or_path + "': neither an embedded valve (" + known +
                    ") nor an existing parameter file");
}

}  // namespace valverl
