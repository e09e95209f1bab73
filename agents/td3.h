// TD3 (Fujimoto, van Hoof, Meger 2018, arXiv:1802.09477) and PI-RL (section IV), which is
// TD3 with a guide behind one overridden hook.
//
// Cost convention (section II-C): the critics estimate the discounted cost-to-go
//   Q(x, u) = E[ sum_t gamma^t c_t ],  target y = c + gamma * (1 - terminated) * max(Q1', Q2')
// and the actor minimises Q1(x, pi(x)). The max of the twin cost estimates is Fujimoto's
// clipped double-Q (the min of two *return* estimates, return = -cost): the pessimistic one.
//
// The actor ends in tanh and outputs a in [-1, 1]; the hook `to_control(x, a)` maps it to the
// control: TD3 spans U (u = u_min + (a + 1) |U| / 2), PI-RL adds a bounded perturbation to the
// guide (u = clamp_U(pi_guide(x) + eta |U| / 2 a)). Exploration and target-smoothing noise
// are Gaussian in a-space, so they scale with the range the agent searches.
//
// The networks are LibTorch modules (FooImpl + TORCH_MODULE) whose parameters are views into
// one flat float buffer per network. The training step runs a hand-written forward/backward
// on those buffers with BLAS sgemm and a flat Adam: on 256 x 64 x 64 products LibTorch's
// dispatch, autograd and allocation cost more than the arithmetic (issue 3). The modules'
// autograd forward is the reference the tests check the hand-written gradients against.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <vector>

#include "core/agent.h"
#include "agents/runtime.h"
#include "agents/guides/guide.h"
#include "agents/replay_buffer.h"
#include "core/config.h"
#include "core/random.h"

namespace valverl {

struct Td3Config {
  std::string type = "td3";
  std::vector<int> hidden = {64, 64};  // section V: 2 hidden layers of 64 ReLU units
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
  bool zero_init_output = false;   // zero the actor's output layer (PI-RL: start as the guide)
  double max_loss = 1e6;           // a critic loss above this (or NaN) is a divergence

  template <class V>
  void visit(V& v) {
    v("type", type, "agent type (registered name)");
    v("hidden", hidden, "hidden layer widths of actor and critics", Range{1, 4096});
    v("actor_lr", actor_lr, "Adam learning rate of the actor", Range{0.0, 1.0});
    v("critic_lr", critic_lr, "Adam learning rate of the critics", Range{0.0, 1.0});
    v("gamma", gamma, "discount factor", Range{0.0, 1.0});
    v("tau", tau, "Polyak rate of the target networks", Range{0.0, 1.0});
    v("batch_size", batch_size, "transitions per gradient step", Range{1, 65536});
    v("buffer_size", buffer_size, "replay buffer capacity", Range{1, 1e9});
    v("learning_starts", learning_starts, "uniform-random steps before learning", Range{0, 1e9});
    v("updates_per_step", updates_per_step, "gradient steps per env step", Range{0, 1000});
    v("policy_delay", policy_delay, "critic steps per actor and target step", Range{1, 1000});
    v("exploration_noise", exploration_noise, "exploration std (half-widths of the range)", Range{0.0, 10.0});
    v("target_noise", target_noise, "target smoothing std (half-widths)", Range{0.0, 10.0});
    v("target_noise_clip", target_noise_clip, "target smoothing clip (half-widths)", Range{0.0, 10.0});
    v("zero_init_output", zero_init_output, "zero-initialise the actor's output layer");
    v("max_loss", max_loss, "critic loss treated as divergence", Range{0.0, 1e300});
  }
  void validate(const YamlReader& r) const {
    if (hidden.empty()) r.fail("hidden", "needs at least one hidden layer");
    if (gamma >= 1.0) r.fail("gamma", "must be < 1 (the paper uses 0.99)");
  }
};

struct PiRlConfig {
  Td3Config td3;
  // The perturbation's range S(U): xi in [-eta |U| / 2, +eta |U| / 2]. Section IV sets
  // eta = 0.5, S(U) of width 0.4 (valves 1, 2) and 0.3 (valve 3); the paper writes [0, 0.4],
  // we centre it on zero as PAG's reference code (HEBO/RLLG: guide + phi * tanh) does, so
  // the learned policy can move the guide's control both ways.
  double eta = 0.5;

  PiRlConfig() {
    td3.type = "pirl";
    td3.zero_init_output = true;
  }
  template <class V>
  void visit(V& v) {
    td3.visit(v);  // TD3's keys, flat in the same mapping
    v("eta", eta, "perturbation half-range as a fraction of |U|/2", Range{0.0, 1.0});
  }
  void validate(const YamlReader& r) const { td3.validate(r); }
};

// ---- networks ----------------------------------------------------------------------------

// in -> hidden (ReLU) ... -> out, optionally tanh on the output.
struct MlpImpl : torch::nn::Module {
  MlpImpl(int in, const std::vector<int>& hidden, int out, bool tanh_output);
  torch::Tensor forward(torch::Tensor x);  // autograd reference path
  std::vector<torch::nn::Linear> layers;
  bool tanh_output;
};
TORCH_MODULE(Mlp);

// The actor: observation -> a in [-1, 1].
struct ActorImpl : torch::nn::Module {
  ActorImpl(int obs_size, const std::vector<int>& hidden);
  torch::Tensor forward(torch::Tensor x) { return net->forward(x); }
  Mlp net;
};
TORCH_MODULE(Actor);

// Twin critics: [observation, control] -> (Q1, Q2), cost-to-go estimates.
struct TwinCriticImpl : torch::nn::Module {
  TwinCriticImpl(int obs_size, const std::vector<int>& hidden);
  std::pair<torch::Tensor, torch::Tensor> forward(torch::Tensor x, torch::Tensor u);
  Mlp q1, q2;
};
TORCH_MODULE(TwinCritic);

// All parameters of a module in one contiguous float32 buffer; the module's parameters are
// re-pointed to views of it, so Adam and Polyak run as one loop each.
class FlatParams {
 public:
  explicit FlatParams(torch::nn::Module& module);
  float* data() { return flat_.data_ptr<float>(); }
  const float* data() const { return flat_.data_ptr<float>(); }
  int64_t size() const { return flat_.numel(); }
  torch::Tensor& tensor() { return flat_; }
  // After something replaced the module's parameter storage (torch::load), copies the
  // values back into the flat buffer and re-points the parameters.
  void rebind(torch::nn::Module& module);

 private:
  torch::Tensor flat_;
};

// The hand-written forward/backward of an Mlp on a flat parameter buffer laid out as the
// module's parameters() (weight [out, in] row-major, then bias, per layer).
class MlpKernel {
 public:
  MlpKernel(int in, const std::vector<int>& hidden, int out, bool tanh_output);
  struct Work {
    int n = 0;
    std::vector<std::vector<float>> act;   // act[0] = input, act[l+1] = layer l's output
    std::vector<std::vector<float>> grad;  // d loss / d act[l]
    bool input_grad = false;               // compute grad[0] in backward()
  };
  Work make_work(int n) const;
  // Writes the output to w.act.back(); reads the input from w.act[0].
  void forward(const float* params, Work& w) const;
  // d loss / d output in w.grad.back(); adds nothing, *overwrites* param_grad (if not null);
  // leaves d loss / d input in w.grad[0] if w.input_grad.
  void backward(const float* params, Work& w, float* param_grad) const;
  int64_t num_params() const { return num_params_; }
  int in() const { return sizes_.front(); }

 private:
  std::vector<int> sizes_;
  std::vector<int64_t> weight_offset_, bias_offset_;
  int64_t num_params_ = 0;
  bool tanh_output_;
};

// Adam (Kingma & Ba 2015) over a flat buffer, the same arithmetic as torch::optim::Adam.
class FlatAdam {
 public:
  FlatAdam(int64_t n, double lr, double beta1 = 0.9, double beta2 = 0.999, double eps = 1e-8);
  void step(float* params, const float* grad);
  std::vector<float> m, v;
  int64_t t = 0;

 private:
  double lr_, beta1_, beta2_, eps_;
};

// ---- TD3 ---------------------------------------------------------------------------------

class Td3Agent : public Agent {
 public:
  Td3Agent(const Td3Config& config, int obs_size, const ControlRange& range, uint64_t seed);

  double act(const Observation& x, bool explore) override;
  void observe(const Transition& t) override;
  UpdateStats update() override;
  void save_checkpoint(const std::string& path) const override;
  void load_checkpoint(const std::string& path) override;
  void save_policy(const std::string& path) const override;
  void load_policy(const std::string& path) override;
  std::string describe() const override;
  YAML::Node resolved_config() const override { return to_yaml(config_); }

  // The hook: the control for squashed actor outputs a (n rows), and du/da (may be null).
  virtual void to_control(const float* x, const float* a, int n, float* u, float* du_da) const;
  // The same map for one observation in double precision (acting: with a = 0, PI-RL's
  // control is the guide's to the last bit).
  virtual double to_control(const Observation& x, double a) const;
  // Half-width of the range the actor searches, in control units (noise scales with it).
  virtual double search_half_width() const { return 0.5 * range_.width(); }

  // One gradient step on a given batch (the tests feed known batches). Returns the
  // critic loss; fills the Bellman targets into `targets` if not null.
  double train_step(const BatchView& batch, std::vector<float>* targets = nullptr);
  // Bellman targets y for a batch, without noise if `smoothing` is false.
  void compute_targets(const BatchView& batch, bool smoothing, float* y);

  const Td3Config& config() const { return config_; }
  Actor& actor() { return actor_; }
  TwinCritic& critic() { return critic_; }
  Actor& actor_target() { return actor_target_; }
  TwinCritic& critic_target() { return critic_target_; }
  FlatParams& actor_params() { return *actor_flat_; }
  FlatParams& critic_params() { return *critic_flat_; }
  FlatParams& actor_target_params() { return *actor_target_flat_; }
  FlatParams& critic_target_params() { return *critic_target_flat_; }
  ReplayBuffer& buffer() { return buffer_; }
  int64_t gradient_steps() const { return gradient_steps_; }
  int64_t env_steps() const { return env_steps_; }

 protected:
  ControlRange range_;
  int obs_;  // observation entries

 private:
  void critic_forward(const float* params, MlpKernel::Work& w1, MlpKernel::Work& w2) const;
  void actor_step(const BatchView& batch);
  void polyak();

  Td3Config config_;
  Rng rng_;  // exploration, target noise, batch sampling
  Actor actor_{nullptr}, actor_target_{nullptr};
  TwinCritic critic_{nullptr}, critic_target_{nullptr};
  std::unique_ptr<FlatParams> actor_flat_, critic_flat_, actor_target_flat_, critic_target_flat_;
  MlpKernel actor_kernel_, critic_kernel_;
  int64_t critic_half_ = 0;  // parameters of one critic; q2 starts there in the flat buffer
  FlatAdam actor_adam_, critic_adam_;
  ReplayBuffer buffer_;
  ReplayBuffer::Batch batch_;
  // Preallocated work of one gradient step.
  MlpKernel::Work aw_, aw1_, cw1_, cw2_, tw1_, tw2_, act_w_;
  std::vector<float> y_, u_next_, u_pi_, du_da_, critic_grad_, actor_grad_;
  int64_t env_steps_ = 0;
  int64_t gradient_steps_ = 0;
  double last_actor_loss_ = std::numeric_limits<double>::quiet_NaN();
  double last_q_mean_ = 0.0;
};

// PI-RL (section IV, eq. 6): control = clamp_U(pi_guide(x) + xi(x)), xi = eta |U|/2 tanh(.).
// Everything else is TD3: the critic's target evaluates this combined policy at x' (guide at
// x' plus the target actor's perturbation at x', with TD3's smoothing noise), the actor step
// minimises Q1(x, pi_guide(x) + xi(x)) through xi only (the guide has no parameters).
class PiRlAgent : public Td3Agent {
 public:
  PiRlAgent(const PiRlConfig& config, std::unique_ptr<Guide> guide, int obs_size,
            const ControlRange& range, uint64_t seed);
  // du/da passes straight through the clamp to U: a perturbation pushing past a saturated
  // guide still gets the critic's gradient at the boundary and is pulled back.
  void to_control(const float* x, const float* a, int n, float* u, float* du_da) const override;
  double to_control(const Observation& x, double a) const override;
  double search_half_width() const override { return eta_ * 0.5 * range_.width(); }
  std::string describe() const override;
  YAML::Node resolved_config() const override { return to_yaml(pirl_config_); }
  const Guide& guide() const { return *guide_; }

 private:
  PiRlConfig pirl_config_;
  std::unique_ptr<Guide> guide_;
  double eta_;
  mutable std::vector<float> g_;
};

}  // namespace valverl
