// TD3 (Fujimoto, van Hoof, Meger 2018, arXiv:1802.09477) on the off-policy base
// (agents/off_policy.h), on any env spec and any registered network.
//
// Cost convention (section II-C): the critics estimate the discounted cost-to-go
//   Q(x, u) = E[ sum_t gamma^t c_t ],  target y = c + gamma * (1 - terminated) * max(Q1', Q2')
// and the actor minimises Q1(x, u(x, pi(x))). The max of the twin cost estimates is
// Fujimoto's clipped double-Q (the min of two *return* estimates, return = -cost).
//
// The actor ends in tanh and outputs a in [-1, 1]^|A| (one entry per input channel of the
// env's spec; the critics take [x, u], obs + |A| inputs); a ControlMap (agents/control_map.h)
// turns it into the control: the whole of U for plain TD3, a bounded perturbation of a
// guide for PAG / PI-RL (agents/guided.h). Exploration and target-smoothing noise are
// Gaussian in a-space, so they scale with the range the agent searches.
//
// The arithmetic runs on Td3Nets (agents/td3_nets.h): the fast kernels for plain ReLU MLPs,
// LibTorch autograd for any other network, or either one when the config says so.
#pragma once

#include <memory>
#include <vector>

#include "agents/off_policy.h"

namespace valverl {

class Td3Nets;

struct Td3Config : OffPolicyConfig {
  // auto: the fast kernels when every network is a plain ReLU MLP (any number of input
  // channels), autograd otherwise.
  std::string backend = "auto";
  // The fast path's matrix products: native (agents/fast/simd.h: AVX-512/AVX2/C++ chosen at
  // run time, the same bits on every CPU and whatever BLAS is installed) or blas (the
  // installed sgemm_, whose bits follow the kernels OpenBLAS picks for the CPU it detects).
  std::string kernels = "native";
  int policy_delay = 2;
  double exploration_noise = 0.1;  // std, in units of the half-width of the searched range
  double target_noise = 0.2;       // std of the target-policy smoothing noise (same units)
  double target_noise_clip = 0.5;
  bool zero_init_output = false;  // zero the actor's output layer (PI-RL: start as the guide)

  Td3Config() { type = "td3"; }
  template <class V>
  void visit(V& v) {
    OffPolicyConfig::visit(v);
    v("backend", backend, "training arithmetic", OneOf{"auto", "fast", "autograd"});
    v("kernels", kernels, "the fast path's matrix products", OneOf{"blas", "native"});
    v("policy_delay", policy_delay, "critic steps per actor and target step", Range{1, 1000});
    v("exploration_noise", exploration_noise, "exploration std (half-widths of the range)",
      Range{0.0, 10.0});
    v("target_noise", target_noise, "target smoothing std (half-widths)", Range{0.0, 10.0});
    v("target_noise_clip", target_noise_clip, "target smoothing clip (half-widths)",
      Range{0.0, 10.0});
    v("zero_init_output", zero_init_output, "zero-initialise the actor's output layer");
  }
};

class Td3Agent : public OffPolicyAgent {
 public:
  // `map` defaults to the whole of U (SpanMap); `mix` is PAG's target mixing (none if empty).
  Td3Agent(const Td3Config& config, const AgentContext& ctx,
           std::shared_ptr<ControlMap> map = nullptr, TargetMix mix = nullptr);
  // For the tests: an agent on `spec` with seed `seed`.
  Td3Agent(const Td3Config& config, const EnvSpec& spec, uint64_t seed,
           std::shared_ptr<ControlMap> map = nullptr)
      : Td3Agent(config, AgentContext{{}, {}, "agent", "agent", spec, seed}, std::move(map)) {}
  ~Td3Agent() override;

  void action(const Observation& x, const float* xf, bool explore, float* a) override;
  StepLosses train_step(const BatchView& batch) override;
  void q_value(const float* x, const float* u, int n, float* q) override;
  void save_state(std::ostream& out) const override;
  void load_state(std::istream& in, const std::string& path) override;
  uint64_t legacy_magic() const override;
  void save_policy(const std::string& path) const override;
  void load_policy(const std::string& path) override;
  std::string describe() const override;
  YAML::Node resolved_config() const override;

  // Bellman targets y for a batch, without noise if `smoothing` is false.
  void compute_targets(const BatchView& batch, bool smoothing, float* y);

  const Td3Config& config() const { return config_; }
  Td3Nets& nets() { return *nets_; }
  const char* backend() const;  // "fast" or "autograd"

 protected:
  double start_action() override {
    return static_cast<float>(OffPolicyAgent::start_action());  // the float the actor acts in
  }

 private:
  Td3Config config_;
  std::unique_ptr<Td3Nets> nets_;
  std::vector<float> y_, a_next_, u_next_, q_next_, lambda_, u_guide_, q_guide_;
};

}  // namespace valverl
