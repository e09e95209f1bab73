#include "study/curves.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <tuple>

#include "core/config.h"
#include "core/statistics.h"
#include "study/guide_comparison.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

using Run = GuidedRun;

struct Group {
  std::vector<Run> runs;
};

std::vector<Run> find_runs(const fs::path& dir) {
  std::vector<Run> out;
  if (!fs::is_directory(dir)) throw ConfigError(dir.string() + ": not a directory");
  std::vector<fs::path> files;
  for (const auto& e :
       fs::recursive_directory_iterator(dir, fs::directory_options::follow_directory_symlink))
    if (e.is_regular_file() && e.path().filename() == "run.h5") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    try {
      out.push_back(read_guided_run(f.string()));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "curves: skipping %s (%s)\n", f.c_str(), e.what());
    }
  }
  return out;
}

// Per-episode mean and CI over seeds of one column, up to the shortest run.
struct Curve {
  std::vector<double> episode, mean, lo, hi;
};
Curve aggregate(const std::vector<std::vector<double>>& ys, const std::vector<double>& x,
                int smooth) {
  Curve c;
  std::size_t n = x.size();
  for (const auto& y : ys) n = std::min(n, y.size());
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<double> v;
    for (const auto& y : ys) {
      // Moving average over the last `smooth` episodes of each seed, then across seeds.
      const std::size_t from = i + 1 >= static_cast<std::size_t>(smooth) ? i + 1 - smooth : 0;
      double s = 0;
      for (std::size_t k = from; k <= i; ++k) s += y[k];
      v.push_back(s / (i + 1 - from));
    }
    const Interval ci = bootstrap_ci(v, 0.95, 1000, i);
    c.episode.push_back(x[i]);
    c.mean.push_back(mean(v));
    c.lo.push_back(ci.lo);
    c.hi.push_back(ci.hi);
  }
  return c;
}

}  // namespace

nlohmann::json learning_curves(const std::string& dir, const CurvesOptions& o) {
  const int smooth = std::max(1, o.smooth);
  const auto runs = find_runs(dir);
  if (runs.empty()) throw ConfigError(dir + ": no run.h5 files found");

  // (valve, agent, seed set)
  std::map<std::tuple<std::string, std::string, std::string>, Group> groups;
  for (const auto& run : runs)
    groups[{run.valve, run.label, o.protocol.role(static_cast<int>(run.seed))}].runs.push_back(run);
  const double bound = o.bound;

  // The guide's final evaluation MSE per valve, over all its runs (it does not learn): the
  // default bar to reach.
  std::map<std::string, double> guide_mse;
  {
    std::map<std::string, std::vector<double>> v;
    for (const auto& [key, g] : groups)
      if (std::get<1>(key) == "guide")
        for (const auto& run : g.runs) v[std::get<0>(key)].push_back(run.eval_mse.back());
    for (const auto& [valve, x] : v) guide_mse[valve] = mean(x);
  }

  nlohmann::json out = nlohmann::json::array();
  for (const auto& [key, g] : groups) {
    std::vector<double> finals;
    std::vector<int> seed_list;
    for (const auto& run : g.runs) {
      finals.push_back(run.eval_mse.back());
      seed_list.push_back(static_cast<int>(run.seed));
    }
    std::sort(seed_list.begin(), seed_list.end());
    const Interval ci = bootstrap_ci(finals, 0.95, 2000, 0);
    double target = std::numeric_limits<double>::quiet_NaN();
    if (o.target_mse)
      target = *o.target_mse;
    else if (guide_mse.count(std::get<0>(key)))
      target = guide_mse[std::get<0>(key)];
    // First evaluation at or below the target, per seed.
    std::vector<double> reach;
    for (const auto& run : g.runs)
      for (std::size_t i = 0; i < run.eval_mse.size(); ++i)
        if (run.eval_mse[i] < target) {  // strictly: PI-RL starts exactly at the guide
          reach.push_back(run.eval_episode[i]);
          break;
        }
    // The cost paid while learning (area under the training curve), per seed.
    std::vector<double> paid;
    for (const auto& run : g.runs) {
      double sum = 0;
      for (double x : run.train_cost) sum += x;
      paid.push_back(sum);
    }
    std::vector<std::vector<double>> costs, evals;
    for (const auto& run : g.runs) {
      costs.push_back(run.train_cost);
      evals.push_back(run.eval_mse);
    }
    const Curve train = aggregate(costs, g.runs[0].train_episode, smooth);
    const Curve eval = aggregate(evals, g.runs[0].eval_episode, 1);
    const int episodes = train.episode.empty() ? 0 : static_cast<int>(train.episode.back());
    const nlohmann::json safety = safety_summary(g.runs, bound, 2000, 0);
    const nlohmann::json cumulative =
        cumulative_cost_summary(g.runs, {50, 100, 500, 2500}, 10, 2000, 0);
    nlohmann::json j = {
        {"valve", std::get<0>(key)},
        {"agent", std::get<1>(key)},
        {"seeds", g.runs.size()},
        {"seed_set", std::get<2>(key)},
        {"seed_list", seed_list},
        {"episodes", episodes},
        {"final_eval_mse",
         {{"mean", mean(finals)}, {"lo", ci.lo}, {"hi", ci.hi}, {"per_seed", finals}}},
        {"training_cost_total", {{"mean", mean(paid)}, {"per_seed", paid}}},
        {"target_mse", std::isnan(target) ? nlohmann::json(nullptr) : nlohmann::json(target)},
        {"episodes_to_target",
         {{"median",
           reach.empty() ? nlohmann::json(nullptr) : nlohmann::json(quantile(reach, 0.5))},
          {"mean", reach.empty() ? nlohmann::json(nullptr) : nlohmann::json(mean(reach))},
          {"per_seed", reach},
          {"seeds_reaching", reach.size()}}},
        {"safety", safety},
        {"cumulative_cost", cumulative},
        {"train_cost",
         {{"smooth", smooth},
          {"episode", train.episode},
          {"mean", train.mean},
          {"lo", train.lo},
          {"hi", train.hi}}},
        {"eval_mse",
         {{"episode", eval.episode}, {"mean", eval.mean}, {"lo", eval.lo}, {"hi", eval.hi}}}};
    out.push_back(j);
  }
  return out;
}

}  // namespace valverl
