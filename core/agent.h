// The agent interface the trainer drives (after Acme's actor/learner and SB3's base class),
// on the ground floor: an agent sees an environment's spec, never a valve.
//
//   Observation x = env.reset(seed);
//   for (;;) {
//     const Action u = agent.act(x, /*explore=*/true);
//     const StepResult& r = env.step(u);
//     agent.observe({x, r.info.control, r.cost, r.observation, r.terminated, r.truncated});
//     agent.update();                       // gradient steps, if the agent learns
//     if (r.terminated || r.truncated) break;
//     x = r.observation;
//   }
//
// Sign convention (section II-C): the task returns a cost c_t that is minimised. Learning
// agents estimate the discounted cost-to-go Q(x, u) and their actors minimise it; nothing
// in valverl negates the cost into a reward.
//
// No LibTorch in this header: the trainer, the CLI and the tests see agents only through it.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/env.h"
#include "core/registry.h"

namespace valverl {

// One environment transition, as the replay buffer stores it.
struct Transition {
  Observation x;
  Action u;  // the control the env applied, per channel (clamped to U, before injected noise)
  double cost = 0.0;
  Observation next_x;
  bool terminated = false;  // a true terminal: the target does not bootstrap
  bool truncated = false;   // a time limit: the target bootstraps through it

  // The outcome of one env step from x, copied into this transition's storage (the loops keep
  // one transition and reuse its vectors, so a step allocates nothing).
  void set_outcome(const StepResult& r) {
    u = r.info.control;
    cost = r.cost;
    next_x = r.observation;
    terminated = r.terminated;
    truncated = r.truncated;
  }
};

// What update() measured, for the learning curves (NaN where not computed).
struct UpdateStats {
  int64_t gradient_steps = 0;  // in this call
  double critic_loss = 0.0;    // mean over the call's gradient steps
  double actor_loss = 0.0;     // mean over the call's actor steps (NaN if none)
  double q_mean = 0.0;         // mean Q(x, u) on the sampled batches
};

// A periodic evaluation's outcome, as the trainer tells the agent (on_evaluation).
struct EvalSummary {
  int episode = 0;  // training episodes completed when it ran
  int64_t env_steps = 0;
  double mse = 0.0;        // the agent's evaluation MSE
  double guide_mse = 0.0;  // the guide's MSE on the same references (NaN: no guide)
};

// Training diverged (NaN or exploding loss): the trainer stops with this message.
class DivergenceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Agent {
 public:
  static constexpr const char* kKind = "agent";
  virtual ~Agent() = default;

  // The control for x, one entry per channel of the env's spec; `explore` adds the agent's
  // exploration (training only).
  virtual Action act(const Observation& x, bool explore) = 0;
  virtual void observe(const Transition& t) = 0;
  // Whatever learning is due after the last observe(): zero or more gradient steps.
  virtual UpdateStats update() = 0;
  // Everything needed to continue training bit-for-bit (networks, optimisers, replay
  // buffer, counters, random states), to one file.
  virtual void save_checkpoint(const std::string& path) const = 0;
  virtual void load_checkpoint(const std::string& path) = 0;
  // Only what acting needs (the trained policy), to one file; `load_policy` reads it.
  virtual void save_policy(const std::string& path) const = 0;
  virtual void load_policy(const std::string& path) = 0;
  virtual std::string describe() const = 0;
  // The agent's config with every default filled in (recorded with the run).
  virtual YAML::Node resolved_config() const = 0;
  virtual bool learns() const { return true; }
  // After each periodic evaluation: what a trust region that follows the evaluations
  // (agents/guided.h) listens to. Default: nothing.
  virtual void on_evaluation(const EvalSummary&) {}
};

// What an agent's factory receives.
struct AgentContext {
  YAML::Node config;  // the `agent:` mapping
  YAML::Node guide;   // the `guide:` mapping (guided agents and the guide agent)
  std::string file;   // for error messages
  std::string key = "agent";
  EnvSpec spec;       // the env it will act on: observation size, U, metadata for guides
  uint64_t seed = 0;  // network initialisation and the agent's random streams
};

using AgentRegistry = Registry<Agent, const AgentContext&>;

// Creates the agent named by `ctx.config["type"]` (ConfigError if absent or unknown).
std::unique_ptr<Agent> make_agent(const AgentContext& ctx);

}  // namespace valverl
