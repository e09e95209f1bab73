// CrossQ's networks and the arithmetic on them, behind one seam so that the algorithm
// (agents/crossq.cpp) reads like the paper whichever path runs it (SAC's is agents/sac_nets.h):
//
//   fast      the batch-renormalisation kernels of agents/fast/batch_renorm_kernel.h with the
//             native products and flat Adam, for batch_renorm_mlp networks with ReLU (every
//             shipped CrossQ config);
//   autograd  any registered network, LibTorch autograd and torch::optim::Adam.
//
// Both start from the same modules, built in the same order from the same torch seed, and
// take the policy's noise from the caller, so that fed the same batches and the same noise
// they stay equal to float rounding (tests/agents/test_crossq_fast.cpp). Training and
// evaluation mode are switched where the paper says (section 3.2): the joint critic pass and
// the actor step's actor in training mode (batch statistics, running ones updated); acting,
// the next action a' and the critics under the actor step in evaluation mode.
#pragma once

#include <iosfwd>
#include <memory>
#include <string>
#include <utility>

#include "agents/control_map.h"
#include "agents/networks/network.h"

namespace valverl {

// CrossQ's three modules, built in this order from torch's generator.
struct CrossQModules {
  std::shared_ptr<Network> actor, q1, q2;
};

struct CrossQNetsOptions {
  int obs_size = 0;
  int batch_size = 256;
  double actor_lr = 1e-3, critic_lr = 1e-3, alpha_lr = 1e-3;
  double adam_beta1 = 0.5;
  double initial_alpha = 1.0;
  int action_size = 1;  // action channels
};

class CrossQNets {
 public:
  virtual ~CrossQNets() = default;
  // a = tanh(mu + sigma eps) and log pi(a|x) for n rows, the actor in evaluation mode.
  virtual void sample(const float* x, int n, const float* eps, float* a, float* log_prob) = 0;
  // The deterministic action tanh(mu(x)) of n rows, evaluation mode.
  virtual void mean_action(const float* x, int n, float* a) = 0;
  // max(Q1, Q2)(x, u), the critics in evaluation mode (the pessimistic cost estimate).
  virtual void q_max(const float* x, const float* u, int n, float* q) = 0;
  // The joint pass: both critics in training mode on the 2n rows [x; x'], [u; u'] (their batch
  // statistics those of the mixture), kept for critic_step; max(Q1, Q2)(x', u') in q_next.
  virtual void joint_forward(const float* x, const float* u, const float* next_x,
                             const float* next_u, int n, float* q_next) = 0;
  // One Adam step on 1/2 sum_k mean_i (Q_k(x_i, u_i) - y_i)^2 through the last joint pass,
  // its batch statistics included (y held fixed); returns (loss, mean Q1).
  virtual std::pair<double, double> critic_step(const float* y, int n) = 0;
  // One Adam step of the actor (training mode) on mean_i [max(Q1, Q2)(x_i, map(x_i, a_i)) +
  // alpha log pi_i] through the critics in evaluation mode; returns the loss, log pi in
  // `log_prob`.
  virtual double actor_step(const float* x, int n, const float* eps, const ControlMap& map,
                            float alpha, float* log_prob) = 0;
  // alpha = exp(log alpha), as the float the target and the actor use.
  virtual float alpha() const = 0;
  // One Adam step of log alpha on mean_i -alpha (log pi_i + target entropy).
  virtual void temperature_step(const float* log_prob, int n, double target_entropy) = 0;
  // Networks (running statistics included), log alpha and optimiser states.
  virtual void save(std::ostream& out) const = 0;
  virtual void load(std::istream& in, const std::string& path) = 0;
  virtual void save_policy(const std::string& path) const = 0;
  virtual void load_policy(const std::string& path) = 0;
  virtual const CrossQModules& modules() const = 0;
  virtual const char* path() const = 0;  // "fast" or "autograd"
};

// The fast kernels apply when the actor and the critics are batch_renorm_mlp with ReLU
// (the critics alike).
bool crossq_fast_path_applies(const CrossQModules& m);
std::unique_ptr<CrossQNets> make_fast_crossq_nets(CrossQModules m, const CrossQNetsOptions& o);
std::unique_ptr<CrossQNets> make_autograd_crossq_nets(CrossQModules m, const CrossQNetsOptions& o);

}  // namespace valverl
