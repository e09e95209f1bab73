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
//     temperature  minimise E[ -alpha (log pi(a|x) + H) ],  H = target entropy = -|A|
// The arithmetic runs on CrossQNets (agents/crossq_nets.h): the fast kernels for
// batch_renorm_mlp networks with ReLU, LibTorch autograd for any other, or either one when the
// config says so.
#pragma once

#include <memory>
#include <vector>

#include "agents/off_policy.h"

namespace valverl {

class CrossQNets;

struct CrossQConfig : OffPolicyConfig {
  // auto: the fast kernels when every network is a batch_renorm_mlp with ReLU, autograd
  // otherwise.
  std::string backend = "auto";
  int policy_delay = 3;     // SB3-contrib's default
  double adam_beta1 = 0.5;  // section 4: beta1 0.5 for every network
  double alpha_lr = 1e-3;
  double initial_alpha = 1.0;
  bool autotune = true;
  // -|A| (NaN until the agent knows its env's channels).
  double target_entropy = std::numeric_limits<double>::quiet_NaN();

  CrossQConfig() {
    type = "crossq";
    default_network = "batch_renorm_mlp";
    takes_batch_statistics = true;
    tau = 1.0;  // no target networks
  }
  template <class V>
  void visit(V& v) {
    OffPolicyConfig::visit(v);
    v("backend", backend, "training arithmetic", OneOf{"auto", "fast", "autograd"});
    v("policy_delay", policy_delay, "critic steps per actor and temperature step", Range{1, 1000});
    v("adam_beta1", adam_beta1, "Adam's first-moment rate, every optimiser", Range{0.0, 1.0});
    v("alpha_lr", alpha_lr, "Adam learning rate of log alpha", Range{0.0, 1.0});
    v("initial_alpha", initial_alpha, "initial temperature alpha", Range{1e-12, 1e6});
    v("autotune", autotune, "learn alpha towards the target entropy (else alpha stays fixed)");
    v("target_entropy", target_entropy,
      "target entropy of pi in a-space (default .nan: -|A|, minus the env's action channels)",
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
  ~CrossQAgent() override;

  void action(const Observation& x, const float* xf, bool explore, float* a) override;
  StepLosses train_step(const BatchView& batch) override;
  void q_value(const float* x, const float* u, int n, float* q) override;
  void save_state(std::ostream& out) const override;
  void load_state(std::istream& in, const std::string& path) override;
  void save_policy(const std::string& path) const override;
  void load_policy(const std::string& path) override;
  std::string describe() const override;
  YAML::Node resolved_config() const override;

  double alpha() const;
  CrossQNets& nets() { return *nets_; }
  const char* backend() const;  // "fast" or "autograd"

 private:
  // n draws of N(0, 1) from the run's stream: the policy's noise, the same on both paths.
  const float* noise(int n);

  CrossQConfig c_;
  std::unique_ptr<CrossQNets> nets_;
  std::vector<float> eps_, y_, a_next_, u_next_, q_next_, log_prob_, lambda_, u_guide_, q_guide_;
};

}  // namespace valverl
