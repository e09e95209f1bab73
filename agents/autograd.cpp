#include "agents/autograd.h"

#include <cmath>

#include "agents/sac_nets.h"
#include "core/config.h"

namespace valverl {

torch::Tensor rows(const float* p, int n, int cols) {
  return torch::from_blob(const_cast<float*>(p), {n, cols}, torch::kFloat32);
}

torch::Tensor control_of(const ControlMap& map, const float* x, const torch::Tensor& a) {
  const int n = static_cast<int>(a.size(0));
  const auto ad = a.detach().contiguous();
  auto u = torch::empty({n, a.size(1)}), du_da = torch::empty({n, a.size(1)});
  map.to_control(x, ad.data_ptr<float>(), n, u.data_ptr<float>(), du_da.data_ptr<float>());
  return u + du_da * (a - ad);  // the map's value, and its derivative du/da for autograd
}

SquashedSample squashed_gaussian(const torch::Tensor& out, Rng& rng) {
  std::vector<float> eps(out.size(0) * (out.size(1) / 2));
  for (auto& e : eps) e = static_cast<float>(rng.normal());
  return squashed_gaussian(out, eps.data());
}

SquashedSample squashed_gaussian(const torch::Tensor& out, const float* eps) {
  const int64_t m = out.size(1) / 2;  // action channels: the means, then the raw log stds
  const auto mean = out.narrow(1, 0, m);
  // log sigma squashed into [-5, 2] (CleanRL's bounds), smooth where a clamp is not.
  const auto log_std = kSacLogStdMin + 0.5 * (kSacLogStdMax - kSacLogStdMin) *
                                           (torch::tanh(out.narrow(1, m, m)) + 1.0);
  const auto noise = torch::from_blob(const_cast<float*>(eps), {out.size(0), m}).clone();
  const auto z = mean + log_std.exp() * noise;
  // log N(z; mu, sigma) with (z - mu) / sigma = noise, minus log |da/dz| = log(1 - tanh^2 z),
  // written as 2 (log 2 - z - softplus(-2 z)) so it stays finite where tanh saturates.
  const auto log_prob = -0.5 * noise * noise - log_std - 0.5 * std::log(2.0 * 3.141592653589793) -
                        2.0 * (std::log(2.0) - z - torch::softplus(-2.0 * z));
  // The channels are independent: log pi(a|x) is the sum of theirs.
  return {torch::tanh(z), m == 1 ? log_prob : log_prob.sum(1, /*keepdim=*/true)};
}

torch::Tensor squashed_mean(const torch::Tensor& out) {
  return torch::tanh(out.narrow(1, 0, out.size(1) / 2));
}

Temperature::Temperature(double initial_alpha, double lr, double beta1)
    : log_alpha_(torch::full({1}, std::log(initial_alpha), torch::kFloat32).requires_grad_(true)),
      opt_(adam({log_alpha_}, lr, beta1)) {}

void Temperature::step(const torch::Tensor& log_prob, double target_entropy) {
  const auto loss = -(log_alpha_.exp() * (log_prob.detach() + target_entropy)).mean();
  opt_->zero_grad();
  loss.backward();
  opt_->step();
}

void polyak(torch::nn::Module& target, torch::nn::Module& online, double tau) {
  torch::NoGradGuard no_grad;
  auto t = target.parameters(), o = online.parameters();
  for (std::size_t k = 0; k < t.size(); ++k) t[k].mul_(1.0 - tau).add_(o[k], tau);
}

std::unique_ptr<torch::optim::Adam> adam(std::vector<torch::Tensor> params, double lr,
                                         double beta1) {
  return std::make_unique<torch::optim::Adam>(std::move(params),
                                              torch::optim::AdamOptions(lr).betas({beta1, 0.999}));
}

void save_archive(std::ostream& o, const NamedModules& m, const NamedOptimizers& opt,
                  const std::function<void(torch::serialize::OutputArchive&)>& more) {
  torch::serialize::OutputArchive ar;
  for (auto [key, module] : m) {
    torch::serialize::OutputArchive sub;
    module->save(sub);
    ar.write(key, sub);
  }
  for (auto [key, optimizer] : opt) {
    torch::serialize::OutputArchive sub;
    optimizer->save(sub);
    ar.write(key, sub);
  }
  if (more) more(ar);
  ar.save_to(o);
}

void load_archive(std::istream& i, const std::string& path, const char* what, const NamedModules& m,
                  const NamedOptimizers& opt,
                  const std::function<void(torch::serialize::InputArchive&)>& more) {
  try {
    torch::serialize::InputArchive ar;
    ar.load_from(i);
    for (auto [key, module] : m) {
      torch::serialize::InputArchive sub;
      ar.read(key, sub);
      module->load(sub);
    }
    for (auto [key, optimizer] : opt) {
      torch::serialize::InputArchive sub;
      ar.read(key, sub);
      optimizer->load(sub);
    }
    if (more) more(ar);
  } catch (const c10::Error& e) {
    const std::string first = e.what();
    throw ConfigError(path + ": cannot be read as a valverl " + what +
                      " checkpoint: it is damaged, or of another network shape (" +
                      first.substr(0, first.find('\n')) + ")");
  }
}

}  // namespace valverl
