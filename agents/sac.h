// Soft Actor-Critic (Haarnoja et al. 2018, arXiv:1812.05905) on the off-policy base
// (agents/off_policy.h): twin critics, a squashed Gaussian actor a = tanh(z),
// z ~ N(mu(x), sigma(x)), automatic temperature, Polyak targets, on LibTorch autograd.
//
// Cost convention (section II-C): the critics estimate the discounted soft cost-to-go. With
// reward r = -c and Q_r = -Q, SAC's min over twin returns is the max over twin costs and its
// entropy bonus -alpha log pi becomes +alpha log pi on costs:
//   critic target  y = c + gamma (1 - terminated) (max(Q1', Q2')(x', u') + alpha log pi(a'|x'))
//   actor          minimise E[ max(Q1, Q2)(x, u(a)) + alpha log pi(a|x) ],  a ~ pi(.|x)
//   temperature    minimise E[ -alpha (log pi(a|x) + H) ],  H = target entropy = -|A| = -1
// With PAG's target mix: y = c + gamma (1 - d) [lambda maxQ'(x', u_g') + (1 - lambda) soft Q'].
#pragma once

#include "agents/autograd.h"
#include "agents/networks/network.h"
#include "agents/off_policy.h"

namespace valverl {

struct SacConfig : OffPolicyConfig {
  double alpha_lr = 3e-4;
  double initial_alpha = 1.0;
  bool autotune = true;
  double target_entropy = -1.0;  // -|A|

  SacConfig() {
    type = "sac";
    actor_lr = critic_lr = 3e-4;
    learning_starts = 5000;
  }
  template <class V>
  void visit(V& v) {
    OffPolicyConfig::visit(v);
    v("alpha_lr", alpha_lr, "Adam learning rate of log alpha", Range{0.0, 1.0});
    v("initial_alpha", initial_alpha, "initial temperature alpha", Range{1e-12, 1e6});
    v("autotune", autotune, "learn alpha towards the target entropy (else alpha stays fixed)");
    v("target_entropy", target_entropy, "target entropy of pi in a-space (-|A| = -1)",
      Range{-100.0, 100.0});
  }
};

class SacAgent : public OffPolicyAgent {
 public:
  SacAgent(const SacConfig& config, const AgentContext& ctx,
           std::shared_ptr<ControlMap> map = nullptr, TargetMix mix = nullptr);

  float action(const Observation& x, const float* xf, bool explore) override;
  StepLosses train_step(const BatchView& batch) override;
  void q_value(const float* x, const float* u, int n, float* q) override;
  void save_state(std::ostream& out) const override;
  void load_state(std::istream& in, const std::string& path) override;
  void save_policy(const std::string& path) const override;
  void load_policy(const std::string& path) override;
  std::string describe() const override;
  YAML::Node resolved_config() const override;

  // The critics' soft Bellman target for a batch (n x 1), without gradient.
  torch::Tensor critic_target(const BatchView& batch);
  Network& q1_target() { return *q1_target_; }
  Network& q2_target() { return *q2_target_; }
  double alpha() const { return log_alpha_.exp().item<double>(); }

 private:
  torch::Tensor max_q(Network& q1, Network& q2, const torch::Tensor& x, const torch::Tensor& u);
  NamedModules modules() const {
    return {{"actor", actor_.get()},
            {"q1", q1_.get()},
            {"q2", q2_.get()},
            {"q1_target", q1_target_.get()},
            {"q2_target", q2_target_.get()}};
  }
  NamedOptimizers optimizers() const {
    return {{"actor_opt", actor_opt_.get()},
            {"critic_opt", critic_opt_.get()},
            {"alpha_opt", alpha_opt_.get()}};
  }

  SacConfig c_;
  std::shared_ptr<Network> actor_, q1_, q2_, q1_target_, q2_target_;
  torch::Tensor log_alpha_;
  std::unique_ptr<torch::optim::Adam> actor_opt_, critic_opt_, alpha_opt_;
};

}  // namespace valverl
