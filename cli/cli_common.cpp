#include "cli/cli_common.h"

#include <cstdio>
#include <fstream>
#include <iostream>

namespace valverl {

std::string command_line(int argc, char** argv) {
  std::string s = "valverl";
  for (int i = 0; i < argc; ++i) s += std::string(" ") + argv[i];
  return s;
}

bool parse_or_help(cxxopts::Options& options, int argc, char** argv, cxxopts::ParseResult& out) {
  options.add_options()("h,help", "Show this help");
  out = options.parse(argc, argv);
  if (out.count("help")) {
    std::cout << options.help() << "\n";
    return false;
  }
  if (!out.unmatched().empty())
    throw ConfigError("unexpected argument '" + out.unmatched().front() + "' (see --help)");
  return true;
}

void add_protocol_options(cxxopts::Options& options) {
  options.add_options()(
      "selection-seeds",
      "Seeds configurations were chosen on, e.g. 0-4 (default: the sweep's selection_seeds, "
      "else 0-4)",
      cxxopts::value<std::string>())(
      "held-out-seeds",
      "Seeds nothing was chosen on, e.g. 10-19 (default: the sweep's held_out_seeds, else 10-19)",
      cxxopts::value<std::string>());
}

std::optional<SeedProtocol> protocol_from_options(const cxxopts::ParseResult& r) {
  if (!r.count("selection-seeds") && !r.count("held-out-seeds")) return std::nullopt;
  return make_protocol(
      r.count("selection-seeds") ? r["selection-seeds"].as<std::string>() : "", "--selection-seeds",
      r.count("held-out-seeds") ? r["held-out-seeds"].as<std::string>() : "", "--held-out-seeds");
}

void add_env_options(cxxopts::Options& options) {
  options.add_options("Environment")("valve", "Valve: valve1, valve2, valve3 or a parameter file",
                                     cxxopts::value<std::string>()->default_value("valve1"))(
      "env", "YAML file whose `env:` section describes the environment (e.g. the bench)",
      cxxopts::value<std::string>())(
      "schedule",
      "Reference schedule: random (one per 5 s episode), 5s or 2.5s (changes every 5 s / 2.5 s), "
      "or any registered spec: steps:1.5s, sine:4s, chirp, ramp:2s, csv:FILE (docs/schedules.md)",
      cxxopts::value<std::string>())(
      "steps",
      "Steps per episode (default: with --schedule other than random 400 = 20 s, else the "
      "env's)",
      cxxopts::value<int>())("output-noise", "Std of noise on the observed angle",
                             cxxopts::value<double>())(
      "control-noise", "Std of noise on the applied PWM", cxxopts::value<double>())(
      "initial", "Episode start: rest, random or continue", cxxopts::value<std::string>())(
      "set", "Override an env key, e.g. --set reference_min=0.2 (repeatable)",
      cxxopts::value<std::vector<std::string>>());
}

EnvSection env_section_from_options(const cxxopts::ParseResult& r,
                                    const std::string& fallback_file) {
  YAML::Node node(YAML::NodeType::Map);
  std::string source = "command line";
  const bool from_file = r.count("env") || (!r.count("valve") && !fallback_file.empty());
  if (from_file) {
    source = r.count("env") ? r["env"].as<std::string>() : fallback_file;
    YAML::Node file = load_yaml_file(source);
    node = file["env"] ? YAML::Clone(file["env"]) : file;
  } else {
    node["valve"] = r["valve"].as<std::string>();
  }
  if (r.count("schedule")) {
    node["schedule"] = r["schedule"].as<std::string>();
    // A schedule that changes the reference is evaluated over its own default length (20 s),
    // whatever the section's episode length was for training.
    if (!r.count("steps") && r["schedule"].as<std::string>() != "random")
      node["episode_steps"] = 400;
  }
  if (r.count("steps")) node["episode_steps"] = r["steps"].as<int>();
  if (r.count("output-noise")) node["noise"]["output_std"] = r["output-noise"].as<double>();
  if (r.count("control-noise")) node["noise"]["control_std"] = r["control-noise"].as<double>();
  if (r.count("initial")) node["initial"] = r["initial"].as<std::string>();
  if (r.count("set")) apply_overrides(node, r["set"].as<std::vector<std::string>>());
  return {node, source, from_file ? "env" : ""};
}

EnvConfig env_config_from_options(const cxxopts::ParseResult& r, std::string* source) {
  const EnvSection env = env_section_from_options(r);
  *source = env.source;
  return read_config<EnvConfig>(env.node, env.source, env.key);
}

void print_json(const nlohmann::json& j) { std::cout << j.dump(2) << std::endl; }

void write_json_file(const std::string& path, const nlohmann::json& j) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw std::runtime_error(path + ": cannot write");
    out << j.dump(2) << "\n";
    if (!out.flush()) throw std::runtime_error(path + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw std::runtime_error(path + ": rename failed");
}

ValveBackend& valve_backend(Env& env) {
  auto* valve_env = dynamic_cast<ValveEnv*>(&env);
  if (!valve_env)
    throw ConfigError("env '" + env.name() + "' is not a valve: open-loop tests need one");
  return valve_env->backend();
}

}  // namespace valverl
