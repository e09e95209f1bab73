#include "agents/crossq.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>
#include <tuple>

#include "agents/crossq_nets.h"

namespace valverl {

CrossQAgent::CrossQAgent(const CrossQConfig& c, const AgentContext& ctx,
                         std::shared_ptr<ControlMap> map, TargetMix mix)
    : OffPolicyAgent(c, ctx, 0xc7055, std::move(map), std::move(mix)), c_(c) {
  // LibTorch's default initialisation from the run's seed, in the order the networks are
  // built: actor (mean and log std of z), q1, q2.
  torch::manual_seed(ctx.seed);
  CrossQModules m;
  m.actor = make_side_network(c, ctx, true, obs_, 2 * na_);
  m.q1 = make_side_network(c, ctx, false, obs_ + na_, 1);
  m.q2 = make_side_network(c, ctx, false, obs_ + na_, 1);
  if (std::isnan(c_.target_entropy)) c_.target_entropy = -na_;  // -|A|
  const CrossQNetsOptions o{obs_,       c.batch_size, c.actor_lr,      c.critic_lr,
                            c.alpha_lr, c.adam_beta1, c.initial_alpha, na_};
  const bool fast = c.backend != "autograd" && crossq_fast_path_applies(m);
  if (c.backend == "fast" && !fast)
    throw ConfigError(ctx.file + ": key '" + ctx.key +
                      ".backend': value 'fast' needs batch_renorm_mlp networks with ReLU, "
                      "the same for both critics (use auto or autograd)");
  nets_ =
      fast ? make_fast_crossq_nets(std::move(m), o) : make_autograd_crossq_nets(std::move(m), o);
  for (auto* v : {&y_, &q_next_, &log_prob_}) v->resize(c.batch_size);
  for (auto* v : {&a_next_, &u_next_}) v->resize(static_cast<std::size_t>(c.batch_size) * na_);
}

CrossQAgent::~CrossQAgent() = default;

const char* CrossQAgent::backend() const { return nets_->path(); }
double CrossQAgent::alpha() const { return nets_->alpha(); }

const float* CrossQAgent::noise(int n) {
  eps_.resize(n);
  for (auto& e : eps_) e = static_cast<float>(rng_.normal());
  return eps_.data();
}

// ---- the algorithm (Bhatt et al. 2024, Algorithm 1) -------------------------------------

void CrossQAgent::action(const Observation& x, const float* xf, bool explore, float* a) {
  squashed_gaussian_action(
      *nets_, x, xf, explore, [this](int n) { return noise(n); }, a);
}

StepLosses CrossQAgent::train_step(const BatchView& b) {
  const int n = b.n;
  if (n != c_.batch_size) throw std::invalid_argument("train_step: batch size differs from config");
  const float alpha = nets_->alpha();
  StepLosses l;

  // Critics: one joint pass over (x, u) and (x', u'), a' ~ pi(.|x') (actor in eval mode);
  // y = c + gamma (1 - term) (max Q(x', u') + alpha log pi(a'|x')), no gradient through it.
  nets_->sample(b.next_x, n, noise(n * na_), a_next_.data(), log_prob_.data());
  map_->to_control(b.next_x, a_next_.data(), n, u_next_.data(), nullptr);
  nets_->joint_forward(b.x, b.u, b.next_x, u_next_.data(), n, q_next_.data());
  for (int i = 0; i < n; ++i) q_next_[i] = q_next_[i] + alpha * log_prob_[i];
  if (mix_) {  // PAG: lambda maxQ(x', u_g') + (1 - lambda) soft Q (critics in eval mode)
    for (auto* v : {&lambda_, &q_guide_}) v->resize(n);
    u_guide_.resize(static_cast<std::size_t>(n) * na_);  // the guide's action, every channel
    mix_(b.next_x, n, lambda_.data(), u_guide_.data());
    nets_->q_max(b.next_x, u_guide_.data(), n, q_guide_.data());
    for (int i = 0; i < n; ++i)
      q_next_[i] = lambda_[i] * q_guide_[i] + (1.0f - lambda_[i]) * q_next_[i];
  }
  const float gamma = static_cast<float>(c_.gamma);
  for (int i = 0; i < n; ++i) y_[i] = b.cost[i] + gamma * b.not_terminal[i] * q_next_[i];
  std::tie(l.critic, l.q_mean) = nets_->critic_step(y_.data(), n);

  // Delayed policy updates: actor and temperature, the critics in evaluation mode.
  if (gradient_steps() % c_.policy_delay == 0 && (l.actor_stepped = actor_may_step())) {
    l.actor = nets_->actor_step(b.x, n, noise(n * na_), *map_, alpha, log_prob_.data());
    if (c_.autotune) nets_->temperature_step(log_prob_.data(), n, c_.target_entropy);
  }
  return l;
}

void CrossQAgent::q_value(const float* x, const float* u, int n, float* q) {
  nets_->q_max(x, u, n, q);
}

// ---- plumbing ----------------------------------------------------------------------------

void CrossQAgent::save_state(std::ostream& o) const { nets_->save(o); }
void CrossQAgent::load_state(std::istream& i, const std::string& path) { nets_->load(i, path); }
void CrossQAgent::save_policy(const std::string& path) const { nets_->save_policy(path); }
void CrossQAgent::load_policy(const std::string& path) { nets_->load_policy(path); }

std::string CrossQAgent::describe() const {
  const CrossQModules& m = nets_->modules();
  return fmt::format("crossq(actor={}, critic={}, {}, U via {})", m.actor->describe(),
                     m.q1->describe(), nets_->path(), map_->describe());
}

YAML::Node CrossQAgent::resolved_config() const {
  const CrossQModules& m = nets_->modules();
  return with_built_networks(to_yaml(c_), *m.actor, *m.q1);
}

VALVERL_REGISTER_OFF_POLICY("crossq", CrossQConfig, CrossQAgent);

}  // namespace valverl
