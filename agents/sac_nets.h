// SAC's networks and the arithmetic on them, behind one seam so that the algorithm
// (agents/sac.cpp) reads like the paper whichever path runs it (TD3's is agents/td3_nets.h):
//
//   fast      the hand-written forward/backward and flat Adam of agents/fast/, for plain ReLU
//             MLPs (the networks every SAC config so far has used);
//   autograd  any registered network (agents/networks/), LibTorch autograd and
//             torch::optim::Adam.
//
// Both start from the same modules, built by the network registry in the same order from the
// same torch seed, and take the policy's noise from the caller, so that fed the same batches
// and the same noise they stay equal to float rounding (tests/agents/test_sac_fast.cpp).
//
// The policy is a squashed Gaussian: the actor outputs (mu, s) per row, log sigma =
// lo + (hi - lo) (tanh s + 1) / 2 (CleanRL's bounds, smooth where a clamp is not), and
//   z = mu + sigma eps,  a = tanh z,
//   log pi(a|x) = -eps^2 / 2 - log sigma - log(2 pi) / 2 - log(1 - tanh^2 z),
// the last term written 2 (log 2 - z - softplus(-2 z)) so it stays finite where tanh saturates.
#pragma once

#include <torch/torch.h>

#include <iosfwd>
#include <memory>
#include <string>
#include <utility>

#include "agents/control_map.h"
#include "agents/fast/simd.h"
#include "agents/networks/network.h"

namespace valverl {

inline constexpr double kSacLogStdMin = simd::kSquashLogStdMin,
                        kSacLogStdMax = simd::kSquashLogStdMax;

// SAC's five modules, built in this order from torch's generator (the order the autograd
// agent has always drawn them in): actor (outputs mu and s), q1, q2, and the targets.
struct SacModules {
  std::shared_ptr<Network> actor, q1, q2, q1_target, q2_target;
};

struct SacNetsOptions {
  int obs_size = 0;
  int batch_size = 256;
  double actor_lr = 3e-4, critic_lr = 3e-4, alpha_lr = 3e-4;
  double initial_alpha = 1.0;
  bool native_kernels = true;  // the fast path's products: native kernels, not sgemm
  int action_size = 1;         // action channels
};

class SacNets {
 public:
  virtual ~SacNets() = default;
  // a = tanh(mu + sigma eps) and log pi(a|x) for n rows (no gradient).
  virtual void sample(const float* x, int n, const float* eps, float* a, float* log_prob) = 0;
  // The deterministic action tanh(mu(x)) of n rows.
  virtual void mean_action(const float* x, int n, float* a) = 0;
  // max(Q1', Q2')(x, u) of the target critics (the pessimistic cost estimate).
  virtual void target_q_max(const float* x, const float* u, int n, float* q) = 0;
  // One Adam step on sum_k mean_i (Q_k(x_i, u_i) - y_i)^2; returns (loss, mean Q1).
  virtual std::pair<double, double> critic_step(const float* x, const float* u, const float* y,
                                                int n) = 0;
  // One Adam step of the actor on mean_i [max(Q1, Q2)(x_i, map(x_i, a_i)) + alpha log pi_i],
  // a_i = tanh(mu + sigma eps_i), through pi only; returns the loss, log pi in `log_prob`.
  virtual double actor_step(const float* x, int n, const float* eps, const ControlMap& map,
                            float alpha, float* log_prob) = 0;
  // alpha = exp(log alpha), as the float the targets and the actor use.
  virtual float alpha() const = 0;
  // One Adam step of log alpha on mean_i -alpha (log pi_i + target entropy).
  virtual void temperature_step(const float* log_prob, int n, double target_entropy) = 0;
  // theta' <- tau theta + (1 - tau) theta' for the target critics.
  virtual void polyak(double tau) = 0;
  // Networks, targets, log alpha and optimiser states.
  virtual void save(std::ostream& out) const = 0;
  virtual void load(std::istream& in, const std::string& path) = 0;
  virtual void save_policy(const std::string& path) const = 0;
  virtual void load_policy(const std::string& path) = 0;
  virtual const SacModules& modules() const = 0;
  virtual const char* path() const = 0;  // "fast" or "autograd"
};

// The fast kernels apply when the actor and the critics are plain ReLU MLPs (critics alike).
bool sac_fast_path_applies(const SacModules& m);
// The fast kernels; nullptr if they do not apply.
std::unique_ptr<SacNets> make_fast_sac_nets(SacModules m, const SacNetsOptions& o);
std::unique_ptr<SacNets> make_autograd_sac_nets(SacModules m, const SacNetsOptions& o);

}  // namespace valverl
