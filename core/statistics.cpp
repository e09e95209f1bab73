#include "core/statistics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "core/random.h"

namespace valverl {

double mean(const std::vector<double>& x) {
  if (x.empty()) return NAN;
  return std::accumulate(x.begin(), x.end(), 0.0) / x.size();
}

double standard_deviation(const std::vector<double>& x) {
  if (x.size() < 2) return 0.0;
  const double m = mean(x);
  double s = 0.0;
  for (double v : x) s += (v - m) * (v - m);
  return std::sqrt(s / (x.size() - 1));
}

double quantile(std::vector<double> x, double q) {
  if (x.empty()) return NAN;
  std::sort(x.begin(), x.end());
  const double pos = q * (x.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(pos));
  const double frac = pos - i;
  return i + 1 < x.size() ? x[i] * (1 - frac) + x[i + 1] * frac : x[i];
}

double interquartile_mean(std::vector<double> x) {
  const std::size_t n = x.size();
  if (n == 0) return NAN;
  std::sort(x.begin(), x.end());
  // Each sample covers [i/n, (i+1)/n) of the distribution; weight it by its overlap with
  // the middle half [0.25, 0.75).
  double sum = 0.0, weight = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double lo = std::max(0.25, double(i) / n), hi = std::min(0.75, double(i + 1) / n);
    if (hi > lo) {
      sum += (hi - lo) * x[i];
      weight += hi - lo;
    }
  }
  return sum / weight;
}

namespace {
Interval percentile_interval(std::vector<double>& stats, double confidence) {
  const double tail = (1.0 - confidence) / 2.0;
  return {quantile(stats, tail), quantile(stats, 1.0 - tail)};
}
}  // namespace

Interval bootstrap_ci(const std::vector<double>& x, double confidence, int resamples, uint64_t seed,
                      bool iqm) {
  return stratified_bootstrap_ci({x}, confidence, resamples, seed, iqm);
}

Interval stratified_bootstrap_ci(const std::vector<std::vector<double>>& groups, double confidence,
                                 int resamples, uint64_t seed, bool iqm) {
  std::size_t total = 0;
  for (const auto& g : groups) total += g.size();
  if (total == 0) return {NAN, NAN};
  Rng rng(seed);
  std::vector<double> stats(resamples), sample;
  sample.reserve(total);
  for (int b = 0; b < resamples; ++b) {
    sample.clear();
    for (const auto& g : groups)
      for (std::size_t k = 0; k < g.size(); ++k) sample.push_back(g[rng.below(g.size())]);
    stats[b] = iqm ? interquartile_mean(sample) : mean(sample);
  }
  return percentile_interval(stats, confidence);
}

double probability_less(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.empty() || y.empty()) return NAN;
  double wins = 0.0;
  for (double a : x)
    for (double b : y) wins += a < b ? 1.0 : (a == b ? 0.5 : 0.0);
  return wins / (double(x.size()) * double(y.size()));
}

}  // namespace valverl
