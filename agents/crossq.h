// CrossQ (Bhatt et al., "CrossQ: Batch Normalization in Deep Reinforcement Learning for Greater
// Sample Efficiency and Simplicity", ICLR 2024; SB3-contrib sb3_contrib/crossq/) on the
// off-policy base (agents/off_policy.h): SAC without target networks, whose critics and actor
// batch-renormalise (agents/networks/batch_renorm.cpp), and whose critics see (x, u) and
// (x', u') in one joint pass, so that their batch statistics are those of the mixture
// (section 3.2).
//
// Costs (section II-C), as SAC (agents/sac.h) with the online critics in place of targets:
//   joint pass     [Q_k(x, u); Q_k(x', u')] = Q_k([x; x'], [u; u'])   (training mode, k = 1, 2)
//   critic target  y = c + gamma (1 - terminated) (max_k Q_k(x', u') + alpha log pi(a'|x')),
//                  a' ~ pi(.|x'), no gradient through y
//   critic loss    1/2 sum_k mean (Q_k(x, u) - y)^2
//   every `policy_delay` steps:
//     actor        minimise E[ max_k Q_k(x, u(a)) + alpha log pi(a|x) ]   (critics in eval mode)
//     temperature  minimise E[ -alpha (log pi(a|x) + H) ],  H = target entropy = -|A| = -1
#pragma once

#include "agents/autograd.h"
#include "agents/networks/network.h"
#include "agents/off_policy.h"

namespace valverl {

struct CrossQConfig : OffPolicyConfig {
  int policy_delay = 3;     // SB3-contrib's default
  double adam_beta1 = 0.5;  // section 4: beta1 0.5 for every network
  double alpha_lr = 1e-3;
  double initial_alpha = 1.0;
  bool autotune = true;
  double target_entropy = -1.0;  // -|A|

  CrossQConfig() {
    type = "crossq";
    default_network = "batch_renorm_mlp";
    takes_batch_statistics = true;
    tau = 1.0;  // no target networks
  }
  template <class V>
  void visit(V& v) {
    OffPolicyConfig::visit(v);
    v("policy_delay", policy_delay, "critic steps per actor and temperature step", Range{1, 1000});
    v("adam_beta1", adam_beta1, "Adam's first-moment rate, every optimiser", Range{0.0, 1.0});
    v("alpha_lr", alpha_lr, "Adam learning rate of log alpha", Range{0.0, 1.0});
    v("initial_alpha", initial_alpha, "initial temperature alpha", Range{1e-12, 1e6});
    v("autotune", autotune, "learn alpha towards the target entropy (else alpha stays fixed)");
    v("target_entropy", target_entropy, "target entropy of pi in a-space (-|A| = -1)",
      Range{-100.0, 100.0});
  }
  void validate(const YamlReader& r) const {
    OffPolicyConfig::validate(r);
    if (tau != 1.0) r.fail("tau", "CrossQ has no target networks: leave tau out (1)");
  }
};

class CrossQAgent : public OffPolicyAgent {
 public:
  CrossQAgent(const CrossQConfig& config, const AgentContext& ctx,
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

 private:
  // max(Q1, Q2)(x, u) per row, in training mode (batch statistics, running ones updated) or not.
  torch::Tensor max_q(const torch::Tensor& x, const torch::Tensor& u, bool training);
  SquashedSample policy(const torch::Tensor& x, bool training);
  NamedModules modules() const {
    return {{"actor", actor_.get()}, {"q1", q1_.get()}, {"q2", q2_.get()}};
  }
  NamedOptimizers optimizers() const {
    return {{"actor_opt", actor_opt_.get()},
            {"critic_opt", critic_opt_.get()},
            {"alpha_opt", temperature_.optimizer()}};
  }

  CrossQConfig c_;
  std::shared_ptr<Network> actor_, q1_, q2_;
  Temperature temperature_;
  std::unique_ptr<torch::optim::Adam> actor_opt_, critic_opt_;
};

}  // namespace valverl
