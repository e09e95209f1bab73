#include "agents/sac.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

#include "agents/sac_nets.h"
#include "agents/serialize.h"

namespace valverl {

SacAgent::SacAgent(const SacConfig& c, const AgentContext& ctx, std::shared_ptr<ControlMap> map,
                   TargetMix mix)
    : OffPolicyAgent(c, ctx, 0x5ac, std::move(map), std::move(mix)), c_(c) {
  // LibTorch's default initialisation from the run's seed, one statement a network (the
  // order torch's generator is drawn in); the nets start the targets as copies.
  torch::manual_seed(ctx.seed);
  SacModules m;
  // mu and s (log sigma's pre-squash) per channel
  m.actor = make_side_network(c, ctx, true, obs_, 2 * na_);
  m.q1 = make_side_network(c, ctx, false, obs_ + na_, 1);
  m.q2 = make_side_network(c, ctx, false, obs_ + na_, 1);
  m.q1_target = make_side_network(c, ctx, false, obs_ + na_, 1);
  m.q2_target = make_side_network(c, ctx, false, obs_ + na_, 1);
  if (std::isnan(c_.target_entropy)) c_.target_entropy = -na_;  // -|A|
  const SacNetsOptions o{obs_,       c.batch_size,    c.actor_lr, c.critic_lr,
                         c.alpha_lr, c.initial_alpha, true,       na_};
  const bool fast = c.backend != "autograd" && sac_fast_path_applies(m);
  if (c.backend == "fast" && !fast)
    throw ConfigError(ctx.file + ": key '" + ctx.key +
                      ".backend': value 'fast' needs plain ReLU MLP networks "
                      "with the same widths for both critics (use auto or autograd)");
  nets_ = fast ? make_fast_sac_nets(std::move(m), o) : make_autograd_sac_nets(std::move(m), o);
  for (auto* v : {&y_, &q_next_, &log_prob_}) v->resize(c.batch_size);
  for (auto* v : {&a_next_, &u_next_}) v->resize(static_cast<std::size_t>(c.batch_size) * na_);
}

SacAgent::~SacAgent() = default;

const char* SacAgent::backend() const { return nets_->path(); }
double SacAgent::alpha() const { return nets_->alpha(); }

const float* SacAgent::noise(int n) {
  eps_.resize(n);
  for (auto& e : eps_) e = static_cast<float>(rng_.normal());
  return eps_.data();
}

// ---- the algorithm (Haarnoja et al. 2018, Algorithm 1) ----------------------------------

void SacAgent::action(const Observation& x, const float* xf, bool explore, float* a) {
  squashed_gaussian_action(
      *nets_, x, xf, explore, [this](int n) { return noise(n); }, a);
}

void SacAgent::critic_target(const BatchView& b, float* y) {
  const int n = b.n;
  // y = c + gamma (1 - term) (max Q'(x', u') + alpha log pi(a'|x')), a' ~ pi(.|x')
  nets_->sample(b.next_x, n, noise(n * na_), a_next_.data(), log_prob_.data());
  map_->to_control(b.next_x, a_next_.data(), n, u_next_.data(), nullptr);
  nets_->target_q_max(b.next_x, u_next_.data(), n, q_next_.data());
  const float alpha = nets_->alpha();
  for (int i = 0; i < n; ++i) q_next_[i] = q_next_[i] + alpha * log_prob_[i];
  if (mix_) {  // PAG: lambda maxQ'(x', u_g') + (1 - lambda) soft Q'
    for (auto* v : {&lambda_, &q_guide_}) v->resize(n);
    u_guide_.resize(static_cast<std::size_t>(n) * na_);  // the guide's action, every channel
    mix_(b.next_x, n, lambda_.data(), u_guide_.data());
    nets_->target_q_max(b.next_x, u_guide_.data(), n, q_guide_.data());
    for (int i = 0; i < n; ++i)
      q_next_[i] = lambda_[i] * q_guide_[i] + (1.0f - lambda_[i]) * q_next_[i];
  }
  const float gamma = static_cast<float>(c_.gamma);
  for (int i = 0; i < n; ++i) y[i] = b.cost[i] + gamma * b.not_terminal[i] * q_next_[i];
}

StepLosses SacAgent::train_step(const BatchView& b) {
  if (b.n != c_.batch_size)
    throw std::invalid_argument("train_step: batch size differs from config");
  const float alpha = nets_->alpha();
  StepLosses l;
  // Critics: regress both on the soft target.
  critic_target(b, y_.data());
  std::tie(l.critic, l.q_mean) = nets_->critic_step(b.x, b.u, y_.data(), b.n);
  if (gradient_steps() % c_.policy_delay == 0 && (l.actor_stepped = actor_may_step())) {
    // Actor: minimise E[max Q(x, u(a)) + alpha log pi(a|x)], a = tanh(mu + sigma eps).
    l.actor = nets_->actor_step(b.x, b.n, noise(b.n * na_), *map_, alpha, log_prob_.data());
    // Temperature: minimise E[-alpha (log pi + target entropy)].
    if (c_.autotune) nets_->temperature_step(log_prob_.data(), b.n, c_.target_entropy);
  }
  // Targets.
  nets_->polyak(c_.tau);
  return l;
}

void SacAgent::q_value(const float* x, const float* u, int n, float* q) {
  nets_->target_q_max(x, u, n, q);
}

// ---- plumbing ----------------------------------------------------------------------------

void SacAgent::save_state(std::ostream& o) const { nets_->save(o); }
void SacAgent::load_state(std::istream& i, const std::string& path) { nets_->load(i, path); }
void SacAgent::save_policy(const std::string& path) const { nets_->save_policy(path); }
void SacAgent::load_policy(const std::string& path) { nets_->load_policy(path); }

std::string SacAgent::describe() const {
  const SacModules& m = nets_->modules();
  return fmt::format("sac(actor={}, critic={}, {}, U via {})", m.actor->describe(),
                     m.q1->describe(), nets_->path(), map_->describe());
}

YAML::Node SacAgent::resolved_config() const {
  const SacModules& m = nets_->modules();
  return with_built_networks(to_yaml(c_), *m.actor, *m.q1);
}

VALVERL_REGISTER_OFF_POLICY("sac", SacConfig, SacAgent);

}  // namespace valverl
