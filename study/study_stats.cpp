#include "study/study_stats.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "core/config.h"
#include "core/evaluation.h"
#include "core/run_log.h"
#include "core/statistics.h"
#include "core/trainer.h"
#include "envs/oracle.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"
#include "study/guide_comparison.h"

namespace fs = std::filesystem;

namespace valverl {

namespace {

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open");
  return nlohmann::json::parse(in);
}

nlohmann::json summary(const std::vector<double>& x, const StatsOptions& o, uint64_t seed) {
  const Interval ci = bootstrap_ci(x, o.confidence, o.resamples, seed);
  return {{"n", x.size()},  {"mean", mean(x)}, {"std", standard_deviation(x)},
          {"ci_lo", ci.lo}, {"ci_hi", ci.hi},  {"iqm", interquartile_mean(x)},
          {"values", x}};
}

// MSE of the run's own guide (the reference controller: its `guide:` section, or the env's
// preset PI for an agent without one, core/trainer.h experiment_guide) and of the oracle (a
// valve task on the simulator: it reads the plant's state) on a training run's evaluation set.
struct Reference {
  double pi = NAN, oracle = NAN;
};

Reference reference_on_eval_set(const ExperimentConfig& c, const std::string& file, bool oracle) {
  Reference out;
  out.pi = guide_evaluation(c, file).mse;
  if (!oracle) return out;
  auto e = make_experiment_env(c, file, c.eval.schedule);
  auto* valve_env = dynamic_cast<ValveEnv*>(e.get());
  auto* sim = valve_env ? dynamic_cast<SimulatedValve*>(&valve_env->backend()) : nullptr;
  if (!sim) return out;
  const ValveParams& valve = valve_env->valve();
  MpcOracle mpc(valve.plant, valve.control_min, valve.control_max, e->period_s());
  out.oracle =
      evaluate(
          *e, [&](const Observation&) { return mpc.control(sim->state(), valve_env->reference()); },
          c.eval.episodes, c.eval.seed)
          .mse;
  return out;
}

// First training episode whose evaluation MSE is below target (-1: never). Strictly below:
// PI-RL starts as the PI and would otherwise "reach" it at episode 0.
double first_reaching(const std::vector<double>& episode, const std::vector<double>& mse,
                      double target) {
  for (std::size_t i = 0; i < mse.size(); ++i)
    if (mse[i] < target) return episode[i];
  return -1;
}

}  // namespace

nlohmann::json sweep_statistics(const std::string& dir, const StatsOptions& o) {
  const nlohmann::json manifest = read_json(dir + "/manifest.json");
  const SeedProtocol protocol = o.protocol ? *o.protocol : manifest_protocol(manifest);
  // The seed set of a job's tags: a controller has no training seed.
  auto set_of = [&](const nlohmann::json& tags) -> std::string {
    if (!tags.contains("seed") || tags["seed"].is_null()) return kNoTrainingSeed;
    return protocol.role(tags["seed"].get<int>());
  };
  // (agent, valve, scenario, seed set) -> values over seeds, and those seeds
  using Key = std::tuple<std::string, std::string, std::string, std::string>;
  std::map<Key, std::vector<double>> finals;
  std::map<Key, std::vector<int>> final_seeds;
  std::set<std::pair<std::string, std::string>> rows;  // (agent, seed set)
  std::set<std::string> valves, scenarios, learner_sets;
  int missing = 0;
  for (const auto& job : manifest["jobs"]) {
    if (job["kind"] != "eval") continue;
    const std::string done = job["done"];
    if (!fs::exists(done)) {
      ++missing;
      continue;
    }
    const auto& t = job["tags"];
    const auto r = read_json(done);
    const std::string agent = tag_label(t), valve = t["valve"], scenario = t["scenario"],
                      set = set_of(t);
    const Key key{agent, valve, scenario, set};
    finals[key].push_back(r["mse"].get<double>());
    if (set != kNoTrainingSeed) {
      final_seeds[key].push_back(t["seed"].get<int>());
      learner_sets.insert(set);
    }
    rows.insert({agent, set});
    valves.insert(valve);
    scenarios.insert(scenario);
  }
  auto seeds_of = [&](const Key& k) {
    auto it = final_seeds.find(k);
    std::vector<int> v = it == final_seeds.end() ? std::vector<int>{} : it->second;
    std::sort(v.begin(), v.end());
    return v;
  };
  nlohmann::json out;
  out["sweep"] = manifest["name"];
  out["protocol"] = protocol.to_json();
  out["missing_evaluations"] = missing;
  out["final"] = nlohmann::json::array();
  uint64_t seed = 0;
  for (const auto& [key, values] : finals) {
    auto s = summary(values, o, ++seed);
    s["agent"] = std::get<0>(key);
    s["valve"] = std::get<1>(key);
    s["scenario"] = std::get<2>(key);
    s["seed_set"] = std::get<3>(key);
    s["seeds"] = seeds_of(key);
    out["final"].push_back(s);
  }

  // Across valves: per-valve means' mean and std (the paper's Fig. 3 bars), and a CI that
  // resamples seeds within each valve (stratified bootstrap).
  out["across_valves"] = nlohmann::json::array();
  out["probabilities"] = nlohmann::json::array();
  // The rows compared with one another: one seed set's learners and every controller.
  std::vector<std::string> compared_sets(learner_sets.begin(), learner_sets.end());
  if (compared_sets.empty()) compared_sets.push_back(kNoTrainingSeed);
  for (const auto& scenario : scenarios) {
    for (const auto& [agent, set] : rows) {
      std::vector<std::vector<double>> strata;
      std::vector<double> valve_means, pooled;
      std::set<int> seeds;
      for (const auto& valve : valves) {
        auto it = finals.find({agent, valve, scenario, set});
        if (it == finals.end()) continue;
        strata.push_back(it->second);
        valve_means.push_back(mean(it->second));
        pooled.insert(pooled.end(), it->second.begin(), it->second.end());
        for (int k : seeds_of({agent, valve, scenario, set})) seeds.insert(k);
      }
      if (strata.empty()) continue;
      const Interval ci = stratified_bootstrap_ci(strata, o.confidence, o.resamples, ++seed);
      out["across_valves"].push_back({{"agent", agent},
                                      {"scenario", scenario},
                                      {"seed_set", set},
                                      {"seeds", std::vector<int>(seeds.begin(), seeds.end())},
                                      {"valves", strata.size()},
                                      {"mean", mean(valve_means)},
                                      {"std", standard_deviation(valve_means)},
                                      {"ci_lo", ci.lo},
                                      {"ci_hi", ci.hi},
                                      {"iqm", interquartile_mean(pooled)}});
    }
    for (const auto& compared : compared_sets) {
      // label -> its seed set in this comparison
      std::map<std::string, std::string> members;
      std::set<int> seeds;
      for (const auto& [agent, set] : rows)
        if (set == compared || set == kNoTrainingSeed) members[agent] = set;
      for (const auto& [key, values] : final_seeds)
        if (std::get<2>(key) == scenario && std::get<3>(key) == compared)
          seeds.insert(values.begin(), values.end());
      auto find = [&](const std::string& x, const std::string& valve) {
        auto m = members.find(x);
        return m == members.end() ? finals.end() : finals.find({x, valve, scenario, m->second});
      };
      // P(X beats Y) on a valve, averaged over the valves where both were run.
      auto prob = [&](const std::string& x, const std::string& y) -> nlohmann::json {
        std::vector<double> per_valve;
        for (const auto& valve : valves) {
          auto a = find(x, valve), b = find(y, valve);
          if (a != finals.end() && b != finals.end())
            per_valve.push_back(probability_less(a->second, b->second));
        }
        if (per_valve.empty()) return nullptr;
        return mean(per_valve);
      };
      nlohmann::json p = {{"scenario", scenario},
                          {"seed_set", compared},
                          {"seeds", std::vector<int>(seeds.begin(), seeds.end())}};
      p["pirl_beats_td3"] = prob("pirl", "td3");
      p["pirl_beats_pi"] = prob("pirl", "pi");
      p["td3_beats_pi"] = prob("td3", "pi");
      p["oracle_beats_pi"] = prob("oracle", "pi");
      // Every ordered pair of the compared rows, whatever their names.
      for (const auto& [x, xs] : members)
        for (const auto& [y, ys] : members)
          if (x != y) p["beats"][x][y] = prob(x, y);
      // How far from the oracle: mean MSE / oracle MSE, per valve, averaged.
      for (const auto& [agent, set] : members) {
        if (agent == "oracle") continue;
        std::vector<double> ratio;
        for (const auto& valve : valves) {
          auto a = find(agent, valve), b = find("oracle", valve);
          if (a != finals.end() && b != finals.end())
            ratio.push_back(mean(a->second) / mean(b->second));
        }
        if (!ratio.empty()) p["mse_over_oracle"][agent] = mean(ratio);
      }
      out["probabilities"].push_back(p);
    }
  }

  // Sample efficiency from the training runs' learning curves.
  out["sample_efficiency"] = nlohmann::json::array();
  std::map<std::string, Reference> references;                       // by valve and eval set
  using RunKey = std::tuple<std::string, std::string, std::string>;  // label, valve, seed set
  std::map<RunKey, std::vector<nlohmann::json>> by_agent_valve;
  for (const auto& job : manifest["jobs"]) {
    if (job["kind"] != "train") continue;
    const std::string run_dir = job["args"][5];
    const std::string h5 = run_dir + "/run.h5";
    if (!fs::exists(run_dir + "/DONE") || !fs::exists(h5)) continue;
    const std::string cfg_file = run_dir + "/config.yaml";
    const ExperimentConfig c = load_experiment(load_yaml_file(cfg_file), cfg_file);
    const std::string env = env_key(c.env, cfg_file);
    // The runs that share an env, a guide and an evaluation set share their references.
    const std::string key = yaml_to_string(c.env) + "|" + yaml_to_string(experiment_guide(c)) +
                            "|" + c.eval.schedule + "|" + std::to_string(c.eval.episodes) + "|" +
                            std::to_string(c.eval.seed);
    if (!references.count(key))
      references[key] = reference_on_eval_set(c, cfg_file, o.reference_controllers);
    const Reference ref = references[key];
    const auto episode = read_column(h5, "tables/eval/episode");
    const auto mse = read_column(h5, "tables/eval/mse");
    by_agent_valve[{tag_label(job["tags"]), env, set_of(job["tags"])}].push_back(
        {{"seed", job["tags"]["seed"]},
         {"pi_mse", ref.pi},
         {"oracle_mse", ref.oracle},
         {"final_eval_mse", mse.empty() ? NAN : mse.back()},
         {"episodes_to_pi", first_reaching(episode, mse, ref.pi)},
         {"episodes_to_oracle_10pct",
          std::isfinite(ref.oracle) ? first_reaching(episode, mse, 1.1 * ref.oracle) : -1.0},
         {"budget", c.episodes}});
  }
  for (const auto& [key, runs] : by_agent_valve) {
    std::vector<double> to_pi, to_oracle, final_mse;
    std::vector<int> seeds;
    int pi_missed = 0, oracle_missed = 0;
    for (const auto& r : runs) {
      const double a = r["episodes_to_pi"], b = r["episodes_to_oracle_10pct"];
      if (a >= 0)
        to_pi.push_back(a);
      else
        ++pi_missed;
      if (b >= 0)
        to_oracle.push_back(b);
      else
        ++oracle_missed;
      final_mse.push_back(r["final_eval_mse"]);
      seeds.push_back(r["seed"]);
    }
    std::sort(seeds.begin(), seeds.end());
    out["sample_efficiency"].push_back(
        {{"agent", std::get<0>(key)},
         {"valve", std::get<1>(key)},
         {"seed_set", std::get<2>(key)},
         {"seeds", seeds},
         {"runs", runs},
         {"pi_mse", runs.front()["pi_mse"]},
         {"oracle_mse", runs.front()["oracle_mse"]},
         {"episodes_to_pi_median",
          to_pi.empty() ? nlohmann::json() : nlohmann::json(quantile(to_pi, 0.5))},
         {"runs_never_reaching_pi", pi_missed},
         {"episodes_to_oracle_10pct_median",
          to_oracle.empty() ? nlohmann::json() : nlohmann::json(quantile(to_oracle, 0.5))},
         {"runs_never_within_10pct_of_oracle", oracle_missed},
         {"final_eval_mse", summary(final_mse, o, ++seed)}});
  }

  // Each training run against its guide on its own references: safety and cumulative cost.
  std::map<RunKey, std::vector<GuidedRun>> guided;
  for (const auto& job : manifest["jobs"]) {
    if (job["kind"] != "train") continue;
    const std::string run_dir = job["args"][5];
    if (!fs::exists(run_dir + "/DONE") || !fs::exists(run_dir + "/run.h5")) continue;
    GuidedRun g = read_guided_run(run_dir + "/run.h5");
    guided[{g.label, g.valve, protocol.role(static_cast<int>(g.seed))}].push_back(std::move(g));
  }
  out["safety"] = nlohmann::json::array();
  out["cumulative_cost"] = nlohmann::json::array();
  for (const auto& [key, runs] : guided) {
    std::vector<int> seeds;
    for (const auto& r : runs) seeds.push_back(static_cast<int>(r.seed));
    std::sort(seeds.begin(), seeds.end());
    auto s = safety_summary(runs, o.safety_bound, o.resamples, ++seed, o.ratio_at);
    s["agent"] = std::get<0>(key);
    s["valve"] = std::get<1>(key);
    s["seed_set"] = std::get<2>(key);
    s["seeds"] = seeds;
    out["safety"].push_back(s);
    auto c = cumulative_cost_summary(runs, o.cumulative_at, 10, o.resamples, ++seed);
    c["agent"] = std::get<0>(key);
    c["valve"] = std::get<1>(key);
    c["seed_set"] = std::get<2>(key);
    c["seeds"] = runs.size();  // a count here, as tools/compare_sweeps.py reads it
    c["seed_list"] = seeds;
    out["cumulative_cost"].push_back(c);
  }
  return out;
}

}  // namespace valverl
