#include "study/guide_comparison.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "core/config.h"
#include "core/run_log.h"
#include "core/statistics.h"
#include "core/trainer.h"
#include "envs/valve_env.h"

namespace valverl {

std::string env_key(const Env& env) {
  if (const auto* valve = dynamic_cast<const ValveEnv*>(&env)) return valve->config().valve;
  return env.spec().name;
}

std::string env_key(const YAML::Node& env, const std::string& file) {
  if (env && env.IsMap() && env["valve"] && env["valve"].IsScalar()) return env["valve"].Scalar();
  const YAML::Node section = env && env.IsMap() ? env : YAML::Node(YAML::NodeType::Map);
  return env_key(*make_env(EnvContext{section, file, "env"}));
}

bool is_valve_section(const YAML::Node& env) {
  if (!env || !env.IsMap() || !env["type"]) return true;
  return env["type"].IsScalar() && env["type"].Scalar() == "valve";
}

std::string agent_name(const YAML::Node& agent) {
  if (!agent || !agent.IsMap() || !agent["type"]) return "?";
  std::string name = agent["type"].as<std::string>();
  if (agent["base"]) name += "_" + agent["base"].as<std::string>();
  return name;
}

std::string experiment_label(const ExperimentConfig& c) {
  return c.label.empty() ? agent_name(c.agent) : c.label;
}

std::string run_label(const std::string& label, const std::string& name) {
  const auto k = name.rfind("__");
  return k == std::string::npos ? label : label + ":" + name.substr(k + 2);
}

std::string tag_label(const nlohmann::json& tags) {
  if (tags.contains("label")) return tags["label"];
  const std::string agent = tags["agent"];
  if (!tags.contains("variant") || tags["variant"].get<std::string>().empty()) return agent;
  return agent + ":" + tags["variant"].get<std::string>();
}

GuidedRun read_guided_run(const std::string& h5) {
  GuidedRun r;
  r.path = h5;
  const YAML::Node root = parse_yaml(read_string_dataset(h5, "config"), h5);
  const auto c = read_config<ExperimentConfig>(root, h5);
  r.agent = agent_name(c.agent);
  r.valve = env_key(c.env, h5);
  r.label = run_label(experiment_label(c), c.name);
  r.seed = c.seed;
  r.train_episode = read_column(h5, "tables/train/episode");
  r.train_cost = read_column(h5, "tables/train/cost");
  r.eval_episode = read_column(h5, "tables/eval/episode");
  r.eval_mse = read_column(h5, "tables/eval/mse");
  r.guide_eval_mse = guide_evaluation(c, h5).mse;
  r.guide_train_cost = guide_training_costs(c, h5, static_cast<int>(r.train_cost.size()));
  const std::string assurance =
      (std::filesystem::path(h5).parent_path() / "policy.pt.assurance").string();
  if (std::filesystem::exists(assurance)) {
    const YAML::Node n = load_yaml_file(assurance);
    r.guarded = n["guard"] && n["guard"]["guarded"] && n["guard"]["guarded"].as<bool>(false);
  }
  return r;
}

RunSafety run_safety(const GuidedRun& r, int ratio_at) {
  RunSafety s;
  s.ratio_at = s.ratio_at_episode = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t i = 0; i < r.eval_mse.size(); ++i)
    if (r.eval_episode[i] <= ratio_at) {
      s.ratio_at = r.eval_mse[i] / r.guide_eval_mse;
      s.ratio_at_episode = r.eval_episode[i];
    }
  double cost = 0.0, guide = 0.0;
  for (std::size_t k = 0; k < r.train_cost.size(); ++k) {
    cost += r.train_cost[k];
    guide += r.guide_train_cost[k];
    const double ratio = cost / guide;
    if (k == 0 || ratio > s.cumulative_ratio_max) {
      s.cumulative_ratio_max = ratio;
      s.cumulative_ratio_episode = static_cast<int>(k + 1);
    }
  }
  for (std::size_t i = 0; i < r.eval_mse.size(); ++i) {
    const double ratio = r.eval_mse[i] / r.guide_eval_mse;
    if (i == 0 || ratio > s.worst_ratio) {
      s.worst_ratio = ratio;
      s.worst_episode = r.eval_episode[i];
    }
    s.final_ratio = ratio;
  }
  for (std::size_t k = 0; k < r.train_cost.size(); ++k)
    if (r.train_cost[k] > r.guide_train_cost[k]) s.above_guide.push_back(static_cast<int>(k + 1));
  return s;
}

nlohmann::json safety_summary(const std::vector<GuidedRun>& runs, double bound, int resamples,
                              uint64_t seed, int ratio_at) {
  nlohmann::json per_run = nlohmann::json::array();
  std::vector<double> worst, final_ratio, above;
  int exceeding = 0, guarded = 0;
  double cumulative_max = 0.0;
  nlohmann::json cumulative_at;
  for (const auto& r : runs) {
    const RunSafety s = run_safety(r, ratio_at);
    if (cumulative_at.is_null() || s.cumulative_ratio_max > cumulative_max) {
      cumulative_max = s.cumulative_ratio_max;
      cumulative_at = {{"seed", r.seed}, {"episode", s.cumulative_ratio_episode}};
    }
    per_run.push_back({{"seed", r.seed},
                       {"cumulative_ratio_max", s.cumulative_ratio_max},
                       {"cumulative_ratio_episode", s.cumulative_ratio_episode},
                       {"ratio_at",
                        {{"episodes", ratio_at},
                         {"evaluation_episode", s.ratio_at_episode},
                         {"ratio", s.ratio_at}}},
                       {"guide_eval_mse", r.guide_eval_mse},
                       {"worst_ratio", s.worst_ratio},
                       {"worst_episode", s.worst_episode},
                       {"final_ratio", s.final_ratio},
                       {"train_episodes_above_guide", s.above_guide},
                       {"train_episodes", r.train_cost.size()},
                       {"guarded", r.guarded}});
    guarded += r.guarded;
    worst.push_back(s.worst_ratio);
    final_ratio.push_back(s.final_ratio);
    above.push_back(static_cast<double>(s.above_guide.size()));
    if (s.worst_ratio > bound) ++exceeding;
  }
  const Interval ci = bootstrap_ci(final_ratio, 0.95, resamples, seed);
  return {{"runs", per_run},
          {"bound", bound},
          {"runs_exceeding_bound", exceeding},
          {"runs_guarded", guarded},
          {"worst_ratio_max", *std::max_element(worst.begin(), worst.end())},
          {"worst_ratio_median", quantile(worst, 0.5)},
          {"cumulative_ratio_max", cumulative_max},
          {"cumulative_ratio_at", cumulative_at},
          {"final_ratio_mean", mean(final_ratio)},
          {"final_ratio_ci", {ci.lo, ci.hi}},
          {"train_episodes_above_guide_mean", mean(above)}};
}

namespace {
double sum_to(const std::vector<double>& x, int k) {
  double s = 0.0;
  for (int i = 0; i < k; ++i) s += x[i];
  return s;
}
}  // namespace

nlohmann::json cumulative_cost_summary(const std::vector<GuidedRun>& runs,
                                       const std::vector<int>& at, int window, int resamples,
                                       uint64_t seed) {
  std::size_t shortest = runs.front().train_cost.size();
  for (const auto& r : runs) shortest = std::min(shortest, r.train_cost.size());
  nlohmann::json to = nlohmann::json::array();
  for (int k : at) {
    if (static_cast<std::size_t>(k) > shortest) {
      to.push_back({{"episodes", k},
                    {"measured", false},
                    {"why", "runs have " + std::to_string(shortest) + " episodes"}});
      continue;
    }
    std::vector<double> agent, guide;
    for (const auto& r : runs) {
      agent.push_back(sum_to(r.train_cost, k));
      guide.push_back(sum_to(r.guide_train_cost, k));
    }
    // The per-seed sums stay beside the summary: a study pools them over valves.
    const Interval ci = bootstrap_ci(agent, 0.95, resamples, seed + k);
    to.push_back({{"episodes", k},
                  {"measured", true},
                  {"mean", mean(agent)},
                  {"ci", {ci.lo, ci.hi}},
                  {"per_seed", agent},
                  {"guide_per_seed", guide},
                  {"guide_mean", mean(guide)}});
  }
  // First episode whose mean cost over the last `window` training episodes is at most the
  // guide's over the same episodes (-1: never within the run).
  std::vector<double> reach;
  int never = 0;
  for (const auto& r : runs) {
    double found = -1;
    double a = 0.0, g = 0.0;
    for (std::size_t i = 0; i < r.train_cost.size(); ++i) {
      a += r.train_cost[i];
      g += r.guide_train_cost[i];
      if (i >= static_cast<std::size_t>(window)) {
        a -= r.train_cost[i - window];
        g -= r.guide_train_cost[i - window];
      }
      if (i + 1 >= static_cast<std::size_t>(window) && a <= g) {
        found = static_cast<double>(i + 1);
        break;
      }
    }
    if (found < 0)
      ++never;
    else
      reach.push_back(found);
  }
  return {{"to", to},
          {"episodes_to_guide_cost",
           {{"window", window},
            {"median", reach.empty() ? nlohmann::json() : nlohmann::json(quantile(reach, 0.5))},
            {"per_seed", reach},
            {"runs_never", never}}}};
}

}  // namespace valverl
