#include "agents/crossq.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "agents/serialize.h"

namespace valverl {

CrossQAgent::CrossQAgent(const CrossQConfig& c, const AgentContext& ctx,
                         std::shared_ptr<ControlMap> map, TargetMix mix)
    : OffPolicyAgent(c, ctx, 0xc7055, std::move(map), std::move(mix)),
      c_(c),
      temperature_(c.initial_alpha, c.alpha_lr, c.adam_beta1) {
  torch::manual_seed(ctx.seed);
  actor_ = make_side_network(c, ctx, true, obs_, 2);  // mean and log std of z
  q1_ = make_side_network(c, ctx, false, obs_ + 1, 1);
  q2_ = make_side_network(c, ctx, false, obs_ + 1, 1);
  std::vector<torch::Tensor> critic_params = q1_->parameters();
  for (const auto& p : q2_->parameters()) critic_params.push_back(p);
  actor_opt_ = adam(actor_->parameters(), c.actor_lr, c.adam_beta1);
  critic_opt_ = adam(critic_params, c.critic_lr, c.adam_beta1);
}

torch::Tensor CrossQAgent::max_q(const torch::Tensor& x, const torch::Tensor& u, bool training) {
  q1_->train(training);
  q2_->train(training);
  const auto xu = torch::cat({x, u}, 1);
  return torch::max(q1_->forward(xu), q2_->forward(xu));  // the pessimistic twin (costs)
}

SquashedSample CrossQAgent::policy(const torch::Tensor& x, bool training) {
  actor_->train(training);
  return squashed_gaussian(actor_->forward(x), rng_);
}

// ---- the algorithm (Bhatt et al. 2024, Algorithm 1) -------------------------------------

float CrossQAgent::action(const Observation& x, const float* xf, bool explore) {
  torch::NoGradGuard no_grad;
  actor_->eval();
  const auto out = actor_->forward(rows(xf, 1, obs_));
  const float a = (explore ? squashed_gaussian(out, rng_).a : squashed_mean(out)).item<float>();
  return filtered(x, xf, a);
}

StepLosses CrossQAgent::train_step(const BatchView& b) {
  const int n = b.n;
  const auto x = rows(b.x, n, obs_), u = rows(b.u, n, 1), next_x = rows(b.next_x, n, obs_);
  const auto alpha = temperature_.alpha();
  StepLosses l;

  // Critics: one joint pass over (x, u) and (x', u'), a' ~ pi(.|x').
  SquashedSample next;
  torch::Tensor u_next;
  {
    torch::NoGradGuard no_grad;
    next = policy(next_x, /*training=*/false);
    u_next = control_of(*map_, b.next_x, next.a);
  }
  q1_->train();
  q2_->train();
  const auto xu = torch::cat({torch::cat({x, next_x}), torch::cat({u, u_next})}, 1);
  const auto q1_all = q1_->forward(xu), q2_all = q2_->forward(xu);
  const auto q1 = q1_all.narrow(0, 0, n), q2 = q2_all.narrow(0, 0, n);
  torch::Tensor y;
  {
    torch::NoGradGuard no_grad;
    auto soft_q =
        torch::max(q1_all.narrow(0, n, n), q2_all.narrow(0, n, n)) + alpha * next.log_prob;
    if (mix_) {  // PAG: lambda maxQ(x', u_g') + (1 - lambda) soft_q
      auto lambda = torch::empty({n, 1}), u_guide = torch::empty({n, 1});
      mix_(b.next_x, n, lambda.data_ptr<float>(), u_guide.data_ptr<float>());
      soft_q = lambda * max_q(next_x, u_guide, false) + (1.0 - lambda) * soft_q;
    }
    y = rows(b.cost, n, 1) + c_.gamma * rows(b.not_terminal, n, 1) * soft_q;
  }
  const auto critic_loss = 0.5 * (torch::mse_loss(q1, y) + torch::mse_loss(q2, y));
  critic_opt_->zero_grad();
  critic_loss.backward();
  critic_opt_->step();
  l.critic = critic_loss.item<double>();
  l.q_mean = q1.mean().item<double>();

  // Delayed policy updates: actor and temperature, the critics in evaluation mode.
  if (gradient_steps() % c_.policy_delay == 0 && (l.actor_stepped = actor_may_step())) {
    const SquashedSample pi = policy(x, /*training=*/true);
    const auto actor_loss =
        (max_q(x, control_of(*map_, b.x, pi.a), false) + alpha * pi.log_prob).mean();
    actor_opt_->zero_grad();
    actor_loss.backward();
    actor_opt_->step();
    l.actor = actor_loss.item<double>();
    if (c_.autotune) temperature_.step(pi.log_prob, c_.target_entropy);
  }
  return l;
}

void CrossQAgent::q_value(const float* x, const float* u, int n, float* q) {
  torch::NoGradGuard no_grad;
  const auto v = max_q(rows(x, n, obs_), rows(u, n, 1), false).contiguous();
  std::copy(v.data_ptr<float>(), v.data_ptr<float>() + n, q);
}

// ---- plumbing ----------------------------------------------------------------------------

void CrossQAgent::save_state(std::ostream& o) const {
  save_archive(o, modules(), optimizers(), [&](auto& ar) { temperature_.save(ar); });
}
void CrossQAgent::load_state(std::istream& i, const std::string& path) {
  load_archive(i, path, "CrossQ", modules(), optimizers(),
               [&](auto& ar) { temperature_.load(ar); });
}
void CrossQAgent::save_policy(const std::string& path) const { torch::save(actor_, path); }
void CrossQAgent::load_policy(const std::string& path) {
  load_module(actor_, path, "CrossQ policy");
}

std::string CrossQAgent::describe() const {
  return fmt::format("crossq(actor={}, critic={}, U via {})", actor_->describe(), q1_->describe(),
                     map_->describe());
}

YAML::Node CrossQAgent::resolved_config() const {
  return with_built_networks(to_yaml(c_), *actor_, *q1_);
}

VALVERL_REGISTER_OFF_POLICY("crossq", CrossQConfig, CrossQAgent);

}  // namespace valverl
