// LibTorch pieces the autograd learners share (TD3, SAC, CrossQ): batches as tensors, the
// control map under autograd, the squashed Gaussian policy and its temperature, Polyak
// averaging, and module archives.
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

// A squashed Gaussian policy's sample: a = tanh(z), n x |A|, and log pi(a|x), n x 1.
struct SquashedSample {
  torch::Tensor a, log_prob;
};
// The sample of a squashed Gaussian whose network outputs (means, raw log stds) per row, |A|
// of each; the noise comes from `rng` (the run's seed, not torch's generator).
SquashedSample squashed_gaussian(const torch::Tensor& out, Rng& rng);
// The same with the noise given: eps[|A| i + k] ~ N(0, 1) for row i, channel k.
SquashedSample squashed_gaussian(const torch::Tensor& out, const float* eps);

// The squashed Gaussian's deterministic action tanh(mean), n x |A|.
torch::Tensor squashed_mean(const torch::Tensor& out);

// The automatic temperature of a squashed Gaussian actor (Haarnoja et al. 2018, section 5;
// SAC's autograd path and CrossQ): log alpha, learnt by Adam. In costs, it minimises
// E[ -alpha (log pi(a|x) + H) ] over a batch's log pi, H the target entropy.
class Temperature {
 public:
  Temperature(double initial_alpha, double lr, double beta1 = 0.9);
  torch::Tensor alpha() const { return log_alpha_.detach().exp(); }
  // One Adam step on a batch's log pi (n x 1; no gradient flows into it).
  void step(const torch::Tensor& log_prob, double target_entropy);
  torch::optim::Optimizer* optimizer() const { return opt_.get(); }
  // log alpha in a checkpoint archive (its optimiser goes with the others, as "alpha_opt").
  void save(torch::serialize::OutputArchive& ar) const { ar.write("log_alpha", log_alpha_); }
  void load(torch::serialize::InputArchive& ar) { ar.read("log_alpha", log_alpha_); }

 private:
  torch::Tensor log_alpha_;
  std::unique_ptr<torch::optim::Adam> opt_;
};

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
