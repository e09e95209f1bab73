// TD3's networks and the arithmetic on them, behind one seam so that the algorithm
// (agents/td3.cpp) reads like the paper whichever path runs it:
//
//   fast      hand-written forward/backward and flat Adam (agents/fast/), for plain ReLU
//             MLPs: what the paper's 2 x 64 networks run on;
//   autograd  any registered network (agents/networks/), LibTorch autograd and
//             torch::optim::Adam.
//
// Both start from the same modules, built by the network registry in the same order from
// the same torch seed, so they start from the same weights and, fed the same batches, stay
// equal to float rounding (tests/agents/test_td3.cpp checks 200 updates).
#pragma once

#include <torch/torch.h>

#include <iosfwd>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "agents/control_map.h"
#include "agents/networks/network.h"

namespace valverl {

// The actor module that policy.pt holds: `net` is the registry's network, the squash is tanh.
struct ActorImpl : torch::nn::Module {
  explicit ActorImpl(std::shared_ptr<Network> n) : net(register_module("net", std::move(n))) {}
  torch::Tensor forward(torch::Tensor x) { return torch::tanh(net->forward(x)); }
  std::shared_ptr<Network> net;
};
TORCH_MODULE(Actor);

// Twin critics on [x, u]: Q1 and Q2, cost-to-go estimates.
struct TwinCriticImpl : torch::nn::Module {
  TwinCriticImpl(std::shared_ptr<Network> a, std::shared_ptr<Network> b)
      : q1(register_module("q1", std::move(a))), q2(register_module("q2", std::move(b))) {}
  std::shared_ptr<Network> q1, q2;
};
TORCH_MODULE(TwinCritic);

// The four modules of TD3, built from the network sections in TD3's order (actor, critics,
// target actor, target critics): the order torch's generator is drawn in.
struct Td3Modules {
  Actor actor{nullptr}, actor_target{nullptr};
  TwinCritic critic{nullptr}, critic_target{nullptr};
};
Td3Modules make_td3_modules(const NetworkContext& actor, const NetworkContext& critic);

class Td3Nets {
 public:
  virtual ~Td3Nets() = default;
  // a = tanh(pi(x)) for n rows (action_size floats each) of the online or the target actor.
  virtual void actor(const float* x, int n, bool target, float* a) = 0;
  // max(Q1', Q2')(x, u) of the target critics (the pessimistic cost estimate).
  virtual void target_q_max(const float* x, const float* u, int n, float* q) = 0;
  // One Adam step on sum_k mean_i (Q_k(x_i, u_i) - y_i)^2; returns (loss, mean Q1).
  virtual std::pair<double, double> critic_step(const float* x, const float* u, const float* y,
                                                int n) = 0;
  // One Adam step on mean_i Q1(x_i, map(x_i, pi(x_i))) through pi only; returns the loss.
  virtual double actor_step(const float* x, int n, const ControlMap& map) = 0;
  // theta' <- tau theta + (1 - tau) theta' for the target actor and critics.
  virtual void polyak(double tau) = 0;
  // Zero the actor's output layer (a guided agent then starts as its guide).
  virtual void zero_actor_output() = 0;
  // Networks, targets and optimiser states.
  virtual void save(std::ostream& out) const = 0;
  virtual void load(std::istream& in, const std::string& path) = 0;
  virtual void save_policy(const std::string& path) const = 0;
  virtual void load_policy(const std::string& path) = 0;
  virtual Td3Modules& modules() = 0;
  virtual const char* path() const = 0;  // "fast" or "autograd"
};

struct Td3NetsOptions {
  int obs_size = 0;
  int batch_size = 256;
  double actor_lr = 1e-3, critic_lr = 1e-3;
  bool native_kernels = false;  // the fast path's products: native kernels, not sgemm
  int action_size = 1;          // control entries per row: the actor's outputs
};

// The fast kernels apply when actor and critics are plain ReLU MLPs (the critics alike).
bool fast_path_applies(const Td3Modules& m);
// The fast kernels; nullptr if they do not apply.
std::unique_ptr<Td3Nets> make_fast_td3_nets(Td3Modules m, const Td3NetsOptions& o);
// The fast path's flat target buffers (tests set known weights); nullptr on autograd.
class FlatParams;
FlatParams* fast_actor_target_params(Td3Nets& nets);
FlatParams* fast_critic_target_params(Td3Nets& nets);
std::unique_ptr<Td3Nets> make_autograd_td3_nets(Td3Modules m, const Td3NetsOptions& o);

}  // namespace valverl
