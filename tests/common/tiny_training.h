// Tiny training runs through the real trainer, for the agent tests.
#pragma once

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <string>

#include "core/agent.h"
#include "core/trainer.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"

namespace valverl::testing {

// An experiment YAML with a tiny budget of `agent` on valve 1, set through the keys the agent
// has (its resolved defaults say which: `hidden` or `network`, the replay keys); `extra` is
// more of the agent's keys (", key: value").
inline std::string tiny_yaml(const std::string& agent, int episodes, int seed,
                             const std::string& extra = "") {
  AgentContext ctx;
  ctx.config = YAML::Load("{type: " + agent + "}");
  ctx.guide = YAML::Load("{type: pi}");
  ctx.file = "defaults";
  ctx.spec = valve_spec(load_valve("valve1"));
  const YAML::Node d = make_agent(ctx)->resolved_config();
  std::string a = "agent: {type: " + agent + extra;
  if (d["hidden"])
    a += ", hidden: [16, 16]";
  else if (d["actor_network"])
    a += ", network: {hidden: [16, 16]}";
  if (d["batch_size"]) a += ", batch_size: 32, learning_starts: 100, buffer_size: 5000";
  a += "}\nguide: {type: pi, gains: preset}\n";
  return "name: tiny_" + agent + "\nseed: " + std::to_string(seed) +
         "\nepisodes: " + std::to_string(episodes) +
         "\ncheckpoint_every: 2\nenv: {valve: valve1, episode_steps: 50}\n" + a +
         "eval: {every: 2, episodes: 2, seed: 7}\n";
}

// Trains `c` into `dir` (emptied first unless resuming), quietly; `stop_after` episodes then
// stop (-1: the whole budget).
inline TrainResult train_run(const ExperimentConfig& c, const std::string& file,
                             const std::filesystem::path& dir, bool resume = false,
                             int stop_after = -1) {
  if (!resume) std::filesystem::remove_all(dir);
  TrainOptions o;
  o.out_dir = dir.string();
  o.progress = 0;
  o.resume = resume;
  o.stop_after = stop_after;
  return train(c, file, o);
}

}  // namespace valverl::testing
