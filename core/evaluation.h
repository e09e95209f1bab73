// Running a controller on an env and scoring it with the paper's metric (section V):
//   mse = mean over all steps of (alpha_t - alpha_ref_t)^2
//   l2  = ||alpha - alpha_ref||_2 per episode, as the paper writes its "MSE", averaged
//         over episodes
//   mean_cost = mean of c_t = |alpha_t - alpha_ref_t|
// Episode k is run after reset(seed) once, so the same seed gives every controller the
// same references and the same valve randomness.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <string>

#include "core/env.h"
#include "core/run_log.h"

namespace valverl {

// A controller: the action for an observation (a callable returning a double is a
// single-input one).
using PolicyFn = std::function<Action(const Observation&)>;

struct EvalResult {
  double mse = 0.0;
  double l2 = 0.0;
  double mean_cost = 0.0;
  int episodes = 0;
  int64_t steps = 0;
  int64_t clamp_count = 0;
};

// The metric's sums over episodes, and the result they give (shared by every loop that
// scores episodes: evaluate() here, the on-board episodes in hardware/onboard.cpp).
class EvalTally {
 public:
  // One episode: its summed squared error, summed cost and step count.
  void add_episode(double sum_sq, double sum_cost, int64_t steps) {
    sum_sq_ += sum_sq;
    sum_cost_ += sum_cost;
    sum_l2_ += std::sqrt(sum_sq);
    steps_ += steps;
    ++episodes_;
  }
  EvalResult result() const {
    EvalResult out;
    out.episodes = episodes_;
    out.steps = steps_;
    out.mse = steps_ ? sum_sq_ / steps_ : 0.0;
    out.mean_cost = steps_ ? sum_cost_ / steps_ : 0.0;
    out.l2 = episodes_ ? sum_l2_ / episodes_ : 0.0;
    return out;
  }

 private:
  double sum_sq_ = 0.0, sum_cost_ = 0.0, sum_l2_ = 0.0;
  int64_t steps_ = 0;
  int episodes_ = 0;
};

// Runs `episodes` episodes; logs every step to `log` if given (one "episodes" row each).
EvalResult evaluate(Env& env, const PolicyFn& policy, int episodes, uint64_t seed,
                    RunLog* log = nullptr);

}  // namespace valverl
