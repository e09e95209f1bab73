// Function approximators by name: an agent asks the registry for a network of a given input
// and output size, and the experiment's YAML says which architecture it gets.
//
//   agent:
//     type: sac
//     network: {type: mlp, hidden: [64, 64], activation: relu}   # section V: 2 x 64 ReLU
//
// A network maps rows of `in` features to rows of `out` values and ends linear: squashing
// (tanh) or splitting the outputs (a Gaussian's mean and log-std) is the agent's business.
//
// Adding an architecture: one source file in agents/networks/ with a config struct, a
// Network subclass and one VALVERL_REGISTER_CONFIG(NetworkRegistry, ...) line (d2rl.cpp is an
// example). The tests build every registered network (tests/agents/test_networks.cpp).
#pragma once

#include <torch/torch.h>
#include <yaml-cpp/yaml.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "agents/fast/batch_renorm_kernel.h"
#include "core/config.h"
#include "core/registry.h"

namespace valverl {

// A batch-renormalised ReLU MLP as its fast kernels take it (agents/fast/batch_renorm_kernel.h).
struct BatchRenormShape {
  std::vector<int> hidden;
  BatchRenormOptions options;
};

class Network : public torch::nn::Module {
 public:
  static constexpr const char* kKind = "network";
  // x: n x in -> n x out.
  virtual torch::Tensor forward(torch::Tensor x) = 0;
  // The hidden widths if this is a plain ReLU MLP with a linear output whose parameters()
  // are, in order, fc0.weight, fc0.bias, fc1.weight, ... (the layout the hand-written TD3
  // kernels run on); nullopt for anything else.
  virtual std::optional<std::vector<int>> plain_relu_widths() const { return std::nullopt; }
  // The shape if this is a batch_renorm_mlp with ReLU whose parameters() are, in order,
  // brn0.scale, brn0.bias, fc0.weight, fc0.bias, brn1.scale, ... and whose buffers are
  // brnL.running_mean, brnL.running_var, brnL.steps; nullopt for anything else.
  virtual std::optional<BatchRenormShape> batch_renorm_relu() const { return std::nullopt; }
  virtual std::string describe() const = 0;
  // The network's config with every default filled in (recorded with the run).
  virtual YAML::Node resolved_config() const = 0;
};

// What a network's factory receives.
struct NetworkContext {
  YAML::Node config;  // the network's mapping (may be empty: the default mlp)
  std::string file;   // for error messages
  std::string key = "network";
  int in = 0;   // input features
  int out = 0;  // outputs
};

using NetworkRegistry = Registry<Network, const NetworkContext&>;

// Creates the network named by `ctx.config["type"]` (default "mlp"); a ConfigError lists the
// registered names if it is unknown. Shared, as torch::nn::Module::register_module takes it.
std::shared_ptr<Network> make_network(const NetworkContext& ctx);

// True if the network keeps state besides its parameters (running batch statistics, as
// batch_renorm_mlp does): its output then depends on the batch and on training mode, which only
// an algorithm that switches modes where its paper says can run (CrossQ, section 3.2).
inline bool keeps_batch_statistics(const Network& n) { return !n.buffers().empty(); }

// ---- building blocks for architectures -------------------------------------------------

// The hidden activations every architecture offers.
enum class Activation { kRelu, kTanh, kElu, kGelu, kSilu, kLeakyRelu };
inline OneOf activation_names() {
  return OneOf{"relu", "tanh", "elu", "gelu", "silu", "leaky_relu"};
}
Activation parse_activation(const std::string& name);
torch::Tensor activate(Activation a, const torch::Tensor& x);

}  // namespace valverl
