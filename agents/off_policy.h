// The off-policy actor-critic base (after Stable-Baselines3's OffPolicyAlgorithm): what TD3,
// SAC and CrossQ share, so that an algorithm is its mathematics and nothing else.
//
// The base owns the shared config keys (OffPolicyConfig), the one network-section rule, the
// replay buffer and batch sampling, the step counters, act()'s uniform start, observe(), the
// update loop with its divergence check and statistics, and one versioned checkpoint envelope.
// An algorithm subclasses it and writes
//
//   action(x, explore)    a in [-1, 1]^|A| for one observation (the base maps it to a control)
//   train_step(batch)     one gradient step: critics, actor when due, targets; its losses
//   q_value(x, u, n, q)   the pessimistic cost-to-go estimate it acts and bootstraps with
//   save_state/load_state its networks and optimisers (the envelope's algorithm blob)
//
// and registers once: VALVERL_REGISTER_OFF_POLICY("name", Config, Agent) puts it in the agent
// registry (plain) and in the base-learner registry (under a guided agent, agents/guided.h).
//
//   loop (the trainer):  u = act(x); env.step(u); observe(t); update()
//   update():            if env_steps >= learning_starts:
//                          repeat updates_per_step: sample batch; ++gradient_steps;
//                                                   train_step(batch); divergence check
//
// Network sections, one rule for every algorithm: each side (actor, critics) takes its own key
// (`actor_network`, `critic_network`) if given, else `network`, else the algorithm's default
// network (mlp 2 x 64 ReLU, section V; CrossQ's batch_renorm_mlp) with `hidden` as its widths
// if given. A section without a `type` is of the algorithm's default network too.
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <iosfwd>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "agents/control_map.h"
#include "agents/replay_buffer.h"
#include "core/agent.h"
#include "core/config.h"
#include "core/random.h"
#include "core/registry.h"

namespace valverl {

class Network;  // agents/networks/network.h

// The keys every off-policy algorithm reads; an algorithm's config derives from it, sets its
// own defaults in its constructor and visits this first.
struct OffPolicyConfig {
  std::string type;
  // The networks (agents/networks/), by the rule above.
  YAML::Node network, actor_network, critic_network;
  std::vector<int> hidden;  // shorthand for {type: <default network>, hidden: [...]}
  double actor_lr = 1e-3;
  double critic_lr = 1e-3;
  double gamma = 0.99;  // section II-C
  double tau = 0.005;
  int batch_size = 256;
  int64_t buffer_size = 1000000;
  int64_t learning_starts = 1000;
  int updates_per_step = 1;
  double max_loss = 1e6;  // a critic loss above this (or NaN) is a divergence
  // The network type of a side no section names (not a key: the algorithm's choice).
  std::string default_network = "mlp";
  // The algorithm runs networks with batch statistics (not a key: CrossQ switches training and
  // evaluation mode where its paper says; TD3 and SAC act and bootstrap in training mode, where
  // one observation's batch statistics are NaN).
  bool takes_batch_statistics = false;

  template <class V>
  void visit(V& v) {
    v("type", type, "agent type (registered name)");
    v("network", network,
      "network of actor and critics (type and its keys; default: the algorithm's, mlp "
      "2x64 ReLU for td3 and sac)");
    v("actor_network", actor_network, "the actor's network, if not `network`");
    v("critic_network", critic_network, "the critics' network, if not `network`");
    v("hidden", hidden, "shorthand: hidden widths of the default network", Range{1, 4096});
    v("actor_lr", actor_lr, "Adam learning rate of the actor", Range{0.0, 1.0});
    v("critic_lr", critic_lr, "Adam learning rate of the critics", Range{0.0, 1.0});
    v("gamma", gamma, "discount factor", Range{0.0, 1.0});
    v("tau", tau, "Polyak rate of the target networks", Range{0.0, 1.0});
    v("batch_size", batch_size, "transitions per gradient step", Range{1, 65536});
    v("buffer_size", buffer_size, "replay buffer capacity", Range{1, 1e9});
    v("learning_starts", learning_starts, "uniform-random steps before learning", Range{0, 1e9});
    v("updates_per_step", updates_per_step, "gradient steps per env step", Range{0, 1000});
    v("max_loss", max_loss, "critic loss treated as divergence", Range{0.0, 1e300});
  }
  void validate(const YamlReader& r) const {
    if (gamma >= 1.0) r.fail("gamma", "must be < 1 (the paper uses 0.99)");
    if (!hidden.empty() && given(network))
      r.fail("hidden", "give either `hidden` or `network`, not both");
  }
  static bool given(const YAML::Node& n) { return n && !n.IsNull(); }
  // The network sections by the rule above, and the key an error in each should name.
  YAML::Node actor_section() const { return section(actor_network); }
  YAML::Node critic_section() const { return section(critic_network); }
  std::string actor_key() const { return given(actor_network) ? "actor_network" : "network"; }
  std::string critic_key() const { return given(critic_network) ? "critic_network" : "network"; }

 private:
  YAML::Node section(const YAML::Node& own) const;
};

// A network for one side, from the section rule: `in` features to `out` outputs.
std::shared_ptr<Network> make_side_network(const OffPolicyConfig& c, const AgentContext& ctx,
                                           bool actor, int in, int out);
// Refuses `net`, built for one side, if it keeps batch statistics and the algorithm does not
// take them: a ConfigError naming the file, the key and the networks the algorithm takes.
void check_side_network(const OffPolicyConfig& c, const AgentContext& ctx, bool actor,
                        const Network& net);
// A config `n` with the networks as built (defaults filled in) in place of the keys that named
// them (`network`, `hidden`), so the recorded config rebuilds the same networks.
YAML::Node with_built_networks(YAML::Node n, const Network& actor, const Network& critic);

// What one gradient step measured (the update statistics average them).
struct StepLosses {
  double critic = 0.0;
  double q_mean = 0.0;         // mean Q1(x, u) on the batch
  bool actor_stepped = false;  // the actor (policy) was updated in this step
  double actor = 0.0;          // its loss, if it was
};

// A guided agent's hook between an algorithm's deterministic action and its exploration
// (agents/guided.h: the Q-filter): the observation (double and float) and a (action_size()
// floats), which it may rewrite in place. Every algorithm hands it its deterministic action
// (TD3 pi(x) before its noise, SAC and CrossQ tanh(mu(x)) before their sample) and explores
// after it with one draw whatever it leaves.
using ActionFilter = std::function<void(const Observation& x, const float* xf, float* a)>;

class OffPolicyAgent : public Agent {
 public:
  static constexpr const char* kKind = "base learner";
  // `salt` separates the algorithm's random stream from others of the same seed; `map`
  // defaults to the whole of U (SpanMap); `mix` is PAG's target mixing (none if empty).
  OffPolicyAgent(const OffPolicyConfig& c, const AgentContext& ctx, uint64_t salt,
                 std::shared_ptr<ControlMap> map, TargetMix mix);

  Action act(const Observation& x, bool explore) final;
  void observe(const Transition& t) final;
  UpdateStats update() final;
  void save_checkpoint(const std::string& path) const final;
  void load_checkpoint(const std::string& path) final;

  // ---- the algorithm -------------------------------------------------------------------
  // a (action_size() floats) for one observation x (obs_size floats): deterministic, or with
  // exploration.
  virtual void action(const Observation& x, const float* xf, bool explore, float* a) = 0;
  // One gradient step on a batch; gradient_steps() already counts it.
  virtual StepLosses train_step(const BatchView& batch) = 0;
  // The pessimistic (max over the twins) cost-to-go of (x, u) for n rows (u: action_size()
  // floats a row), from the networks
  // the algorithm bootstraps from: the Q-function interface a guided agent works through.
  virtual void q_value(const float* x, const float* u, int n, float* q) = 0;
  // The algorithm blob of the checkpoint: networks, optimisers, anything else it learns.
  virtual void save_state(std::ostream& out) const = 0;
  virtual void load_state(std::istream& in, const std::string& path) = 0;
  // The first word of this algorithm's format-version-0 checkpoints, which have no envelope
  // (0: none it reads).
  virtual uint64_t legacy_magic() const { return 0; }

  // ---- what a guided agent sets (agents/guided.h) ---------------------------------------
  void set_target_mix(TargetMix mix) { mix_ = std::move(mix); }
  // The first `steps` gradient steps train only the critics, and acting before
  // learning_starts uses the actor plus exploration instead of uniform actions.
  void set_critic_warmup(int64_t steps) { critic_warmup_ = steps; }
  void set_action_filter(ActionFilter f) { filter_ = std::move(f); }
  // The algorithm blob alone, to a file and back (a Q-filtered policy's critics).
  void save_state_file(const std::string& path) const;
  void load_state_file(const std::string& path);

  const OffPolicyConfig& base_config() const { return c_; }
  const ControlMap& control_map() const { return *map_; }
  ReplayBuffer& buffer() { return buffer_; }
  int64_t env_steps() const { return env_steps_; }
  int64_t gradient_steps() const { return gradient_steps_; }
  int obs_size() const { return obs_; }
  int action_size() const { return na_; }

 protected:
  // Past the critic warm-up: the actor may step.
  bool actor_may_step() const { return gradient_steps_ > critic_warmup_; }
  void filter(const Observation& x, const float* xf, float* a) const {
    if (filter_) filter_(x, xf, a);
  }
  bool filtering() const { return static_cast<bool>(filter_); }
  // A squashed-Gaussian actor's action (SAC, CrossQ): a filter judges the deterministic action
  // tanh(mu(x)), as TD3's judges pi(x) before its noise; exploring, one draw whichever it
  // returns (the stream stays aligned): the policy's sample where it keeps the learner's
  // action, its own action where it does not. `draw(n)`: n N(0, 1) draws of the run's stream.
  template <class Nets, class Draw>
  void squashed_gaussian_action(Nets& nets, const Observation& x, const float* xf, bool explore,
                                Draw&& draw, float* a) const {
    if (!explore) {
      nets.mean_action(xf, 1, a);
      filter(x, xf, a);
      return;
    }
    const float* eps = draw(na_);
    if (filtering()) {
      float mean[kMaxActionSize], kept[kMaxActionSize];
      nets.mean_action(xf, 1, mean);
      std::copy(mean, mean + na_, kept);
      filter(x, xf, kept);
      if (!std::equal(kept, kept + na_, mean)) {
        std::copy(kept, kept + na_, a);
        return;
      }
    }
    float log_prob;
    nets.sample(xf, 1, eps, a, &log_prob);
  }
  // The uniform start's a; TD3 rounds it to the float its networks act in.
  virtual double start_action() { return rng_.uniform(-1.0, 1.0); }

  int obs_;
  int na_;  // action channels (EnvSpec::actions)
  std::shared_ptr<ControlMap> map_;
  TargetMix mix_;
  Rng rng_;  // exploration, target noise, batch sampling

 private:
  void write_head(std::ostream& o) const;
  void read_head(std::istream& i, const std::string& path, const char* what);

  OffPolicyConfig c_;
  std::string algorithm_;
  ReplayBuffer buffer_;
  ReplayBuffer::Batch batch_;
  std::vector<float> xf_;
  float af_[kMaxActionSize] = {};
  double ad_[kMaxActionSize] = {};
  int64_t critic_warmup_ = 0;
  ActionFilter filter_;
  int64_t env_steps_ = 0;
  int64_t gradient_steps_ = 0;
};

// Base learners a guided agent can wrap: the base's config section, the guided map, and the
// target mixing (empty: none). Every off-policy algorithm is one (VALVERL_REGISTER_OFF_POLICY).
using BaseLearnerRegistry =
    Registry<OffPolicyAgent, const AgentContext&, std::shared_ptr<ControlMap>, TargetMix>;

// An off-policy algorithm in both registries: AgentClass(const ConfigType&, const
// AgentContext&, std::shared_ptr<ControlMap> map, TargetMix mix) with map null for plain use.
#define VALVERL_REGISTER_OFF_POLICY(name, ConfigType, AgentClass)                                \
  static const bool VALVERL_CONCAT(valverl_registered_agent_, __LINE__) [[maybe_unused]] =       \
      ::valverl::AgentRegistry::instance().add(                                                  \
          name,                                                                                  \
          [](const ::valverl::AgentContext& ctx) -> std::unique_ptr<::valverl::Agent> {          \
            return std::make_unique<AgentClass>(                                                 \
                ::valverl::read_config<ConfigType>(ctx.config, ctx.file, ctx.key), ctx, nullptr, \
                nullptr);                                                                        \
          },                                                                                     \
          &::valverl::document_plugin<ConfigType>);                                              \
  static const bool VALVERL_CONCAT(valverl_registered_base_, __LINE__) [[maybe_unused]] =        \
      ::valverl::BaseLearnerRegistry::instance().add(                                            \
          name,                                                                                  \
          [](const ::valverl::AgentContext& ctx, std::shared_ptr<::valverl::ControlMap> m,       \
             ::valverl::TargetMix mix) -> std::unique_ptr<::valverl::OffPolicyAgent> {           \
            return std::make_unique<AgentClass>(                                                 \
                ::valverl::read_config<ConfigType>(ctx.config, ctx.file, ctx.key), ctx,          \
                std::move(m), std::move(mix));                                                   \
          },                                                                                     \
          &::valverl::document_plugin<ConfigType>)

}  // namespace valverl
