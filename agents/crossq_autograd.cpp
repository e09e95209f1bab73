// CrossQ's autograd path: any registered network, LibTorch autograd and torch::optim::Adam.
#include <cstring>

#include "agents/autograd.h"
#include "agents/crossq_nets.h"
#include "agents/serialize.h"

namespace valverl {

namespace {

class AutogradCrossQNets : public CrossQNets {
 public:
  AutogradCrossQNets(CrossQModules m, const CrossQNetsOptions& o)
      : m_(std::move(m)),
        obs_(o.obs_size),
        na_(o.action_size),
        temperature_(o.initial_alpha, o.alpha_lr, o.adam_beta1) {
    std::vector<torch::Tensor> critic_params = m_.q1->parameters();
    for (const auto& p : m_.q2->parameters()) critic_params.push_back(p);
    actor_opt_ = adam(m_.actor->parameters(), o.actor_lr, o.adam_beta1);
    critic_opt_ = adam(critic_params, o.critic_lr, o.adam_beta1);
  }

  void sample(const float* x, int n, const float* eps, float* a, float* log_prob) override {
    torch::NoGradGuard no_grad;
    m_.actor->eval();
    const SquashedSample s = squashed_gaussian(m_.actor->forward(rows(x, n, obs_)), eps);
    copy_out(s.a, a);
    copy_out(s.log_prob, log_prob);
  }

  void mean_action(const float* x, int n, float* a) override {
    torch::NoGradGuard no_grad;
    m_.actor->eval();
    copy_out(squashed_mean(m_.actor->forward(rows(x, n, obs_))), a);
  }

  void q_max(const float* x, const float* u, int n, float* q) override {
    torch::NoGradGuard no_grad;
    copy_out(max_q(rows(x, n, obs_), rows(u, n, na_), false), q);
  }

  void joint_forward(const float* x, const float* u, const float* next_x, const float* next_u,
                     int n, float* q_next) override {
    m_.q1->train();
    m_.q2->train();
    const auto xu = torch::cat({torch::cat({rows(x, n, obs_), rows(next_x, n, obs_)}),
                                torch::cat({rows(u, n, na_), rows(next_u, n, na_)})},
                               1);
    q1_all_ = m_.q1->forward(xu);
    q2_all_ = m_.q2->forward(xu);
    torch::NoGradGuard no_grad;
    copy_out(torch::max(q1_all_.narrow(0, n, n), q2_all_.narrow(0, n, n)), q_next);
  }

  std::pair<double, double> critic_step(const float* y, int n) override {
    const auto q1 = q1_all_.narrow(0, 0, n), q2 = q2_all_.narrow(0, 0, n);
    const auto yt = rows(y, n, 1);
    const auto loss = 0.5 * (torch::mse_loss(q1, yt) + torch::mse_loss(q2, yt));
    critic_opt_->zero_grad();
    loss.backward();
    critic_opt_->step();
    const std::pair<double, double> out{loss.item<double>(), q1.mean().item<double>()};
    q1_all_ = q2_all_ = torch::Tensor();
    return out;
  }

  double actor_step(const float* x, int n, const float* eps, const ControlMap& map, float alpha,
                    float* log_prob) override {
    const auto xt = rows(x, n, obs_);
    m_.actor->train();
    const SquashedSample pi = squashed_gaussian(m_.actor->forward(xt), eps);
    const auto alpha_t = torch::full({1}, alpha, torch::kFloat32);
    const auto loss = (max_q(xt, control_of(map, x, pi.a), false) + alpha_t * pi.log_prob).mean();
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

  void save(std::ostream& o) const override {
    save_archive(o, named_modules(), optimizers(), [&](auto& ar) { temperature_.save(ar); });
  }
  void load(std::istream& i, const std::string& path) override {
    load_archive(i, path, "CrossQ", named_modules(), optimizers(),
                 [&](auto& ar) { temperature_.load(ar); });
  }
  void save_policy(const std::string& path) const override { torch::save(m_.actor, path); }
  void load_policy(const std::string& path) override {
    load_module(m_.actor, path, "CrossQ policy");
  }
  const CrossQModules& modules() const override { return m_; }
  const char* path() const override { return "autograd"; }

 private:
  static void copy_out(const torch::Tensor& t, float* out) {
    const auto c = t.contiguous();
    std::memcpy(out, c.data_ptr<float>(), sizeof(float) * c.numel());
  }
  // max(Q1, Q2)(x, u) per row, in training mode or not.
  torch::Tensor max_q(const torch::Tensor& x, const torch::Tensor& u, bool training) {
    m_.q1->train(training);
    m_.q2->train(training);
    const auto xu = torch::cat({x, u}, 1);
    return torch::max(m_.q1->forward(xu), m_.q2->forward(xu));  // the pessimistic twin (costs)
  }
  NamedModules named_modules() const {
    return {{"actor", m_.actor.get()}, {"q1", m_.q1.get()}, {"q2", m_.q2.get()}};
  }
  NamedOptimizers optimizers() const {
    return {{"actor_opt", actor_opt_.get()},
            {"critic_opt", critic_opt_.get()},
            {"alpha_opt", temperature_.optimizer()}};
  }

  CrossQModules m_;
  int obs_;
  int na_;  // action channels
  Temperature temperature_;
  std::unique_ptr<torch::optim::Adam> actor_opt_, critic_opt_;
  torch::Tensor q1_all_, q2_all_;  // the joint pass, until its critic step
};

}  // namespace

std::unique_ptr<CrossQNets> make_autograd_crossq_nets(CrossQModules m, const CrossQNetsOptions& o) {
  return std::make_unique<AutogradCrossQNets>(std::move(m), o);
}

}  // namespace valverl
