#include "agents/guided.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>

#include "agents/serialize.h"
#include "agents/td3.h"

namespace valverl {

namespace fs = std::filesystem;

double BetaSchedule::at(int64_t env_steps) const {
  const double b = initial * std::pow(decay, static_cast<double>(env_steps / every_steps));
  return std::max(min, b);
}

double TrustRegion::next(double open, double mse, double guide_mse) const {
  // Strictly: an evaluation equal to the guide's (an actor that has not moved yet) is no
  // evidence, so S(U) holds.
  const bool additive = step > 0.0;
  if (mse < ratio * guide_mse) return std::min(1.0, additive ? open + step : open * growth);
  if (mse > ratio * guide_mse) return std::max(floor, additive ? open - step : open * shrink);
  return open;
}

GuidedMap::GuidedMap(std::shared_ptr<Guide> guide, double phi, const BetaSchedule& beta,
                     const ControlRange& range, int obs_size)
    : guide_(std::move(guide)),
      phi_(phi),
      schedule_(beta),
      beta_(beta.at(0)),
      range_(range),
      obs_(obs_size),
      h_(phi * 0.5 * range.width()) {}

void GuidedMap::to_control(const float* x, const float* a, int n, float* u, float* du_da) const {
  if (static_cast<int>(g_.size()) < n) g_.resize(n);
  guide_->control_batch(x, n, obs_, g_.data());
  const float h = static_cast<float>(h_);
  const float lo = static_cast<float>(range_.min), hi = static_cast<float>(range_.max);
  // du/da passes straight through the clamp to U: a perturbation pushing past a saturated
  // guide still gets the critic's gradient at the boundary and is pulled back.
  for (int i = 0; i < n; ++i) {
    u[i] = std::clamp(g_[i] + h * a[i], lo, hi);
    if (du_da) du_da[i] = h;
  }
}

double GuidedMap::to_control(const Observation& x, double a) const {
  return range_.clamp(guide_->control(x) + (1.0 - beta_) * h_ * a);
}

std::string GuidedMap::describe() const {
  return fmt::format("guided(phi={}, beta={}, guide={})", phi_, beta_, guide_->describe());
}

namespace {

// The acting-state record (GuidedActingState), written with put/get: the payload, then its
// version and a magic number last, so that it is found from the end of a checkpoint whose
// first part is the base learner's. A new version appends fields and bumps kStateVersion.
constexpr uint64_t kStateMagic = 0x4554415453444755ull;  // "UGDSTATE"
constexpr uint32_t kStateVersion = 1;
constexpr std::streamoff kStateBytes = 2 * sizeof(double) + sizeof(uint32_t) + sizeof(uint64_t);

void put_acting_state(std::ostream& o, const GuidedActingState& s) {
  put(o, s.beta);
  put(o, s.open);
  put(o, kStateVersion);
  put(o, kStateMagic);
}

// The record at the end of `path`; none if the file does not end with one (a file written
// before the record existed); ConfigError naming the file if it is unreadable or damaged.
std::optional<GuidedActingState> get_acting_state(const std::string& path) {
  std::ifstream i(path, std::ios::binary);
  if (!i) throw ConfigError(path + ": cannot be read");
  i.seekg(0, std::ios::end);
  if (i.tellg() < kStateBytes) return std::nullopt;
  i.seekg(-kStateBytes, std::ios::end);
  GuidedActingState s;
  uint32_t version = 0;
  uint64_t magic = 0;
  get(i, s.beta);
  get(i, s.open);
  get(i, version);
  get(i, magic);
  if (!i) throw ConfigError(path + ": the guided acting state cannot be read (damaged file)");
  if (magic != kStateMagic) return std::nullopt;
  if (version != kStateVersion)
    throw ConfigError(fmt::format(
        "{}: guided acting state of version {}, this valverl reads version {}: written by "
        "another version of valverl",
        path, version, kStateVersion));
  if (!(s.beta >= 0.0 && s.beta <= 1.0 && s.open >= 0.0 && s.open <= 1.0))
    throw ConfigError(path + ": the guided acting state holds beta or an open fraction " +
                      "outside [0, 1]: the file is damaged");
  return s;
}

// At the end of `path` (a checkpoint), or as the whole file (a policy's companion).
void write_acting_state(const std::string& path, const GuidedActingState& s,
                        std::ios::openmode mode) {
  std::ofstream o(path, std::ios::binary | mode);
  put_acting_state(o, s);
  o.close();
  if (!o) throw ConfigError(path + ": the guided acting state cannot be written");
}

std::string acting_state_path(const std::string& policy) { return policy + ".guided"; }

// PAG's own keys; every other key of the section is the base learner's.
struct PagConfig {
  static constexpr const char* kDocNote =
      "every other key of the section goes to the base learner named by `base` (see base.*); "
      "the guide is the experiment's `guide:` section (see guide.*)";
  std::string type = "pag";
  std::string base = "td3";
  double phi = 0.5;  // reference grid: 0.5, 0.7, 0.9 (the paper's eta)
  BetaSchedule beta;
  double target_mixing = 1.0;  // reference: lambda = use_local = 1 where the guide is trusted

  template <class V>
  void visit(V& v) {
    v("type", type, "agent type (registered name)");
    v("base", base, "the base learner (a registered base: td3, sac)");
    v("phi", phi, "perturbation half-range as a fraction of |U|/2 (reference: 0.5-0.9)",
      Range{0.0, 1.0});
    v("beta", beta, "the perturbation's ramp: acting uses (1 - beta) phi");
    v("target_mixing", target_mixing, "weight of the guide's next action in the critic target",
      Range{0.0, 1.0});
  }
};

// PI-RL (section IV): TD3's keys and eta, flat in one mapping, as the paper runs it, and
// the safety mechanisms of issue 12 (agents/guided.h), each off by default.
struct PiRlConfig {
  static constexpr const char* kDocNote =
      "td3's keys with PI-RL's defaults, eta, and the safety mechanisms (critic_warmup, beta, "
      "trust_region, q_filter, target_mixing: all off by default, the paper's PI-RL); the "
      "guide is the experiment's `guide:` section (see guide.*)";
  Td3Config td3;
  double eta = 0.5;           // S(U) half-width as a fraction of |U|/2 (section IV: 0.5)
  int64_t critic_warmup = 0;  // Silver et al. 2018: critic-only steps before the actor's
  BetaSchedule beta;          // PAG's ramp; initial 0: the whole S(U) from the start
  TrustRegion trust_region;
  bool q_filter = false;
  double target_mixing = 0.0;
  PiRlConfig() {
    td3.type = "pirl";
    td3.zero_init_output = true;  // the output layer starts at zero: PI-RL starts as the PI
    beta.initial = 0.0;           // the paper applies the whole perturbation from the start
  }
  template <class V>
  void visit(V& v) {
    td3.visit(v);
    v("eta", eta, "perturbation half-range as a fraction of |U|/2", Range{0.0, 1.0});
    v("critic_warmup", critic_warmup,
      "gradient steps training only the critics before the first actor step; meanwhile the "
      "agent acts as its actor (the guide) plus exploration noise, not uniformly (0: off)",
      Range{0, 1e12});
    v("beta", beta, "PAG's ramp of S(U): acting uses (1 - beta) eta (initial 0: off)");
    v("trust_region", trust_region,
      "S(U) opens only while evaluations stay at most ratio x the guide's MSE (step 0: off)");
    v("q_filter", q_filter,
      "act as the guide wherever the critics expect no lower cost-to-go from the perturbation");
    v("target_mixing", target_mixing,
      "weight of the guide's next action in the critic target (PAG's lambda; 0: off)",
      Range{0.0, 1.0});
  }
  void validate(const YamlReader& r) const {
    td3.validate(r);
    const TrustRegion& t = trust_region;
    if (t.enabled() && beta.initial > 0.0)
      r.fail("trust_region",
             "drives beta itself: give beta.initial 0 or turn the trust region off");
    if (t.step > 0.0 && t.growth > 1.0)
      r.fail("trust_region", "one rule: an additive step or a multiplicative growth, not both");
    if (t.growth > 1.0 && !(t.shrink < 1.0 && t.initial > 0.0))
      r.fail("trust_region",
             "the multiplicative rule needs initial > 0 (0 x growth stays 0) and shrink < 1");
    if (t.floor > t.initial) r.fail("trust_region.floor", "must be at most trust_region.initial");
  }
};

// The base learner built with the guided map, recorded under the guided agent's own config.
class GuidedAgent : public Agent {
 public:
  GuidedAgent(std::unique_ptr<Agent> base, std::shared_ptr<GuidedMap> map, YAML::Node resolved,
              TrustRegion trust = {})
      : base_(std::move(base)),
        map_(std::move(map)),
        resolved_(std::move(resolved)),
        trust_(trust),
        open_(trust.enabled() ? trust.initial : 0.0) {
    if (trust_.enabled()) map_->hold_beta(1.0 - open_);
  }
  double act(const Observation& x, bool explore) override { return base_->act(x, explore); }
  void observe(const Transition& t) override { base_->observe(t); }
  UpdateStats update() override { return base_->update(); }
  void on_evaluation(const EvalSummary& e) override {
    base_->on_evaluation(e);
    if (!trust_.enabled() || std::isnan(e.guide_mse)) return;
    open_ = trust_.next(open_, e.mse, e.guide_mse);
    map_->hold_beta(1.0 - open_);
  }
  // The acting state rides after the base learner's record.
  void save_checkpoint(const std::string& p) const override {
    base_->save_checkpoint(p);
    write_acting_state(p, {map_->beta(), open_}, std::ios::app);
  }
  void load_checkpoint(const std::string& p) override {
    base_->load_checkpoint(p);  // restores a scheduled beta from the env steps
    const auto s = get_acting_state(p);
    if (!s) {
      if (!trust_.enabled()) return;  // checkpoints from before the record: nothing else to restore
      throw ConfigError(p + ": no guided acting state at its end: the checkpoint was written " +
                        "before valverl recorded the trust region's state this way (retrain " +
                        "the run)");
    }
    if (!trust_.enabled()) return;
    open_ = s->open;
    map_->hold_beta(1.0 - open_);
  }
  // The base learner's policy file, and beside it the acting state: without it a reloaded PAG
  // policy would act as the guide alone (beta back at its start).
  void save_policy(const std::string& p) const override {
    base_->save_policy(p);
    const std::string state = acting_state_path(p);
    write_acting_state(state, {map_->beta(), open_}, std::ios::trunc);
  }
  void load_policy(const std::string& p) override {
    base_->load_policy(p);
    if (const auto s = read_guided_acting_state(p)) {
      map_->restore_beta(s->beta);
      open_ = s->open;
      return;
    }
    const std::string legacy = p + ".guided.yaml";  // policies saved before the record
    if (fs::exists(legacy)) {
      const YAML::Node n = load_yaml_file(legacy);
      const double beta = n["beta"] ? n["beta"].as<double>(-1.0) : -1.0;
      if (!(beta >= 0.0 && beta <= 1.0))
        throw ConfigError(legacy + ": key 'beta' must be a number in [0, 1]");
      map_->restore_beta(beta);
      return;
    }
    if (map_->beta_is_constant()) return;  // nothing to restore (pirl files before the state)
    throw ConfigError(acting_state_path(p) +
                      ": missing; a guided policy whose beta follows a schedule or a " +
                      "trust region needs it (valverl saves it with every guided policy; " +
                      "retrain runs made before it)");
  }
  std::string describe() const override { return base_->describe(); }
  YAML::Node resolved_config() const override { return resolved_; }
  Agent& base() { return *base_; }
  const GuidedMap& map() const { return *map_; }

 private:
  std::unique_ptr<Agent> base_;
  std::shared_ptr<GuidedMap> map_;
  YAML::Node resolved_;
  TrustRegion trust_;
  double open_;  // the trust region's open fraction of S(U)
};

std::shared_ptr<Guide> guide_for(const AgentContext& ctx) {
  return make_guide(GuideContext{ctx.guide, ctx.file, "guide", ctx.spec});
}

TargetMix mixing(std::shared_ptr<Guide> guide, double weight, int obs) {
  if (weight <= 0.0) return {};
  return [guide, weight, obs](const float* x, int n, float* lambda, float* u) {
    guide->control_batch(x, n, obs, u);
    for (int i = 0; i < n; ++i) lambda[i] = static_cast<float>(weight);
  };
}

}  // namespace

std::optional<GuidedActingState> read_guided_acting_state(const std::string& policy) {
  const std::string state = acting_state_path(policy);
  if (!fs::exists(state)) return std::nullopt;
  const auto s = get_acting_state(state);
  if (!s) throw ConfigError(state + ": not a guided acting-state file (damaged)");
  return s;
}

VALVERL_REGISTER_CONFIG(AgentRegistry, "pag", PagConfig,
                        [](const AgentContext& ctx) -> std::unique_ptr<Agent> {
                          // PAG's keys are read here; the rest of the section goes to the base
                          // learner.
                          YAML::Node own(YAML::NodeType::Map), rest(YAML::NodeType::Map);
                          const PagConfig defaults;
                          const auto own_keys = to_yaml(defaults);
                          for (const auto& kv : ctx.config) {
                            const std::string k = kv.first.Scalar();
                            (own_keys[k] ? own : rest)[k] = kv.second;
                          }
                          const auto c = read_config<PagConfig>(own, ctx.file, ctx.key);
                          rest["type"] = c.base;
                          AgentContext base_ctx = ctx;
                          base_ctx.config.reset(
                              rest);  // rebinds: `=` would write into the experiment's own node
                          auto guide = guide_for(ctx);
                          auto map = std::make_shared<GuidedMap>(
                              guide, c.phi, c.beta, ctx.spec.control, ctx.spec.observation_size());
                          auto base = BaseLearnerRegistry::instance().create(
                              c.base, ctx.file + ": key '" + ctx.key + ".base'", base_ctx, map,
                              mixing(guide, c.target_mixing, ctx.spec.observation_size()));
                          YAML::Node resolved = base->resolved_config();
                          for (const auto& kv : to_yaml(c)) resolved[kv.first.Scalar()] = kv.second;
                          return std::make_unique<GuidedAgent>(std::move(base), map, resolved);
                        });

VALVERL_REGISTER_CONFIG(
    AgentRegistry, "pirl", PiRlConfig, [](const AgentContext& ctx) -> std::unique_ptr<Agent> {
      const auto c = read_config<PiRlConfig>(ctx.config, ctx.file, ctx.key);
      auto guide = guide_for(ctx);
      auto map = std::make_shared<GuidedMap>(guide, c.eta, c.beta, ctx.spec.control,
                                             ctx.spec.observation_size());
      auto base = std::make_unique<Td3Agent>(c.td3, ctx.spec, ctx.seed, map, ctx.file);
      base->set_target_mix(mixing(guide, c.target_mixing, ctx.spec.observation_size()));
      base->set_critic_warmup(c.critic_warmup);
      base->set_q_filter(c.q_filter);
      return std::make_unique<GuidedAgent>(std::move(base), map, to_yaml(c), c.trust_region);
    });

}  // namespace valverl
