#include "core/env_test_config.h"

#include <map>

namespace valverl {

namespace {
std::map<std::string, std::function<EnvTestConfig()>>& configs() {
  static std::map<std::string, std::function<EnvTestConfig()>> m;
  return m;
}
}  // namespace

bool add_env_test_config(const std::string& env, std::function<EnvTestConfig()> make) {
  configs()[env] = std::move(make);
  return true;
}

std::optional<EnvTestConfig> env_test_config(const std::string& env) {
  const auto it = configs().find(env);
  if (it == configs().end()) return std::nullopt;
  return it->second();
}

}  // namespace valverl
