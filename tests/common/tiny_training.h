// Tiny training runs through the real trainer, for the agent tests.
#pragma once

#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "core/agent.h"
#include "core/run_log.h"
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

// A learning test's run: train_run into `dir`, timed, with its evaluation MSEs
// (tables/eval/mse), printed under `label` so that a failed test's log shows the curve.
struct LearningRun {
  TrainResult result;
  std::vector<double> eval_mse;
};
inline LearningRun learning_run(const ExperimentConfig& c, const std::string& file,
                                const std::filesystem::path& dir, const std::string& label) {
  const auto start = std::chrono::steady_clock::now();
  LearningRun run{train_run(c, file, dir), {}};
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  run.eval_mse = read_column((dir / "run.h5").string(), "tables/eval/mse");
  std::printf("%s, eval mse per evaluation:", label.c_str());
  for (double m : run.eval_mse) std::printf(" %.5f", m);
  std::printf("\n%d episodes trained in %.1f s\n", run.result.episodes, seconds);
  return run;
}

}  // namespace valverl::testing
