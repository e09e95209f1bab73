// Guided learning: PAG (Daoudi et al. 2023, "RL with guides"; HEBO RLLG/agents/algos/pag.py)
// over any base learner, and PI-RL, the throttle-valve paper's configuration of it
// (section IV, eq. 6):
//
//   control     u_k = clamp_U_k(guide_k(x) + (1 - beta) phi |U_k|/2 tanh(.)_k)   (acting)
//               on every input channel k: guide(x) is the guide's Action (the channel it
//               drives, the others at their held values, agents/guides/guide.h), and one phi
//               for all channels, each perturbation a fraction phi of its own range
//   losses      use beta = 0: the actor learns the perturbation it will eventually apply
//   beta        starts at `beta.initial` and is multiplied by `beta.decay` every
//               `beta.every_steps` env steps, down to `beta.min`
//   target      y = c + gamma (1 - d) [lambda(x') Q'(x', guide(x')) + (1 - lambda(x')) Q'(x', u')]
//               with lambda(x') = target_mixing * guide.confidence(x')
//
// One guided agent over any base learner (agents/off_policy.h: td3, sac, crossq, ...); `pirl`
// is its preset with the paper's settings (base td3, beta fixed at 0, no target mixing, the
// actor's output layer zeroed so that it starts as the guide), `eta` its name for phi:
//
//   agent: {type: pag, base: sac, phi: 0.5, beta: {initial: 1, decay: 0.9, every_steps: 5000},
//           target_mixing: 1, ...base learner's keys...}
//   agent: {type: pirl, eta: 0.5, ...td3's keys...}
//
// The safety mechanisms, each one key of either form, all off by default (the paper's PI-RL),
// over any base through its Q-function interface (OffPolicyAgent::q_value):
//   critic_warmup   N critic-only gradient steps before the first actor step, acting as the
//                   guide plus exploration noise meanwhile (residual RL, Silver et al. 2018)
//   beta            PAG's ramp of S(U), as above
//   trust_region    S(U) opens after each evaluation below `ratio` x the guide's MSE and
//                   closes after one above it (acting: (1 - beta) = open): by `step`, or by
//                   the factors `growth` / `shrink` down to a `floor` that keeps it testable
//   q_filter        act as the guide wherever max Q'(x, guide + xi) >= max Q'(x, guide)
//                   (costs: the perturbation must lower the pessimistic cost-to-go)
//   target_mixing   PAG's confidence-mixed critic target, as above
//   assurance       runtime assurance (agents/assurance.h): a decision module, shared with
//                   the firmware, gives the guide every tick whose learned control would take
//                   the episode's cost past (1 + alpha) the guide's, predicted on an ARX the
//                   run identifies from its own first episodes (no copy of the plant)
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "agents/control_map.h"
#include "agents/guides/guide.h"
#include "agents/off_policy.h"
#include "core/agent.h"
#include "core/config.h"
#include "core/registry.h"

namespace valverl {

struct BetaSchedule {
  double initial = 1.0;        // reference: beta = 1 (the first actions are the guide's)
  double decay = 0.9;          // reference configs: 0.7-0.9
  int64_t every_steps = 5000;  // reference: every 50 epochs; here in env steps (50 episodes)
  double min = 0.0;

  template <class V>
  void visit(V& v) {
    v("initial", initial, "beta at the start (1: act as the guide)", Range{0.0, 1.0});
    v("decay", decay, "factor applied to beta every `every_steps`", Range{0.0, 1.0});
    v("every_steps", every_steps, "env steps between decays", Range{1, 1e12});
    v("min", min, "lowest beta", Range{0.0, 1.0});
  }
  double at(int64_t env_steps) const;
};

// S(U) opened by the evaluations (the trainer's on_evaluation): open = 1 - beta.
//
// Two rules. Additive (`step`): open +- step, clamped to [floor, 1]. Multiplicative (`growth`
// > 1): open x growth after a good evaluation, x shrink after a bad one, in [floor, 1]: the
// radius update of trust-region methods (Nocedal & Wright, Numerical Optimization, 2nd ed.
// 2006, Alg. 4.1: x2 on a successful step, x1/4 on a poor one), whose radius never reaches
// zero, and PPO's adaptive KL coefficient (Schulman et al. 2017, sec. 4: x2 / x1/2). Why a
// floor: a closed region (open 0) acts exactly as the guide, so every evaluation equals the
// guide's, which is no evidence either way and the region never reopens (docs/safety.md,
// "Ablation"). At floor > 0 each evaluation still measures, at
// a small and safe scale, whether the actor's perturbation helps, and the region reopens as
// soon as it does.
struct TrustRegion {
  double step = 0.0;      // additive rule; 0: off
  double growth = 1.0;    // multiplicative rule; 1: off
  double shrink = 0.5;    // multiplicative rule: the factor after a bad evaluation
  double floor = 0.0;     // lowest open fraction (0: the region can close for good)
  double initial = 0.25;  // open fraction at the start: room to show an improvement
  double ratio = 1.0;     // an evaluation below ratio x the guide's MSE widens S(U)

  template <class V>
  void visit(V& v) {
    v("step", step,
      "additive rule: open fraction added (removed) per good (bad) evaluation; 0: off",
      Range{0.0, 1.0});
    v("growth", growth,
      "multiplicative rule: factor on the open fraction after a good evaluation (1: off; "
      "trust-region methods use 2)",
      Range{1.0, 1e3});
    v("shrink", shrink, "multiplicative rule: factor on the open fraction after a bad evaluation",
      Range{0.0, 1.0});
    v("floor", floor,
      "lowest open fraction: above 0 the evaluations keep testing the actor, so S(U) reopens",
      Range{0.0, 1.0});
    v("initial", initial, "open fraction of S(U) at the start", Range{0.0, 1.0});
    v("ratio", ratio,
      "an evaluation MSE below ratio x the guide's widens S(U), above it narrows, equal holds",
      Range{0.0, 1e6});
  }
  bool enabled() const { return step > 0.0 || growth > 1.0; }
  // The open fraction after an evaluation.
  double next(double open, double mse, double guide_mse) const;
};

// What a guided agent needs beyond its base learner's networks to act as it did: the acting
// beta and the trust region's open fraction. One versioned record (agents/guided.cpp), at the
// end of every guided checkpoint and in the policy's companion file `POLICY.guided`.
struct GuidedActingState {
  double beta = 0.0;
  double open = 0.0;  // the trust region's open fraction (0 when it is off)
};

// The acting state saved with the guided policy file `policy` (its companion `POLICY.guided`);
// none if the policy has no companion (its beta is then its schedule's constant). ConfigError
// naming the file if the companion is damaged. For readers of a finished run, e.g. the exporter.
std::optional<GuidedActingState> read_guided_acting_state(const std::string& policy);

// The guided control map (agents/control_map.h), channel by channel around the guide's Action.
class GuidedMap : public ControlMap {
 public:
  // `ranges`: every input channel's (action_ranges(spec)).
  GuidedMap(std::shared_ptr<Guide> guide, double phi, const BetaSchedule& beta,
            std::vector<ControlRange> ranges, int obs_size);
  GuidedMap(std::shared_ptr<Guide> guide, double phi, const BetaSchedule& beta,
            const ControlRange& range, int obs_size)
      : GuidedMap(std::move(guide), phi, beta, std::vector<ControlRange>{range}, obs_size) {}
  using ControlMap::to_control;
  int channels() const override { return static_cast<int>(ranges_.size()); }
  void to_control(const float* x, const float* a, int n, float* u, float* du_da) const override;
  void to_control(const Observation& x, const double* a, Action& u) const override;
  double search_half_width(int channel = 0) const override { return h_[channel]; }
  // The guide's Action for n observations: channels() floats a row.
  void guide_batch(const float* x, int n, float* u) const;
  std::string describe() const override;
  // beta changes only where the ramp steps (every `every_steps`): pow only there.
  void on_env_step(int64_t env_steps) override {
    if (held_) return;
    const int64_t k = env_steps / schedule_.every_steps;
    if (k == ramp_k_) return;
    ramp_k_ = k;
    beta_ = schedule_.at(env_steps);
  }
  double beta() const { return beta_; }
  // Sets beta and stops following the schedule (the trust region drives it).
  void hold_beta(double beta) {
    held_ = true;
    beta_ = beta;
  }
  // A loaded policy acts with the beta it was saved with, not the schedule's start.
  void restore_beta(double beta) {
    beta_ = beta;
    ramp_k_ = -1;  // a later env step recomputes it from the schedule
  }
  bool beta_is_constant() const {
    return !held_ && (schedule_.initial == schedule_.min || schedule_.decay == 1.0);
  }
  const Guide& guide() const { return *guide_; }

 private:
  std::shared_ptr<Guide> guide_;
  double phi_;
  BetaSchedule schedule_;
  double beta_;
  bool held_ = false;
  int64_t ramp_k_ = 0;  // the ramp's step index beta_ was computed for
  std::vector<ControlRange> ranges_;
  int obs_;
  std::vector<double> h_;         // phi |U_k| / 2
  mutable std::vector<float> g_;  // the guide's driven control, a row each
};

// The Q-filter over any base learner (agents/off_policy.h): act with a = 0 (the guide)
// wherever the base's critics do not expect the actor's a to lower the cost-to-go,
// Q(x, u(x, a)) >= Q(x, u(x, 0)), Q the base's pessimistic estimate (q_value).
ActionFilter q_filter(OffPolicyAgent& base, const ControlMap& map);

}  // namespace valverl
