// LibTorch pieces the autograd learners share (SAC, CrossQ): batches as tensors, the control
// map under autograd, the squashed Gaussian policy, Polyak averaging, and module archives.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <iosfwd>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "agents/control_map.h"
#include "core/random.h"

namespace valverl {

// n rows of `cols` floats at p, as an n x cols tensor (no copy).
torch::Tensor rows(const float* p, int n, int cols);
// u = map(x, a) with its derivative du/da for autograd (the map's value exactly).
torch::Tensor control_of(const ControlMap& map, const float* x, const torch::Tensor& a);

// A squashed Gaussian policy's sample: a = tanh(z) and log pi(a|x), n x 1 each.
struct SquashedSample {
  torch::Tensor a, log_prob;
};
// The sample of a squashed Gaussian whose network outputs (mean, raw log std) per row; the
// noise comes from `rng` (the run's seed, not torch's generator).
SquashedSample squashed_gaussian(const torch::Tensor& out, Rng& rng);
// The same with the noise given: eps[i] ~ N(0, 1) for row i.
SquashedSample squashed_gaussian(const torch::Tensor& out, const float* eps);

// target <- (1 - tau) target + tau online, parameter by parameter.
void polyak(torch::nn::Module& target, torch::nn::Module& online, double tau);
std::unique_ptr<torch::optim::Adam> adam(std::vector<torch::Tensor> params, double lr,
                                         double beta1 = 0.9);

// Modules and optimisers by name, in one archive (the algorithm blob of a checkpoint).
using NamedModules = std::vector<std::pair<const char*, torch::nn::Module*>>;
using NamedOptimizers = std::vector<std::pair<const char*, torch::optim::Optimizer*>>;
void save_archive(std::ostream& o, const NamedModules& m, const NamedOptimizers& opt,
                  const std::function<void(torch::serialize::OutputArchive&)>& more = nullptr);
// ConfigError naming `path` if the archive is damaged or of other network shapes.
void load_archive(std::istream& i, const std::string& path, const char* what, const NamedModules& m,
                  const NamedOptimizers& opt,
                  const std::function<void(torch::serialize::InputArchive&)>& more = nullptr);

}  // namespace valverl
