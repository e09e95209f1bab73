// The training loop (the trainer owns it; agents implement agents/agent.h) and the
// experiment schema that fully describes a run.
//
//   name: pirl_valve1
//   seed: 0
//   episodes: 2500                 # budget (section V-C: 2500 episodes of 100 steps)
//   checkpoint_every: 100          # episodes between atomic checkpoints
//   env:   {type: valve, valve: valve1, schedule: random, episode_steps: 100, noise: {...}}
//   agent: {type: pirl, eta: 0.5, gamma: 0.99, ...}
//   guide: {type: pi, gains: preset}
//   eval:  {every: 25, episodes: 10, seed: 1000, schedule: random}
//
// A run directory holds run.h5 (tables "train" and "eval", the resolved config, the seed),
// config.yaml (the resolved experiment, what `--resume` and load_policy read), policy.pt
// (the final actor, torch::save format), and the last checkpoint (trainer_state.yaml naming
// checkpoint-<episode>.bin: written to a temporary name, then renamed).
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/agent.h"
#include "core/config.h"
#include "core/evaluation.h"

namespace valverl {

// The periodic deterministic evaluation: the same references for every agent and seed.
struct EvalConfig {
  int every = 25;  // episodes between evaluations (and after the last one)
  int episodes = 10;
  uint64_t seed = 1000;  // fixed: not derived from the run's seed
  // A schedule spec (core/schedule.h), checked against `env:`; empty: the env's own.
  std::string schedule;

  template <class V>
  void visit(V& v) {
    v("every", every, "training episodes between evaluations", Range{1, 1e9});
    v("episodes", episodes, "episodes per evaluation", Range{1, 1e6});
    v("seed", seed, "evaluation seed (the same for every agent and seed)");
    v("schedule", schedule,
      "reference schedule of the evaluation (docs/schedules.md; empty: the env's)");
  }
};

struct ExperimentConfig {
  std::string name = "run";
  std::string label;  // empty: the agent's type
  uint64_t seed = 0;
  int episodes = 2500;
  int checkpoint_every = 100;
  YAML::Node env;    // parsed by the env named in env.type (default: valve)
  YAML::Node agent;  // parsed by the agent named in agent.type
  YAML::Node guide;  // parsed by the guide named in guide.type (pirl, guide agents)
  EvalConfig eval;

  template <class V>
  void visit(V& v) {
    v("name", name, "experiment name");
    v("label", label,
      "the name of this experiment's runs in a study's tables and figures (valverl stats, "
      "report, curves); empty: the agent's type. Two experiments of one sweep with the same "
      "label, valve and seed are refused (their runs would be pooled as one)");
    v("seed", seed, "seed of the run (networks, exploration, training references)");
    v("episodes", episodes, "training budget in episodes", Range{0, 1e9});
    v("checkpoint_every", checkpoint_every, "episodes between checkpoints (0: only at the end)",
      Range{0, 1e9});
    v("env", env, "the training task: type and its keys");
    v("agent", agent, "the agent: type and hyperparameters");
    v("guide", guide, "the guide controller (pirl, guide)");
    v("eval", eval, "periodic deterministic evaluation");
  }
  void validate(const YamlReader& r) const {
    if (!agent || !agent.IsMap())
      r.fail("agent", "is missing: an `agent:` mapping with a `type` is required");
  }
};

// Reads an experiment (after --set overrides); ConfigError on any bad key or value, including
// the agent's and guide's sections (checked by building them once).
ExperimentConfig load_experiment(const YAML::Node& root, const std::string& file);
// The experiment with every default filled in, the agent's and guide's sections included.
YAML::Node resolved_experiment(const ExperimentConfig& c, const std::string& file);

struct TrainOptions {
  std::string out_dir;
  bool resume = false;
  std::string command;  // recorded in the run file
  int progress = -1;    // 1: progress bar, 0: quiet, -1: bar if stderr is a terminal
  int stop_after = -1;  // stop after this many episodes of this call (tests: interruption)
};

struct TrainResult {
  int episodes = 0;  // completed training episodes (all calls)
  int64_t env_steps = 0;
  EvalResult final_eval;
  bool diverged = false;
  std::string message;  // why it stopped, if not at the budget
  double wall_s = 0.0;
};

TrainResult train(const ExperimentConfig& config, const std::string& file,
                  const TrainOptions& options);

// The env an experiment trains on (`eval_schedule`: evaluation's reference schedule instead
// of the env's own, if not empty).
std::unique_ptr<Env> make_experiment_env(const ExperimentConfig& c, const std::string& file,
                                         const std::string& eval_schedule = "");
// The agent an experiment trains, built for `spec`.
std::unique_ptr<Agent> make_experiment_agent(const ExperimentConfig& c, const std::string& file,
                                             const EnvSpec& spec);

// The guide a run is measured against: its `guide:` section, or the valve's preset PI ({type:
// pi, gains: preset}: the paper's published gains, or a variant valve's own) when the
// experiment has none (TD3, SAC).
YAML::Node experiment_guide(const ExperimentConfig& c);
// The guide on the run's own evaluation references: the env, schedule, episodes and seed of
// every row of its `eval` table, so agent MSE / guide MSE is exact, not a stored constant.
// NaN where there is no guide (no `guide:` section and no published PI gains).
EvalResult guide_evaluation(const ExperimentConfig& c, const std::string& file);
// The guide's cost on each of the run's first `episodes` training episodes: the same
// references and valve randomness (training_episode_seed), without exploration.
std::vector<double> guide_training_costs(const ExperimentConfig& c, const std::string& file,
                                         int episodes);

// The trained policy of a run directory (deterministic: no exploration).
PolicyFn load_policy(const std::string& run_dir);
// The agent behind it, e.g. to describe() it; `spec`, if given: the spec of the env it was
// built for (what it observes).
std::shared_ptr<Agent> load_agent(const std::string& run_dir, EnvSpec* spec = nullptr);

// The seed of training episode k of a run: every episode starts from its own seed, so a
// resumed run meets the same references and valve randomness as an uninterrupted one.
uint64_t training_episode_seed(uint64_t run_seed, int episode);

}  // namespace valverl
