#include "agents/td3.h"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "agents/serialize.h"
#include "agents/td3_nets.h"

namespace valverl {

Td3Agent::Td3Agent(const Td3Config& c, const AgentContext& ctx, std::shared_ptr<ControlMap> map,
                   TargetMix mix)
    : OffPolicyAgent(c, ctx, 0x7d3, std::move(map), std::move(mix)), config_(c) {
  // LibTorch's default initialisation (Kaiming-uniform weights), from the run's seed.
  torch::manual_seed(ctx.seed);
  const std::string key = ctx.key + ".";
  Td3Modules m =
      make_td3_modules({c.actor_section(), ctx.file, key + c.actor_key(), obs_, na_},
                       {c.critic_section(), ctx.file, key + c.critic_key(), obs_ + na_, 1});
  check_side_network(c, ctx, true, *m.actor->net);
  check_side_network(c, ctx, false, *m.critic->q1);
  const Td3NetsOptions o{obs_, c.batch_size, c.actor_lr, c.critic_lr, c.kernels == "native", na_};
  const bool fast = c.backend != "autograd" && fast_path_applies(m);
  if (c.backend == "fast" && !fast)
    throw ConfigError(ctx.file + ": key '" + ctx.key +
                      ".backend': value 'fast' needs plain ReLU MLP networks "
                      "with the same widths for both critics (use auto or autograd)");
  nets_ = fast ? make_fast_td3_nets(std::move(m), o) : make_autograd_td3_nets(std::move(m), o);
  if (c.zero_init_output) nets_->zero_actor_output();
  for (auto* v : {&y_, &q_next_}) v->resize(c.batch_size);
  for (auto* v : {&a_next_, &u_next_}) v->resize(static_cast<std::size_t>(c.batch_size) * na_);
}

Td3Agent::~Td3Agent() = default;

const char* Td3Agent::backend() const { return nets_->path(); }

// ---- the algorithm (Fujimoto et al. 2018, Algorithm 1) ----------------------------------

void Td3Agent::action(const Observation& x, const float* xf, bool explore, float* a) {
  nets_->actor(xf, 1, /*target=*/false, a);
  filter(x, xf, a);
  if (!explore) return;
  for (int k = 0; k < na_; ++k)  // Gaussian exploration, channel by channel
    a[k] = std::clamp(a[k] + static_cast<float>(config_.exploration_noise * rng_.normal()), -1.0f,
                      1.0f);
}

void Td3Agent::compute_targets(const BatchView& b, bool smoothing, float* y) {
  const int n = b.n;
  // Target policy smoothing: a' = clip(pi'(x') + clip(eps, -c, c)), eps ~ N(0, sigma).
  nets_->actor(b.next_x, n, /*target=*/true, a_next_.data());
  if (smoothing) {
    const double clip = config_.target_noise_clip;
    for (int i = 0; i < n * na_; ++i) {
      const double eps = std::clamp(config_.target_noise * rng_.normal(), -clip, clip);
      a_next_[i] = std::clamp(a_next_[i] + static_cast<float>(eps), -1.0f, 1.0f);
    }
  }
  // Clipped double-Q on costs: y = c + gamma (1 - d) max(Q1', Q2')(x', u(x', a')).
  map_->to_control(b.next_x, a_next_.data(), n, u_next_.data(), nullptr);
  nets_->target_q_max(b.next_x, u_next_.data(), n, q_next_.data());
  if (mix_) {  // PAG: lambda max Q'(x', u_g') + (1 - lambda) max Q'(x', u')
    for (auto* v : {&lambda_, &q_guide_}) v->resize(n);
    u_guide_.resize(static_cast<std::size_t>(n) * na_);  // the guide's action, every channel
    mix_(b.next_x, n, lambda_.data(), u_guide_.data());
    nets_->target_q_max(b.next_x, u_guide_.data(), n, q_guide_.data());
    for (int i = 0; i < n; ++i)
      q_next_[i] = lambda_[i] * q_guide_[i] + (1.0f - lambda_[i]) * q_next_[i];
  }
  const float gamma = static_cast<float>(config_.gamma);
  for (int i = 0; i < n; ++i) y[i] = b.cost[i] + gamma * b.not_terminal[i] * q_next_[i];
}

StepLosses Td3Agent::train_step(const BatchView& b) {
  if (b.n != config_.batch_size)
    throw std::invalid_argument("train_step: batch size differs from config");
  StepLosses l;
  compute_targets(b, /*smoothing=*/true, y_.data());
  // Critic step: minimise sum_k mean (Q_k(x, u) - y)^2.
  std::tie(l.critic, l.q_mean) = nets_->critic_step(b.x, b.u, y_.data(), b.n);
  // Delayed policy updates: every d critic steps, the actor minimises mean Q1(x, u(x, pi(x)))
  // and the targets follow by Polyak averaging.
  if (gradient_steps() % config_.policy_delay == 0) {
    if ((l.actor_stepped = actor_may_step())) l.actor = nets_->actor_step(b.x, b.n, *map_);
    nets_->polyak(config_.tau);
  }
  return l;
}

void Td3Agent::q_value(const float* x, const float* u, int n, float* q) {
  nets_->target_q_max(x, u, n, q);
}

// ---- plumbing ----------------------------------------------------------------------------

// TD3's format-version-0 checkpoints (no envelope) begin with this word, then the networks.
uint64_t Td3Agent::legacy_magic() const { return 0x31334454564c4156ULL; }  // "VALVTD31"
void Td3Agent::save_state(std::ostream& o) const { nets_->save(o); }
void Td3Agent::load_state(std::istream& i, const std::string& path) { nets_->load(i, path); }
void Td3Agent::save_policy(const std::string& path) const { nets_->save_policy(path); }
void Td3Agent::load_policy(const std::string& path) { nets_->load_policy(path); }

YAML::Node Td3Agent::resolved_config() const {
  YAML::Node n = to_yaml(config_);
  // The networks as built, defaults filled in, unless the shorthand said it all.
  if (config_.hidden.empty()) {
    auto& m = nets_->modules();
    n["actor_network"] = m.actor->net->resolved_config();
    n["critic_network"] = m.critic->q1->resolved_config();
    n.remove("network");
  }
  return n;
}

std::string Td3Agent::describe() const {
  auto& m = nets_->modules();
  return fmt::format("td3(actor={}, critic={}, {}, U via {})", m.actor->net->describe(),
                     m.critic->q1->describe(), nets_->path(), map_->describe());
}

VALVERL_REGISTER_OFF_POLICY("td3", Td3Config, Td3Agent);

}  // namespace valverl
