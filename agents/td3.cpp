#include "agents/td3.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include "agents/guided.h"
#include "agents/serialize.h"
#include "agents/td3_nets.h"

namespace valverl {

namespace {
constexpr uint64_t kCheckpointMagic = 0x31334454564c4156ULL;  // "VALVTD31"
}  // namespace

YAML::Node Td3Config::actor_section() const {
  if (given(actor_network)) return actor_network;
  if (given(network)) return network;
  YAML::Node n(YAML::NodeType::Map);
  if (!hidden.empty()) n["hidden"] = hidden;
  return n;
}
YAML::Node Td3Config::critic_section() const {
  if (given(critic_network)) return critic_network;
  return given(actor_network) && !given(network) ? YAML::Node(YAML::NodeType::Map)
                                                 : actor_section();
}

Td3Agent::Td3Agent(const Td3Config& c, const EnvSpec& spec, uint64_t seed,
                   std::shared_ptr<ControlMap> map, const std::string& file)
    : config_(c),
      obs_(spec.observation_size()),
      map_(map ? std::move(map) : std::make_shared<SpanMap>(spec.control)),
      rng_(Rng(seed).split(0x7d3)),
      buffer_(c.buffer_size, obs_),
      batch_(c.batch_size, obs_) {
  // LibTorch's default initialisation (Kaiming-uniform weights), from the run's seed.
  torch::manual_seed(seed);
  const auto key = [&](const char* k) { return std::string("agent.") + k; };
  Td3Modules m = make_td3_modules(
      {c.actor_section(), file,
       key(Td3Config::given(c.actor_network) ? "actor_network" : "network"), obs_, 1},
      {c.critic_section(), file,
       key(Td3Config::given(c.critic_network) ? "critic_network" : "network"), obs_ + 1, 1});
  const Td3NetsOptions o{obs_, c.batch_size, c.actor_lr, c.critic_lr, c.kernels == "native"};
  const bool fast = c.backend != "autograd" && fast_path_applies(m);
  if (c.backend == "fast" && !fast)
    throw ConfigError(file +
                      ": key 'agent.backend': value 'fast' needs plain ReLU MLP networks "
                      "with the same widths for both critics (use auto or autograd)");
  nets_ = fast ? make_fast_td3_nets(std::move(m), o) : make_autograd_td3_nets(std::move(m), o);
  if (c.zero_init_output) nets_->zero_actor_output();
  const int n = c.batch_size;
  for (auto* v : {&y_, &a_next_, &u_next_, &q_next_}) v->resize(n);
  obs_f_.resize(obs_);
}

Td3Agent::~Td3Agent() = default;

const char* Td3Agent::backend() const { return nets_->path(); }

double Td3Agent::act(const Observation& x, bool explore) {
  if (static_cast<int>(x.size()) != obs_)  // would read past it, or act on a truncated state
    throw std::invalid_argument(fmt::format(
        "Td3Agent::act: an observation of {} entries; this agent observes {}", x.size(), obs_));
  float a;
  if (explore && env_steps_ < config_.learning_starts && critic_warmup_ == 0) {
    a = static_cast<float>(rng_.uniform(-1.0, 1.0));  // uniform over the searched range
  } else {
    for (int k = 0; k < obs_; ++k) obs_f_[k] = static_cast<float>(x[k]);
    nets_->actor(obs_f_.data(), 1, false, &a);
    if (q_filter_) a = q_filtered(x, a);
    if (explore)
      a = std::clamp(a + static_cast<float>(config_.exploration_noise * rng_.normal()), -1.0f,
                     1.0f);
  }
  return map_->to_control(x, a);
}

void Td3Agent::observe(const Transition& t) {
  buffer_.add(t);
  ++env_steps_;
  map_->on_env_step(env_steps_);
}

// ---- the algorithm (Fujimoto et al. 2018, Algorithm 1) ----------------------------------

void Td3Agent::compute_targets(const BatchView& b, bool smoothing, float* y) {
  const int n = b.n;
  // Target policy smoothing: a' = clip(pi'(x') + clip(eps, -c, c)), eps ~ N(0, sigma).
  nets_->actor(b.next_x, n, /*target=*/true, a_next_.data());
  if (smoothing) {
    const double clip = config_.target_noise_clip;
    for (int i = 0; i < n; ++i) {
      const double eps = std::clamp(config_.target_noise * rng_.normal(), -clip, clip);
      a_next_[i] = std::clamp(a_next_[i] + static_cast<float>(eps), -1.0f, 1.0f);
    }
  }
  // Clipped double-Q on costs: y = c + gamma (1 - d) max(Q1', Q2')(x', u(x', a')).
  map_->to_control(b.next_x, a_next_.data(), n, u_next_.data(), nullptr);
  nets_->target_q_max(b.next_x, u_next_.data(), n, q_next_.data());
  if (target_mix_) mix_guide_into_target(b, n);
  const float gamma = static_cast<float>(config_.gamma);
  for (int i = 0; i < n; ++i) y[i] = b.cost[i] + gamma * b.not_terminal[i] * q_next_[i];
}

double Td3Agent::train_step(const BatchView& b, std::vector<float>* targets) {
  const int n = b.n;
  if (n != config_.batch_size)
    throw std::invalid_argument("train_step: batch size differs from config");
  compute_targets(b, true, y_.data());
  if (targets) targets->assign(y_.begin(), y_.end());
  // Critic step: minimise sum_k mean (Q_k(x, u) - y)^2.
  const auto [loss, q_mean] = nets_->critic_step(b.x, b.u, y_.data(), n);
  last_q_mean_ = q_mean;
  ++gradient_steps_;
  // Delayed policy updates: every d critic steps, the actor minimises mean Q1(x, u(x, pi(x)))
  // and the targets follow by Polyak averaging.
  if (gradient_steps_ % config_.policy_delay == 0) {
    if (gradient_steps_ > critic_warmup_) last_actor_loss_ = nets_->actor_step(b.x, n, *map_);
    nets_->polyak(config_.tau);
  }
  return loss;
}

// ---- plumbing ----------------------------------------------------------------------------

bool Td3Agent::actor_step_due() const {
  return gradient_steps_ % config_.policy_delay == 0 && gradient_steps_ > critic_warmup_;
}

float Td3Agent::q_filtered(const Observation& x, float a) {
  // The acting controls of a and of a = 0, judged by the pessimistic (cost) twin.
  float u[2] = {static_cast<float>(map_->to_control(x, a)),
                static_cast<float>(map_->to_control(x, 0.0))};
  float q[2];
  for (int k = 0; k < 2; ++k) nets_->target_q_max(obs_f_.data(), &u[k], 1, &q[k]);
  return q[0] < q[1] ? a : 0.0f;
}

void Td3Agent::mix_guide_into_target(const BatchView& b, int n) {
  lambda_.resize(n);
  u_guide_.resize(n);
  q_guide_.resize(n);
  target_mix_(b.next_x, n, lambda_.data(), u_guide_.data());
  nets_->target_q_max(b.next_x, u_guide_.data(), n, q_guide_.data());
  for (int i = 0; i < n; ++i)
    q_next_[i] = lambda_[i] * q_guide_[i] + (1.0f - lambda_[i]) * q_next_[i];
}

UpdateStats Td3Agent::update() {
  UpdateStats s;
  if (env_steps_ < config_.learning_starts || buffer_.size() == 0) {
    s.critic_loss = s.actor_loss = s.q_mean = std::numeric_limits<double>::quiet_NaN();
    return s;
  }
  double loss_sum = 0.0, q_sum = 0.0, actor_sum = 0.0;
  int64_t actor_steps = 0;
  const BatchView b = batch_.view();
  for (int k = 0; k < config_.updates_per_step; ++k) {
    buffer_.sample(rng_, b);
    const double loss = train_step(b);
    if (!std::isfinite(loss) || loss > config_.max_loss)
      throw DivergenceError(fmt::format(
          "critic loss {} at gradient step {} (env step {}) exceeds max_loss {}: training diverged "
          "(lower the learning rates or check the costs)",
          loss, gradient_steps_, env_steps_, config_.max_loss));
    loss_sum += loss;
    q_sum += last_q_mean_;
    if (actor_step_due()) {
      actor_sum += last_actor_loss_;
      ++actor_steps;
    }
    ++s.gradient_steps;
  }
  s.critic_loss =
      s.gradient_steps ? loss_sum / s.gradient_steps : std::numeric_limits<double>::quiet_NaN();
  s.q_mean = s.gradient_steps ? q_sum / s.gradient_steps : std::numeric_limits<double>::quiet_NaN();
  s.actor_loss = actor_steps ? actor_sum / actor_steps : std::numeric_limits<double>::quiet_NaN();
  return s;
}

void Td3Agent::save_checkpoint(const std::string& path) const {
  std::ofstream o(path, std::ios::binary | std::ios::trunc);
  if (!o) throw std::runtime_error("cannot write checkpoint " + path);
  put(o, kCheckpointMagic);
  nets_->save(o);
  put(o, rng_.state());
  put(o, env_steps_);
  put(o, gradient_steps_);
  put(o, last_actor_loss_);
  put(o, last_q_mean_);
  buffer_.save(o);
  if (!o) throw std::runtime_error("error writing checkpoint " + path);
}

void Td3Agent::load_checkpoint(const std::string& path) {
  std::ifstream i(path, std::ios::binary);
  if (!i) throw ConfigError("cannot read checkpoint " + path);
  uint64_t magic = 0;
  get(i, magic);
  if (magic != kCheckpointMagic)
    throw ConfigError(
        path + " is not a TD3/PI-RL checkpoint (another agent, another version, or damaged)");
  nets_->load(i, path);
  Rng::State st;
  get(i, st);
  rng_.set_state(st);
  get(i, env_steps_);
  get(i, gradient_steps_);
  get(i, last_actor_loss_);
  get(i, last_q_mean_);
  if (!i) throw ConfigError(path + ": the checkpoint is truncated or damaged");
  try {
    buffer_.load(i);
  } catch (const std::runtime_error& e) {
    throw ConfigError(path + ": " + e.what());
  }
  map_->on_env_step(env_steps_);
}

// A Q-filtered policy acts on its target critics too (q_filtered), so it carries them: the
// networks' whole state beside the actor's file. Without them a reloaded policy filtered with
// the fresh critics of a new agent (measured: 1.92e-3 against 1.31e-3 unfiltered on the 5 s
// schedule, one valve-1 run).
namespace {
std::string critics_path(const std::string& policy) { return policy + ".critics"; }
}  // namespace

void Td3Agent::save_policy(const std::string& path) const {
  nets_->save_policy(path);
  if (!q_filter_) return;
  const std::string critics = critics_path(path);
  std::ofstream o(critics, std::ios::binary | std::ios::trunc);
  if (!o) throw std::runtime_error("cannot write " + critics);
  put(o, kCheckpointMagic);
  nets_->save(o);
  if (!o) throw std::runtime_error("error writing " + critics);
}

void Td3Agent::load_policy(const std::string& path) {
  nets_->load_policy(path);
  if (!q_filter_) return;
  const std::string critics = critics_path(path);
  std::ifstream i(critics, std::ios::binary);
  if (!i)
    throw ConfigError(critics + ": missing; a policy with agent.q_filter acts on its critics, " +
                      "saved beside it since 2026-12-15 (retrain, or evaluate with " +
                      "agent.q_filter: false for the actor alone)");
  uint64_t magic = 0;
  get(i, magic);
  if (!i || magic != kCheckpointMagic)
    throw ConfigError(critics + ": not a valverl critics file (damaged or from another version)");
  nets_->load(i, critics);
}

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

VALVERL_REGISTER_CONFIG(AgentRegistry, "td3", Td3Config,
                        [](const AgentContext& ctx) -> std::unique_ptr<Agent> {
                          return std::make_unique<Td3Agent>(
                              read_config<Td3Config>(ctx.config, ctx.file, ctx.key), ctx.spec,
                              ctx.seed, nullptr, ctx.file);
                        });
VALVERL_REGISTER_CONFIG(BaseLearnerRegistry, "td3", Td3Config,
                        [](const AgentContext& ctx, std::shared_ptr<ControlMap> map,
                           TargetMix mix) -> std::unique_ptr<Agent> {
                          auto a = std::make_unique<Td3Agent>(
                              read_config<Td3Config>(ctx.config, ctx.file, ctx.key), ctx.spec,
                              ctx.seed, std::move(map), ctx.file);
                          a->set_target_mix(std::move(mix));
                          return a;
                        });

}  // namespace valverl
