// Soft Actor-Critic (Haarnoja et al. 2018, arXiv:1812.05905) on the off-policy base
// (agents/off_policy.h): twin critics, a squashed Gaussian actor a = tanh(z),
// z ~ N(mu(x), sigma(x)), automatic temperature, Polyak targets. The arithmetic runs on
// SacNets (agents/sac_nets.h): the fast kernels for plain ReLU MLPs, LibTorch autograd for
// any other network, or either one when the config says so.
//
// Cost convention (section II-C): the critics estimate the discounted soft cost-to-go. With
// reward r = -c and Q_r = -Q, SAC's min over twin returns is the max over twin costs and its
// entropy bonus -alpha log pi becomes +alpha log pi on costs:
//   critic target  y = c + gamma (1 - terminated) (max(Q1', Q2')(x', u') + alpha log pi(a'|x'))
//   actor          minimise E[ max(Q1, Q2)(x, u(a)) + alpha log pi(a|x) ],  a ~ pi(.|x)
//   temperature    minimise E[ -alpha (log pi(a|x) + H) ],  H = target entropy = -|A|
// The actor and the temperature step every `policy_delay` critic steps (1: SAC's own).
// With PAG's target mix: y = c + gamma (1 - d) [lambda maxQ'(x', u_g') + (1 - lambda) soft Q'].
#pragma once

#include <memory>
#include <vector>

#include "agents/off_policy.h"

namespace valverl {

class SacNets;

struct SacConfig : OffPolicyConfig {
  // auto: the fast kernels when every network is a plain ReLU MLP, autograd otherwise.
  std::string backend = "auto";
  double alpha_lr = 3e-4;
  double initial_alpha = 1.0;
  bool autotune = true;
  // -|A| (NaN until the agent knows its env's channels).
  double target_entropy = std::numeric_limits<double>::quiet_NaN();
  int policy_delay = 1;  // SAC's own: an actor step with every critic step

  SacConfig() {
    type = "sac";
    actor_lr = critic_lr = 3e-4;
    learning_starts = 5000;
  }
  template <class V>
  void visit(V& v) {
    OffPolicyConfig::visit(v);
    v("backend", backend, "training arithmetic", OneOf{"auto", "fast", "autograd"});
    v("alpha_lr", alpha_lr, "Adam learning rate of log alpha", Range{0.0, 1.0});
    v("initial_alpha", initial_alpha, "initial temperature alpha", Range{1e-12, 1e6});
    v("autotune", autotune, "learn alpha towards the target entropy (else alpha stays fixed)");
    v("target_entropy", target_entropy,
      "target entropy of pi in a-space (default .nan: -|A|, minus the env's action channels)",
      Range{-100.0, 100.0});
    v("policy_delay", policy_delay,
      "critic steps per actor and temperature step (1: SAC's own; 2: as TD3's delayed policy "
      "updates, fewer products a step)",
      Range{1, 1000});
  }
};

class SacAgent : public OffPolicyAgent {
 public:
  SacAgent(const SacConfig& config, const AgentContext& ctx,
           std::shared_ptr<ControlMap> map = nullptr, TargetMix mix = nullptr);
  ~SacAgent() override;

  void action(const Observation& x, const float* xf, bool explore, float* a) override;
  StepLosses train_step(const BatchView& batch) override;
  void q_value(const float* x, const float* u, int n, float* q) override;
  void save_state(std::ostream& out) const override;
  void load_state(std::istream& in, const std::string& path) override;
  void save_policy(const std::string& path) const override;
  void load_policy(const std::string& path) override;
  std::string describe() const override;
  YAML::Node resolved_config() const override;

  // The critics' soft Bellman targets y for a batch (n floats).
  void critic_target(const BatchView& batch, float* y);
  double alpha() const;
  SacNets& nets() { return *nets_; }
  const char* backend() const;  // "fast" or "autograd"

 private:
  // n draws of N(0, 1) from the run's stream: the policy's noise, the same on both paths.
  const float* noise(int n);

  SacConfig c_;
  std::unique_ptr<SacNets> nets_;
  std::vector<float> eps_, y_, a_next_, u_next_, q_next_, log_prob_, lambda_, u_guide_, q_guide_;
};

}  // namespace valverl
