#include "agents/guided.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "agents/assurance.h"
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
                     std::vector<ControlRange> ranges, int obs_size)
    : guide_(std::move(guide)),
      phi_(phi),
      schedule_(beta),
      beta_(beta.at(0)),
      ranges_(std::move(ranges)),
      obs_(obs_size) {
  for (const auto& r : ranges_) h_.push_back(phi * 0.5 * r.width());
}

void GuidedMap::guide_batch(const float* x, int n, float* u) const {
  const int m = channels();
  if (m == 1) return guide_->control_batch(x, n, obs_, u);
  if (static_cast<int>(g_.size()) < n) g_.resize(n);
  guide_->control_batch(x, n, obs_, g_.data());
  const int j = guide_->channel();
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < m; ++k)
      u[m * i + k] = k == j ? g_[i] : static_cast<float>(guide_->held()[k]);
}

void GuidedMap::to_control(const float* x, const float* a, int n, float* u, float* du_da) const {
  const int m = channels();
  if (static_cast<int>(g_.size()) < n * m) g_.resize(static_cast<std::size_t>(n) * m);
  if (m == 1)
    guide_->control_batch(x, n, obs_, g_.data());
  else
    guide_batch(x, n, u);  // the guide's action first, then each channel's perturbation of it
  const float* g = m == 1 ? g_.data() : u;
  // du/da passes straight through the clamp to U: a perturbation pushing past a saturated
  // guide still gets the critic's gradient at the boundary and is pulled back.
  for (int k = 0; k < m; ++k) {
    const float h = static_cast<float>(h_[k]);
    const float lo = static_cast<float>(ranges_[k].min), hi = static_cast<float>(ranges_[k].max);
    for (int i = 0; i < n; ++i) {
      u[m * i + k] = std::clamp(g[m * i + k] + h * a[m * i + k], lo, hi);
      if (du_da) du_da[m * i + k] = h;
    }
  }
}

void GuidedMap::to_control(const Observation& x, const double* a, Action& u) const {
  if (channels() == 1) {
    u = ranges_[0].clamp(guide_->control(x) + (1.0 - beta_) * h_[0] * a[0]);
    return;
  }
  u = guide_->control_action(x);
  for (int k = 0; k < channels(); ++k) u[k] = ranges_[k].clamp(u[k] + (1.0 - beta_) * h_[k] * a[k]);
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
constexpr uint64_t kAssuranceMagic = 0x5255534153534152ull;  // "RASSASUR"

void put_acting_state(std::ostream& o, const GuidedActingState& s) {
  put(o, s.beta);
  put(o, s.open);
  put(o, kStateVersion);
  put(o, kStateMagic);
}

// The record at the end of `path`; none if the file does not end with one (a checkpoint
// of a format without it); ConfigError naming the file if it is unreadable or damaged.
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

// The safety mechanisms (agents/guided.h), flat in either form's section.
struct Safety {
  int64_t critic_warmup = 0;  // Silver et al. 2018: critic-only steps before the actor's
  TrustRegion trust_region;
  bool q_filter = false;
  AssuranceConfig assurance;

  template <class V>
  void visit(V& v) {
    v("critic_warmup", critic_warmup,
      "gradient steps training only the critics before the first actor step; meanwhile the "
      "agent acts as its actor (the guide) plus exploration noise, not uniformly (0: off)",
      Range{0, 1e12});
    v("trust_region", trust_region,
      "S(U) opens only while evaluations stay at most ratio x the guide's MSE (step 0: off)");
    v("q_filter", q_filter,
      "act as the guide wherever the critics expect no lower cost-to-go from the perturbation");
    v("assurance", assurance,
      "runtime assurance (Simplex with a conservative cost budget; agents/assurance.h): an ARX "
      "identified from the run's first episodes predicts the guide's cost, and the guide acts "
      "for any tick whose learned control would take the episode past (1 + alpha) of it");
  }
  void validate(const YamlReader& r, const BetaSchedule& beta) const {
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

// The guided agent's own keys; every other key of the section is the base learner's.
struct PagConfig {
  static constexpr const char* kDocNote =
      "every other key of the section goes to the base learner named by `base` (see base.*); "
      "the guide is the experiment's `guide:` section (see guide.*)";
  std::string type = "pag";
  std::string base = "td3";
  double phi = 0.5;  // reference grid: 0.5, 0.7, 0.9 (the paper's eta)
  BetaSchedule beta;
  double target_mixing = 1.0;  // reference: lambda = use_local = 1 where the guide is trusted
  Safety safety;

  template <class V>
  void visit(V& v) {
    v("type", type, "agent type (registered name)");
    v("base", base, "the base learner (a registered base: td3, sac, crossq, ...)");
    v("phi", phi,
      "perturbation half-range as a fraction of |U|/2, one for every input channel (each of its "
      "own |U_k|/2; reference: 0.5-0.9)",
      Range{0.0, 1.0});
    v("beta", beta, "the perturbation's ramp: acting uses (1 - beta) phi");
    v("target_mixing", target_mixing, "weight of the guide's next action in the critic target",
      Range{0.0, 1.0});
    safety.visit(v);
  }
  void validate(const YamlReader& r) const { safety.validate(r, beta); }
};

// The preset PI-RL (section IV): the guided agent over td3, td3's keys and eta flat in one
// mapping as the paper runs it, beta 0 and no target mixing unless the section says so.
struct PiRlConfig {
  static constexpr const char* kDocNote =
      "the guided agent (pag) over td3 with PI-RL's defaults: td3's keys, eta (pag's phi), and "
      "the safety mechanisms (critic_warmup, beta, trust_region, q_filter, target_mixing, "
      "assurance: all off by default, the paper's PI-RL); the guide is the experiment's `guide:` "
      "section (see guide.*)";
  Td3Config td3;
  double eta = 0.5;   // S(U) half-width as a fraction of |U|/2 (section IV: 0.5)
  BetaSchedule beta;  // PAG's ramp; initial 0: the whole S(U) from the start
  double target_mixing = 0.0;
  Safety safety;
  PiRlConfig() {
    td3.type = "pirl";
    td3.zero_init_output = true;  // the output layer starts at zero: PI-RL starts as the PI
    beta.initial = 0.0;           // the paper applies the whole perturbation from the start
  }
  template <class V>
  void visit(V& v) {
    td3.visit(v);
    v("eta", eta,
      "perturbation half-range as a fraction of |U|/2, one for every input channel (each of its "
      "own |U_k|/2; pag's phi)",
      Range{0.0, 1.0});
    v("beta", beta, "PAG's ramp of S(U): acting uses (1 - beta) eta (initial 0: off)");
    v("target_mixing", target_mixing,
      "weight of the guide's next action in the critic target (PAG's lambda; 0: off)",
      Range{0.0, 1.0});
    safety.visit(v);
  }
  void validate(const YamlReader& r) const {
    td3.validate(r);
    safety.validate(r, beta);
  }
  // The guided agent's keys this preset stands for.
  PagConfig guided() const {
    PagConfig g;
    g.type = "pirl";
    g.phi = eta;
    g.beta = beta;
    g.target_mixing = target_mixing;
    g.safety = safety;
    return g;
  }
};

// The base learner built with the guided map, recorded under the guided agent's own config.
class GuidedAgent : public Agent {
 public:
  GuidedAgent(std::unique_ptr<OffPolicyAgent> base, std::shared_ptr<GuidedMap> map,
              YAML::Node resolved, const Safety& safety,
              std::unique_ptr<RuntimeAssurance> assurance)
      : base_(std::move(base)),
        map_(std::move(map)),
        resolved_(std::move(resolved)),
        safety_(safety),
        open_(trust().enabled() ? trust().initial : 0.0),
        assurance_(std::move(assurance)) {
    base_->set_critic_warmup(safety.critic_warmup);
    if (safety.q_filter) base_->set_action_filter(q_filter(*base_, *map_));
    if (trust().enabled()) map_->hold_beta(1.0 - open_);
  }
  Action act(const Observation& x, bool explore) override {
    if (!assurance_) return base_->act(x, explore);
    const auto learner = [&] { return base_->act(x, explore)[0]; };  // one channel (assured)
    const auto guide = [&] { return map_->to_control(x, 0.0); };
    return explore ? assurance_->act_training(x, learner, guide)
                   : assurance_->act_greedy(x, learner, guide);
  }
  void observe(const Transition& t) override {
    base_->observe(t);
    if (assurance_) assurance_->observe(t);
  }
  // A run the guard holds to its guide never hands the learner a tick: training it would be
  // work for nothing.
  UpdateStats update() override {
    if (assurance_ && assurance_->guarded()) return {};
    return base_->update();
  }
  void on_evaluation(const EvalSummary& e) override {
    base_->on_evaluation(e);
    if (!trust().enabled() || std::isnan(e.guide_mse)) return;
    open_ = trust().next(open_, e.mse, e.guide_mse);
    map_->hold_beta(1.0 - open_);
  }
  // The acting state rides after the base learner's record.
  // With runtime assurance its record sits between the two: its payload, its size, a magic.
  void save_checkpoint(const std::string& p) const override {
    base_->save_checkpoint(p);
    if (assurance_) {
      std::ostringstream record;
      assurance_->save(record);
      const std::string bytes = record.str();
      std::ofstream o(p, std::ios::binary | std::ios::app);
      o.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      put(o, static_cast<uint64_t>(bytes.size()));
      put(o, kAssuranceMagic);
      o.close();
      if (!o) throw ConfigError(p + ": the runtime-assurance record cannot be written");
    }
    write_acting_state(p, {map_->beta(), open_}, std::ios::app);
  }
  void load_checkpoint(const std::string& p) override {
    base_->load_checkpoint(p);  // restores a scheduled beta from the env steps
    if (assurance_) load_assurance(p);
    const auto s = get_acting_state(p);
    if (!s) {
      if (!trust().enabled()) return;  // checkpoints from before the record: nothing to restore
      throw ConfigError(p + ": no guided acting state at its end: the checkpoint was written " +
                        "before valverl recorded the trust region's state this way (retrain " +
                        "the run)");
    }
    if (!trust().enabled()) return;
    open_ = s->open;
    map_->hold_beta(1.0 - open_);
  }
  // The base learner's policy file, and beside it the acting state: without it a reloaded PAG
  // policy would act as the guide alone (beta back at its start). A Q-filtered policy acts on
  // its critics too, so it carries them (`POLICY.critics`, the base's networks).
  // With runtime assurance the decision module's parameters too (`POLICY.assurance`): the
  // module is part of the deployed controller.
  void save_policy(const std::string& p) const override {
    base_->save_policy(p);
    write_acting_state(acting_state_path(p), {map_->beta(), open_}, std::ios::trunc);
    if (safety_.q_filter) base_->save_state_file(p + ".critics");
    if (assurance_) {
      const std::string path = p + ".assurance";
      if (assurance_->assured()) {
        assurance_->write_policy_file(path);
      } else {
        std::ofstream o(path);
        o << "calibrated: false  # saved before the calibration ended: the policy acts as the "
             "guide\n";
        if (!o) throw ConfigError(path + ": cannot be written");
      }
    }
  }
  void load_policy(const std::string& p) override {
    base_->load_policy(p);
    if (assurance_) {
      const std::string path = p + ".assurance";
      if (!fs::exists(path))
        throw ConfigError(path + ": missing; a policy trained with agent.assurance acts with " +
                          "its decision module, whose parameters are saved beside it (retrain, " +
                          "or evaluate with agent.assurance.enabled: false for the actor alone)");
      const YAML::Node n = load_yaml_file(path);
      if (!(n["calibrated"] && !n["calibrated"].as<bool>(true))) assurance_->load_policy_file(path);
    }
    if (safety_.q_filter) {
      const std::string critics = p + ".critics";
      if (!fs::exists(critics))
        throw ConfigError(critics + ": missing; a policy with agent.q_filter acts on its " +
                          "critics, saved beside it (retrain, or evaluate with " +
                          "agent.q_filter: false for the actor alone)");
      base_->load_state_file(critics);
    }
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

 private:
  const TrustRegion& trust() const { return safety_.trust_region; }
  void load_assurance(const std::string& p) {
    std::ifstream i(p, std::ios::binary);
    if (!i) throw ConfigError(p + ": cannot be read");
    i.seekg(0, std::ios::end);
    const std::streamoff end = i.tellg();
    const std::streamoff tail = kStateBytes + 2 * static_cast<std::streamoff>(sizeof(uint64_t));
    uint64_t size = 0, magic = 0;
    if (end >= tail) {
      i.seekg(end - tail);
      get(i, size);
      get(i, magic);
    }
    if (!i || magic != kAssuranceMagic || static_cast<std::streamoff>(size) > end - tail)
      throw ConfigError(p + ": no runtime-assurance record before its end: the checkpoint was " +
                        "written without agent.assurance (resume with the run's own config)");
    i.seekg(end - tail - static_cast<std::streamoff>(size));
    assurance_->load(i, p);
  }
  std::unique_ptr<OffPolicyAgent> base_;
  std::shared_ptr<GuidedMap> map_;
  YAML::Node resolved_;
  Safety safety_;
  double open_;  // the trust region's open fraction of S(U)
  std::unique_ptr<RuntimeAssurance> assurance_;
};

TargetMix mixing(std::shared_ptr<GuidedMap> map, double weight) {
  if (weight <= 0.0) return {};
  return [map, weight](const float* x, int n, float* lambda, float* u) {
    map->guide_batch(x, n, u);
    for (int i = 0; i < n; ++i) lambda[i] = static_cast<float>(weight);
  };
}

// The guided agent of either form: the guide from the experiment, the guided map, the base
// built by `make_base` with that map and the target mix, and the safety mechanisms on it.
// `resolved` empty: the base's resolved config with the guided keys over it.
using BaseFactory =
    std::function<std::unique_ptr<OffPolicyAgent>(std::shared_ptr<ControlMap>, TargetMix)>;
std::unique_ptr<Agent> make_guided(const AgentContext& ctx, const PagConfig& c,
                                   const BaseFactory& make_base, YAML::Node resolved) {
  const int obs = ctx.spec.observation_size();
  // The decision module's model is the single-input ARX of section III-A: it is not
  // generalised to several channels, so an env with more is refused here, at the edge.
  if (c.safety.assurance.enabled && ctx.spec.action_size() > 1)
    throw ConfigError(fmt::format(
        "{}: key '{}.assurance.enabled': runtime assurance takes an env of one input channel; "
        "env '{}' has {} (set it false, or drive a single-input env)",
        ctx.file, ctx.key, ctx.spec.name, ctx.spec.action_size()));
  std::shared_ptr<Guide> guide = make_guide(GuideContext{ctx.guide, ctx.file, "guide", ctx.spec});
  auto map = std::make_shared<GuidedMap>(guide, c.phi, c.beta, action_ranges(ctx.spec), obs);
  auto base = make_base(map, mixing(map, c.target_mixing));
  if (!resolved || resolved.IsNull()) {
    resolved = base->resolved_config();
    for (const auto& kv : to_yaml(c)) resolved[kv.first.Scalar()] = kv.second;
  }
  std::unique_ptr<RuntimeAssurance> assurance;
  if (c.safety.assurance.enabled) {
    // The decision module simulates the guide's PI on the identified ARX: it needs its gains.
    const auto* pi = dynamic_cast<const PiGuide*>(guide.get());
    if (!pi)
      throw ConfigError(ctx.file + ": key '" + ctx.key + ".assurance.enabled': runtime " +
                        "assurance simulates a PI guide (guide type 'pi'), not " +
                        guide->describe());
    const double guard = c.safety.assurance.guard;
    if (guard > 0 && guard < 1)  // each episode's own fit never leaves more than the run's ARX
      throw ConfigError(fmt::format(
          "{}: key '{}.assurance.guard': {} would stop every run; 0 (off) or a ratio of at least "
          "1 (the run's ARX residual over the calibration episodes' own fits)",
          ctx.file, ctx.key, guard));
    const std::string who = ctx.file + ": " + ctx.key + ".assurance";
    assurance = std::make_unique<RuntimeAssurance>(
        c.safety.assurance,
        AssuredGuide{pi->gains(), ctx.spec.control, PiLayout::from(ctx.spec, who),
                     ctx.spec.find("supply"), ctx.guide["supply_compensation"].as<bool>(false)},
        map->search_half_width(), ctx.seed);
  }
  return std::make_unique<GuidedAgent>(std::move(base), map, resolved, c.safety,
                                       std::move(assurance));
}

}  // namespace

std::optional<GuidedActingState> read_guided_acting_state(const std::string& policy) {
  const std::string state = acting_state_path(policy);
  if (!fs::exists(state)) return std::nullopt;
  const auto s = get_acting_state(state);
  if (!s) throw ConfigError(state + ": not a guided acting-state file (damaged)");
  return s;
}

ActionFilter q_filter(OffPolicyAgent& base, const ControlMap& map) {
  return [&base, &map](const Observation& x, const float* xf, float* a) {
    // The acting controls of a and of a = 0, judged by the pessimistic (cost) estimate.
    const int m = map.channels();
    double ad[kMaxActionSize], zero[kMaxActionSize] = {};
    for (int k = 0; k < m; ++k) ad[k] = a[k];
    Action ua, ug;
    map.to_control(x, ad, ua);
    map.to_control(x, zero, ug);
    float u[2][kMaxActionSize];
    for (int k = 0; k < m; ++k) {
      u[0][k] = static_cast<float>(ua[k]);
      u[1][k] = static_cast<float>(ug[k]);
    }
    float q[2];
    for (int k = 0; k < 2; ++k) base.q_value(xf, u[k], 1, &q[k]);
    if (!(q[0] < q[1])) std::fill(a, a + m, 0.0f);
  };
}

VALVERL_REGISTER_CONFIG(AgentRegistry, "pag", PagConfig,
                        [](const AgentContext& ctx) -> std::unique_ptr<Agent> {
                          // The guided agent's keys are read here; the rest of the section goes to
                          // the base.
                          YAML::Node own(YAML::NodeType::Map), rest(YAML::NodeType::Map);
                          const auto own_keys = to_yaml(PagConfig{});
                          for (const auto& kv : ctx.config) {
                            const std::string k = kv.first.Scalar();
                            (own_keys[k] ? own : rest)[k] = kv.second;
                          }
                          const auto c = read_config<PagConfig>(own, ctx.file, ctx.key);
                          rest["type"] = c.base;
                          AgentContext base_ctx = ctx;
                          base_ctx.config.reset(
                              rest);  // rebinds: `=` would write into the experiment's own node
                          return make_guided(
                              ctx, c,
                              [&](std::shared_ptr<ControlMap> map, TargetMix mix) {
                                return BaseLearnerRegistry::instance().create(
                                    c.base, ctx.file + ": key '" + ctx.key + ".base'", base_ctx,
                                    std::move(map), std::move(mix));
                              },
                              YAML::Node());
                        });

// PI-RL: the guided agent's preset over td3.
VALVERL_REGISTER_CONFIG(
    AgentRegistry, "pirl", PiRlConfig, [](const AgentContext& ctx) -> std::unique_ptr<Agent> {
      const auto c = read_config<PiRlConfig>(ctx.config, ctx.file, ctx.key);
      return make_guided(
          ctx, c.guided(),
          [&](std::shared_ptr<ControlMap> map, TargetMix mix) -> std::unique_ptr<OffPolicyAgent> {
            return std::make_unique<Td3Agent>(c.td3, ctx, std::move(map), std::move(mix));
          },
          to_yaml(c));
    });

}  // namespace valverl
