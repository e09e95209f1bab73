// An oracle bound: sampling-based model-predictive control with privileged access to the
// simulator's full state (plate angle and speed, current, the command in flight, this
// moment's friction and winding temperature), rolling out copies of the exact plant.
//
// At every sample it runs the cross-entropy method over PWM sequences of `horizon` steps:
//   J(u_0..u_{H-1}) = sum_h |alpha_{h+1} - alpha_ref|  (the task's cost, true angle)
// from the true state, with the current reference held over the horizon (the oracle knows
// the valve, not the future of the schedule), and applies the first PWM of the best mean.
// The friction's random walk is frozen in the rollouts (its level is known, its future is
// not). It is the best cost we know how to reach on a scenario, an estimate of the achievable,
// not a proof of optimality: a controller may beat it, e.g. by anticipating friction changes.
#pragma once

#include <vector>

#include "core/config.h"
#include "core/random.h"
#include "envs/valve_plant.h"

namespace valverl {

struct OracleConfig {
  int horizon = 10;        // steps (50 ms) planned ahead
  int population = 64;     // candidate sequences per iteration
  int elites = 8;          // best candidates refitting the sampling distribution
  int iterations = 3;      // CEM iterations per control step
  double initial_std = 0.15;  // PWM std of the first iteration's samples
  double min_std = 0.01;   // floor of the sampling std
  uint64_t seed = 0;       // the planner's own sampling randomness

  template <class V>
  void visit(V& v) {
    v("horizon", horizon, "steps planned ahead", Range{1, 200});
    v("population", population, "candidates per CEM iteration", Range{2, 100000});
    v("elites", elites, "elite candidates", Range{1, 100000});
    v("iterations", iterations, "CEM iterations per step", Range{1, 100});
    v("initial_std", initial_std, "initial sampling std (PWM)", Range{1e-4, 1.0});
    v("min_std", min_std, "floor of the sampling std (PWM)", Range{0.0, 1.0});
    v("seed", seed, "planner sampling seed", Range{0, 1e18});
  }
  void validate(const YamlReader& r) const {
    if (elites > population) r.fail("elites", "must not exceed population (" + std::to_string(population) + ")");
  }
};

class MpcOracle {
 public:
  MpcOracle(const PlantParams& plant, double control_min, double control_max, double period_s,
            const OracleConfig& c = {});
  // The PWM to apply now, from the true state and the current reference.
  double control(const PlantState& state, double reference);
  // Forget the warm start (a new episode).
  void reset();

 private:
  double rollout_cost(const PlantState& s, const double* u, double reference) const;

  ValvePlant plant_;  // the valve's own model with its within-period randomness frozen
  double lo_, hi_, period_;
  OracleConfig c_;
  Rng rng_;
  std::vector<double> mean_, std_, samples_, costs_;
  std::vector<int> order_;
};

}  // namespace valverl
