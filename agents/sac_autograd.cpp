// SAC's autograd path: any registered network, LibTorch autograd and torch::optim::Adam.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "agents/autograd.h"
#include "agents/sac_nets.h"
#include "agents/serialize.h"

namespace valverl {

namespace {

class AutogradSacNets : public SacNets {
 public:
  AutogradSacNets(SacModules m, const SacNetsOptions& o)
      : m_(std::move(m)),
        obs_(o.obs_size),
        na_(o.action_size),
        temperature_(o.initial_alpha, o.alpha_lr) {
    // The targets start as copies.
    valverl::polyak(*m_.q1_target, *m_.q1, 1.0);
    valverl::polyak(*m_.q2_target, *m_.q2, 1.0);
    for (auto* t : {m_.q1_target.get(), m_.q2_target.get()})
      for (auto& p : t->parameters()) p.set_requires_grad(false);
    std::vector<torch::Tensor> critic_params = m_.q1->parameters();
    for (const auto& p : m_.q2->parameters()) critic_params.push_back(p);
    actor_opt_ = adam(m_.actor->parameters(), o.actor_lr);
    critic_opt_ = adam(critic_params, o.critic_lr);
  }

  void sample(const float* x, int n, const float* eps, float* a, float* log_prob) override {
    torch::NoGradGuard no_grad;
    const SquashedSample s = squashed_gaussian(m_.actor->forward(rows(x, n, obs_)), eps);
    copy_out(s.a, a);
    copy_out(s.log_prob, log_prob);
  }

  void mean_action(const float* x, int n, float* a) override {
    torch::NoGradGuard no_grad;
    copy_out(squashed_mean(m_.actor->forward(rows(x, n, obs_))), a);
  }

  void target_q_max(const float* x, const float* u, int n, float* q) override {
    torch::NoGradGuard no_grad;
    copy_out(max_q(*m_.q1_target, *m_.q2_target, rows(x, n, obs_), rows(u, n, na_)), q);
  }

  std::pair<double, double> critic_step(const float* x, const float* u, const float* y,
                                        int n) override {
    const auto xu = torch::cat({rows(x, n, obs_), rows(u, n, na_)}, 1);
    const auto yt = rows(y, n, 1);
    const auto q1 = m_.q1->forward(xu), q2 = m_.q2->forward(xu);
    const auto loss = torch::mse_loss(q1, yt) + torch::mse_loss(q2, yt);
    critic_opt_->zero_grad();
    loss.backward();
    critic_opt_->step();
    return {loss.item<double>(), q1.mean().item<double>()};
  }

  double actor_step(const float* x, int n, const float* eps, const ControlMap& map, float alpha,
                    float* log_prob) override {
    const auto xt = rows(x, n, obs_);
    const SquashedSample pi = squashed_gaussian(m_.actor->forward(xt), eps);
    const auto alpha_t = torch::full({1}, alpha, torch::kFloat32);
    const auto loss =
        (max_q(*m_.q1, *m_.q2, xt, control_of(map, x, pi.a)) + alpha_t * pi.log_prob).mean();
    actor_opt_->zero_grad();
    loss.backward();
    actor_opt_->step();
    copy_out(pi.log_prob.detach(), log_prob);
    return loss.item<double>();
  }

  float alpha() const override { return temperature_.alpha().item<float>(); }

  void temperature_step(const float* log_prob, int n, double target_entropy) override {
    temperature_.step(rows(log_prob, n, 1), target_entropy);
  }

  void polyak(double tau) override {
    valverl::polyak(*m_.q1_target, *m_.q1, tau);
    valverl::polyak(*m_.q2_target, *m_.q2, tau);
  }

  // One LibTorch archive of the networks, the optimisers and log alpha.
  void save(std::ostream& o) const override {
    save_archive(o, named_modules(), optimizers(), [&](auto& ar) { temperature_.save(ar); });
  }
  void load(std::istream& i, const std::string& path) override {
    load_archive(i, path, "SAC", named_modules(), optimizers(),
                 [&](auto& ar) { temperature_.load(ar); });
  }
  void save_policy(const std::string& path) const override { torch::save(m_.actor, path); }
  void load_policy(const std::string& path) override { load_module(m_.actor, path, "SAC policy"); }
  const SacModules& modules() const override { return m_; }
  const char* path() const override { return "autograd"; }

 private:
  static void copy_out(const torch::Tensor& t, float* out) {
    const auto c = t.contiguous();
    std::memcpy(out, c.data_ptr<float>(), sizeof(float) * c.numel());
  }
  torch::Tensor max_q(Network& q1, Network& q2, const torch::Tensor& x, const torch::Tensor& u) {
    const auto xu = torch::cat({x, u}, 1);
    return torch::max(q1.forward(xu), q2.forward(xu));  // the pessimistic twin (costs)
  }
  NamedModules named_modules() const {
    return {{"actor", m_.actor.get()},
            {"q1", m_.q1.get()},
            {"q2", m_.q2.get()},
            {"q1_target", m_.q1_target.get()},
            {"q2_target", m_.q2_target.get()}};
  }
  NamedOptimizers optimizers() const {
    return {{"actor_opt", actor_opt_.get()},
            {"critic_opt", critic_opt_.get()},
            {"alpha_opt", temperature_.optimizer()}};
  }

  SacModules m_;
  int obs_;
  int na_;  // action channels
  Temperature temperature_;
  std::unique_ptr<torch::optim::Adam> actor_opt_, critic_opt_;
};

}  // namespace

std::unique_ptr<SacNets> make_autograd_sac_nets(SacModules m, const SacNetsOptions& o) {
  return std::make_unique<AutogradSacNets>(std::move(m), o);
}

}  // namespace valverl
