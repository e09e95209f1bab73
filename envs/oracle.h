// An oracle bound: sampling-based model-predictive control with privileged access to the
// simulator's full state (plate angle and speed, current, the command in flight, this
// moment's friction and winding temperature), rolling out copies of the exact plant.
//
// At every sample it runs the cross-entropy method over PWM sequences of `horizon` steps,
//   J(u_0..u_{H-1}) = sum_h (alpha_{h+1} - alpha_ref)^2   (cost: squared, the tables' MSE)
//                  or sum_h |alpha_{h+1} - alpha_ref|      (cost: abs, the training cost)
// from the true state, with the current reference held over the horizon (the oracle knows
// the valve, not the future of the schedule), and applies the first PWM of the best
// sequence found.
//
// Why it is shaped this way (measured, docs/oracle.md): with one free PWM
// per step, CEM's few samples spread over 20-40 dimensions and a longer horizon made the
// plan worse, not better. The optimal moves on this plant are a kick then a hold inside the
// friction band, so the sequence is move-blocked: `free_steps` single-step blocks, then blocks
// doubling in length to the horizon (1 s in 7 numbers by default). The first iteration also
// tries holding each of `hold_levels` PWMs, straight away or after a kick to either end of the
// range for the first 1..free_steps steps (9 x 7 = 63 candidates); the best sequence so far is
// always a candidate, so more iterations never make the plan worse. CEM then hands its best to a
// coordinate search (each block moved up and down, the step halved each pass), which finds
// the exact kick and hold levels that random samples only come near.
//
// The friction's random walk is frozen in the rollouts (its level is known, its future is
// not). It is the best cost we know how to reach on a scenario, an estimate of the
// achievable, not a proof of optimality.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "core/config.h"
#include "core/random.h"
#include "envs/valve_plant.h"

namespace valverl {

struct OracleConfig {
  int horizon = 20;              // control periods planned ahead
  int free_steps = 3;            // leading steps with a PWM of their own; then doubling blocks
  int population = 64;           // candidate sequences per iteration
  int elites = 8;                // best candidates refitting the sampling distribution
  int iterations = 4;            // CEM iterations per control step
  int hold_levels = 9;           // PWM levels held by the first iteration's structured candidates
  int refine_passes = 8;         // coordinate-search passes polishing the best sequence
  double initial_std = 0.3;      // PWM std of the first iteration's samples
  double min_std = 0.01;         // floor of the sampling std
  std::string cost = "squared";  // squared (the MSE the tables report) or abs (the task cost)
  uint64_t seed = 0;             // the planner's own sampling randomness

  template <class V>
  void visit(V& v) {
    v("horizon", horizon, "steps planned ahead", Range{1, 400});
    v("free_steps", free_steps, "leading steps with a PWM each, then doubling blocks",
      Range{1, 400});
    v("population", population, "candidates per CEM iteration", Range{2, 100000});
    v("elites", elites, "elite candidates", Range{1, 100000});
    v("iterations", iterations, "CEM iterations per step", Range{1, 100});
    v("hold_levels", hold_levels,
      "held PWM levels of the first iteration's kick-then-hold candidates", Range{1, 1000});
    v("refine_passes", refine_passes, "coordinate-search passes over the blocks after CEM",
      Range{0, 100});
    v("initial_std", initial_std, "initial sampling std (PWM)", Range{1e-4, 1.0});
    v("min_std", min_std, "floor of the sampling std (PWM)", Range{0.0, 1.0});
    v("cost", cost, "planning cost", OneOf{"squared", "abs"});
    v("seed", seed, "planner sampling seed", Range{0, 1e18});
  }
  void validate(const YamlReader& r) const {
    if (elites > population)
      r.fail("elites", "must not exceed population (" + std::to_string(population) + ")");
    if (hold_levels * (1 + 2 * free_steps) + 1 > population)
      r.fail("hold_levels",
             "must leave room in the population (" + std::to_string(population) + ")");
  }
  // "cem, horizon 20 (7 blocks), 48 x 4, squared": what the tables name.
  std::string describe() const;
};

class MpcOracle {
 public:
  MpcOracle(const PlantParams& plant, double control_min, double control_max, double period_s,
            const OracleConfig& c = {});
  // The PWM to apply now, from the true state and the current reference.
  double control(const PlantState& state, double reference);
  // Forget the warm start (a new episode).
  void reset();
  // Block lengths of the planned sequence (they sum to the horizon).
  const std::vector<int>& blocks() const { return blocks_; }
  // The last control()'s plan (PWM per step over the horizon) and its predicted cost J.
  const std::vector<double>& plan() const { return best_; }
  double planned_cost() const { return planned_cost_; }

 private:
  // The plan's cost, or, once its running cost passes `bound`, that running cost: the terms
  // are never negative, so such a plan cannot come under the bound any more. Pruning against
  // the current elites' worst cost leaves the elites, the plan and its cost exactly as
  // without it, at about half the rollouts' steps.
  double rollout_cost(const PlantState& s, const double* u, double reference,
                      double bound = INFINITY) const;
  // Polishes best_ (of cost best_cost) in place; returns its new cost.
  double refine(const PlantState& s, double reference, double best_cost);

  ValvePlant plant_;  // the valve's own model with its within-period randomness frozen
  double lo_, hi_, period_;
  OracleConfig c_;
  bool squared_;  // c_.cost == "squared", decided once: rollout_cost is the inner loop
  Rng rng_;
  std::vector<int> blocks_, block_of_;  // block lengths; the block of each step
  std::vector<double> best_, mean_, std_, samples_, costs_;
  std::vector<double>
      block_scratch_;  // per block: a sample's perturbation, then the elites' variance
  std::vector<double> elite_costs_;  // the iteration's best costs so far, ascending
  std::vector<int> order_;
  double planned_cost_ = 0.0;
};

}  // namespace valverl
