// Pieces every command shares: the command line as text, the env options, JSON output.
#pragma once

#include <cxxopts.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "envs/valve_env.h"
#include "study/protocol.h"

namespace valverl {

std::string command_line(int argc, char** argv);

// Parses argv; prints help and returns false if --help was given.
bool parse_or_help(cxxopts::Options& options, int argc, char** argv, cxxopts::ParseResult& out);

// --valve, --env FILE (an `env:` section, e.g. the bench), --schedule, --steps,
// --output-noise, --control-noise, --initial, --set.
void add_env_options(cxxopts::Options& options);
// The `env:` section the options describe, as written (a file's `env:` section; else, when
// neither --env nor --valve is given and `fallback_file` is, that file's `env:` section, e.g. a
// run's config.yaml; else {valve: V}) with --schedule, --steps, the noises, --initial and --set
// applied over it; the file to cite in errors and the key the section is at there.
struct EnvSection {
  YAML::Node node;
  std::string source;
  std::string key;  // "env" for a file's section, "" for the command line's
};
EnvSection env_section_from_options(const cxxopts::ParseResult& r,
                                    const std::string& fallback_file = "");
// The valve task's config the options describe, and the file name to cite in errors.
EnvConfig env_config_from_options(const cxxopts::ParseResult& r, std::string* source);

// --selection-seeds, --held-out-seeds: the study's protocol (study/protocol.h) over the
// sweep's own; nullopt when neither is given.
void add_protocol_options(cxxopts::Options& options);
std::optional<SeedProtocol> protocol_from_options(const cxxopts::ParseResult& r);

void print_json(const nlohmann::json& j);
// Writes `j` to `path` through a temporary file and a rename: never a half-written file.
void write_json_file(const std::string& path, const nlohmann::json& j);

// The valve behind an env built by make_env (simulated or bench), for the open-loop
// procedures. Throws ConfigError if the env is not a valve task.
ValveBackend& valve_backend(Env& env);

}  // namespace valverl
