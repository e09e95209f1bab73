// Pieces every command shares: the command line as text, the env options, JSON output.
#pragma once

#include <string>
#include <vector>

#include <cxxopts.hpp>
#include <nlohmann/json.hpp>

#include "envs/valve_env.h"

namespace valverl {

std::string command_line(int argc, char** argv);

// Parses argv; prints help and returns false if --help was given.
bool parse_or_help(cxxopts::Options& options, int argc, char** argv, cxxopts::ParseResult& out);

// --valve, --env FILE (an `env:` section, e.g. the bench), --schedule, --steps,
// --output-noise, --control-noise, --initial, --set.
void add_env_options(cxxopts::Options& options);
// The env config the options describe, and the file name to cite in errors.
EnvConfig env_config_from_options(const cxxopts::ParseResult& r, std::string* source);

void print_json(const nlohmann::json& j);

}  // namespace valverl
