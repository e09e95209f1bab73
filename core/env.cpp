#include "core/env.h"

#include <cmath>
#include <ostream>
#include <stdexcept>
#include <utility>

#include "core/config.h"
#include "core/observation_names.h"

namespace valverl {

namespace {
std::string join(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}
}  // namespace

// By name, else by the name's other spelling (core/observation_names.h: a valve's `angle` is
// the generic `output`).
int EnvSpec::find(const std::string& observation_name) const {
  for (std::size_t i = 0; i < observation_names.size(); ++i)
    if (observation_names[i] == observation_name) return static_cast<int>(i);
  const std::string alias = obs::alias_of(observation_name);
  if (alias.empty()) return -1;
  for (std::size_t i = 0; i < observation_names.size(); ++i)
    if (observation_names[i] == alias) return static_cast<int>(i);
  return -1;
}

int EnvSpec::index(const std::string& observation_name, const std::string& who) const {
  const int i = find(observation_name);
  if (i < 0)
    throw ConfigError(who + " needs the observation entry '" + observation_name + "', which env '" +
                      name + "' does not have (it has: " + join(observation_names) + ")");
  return i;
}

std::ostream& operator<<(std::ostream& o, const Action& a) {
  o << '{';
  for (int k = 0; k < a.size(); ++k) o << (k ? ", " : "") << a[k];
  return o << '}';
}

void EnvSpec::set_actions(std::vector<ActionChannel> channels) {
  if (channels.empty() || static_cast<int>(channels.size()) > kMaxActionSize)
    throw std::invalid_argument("env '" + name + "' declares " + std::to_string(channels.size()) +
                                " input channels; valverl takes 1 to " +
                                std::to_string(kMaxActionSize));
  actions = std::move(channels);
  control = actions.front().range;
}

int EnvSpec::find_action(const std::string& channel) const {
  for (std::size_t i = 0; i < actions.size(); ++i)
    if (actions[i].name == channel) return static_cast<int>(i);
  return -1;
}

double EnvSpec::period(const std::string& who) const {
  if (!(std::isfinite(period_s) && period_s > 0.0))
    throw ConfigError(who + " needs the control period of env '" + name +
                      "', which sets none (EnvSpec::period_s is " + shortest_repr(period_s) +
                      "; an env sets it when it builds its spec)");
  return period_s;
}

double EnvSpec::meta(const std::string& key, const std::string& who) const {
  const auto it = metadata.find(key);
  if (it == metadata.end()) {
    std::vector<std::string> keys;
    for (const auto& kv : metadata) keys.push_back(kv.first);
    throw ConfigError(
        who + " needs '" + key + "' from the env, which env '" + name +
        "' does not publish (it publishes: " + (keys.empty() ? "nothing" : join(keys)) + ")");
  }
  return it->second;
}

std::unique_ptr<Env> make_env(const EnvContext& ctx) {
  std::string type = "valve";
  if (ctx.config && ctx.config.IsMap() && ctx.config["type"]) {
    if (!ctx.config["type"].IsScalar())
      throw ConfigError(ctx.file + ": key '" + ctx.key + ".type': expected a name");
    type = ctx.config["type"].Scalar();
  }
  return EnvRegistry::instance().create(type, ctx.file + ": key '" + ctx.key + ".type'", ctx);
}

}  // namespace valverl
