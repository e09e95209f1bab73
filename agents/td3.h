// TD3 (Fujimoto, van Hoof, Meger 2018, arXiv:1802.09477) on any env spec and any registered
// network.
//
// Cost convention (section II-C): the critics estimate the discounted cost-to-go
//   Q(x, u) = E[ sum_t gamma^t c_t ],  target y = c + gamma * (1 - terminated) * max(Q1', Q2')
// and the actor minimises Q1(x, u(x, pi(x))). The max of the twin cost estimates is
// Fujimoto's clipped double-Q (the min of two *return* estimates, return = -cost).
//
// The actor ends in tanh and outputs a in [-1, 1]; a ControlMap (agents/control_map.h)
// turns it into the control: the whole of U for plain TD3, a bounded perturbation of a
// guide for PAG / PI-RL (agents/guided.h). Exploration and target-smoothing noise are
// Gaussian in a-space, so they scale with the range the agent searches.
//
// The arithmetic runs on Td3Nets (agents/td3_nets.h): the fast kernels for plain ReLU MLPs,
// LibTorch autograd for any other network, or either one when the config says so.
#pragma once

#include <limits>
#include <memory>
#include <vector>

#include "agents/control_map.h"
#include "agents/replay_buffer.h"
#include "agents/runtime.h"
#include "core/agent.h"
#include "core/config.h"
#include "core/random.h"

namespace valverl {

class Td3Nets;

struct Td3Config {
  std::string type = "td3";
  // The networks: `network` for actor and critics, or `actor_network` / `critic_network`
  // apart (agents/networks/: default mlp, 2 x 64 ReLU, section V).
  YAML::Node network;
  YAML::Node actor_network;
  YAML::Node critic_network;
  std::vector<int> hidden;  // shorthand for network: {type: mlp, hidden: [...]}
  // auto: the fast kernels when every network is a plain ReLU MLP, autograd otherwise.
  std::string backend = "auto";
  // The fast path's matrix products: native (agents/fast/simd.h: AVX-512/AVX2/C++ chosen at
  // run time, the same bits on every CPU and whatever BLAS is installed) or blas (the
  // installed sgemm_, whose bits follow the kernels OpenBLAS picks for the CPU it detects; the
  // default of runs made before 2026-12-15).
  std::string kernels = "native";
  double actor_lr = 1e-3;
  double critic_lr = 1e-3;
  double gamma = 0.99;  // section II-C
  double tau = 0.005;
  int batch_size = 256;
  int64_t buffer_size = 1000000;
  int64_t learning_starts = 1000;
  int updates_per_step = 1;
  int policy_delay = 2;
  double exploration_noise = 0.1;  // std, in units of the half-width of the searched range
  double target_noise = 0.2;       // std of the target-policy smoothing noise (same units)
  double target_noise_clip = 0.5;
  bool zero_init_output = false;  // zero the actor's output layer (PI-RL: start as the guide)
  double max_loss = 1e6;          // a critic loss above this (or NaN) is a divergence

  template <class V>
  void visit(V& v) {
    v("type", type, "agent type (registered name)");
    v("network", network,
      "network of actor and critics (type and its keys; default mlp 2x64 ReLU)");
    v("actor_network", actor_network, "the actor's network, if not `network`");
    v("critic_network", critic_network, "the critics' network, if not `network`");
    v("hidden", hidden, "shorthand: hidden widths of an mlp network", Range{1, 4096});
    v("backend", backend, "training arithmetic", OneOf{"auto", "fast", "autograd"});
    v("kernels", kernels, "the fast path's matrix products", OneOf{"blas", "native"});
    v("actor_lr", actor_lr, "Adam learning rate of the actor", Range{0.0, 1.0});
    v("critic_lr", critic_lr, "Adam learning rate of the critics", Range{0.0, 1.0});
    v("gamma", gamma, "discount factor", Range{0.0, 1.0});
    v("tau", tau, "Polyak rate of the target networks", Range{0.0, 1.0});
    v("batch_size", batch_size, "transitions per gradient step", Range{1, 65536});
    v("buffer_size", buffer_size, "replay buffer capacity", Range{1, 1e9});
    v("learning_starts", learning_starts, "uniform-random steps before learning", Range{0, 1e9});
    v("updates_per_step", updates_per_step, "gradient steps per env step", Range{0, 1000});
    v("policy_delay", policy_delay, "critic steps per actor and target step", Range{1, 1000});
    v("exploration_noise", exploration_noise, "exploration std (half-widths of the range)",
      Range{0.0, 10.0});
    v("target_noise", target_noise, "target smoothing std (half-widths)", Range{0.0, 10.0});
    v("target_noise_clip", target_noise_clip, "target smoothing clip (half-widths)",
      Range{0.0, 10.0});
    v("zero_init_output", zero_init_output, "zero-initialise the actor's output layer");
    v("max_loss", max_loss, "critic loss treated as divergence", Range{0.0, 1e300});
  }
  void validate(const YamlReader& r) const {
    if (gamma >= 1.0) r.fail("gamma", "must be < 1 (the paper uses 0.99)");
    if (!hidden.empty() && given(network))
      r.fail("hidden", "give either `hidden` or `network`, not both");
  }
  static bool given(const YAML::Node& n) { return n && !n.IsNull(); }
  // The network sections with the shorthand applied.
  YAML::Node actor_section() const;
  YAML::Node critic_section() const;
};

class Td3Agent : public Agent {
 public:
  // `file` names the config in errors; `map` defaults to the whole of U (SpanMap).
  Td3Agent(const Td3Config& config, const EnvSpec& spec, uint64_t seed,
           std::shared_ptr<ControlMap> map = nullptr, const std::string& file = "agent");
  ~Td3Agent() override;

  double act(const Observation& x, bool explore) override;
  void observe(const Transition& t) override;
  UpdateStats update() override;
  void save_checkpoint(const std::string& path) const override;
  void load_checkpoint(const std::string& path) override;
  void save_policy(const std::string& path) const override;
  void load_policy(const std::string& path) override;
  std::string describe() const override;
  YAML::Node resolved_config() const override;

  // With a mix, the target is y = c + gamma (1 - d) [lambda max Q'(x', u_g') + (1 - lambda)
  // max Q'(x', u')] (PAG).
  void set_target_mix(TargetMix mix) { target_mix_ = std::move(mix); }
  // Critic warm-up (residual policy learning, Silver et al. 2018): the first `steps`
  // gradient steps train only the critics, and until then the agent acts with its actor plus
  // exploration noise instead of uniformly (a zero-initialised guided actor: the guide's
  // own transitions).
  void set_critic_warmup(int64_t steps) { critic_warmup_ = steps; }
  // Q-filter: act with a = 0 (a guided map's guide) wherever the critics do not expect the
  // actor's a to lower the cost-to-go: max(Q1', Q2')(x, u(x, a)) >= max(Q1', Q2')(x, u(x, 0)).
  void set_q_filter(bool on) { q_filter_ = on; }

  // One gradient step on a given batch (the tests feed known batches). Returns the critic
  // loss; fills the Bellman targets into `targets` if not null.
  double train_step(const BatchView& batch, std::vector<float>* targets = nullptr);
  // Bellman targets y for a batch, without noise if `smoothing` is false.
  void compute_targets(const BatchView& batch, bool smoothing, float* y);

  const Td3Config& config() const { return config_; }
  const ControlMap& control_map() const { return *map_; }
  Td3Nets& nets() { return *nets_; }
  const char* backend() const;  // "fast" or "autograd"
  ReplayBuffer& buffer() { return buffer_; }
  int64_t gradient_steps() const { return gradient_steps_; }
  int64_t env_steps() const { return env_steps_; }

 private:
  void mix_guide_into_target(const BatchView& b, int n);
  bool actor_step_due() const;  // after a critic step: delayed policy update, past warm-up
  float q_filtered(const Observation& x, float a);

  Td3Config config_;
  int obs_;
  std::shared_ptr<ControlMap> map_;
  Rng rng_;  // exploration, target noise, batch sampling
  std::unique_ptr<Td3Nets> nets_;
  ReplayBuffer buffer_;
  ReplayBuffer::Batch batch_;
  TargetMix target_mix_;
  int64_t critic_warmup_ = 0;
  bool q_filter_ = false;
  std::vector<float> y_, a_next_, u_next_, q_next_, lambda_, u_guide_, q_guide_, obs_f_;
  int64_t env_steps_ = 0;
  int64_t gradient_steps_ = 0;
  double last_actor_loss_ = std::numeric_limits<double>::quiet_NaN();
  double last_q_mean_ = 0.0;
};

}  // namespace valverl
