#include "agents/sac.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "agents/serialize.h"

namespace valverl {

SacAgent::SacAgent(const SacConfig& c, const AgentContext& ctx, std::shared_ptr<ControlMap> map,
                   TargetMix mix)
    : OffPolicyAgent(c, ctx, 0x5ac, std::move(map), std::move(mix)), c_(c) {
  // LibTorch's default initialisation from the run's seed; targets start as copies.
  torch::manual_seed(ctx.seed);
  actor_ = make_side_network(c, ctx, true, obs_, 2);  // mean and log std of z
  for (auto* q : {&q1_, &q2_, &q1_target_, &q2_target_})
    *q = make_side_network(c, ctx, false, obs_ + 1, 1);
  polyak(*q1_target_, *q1_, 1.0);
  polyak(*q2_target_, *q2_, 1.0);
  for (auto* t : {q1_target_.get(), q2_target_.get()})
    for (auto& p : t->parameters()) p.set_requires_grad(false);
  log_alpha_ = torch::full({1}, std::log(c.initial_alpha), torch::kFloat32).requires_grad_(true);
  std::vector<torch::Tensor> critic_params = q1_->parameters();
  for (const auto& p : q2_->parameters()) critic_params.push_back(p);
  actor_opt_ = adam(actor_->parameters(), c.actor_lr);
  critic_opt_ = adam(critic_params, c.critic_lr);
  alpha_opt_ = adam({log_alpha_}, c.alpha_lr);
}

torch::Tensor SacAgent::max_q(Network& q1, Network& q2, const torch::Tensor& x,
                              const torch::Tensor& u) {
  const auto xu = torch::cat({x, u}, 1);
  return torch::max(q1.forward(xu), q2.forward(xu));  // the pessimistic twin (costs)
}

// ---- the algorithm (Haarnoja et al. 2018, Algorithm 1) ----------------------------------

float SacAgent::action(const Observation& x, const float* xf, bool explore) {
  torch::NoGradGuard no_grad;
  const auto out = actor_->forward(rows(xf, 1, obs_));
  const float a =
      explore ? squashed_gaussian(out, rng_).a.item<float>() : torch::tanh(out[0][0]).item<float>();
  return filtered(x, xf, a);
}

torch::Tensor SacAgent::critic_target(const BatchView& b) {
  torch::NoGradGuard no_grad;
  const int n = b.n;
  const auto next_x = rows(b.next_x, n, obs_);
  // y = c + gamma (1 - term) (max Q'(x', u') + alpha log pi(a'|x')), a' ~ pi(.|x')
  const SquashedSample next = squashed_gaussian(actor_->forward(next_x), rng_);
  auto soft_q = max_q(*q1_target_, *q2_target_, next_x, control_of(*map_, b.next_x, next.a)) +
                log_alpha_.exp() * next.log_prob;
  if (mix_) {  // PAG: lambda maxQ'(x', u_g') + (1 - lambda) soft_q
    auto lambda = torch::empty({n, 1}), u_guide = torch::empty({n, 1});
    mix_(b.next_x, n, lambda.data_ptr<float>(), u_guide.data_ptr<float>());
    soft_q = lambda * max_q(*q1_target_, *q2_target_, next_x, u_guide) + (1.0 - lambda) * soft_q;
  }
  return rows(b.cost, n, 1) + c_.gamma * rows(b.not_terminal, n, 1) * soft_q;
}

StepLosses SacAgent::train_step(const BatchView& b) {
  const int n = b.n;
  const auto x = rows(b.x, n, obs_), u = rows(b.u, n, 1);
  const auto alpha = log_alpha_.detach().exp();
  StepLosses l;

  // Critics: regress both on the soft target.
  const auto y = critic_target(b);
  const auto xu = torch::cat({x, u}, 1);
  const auto q1 = q1_->forward(xu), q2 = q2_->forward(xu);
  const auto critic_loss = torch::mse_loss(q1, y) + torch::mse_loss(q2, y);
  critic_opt_->zero_grad();
  critic_loss.backward();
  critic_opt_->step();
  l.critic = critic_loss.item<double>();
  l.q_mean = q1.mean().item<double>();

  if ((l.actor_stepped = actor_may_step())) {
    // Actor: minimise E[max Q(x, u(a)) + alpha log pi(a|x)].
    const SquashedSample pi = squashed_gaussian(actor_->forward(x), rng_);
    const auto actor_loss =
        (max_q(*q1_, *q2_, x, control_of(*map_, b.x, pi.a)) + alpha * pi.log_prob).mean();
    actor_opt_->zero_grad();
    actor_loss.backward();
    actor_opt_->step();
    l.actor = actor_loss.item<double>();
    // Temperature: minimise E[-alpha (log pi + target entropy)].
    if (c_.autotune) {
      const auto alpha_loss =
          -(log_alpha_.exp() * (pi.log_prob.detach() + c_.target_entropy)).mean();
      alpha_opt_->zero_grad();
      alpha_loss.backward();
      alpha_opt_->step();
    }
  }

  // Targets.
  polyak(*q1_target_, *q1_, c_.tau);
  polyak(*q2_target_, *q2_, c_.tau);
  return l;
}

void SacAgent::q_value(const float* x, const float* u, int n, float* q) {
  torch::NoGradGuard no_grad;
  const auto v = max_q(*q1_target_, *q2_target_, rows(x, n, obs_), rows(u, n, 1)).contiguous();
  std::copy(v.data_ptr<float>(), v.data_ptr<float>() + n, q);
}

// ---- plumbing ----------------------------------------------------------------------------

// One LibTorch archive of the networks, the optimisers and log alpha.
void SacAgent::save_state(std::ostream& o) const {
  save_archive(o, modules(), optimizers(), [&](auto& ar) { ar.write("log_alpha", log_alpha_); });
}
void SacAgent::load_state(std::istream& i, const std::string& path) {
  load_archive(i, path, "SAC", modules(), optimizers(),
               [&](auto& ar) { ar.read("log_alpha", log_alpha_); });
}

void SacAgent::save_policy(const std::string& path) const { torch::save(actor_, path); }
void SacAgent::load_policy(const std::string& path) { load_module(actor_, path, "SAC policy"); }

std::string SacAgent::describe() const {
  return fmt::format("sac(actor={}, critic={}, U via {})", actor_->describe(), q1_->describe(),
                     map_->describe());
}

YAML::Node SacAgent::resolved_config() const {
  return with_built_networks(to_yaml(c_), *actor_, *q1_);
}

VALVERL_REGISTER_OFF_POLICY("sac", SacConfig, SacAgent);

}  // namespace valverl
