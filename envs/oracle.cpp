#include "envs/oracle.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace valverl {

namespace {
PlantParams frozen(PlantParams p) {
  p.friction_walk_std = 0.0;  // the future of the walk is not known
  p.sensor_noise = 0.0;       // rollouts score the true angle
  return p;
}
}  // namespace

MpcOracle::MpcOracle(const PlantParams& plant, double control_min, double control_max,
                     double period_s, const OracleConfig& c)
    : plant_(frozen(plant)), lo_(control_min), hi_(control_max), period_(period_s), c_(c),
      rng_(c.seed) {
  reset();
}

void MpcOracle::reset() {
  mean_.assign(c_.horizon, 0.5 * (lo_ + hi_));
  std_.assign(c_.horizon, c_.initial_std);
  samples_.assign(static_cast<std::size_t>(c_.population) * c_.horizon, 0.0);
  costs_.assign(c_.population, 0.0);
  order_.resize(c_.population);
}

double MpcOracle::rollout_cost(const PlantState& s0, const double* u, double reference) const {
  // The frozen plant draws no random numbers, but step() takes a generator.
  Rng unused(0);
  PlantState s = s0;
  double cost = 0.0;
  for (int h = 0; h < c_.horizon; ++h) {
    s = plant_.step(s, u[h], period_, unused);
    cost += std::abs(plant_.normalised_angle(s) - reference);
  }
  return cost;
}

double MpcOracle::control(const PlantState& state, double reference) {
  const int H = c_.horizon, N = c_.population;
  // Warm start: the previous plan shifted by one step, its spread reopened.
  std::rotate(mean_.begin(), mean_.begin() + 1, mean_.end());
  mean_.back() = mean_[H >= 2 ? H - 2 : 0];
  std::fill(std_.begin(), std_.end(), c_.initial_std);
  for (int it = 0; it < c_.iterations; ++it) {
    for (int n = 0; n < N; ++n) {
      double* u = &samples_[static_cast<std::size_t>(n) * H];
      for (int h = 0; h < H; ++h) {
        // Candidate 0 is the current mean itself, so the plan never gets worse.
        const double x = n == 0 ? mean_[h] : mean_[h] + std_[h] * rng_.normal();
        u[h] = std::clamp(x, lo_, hi_);
      }
      costs_[n] = rollout_cost(state, u, reference);
    }
    std::iota(order_.begin(), order_.end(), 0);
    std::partial_sort(order_.begin(), order_.begin() + c_.elites, order_.end(),
                      [&](int a, int b) { return costs_[a] < costs_[b]; });
    for (int h = 0; h < H; ++h) {
      double m = 0.0, v = 0.0;
      for (int e = 0; e < c_.elites; ++e) m += samples_[static_cast<std::size_t>(order_[e]) * H + h];
      m /= c_.elites;
      for (int e = 0; e < c_.elites; ++e) {
        const double d = samples_[static_cast<std::size_t>(order_[e]) * H + h] - m;
        v += d * d;
      }
      mean_[h] = m;
      std_[h] = std::max(c_.min_std, std::sqrt(v / c_.elites));
    }
  }
  // Apply the best sequence found, not only the elite mean.
  const double* best = &samples_[static_cast<std::size_t>(order_[0]) * H];
  return std::clamp(best[0], lo_, hi_);
}

}  // namespace valverl
