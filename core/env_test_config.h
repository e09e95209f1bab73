// What the tests that iterate the env registry run on each registered env
// (tests/agents/test_every_agent.cpp, STYLE.md 14): small env sections, a few dozen steps each,
// and a guide section that drives them. One line beside the env's registration:
//
//   VALVERL_ENV_TEST("arx", "{type: pi}", {"{type: arx, preset: valve1, episode_steps: 30}"});
//
// The sections are an expression evaluated when a test asks (it may read files: the valve env
// lists the embedded valves). An env these tests cannot run (the bench needs a board or its
// emulator) says which test runs it instead:
//
//   VALVERL_ENV_TESTED_ELSEWHERE("hardware", "tests/fil: the real firmware in simavr");
//
// An env that registers neither fails those tests, named.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/registry.h"

namespace valverl {

struct EnvTestConfig {
  std::vector<std::string> sections;  // env sections (YAML mappings), each small
  std::string guide;                  // a guide section that can drive every one of them
  std::string elsewhere;              // not empty: no sections; the tests that run this env instead
};

bool add_env_test_config(const std::string& env, std::function<EnvTestConfig()> make);
// The registered env's test config; nullopt if it registered none.
std::optional<EnvTestConfig> env_test_config(const std::string& env);

#define VALVERL_ENV_TEST(NAME, GUIDE, ...)                                                 \
  static const bool VALVERL_CONCAT(valverl_env_test_, __LINE__) [[maybe_unused]] =         \
      ::valverl::add_env_test_config(NAME, [] {                                            \
        return ::valverl::EnvTestConfig{std::vector<std::string>(__VA_ARGS__), GUIDE, ""}; \
      })
#define VALVERL_ENV_TESTED_ELSEWHERE(NAME, WHERE)                                  \
  static const bool VALVERL_CONCAT(valverl_env_test_, __LINE__) [[maybe_unused]] = \
      ::valverl::add_env_test_config(NAME, [] {                                    \
        return ::valverl::EnvTestConfig{{}, "", WHERE};                            \
      })

}  // namespace valverl
