#include "agents/off_policy.h"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "agents/networks/network.h"
#include "agents/serialize.h"

namespace valverl {

namespace {

// The checkpoint envelope, version 1:
//   magic, version, algorithm name, algorithm blob (length-prefixed), generator state,
//   env steps, gradient steps, replay buffer.
// A new version changes kVersion and keeps a reader for the old ones, or refuses them by name.
constexpr uint64_t kMagic = 0x544b434c52564c56ULL;  // "VLVRLCKT"
constexpr uint32_t kVersion = 1;

void put_string(std::ostream& o, const std::string& s) {
  put(o, static_cast<uint64_t>(s.size()));
  o.write(s.data(), static_cast<std::streamsize>(s.size()));
}
}  // namespace

YAML::Node OffPolicyConfig::section(const YAML::Node& own) const {
  const YAML::Node& chosen = given(own) ? own : network;
  if (given(chosen)) {
    if (!chosen.IsMap() || chosen["type"]) return chosen;
    // A section that names no type is of the algorithm's network (CrossQ's is batch-renormalised,
    // and a plain MLP in its place would silently be another algorithm).
    YAML::Node n = YAML::Clone(chosen);
    n["type"] = default_network;
    return n;
  }
  YAML::Node n(YAML::NodeType::Map);  // a new node: assigning into a config's would alias it
  n["type"] = default_network;
  if (!hidden.empty()) n["hidden"] = hidden;
  return n;
}

std::shared_ptr<Network> make_side_network(const OffPolicyConfig& c, const AgentContext& ctx,
                                           bool actor, int in, int out) {
  auto net = make_network({actor ? c.actor_section() : c.critic_section(), ctx.file,
                           ctx.key + "." + (actor ? c.actor_key() : c.critic_key()), in, out});
  check_side_network(c, ctx, actor, *net);
  return net;
}

void check_side_network(const OffPolicyConfig& c, const AgentContext& ctx, bool actor,
                        const Network& net) {
  if (c.takes_batch_statistics || !keeps_batch_statistics(net)) return;
  std::string takes;  // the registered networks without batch statistics, each built once
  for (const auto& name : NetworkRegistry::instance().names()) {
    YAML::Node n(YAML::NodeType::Map);
    n["type"] = name;
    if (!keeps_batch_statistics(*make_network({n, ctx.file, "network", 2, 1})))
      takes += (takes.empty() ? "" : ", ") + name;
  }
  const YAML::Node section = actor ? c.actor_section() : c.critic_section();
  throw ConfigError(fmt::format(
      "{}: key '{}.{}.type': {} cannot run network '{}': it normalises by batch statistics, and "
      "{} acts and bootstraps in training mode (one observation's statistics are NaN); {} takes: "
      "{} (crossq runs batch-statistics networks)",
      ctx.file, ctx.key, actor ? c.actor_key() : c.critic_key(), c.type, section["type"].Scalar(),
      c.type, c.type, takes));
}

YAML::Node with_built_networks(YAML::Node n, const Network& actor, const Network& critic) {
  n.remove("network");
  n.remove("hidden");
  n["actor_network"] = actor.resolved_config();
  n["critic_network"] = critic.resolved_config();
  return n;
}

OffPolicyAgent::OffPolicyAgent(const OffPolicyConfig& c, const AgentContext& ctx, uint64_t salt,
                               std::shared_ptr<ControlMap> map, TargetMix mix)
    : obs_(ctx.spec.observation_size()),
      na_(ctx.spec.action_size()),
      map_(map ? std::move(map) : std::make_shared<SpanMap>(action_ranges(ctx.spec))),
      mix_(std::move(mix)),
      rng_(Rng(ctx.seed).split(salt)),
      c_(c),
      algorithm_(c.type),
      buffer_(c.buffer_size, obs_, na_),
      batch_(c.batch_size, obs_, na_),
      xf_(obs_) {
  if (map_->channels() != na_)  // a map built for another env
    throw std::invalid_argument(fmt::format("{}: a control map of {} channels on env '{}' of {}",
                                            c.type, map_->channels(), ctx.spec.name, na_));
}

Action OffPolicyAgent::act(const Observation& x, bool explore) {
  if (static_cast<int>(x.size()) != obs_)  // would read past it, or act on a truncated state
    throw std::invalid_argument(fmt::format(
        "{}: an observation of {} entries; this agent observes {}", algorithm_, x.size(), obs_));
  Action u;
  if (explore && env_steps_ < c_.learning_starts && critic_warmup_ == 0) {
    for (int k = 0; k < na_; ++k) ad_[k] = start_action();  // uniform over the searched range
    map_->to_control(x, ad_, u);
    return u;
  }
  for (int k = 0; k < obs_; ++k) xf_[k] = static_cast<float>(x[k]);
  action(x, xf_.data(), explore, af_);
  for (int k = 0; k < na_; ++k) ad_[k] = af_[k];
  map_->to_control(x, ad_, u);
  return u;
}

void OffPolicyAgent::observe(const Transition& t) {
  buffer_.add(t);
  ++env_steps_;
  map_->on_env_step(env_steps_);
}

UpdateStats OffPolicyAgent::update() {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  UpdateStats s;
  s.critic_loss = s.actor_loss = s.q_mean = nan;
  if (env_steps_ < c_.learning_starts || buffer_.size() == 0 || c_.updates_per_step == 0) return s;
  double critic_sum = 0.0, q_sum = 0.0, actor_sum = 0.0;
  int64_t actor_steps = 0;
  const BatchView b = batch_.view();
  for (int k = 0; k < c_.updates_per_step; ++k) {
    buffer_.sample(rng_, b);
    ++gradient_steps_;
    const StepLosses l = train_step(b);
    if (!std::isfinite(l.critic) || l.critic > c_.max_loss)
      throw DivergenceError(fmt::format(
          "critic loss {} at gradient step {} (env step {}) exceeds max_loss {}: training diverged "
          "(lower the learning rates or check the costs)",
          l.critic, gradient_steps_, env_steps_, c_.max_loss));
    critic_sum += l.critic;
    q_sum += l.q_mean;
    if (l.actor_stepped) {
      actor_sum += l.actor;
      ++actor_steps;
    }
    ++s.gradient_steps;
  }
  s.critic_loss = critic_sum / s.gradient_steps;
  s.q_mean = q_sum / s.gradient_steps;
  s.actor_loss = actor_steps ? actor_sum / actor_steps : nan;
  return s;
}

void OffPolicyAgent::write_head(std::ostream& o) const {
  put(o, kMagic);
  put(o, kVersion);
  put_string(o, algorithm_);
  std::ostringstream blob(std::ios::binary);
  save_state(blob);
  put_string(o, blob.str());
}

// Reads the envelope's head and loads the algorithm blob; the legacy format of the algorithm
// (its own first word) is read in place.
void OffPolicyAgent::read_head(std::istream& i, const std::string& path, const char* what) {
  uint64_t magic = 0;
  get(i, magic);
  if (!i) throw ConfigError(path + ": empty or unreadable " + what);
  if (legacy_magic() != 0 && magic == legacy_magic()) {
    load_state(i, path);  // version 0: the blob unframed, right after the magic
    return;
  }
  if (magic != kMagic)
    throw ConfigError(fmt::format(
        "{}: not a valverl {} {}: no envelope (a file of another program, damaged, or of "
        "format version 0 of another algorithm, which this valverl does not read: retrain)",
        path, algorithm_, what));
  uint32_t version = 0;
  get(i, version);
  if (!i || version != kVersion)
    throw ConfigError(fmt::format(
        "{}: a {} of format version {}; this valverl reads version {} (written by another "
        "version of valverl, or damaged)",
        path, what, version, kVersion));
  const std::string algorithm = get_sized(i, path, "agent name");
  if (algorithm != algorithm_)
    throw ConfigError(fmt::format("{}: a {} of agent '{}', this agent is '{}'", path, what,
                                  algorithm, algorithm_));
  std::istringstream blob(get_sized(i, path, "networks"), std::ios::binary);
  load_state(blob, path);
}

void OffPolicyAgent::save_checkpoint(const std::string& path) const {
  std::ofstream o(path, std::ios::binary | std::ios::trunc);
  if (!o) throw std::runtime_error("cannot write checkpoint " + path);
  write_head(o);
  put(o, rng_.state());
  put(o, env_steps_);
  put(o, gradient_steps_);
  buffer_.save(o);
  if (!o) throw std::runtime_error("error writing checkpoint " + path);
}

void OffPolicyAgent::load_checkpoint(const std::string& path) {
  std::ifstream i(path, std::ios::binary);
  if (!i) throw ConfigError("cannot read checkpoint " + path);
  uint64_t first = 0;
  get(i, first);
  const bool legacy = legacy_magic() != 0 && first == legacy_magic();
  i.seekg(0);
  read_head(i, path, "checkpoint");
  Rng::State st;
  get(i, st);
  rng_.set_state(st);
  get(i, env_steps_);
  get(i, gradient_steps_);
  if (legacy) {  // version 0 also held the last losses, which only the statistics read
    double last_losses[2];
    get(i, last_losses);
  }
  if (!i) throw ConfigError(path + ": the checkpoint is truncated or damaged");
  try {
    buffer_.load(i);
  } catch (const std::runtime_error& e) {
    throw ConfigError(path + ": " + e.what());
  }
  map_->on_env_step(env_steps_);
}

void OffPolicyAgent::save_state_file(const std::string& path) const {
  std::ofstream o(path, std::ios::binary | std::ios::trunc);
  if (!o) throw std::runtime_error("cannot write " + path);
  write_head(o);
  if (!o) throw std::runtime_error("error writing " + path);
}

void OffPolicyAgent::load_state_file(const std::string& path) {
  std::ifstream i(path, std::ios::binary);
  if (!i) throw ConfigError(path + ": cannot be read");
  read_head(i, path, "networks file");
}

}  // namespace valverl
