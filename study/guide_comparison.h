// A training run measured against its guide, from its run.h5 alone:
//
//   safety      worst over the run of eval MSE / guide's eval MSE, the guide evaluated on
//               the same references (the run's `eval:` env, schedule, episodes and seed), and
//               the training episodes whose cost exceeded the guide's on the same references
//               (training_episode_seed): both exact, recomputed, never a stored constant;
//   cumulative  the training cost summed to episode K (the paper's Fig. 5 metric), and the
//               first episode whose moving-average cost is at most the guide's over the same
//               episodes.
//
// The guide is the run's `guide:` section, or the env's preset PI (the paper's published
// gains unless the valve file has its own) for an agent without one (core/trainer.h,
// experiment_guide). A run's env is keyed by env_key: the valve, or the env's spec name.
#pragma once

#include <yaml-cpp/yaml.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace valverl {

struct ExperimentConfig;
class Env;

struct GuidedRun {
  std::string path;          // run.h5
  std::string label;         // agent type, ":variant" for a sweep variant (name "<exp>__<variant>")
  std::string agent, valve;  // valve: the env's key (env_key)
  uint64_t seed = 0;
  std::vector<double> train_episode, train_cost, eval_episode, eval_mse;
  double guide_eval_mse = 0.0;
  std::vector<double> guide_train_cost;  // per training episode, the same references
  // Runtime assurance's guard held the run to its guide (POLICY.assurance beside run.h5).
  bool guarded = false;
};

// Reads a run and evaluates its guide on the run's references.
GuidedRun read_guided_run(const std::string& run_h5);

// The name a study keys an env's results by: a valve task's `valve` (valve1, a parameter
// file), else the env's spec name (arx(valve1), ...).
std::string env_key(const Env& env);
// The same from an `env:` section (its `valve` key if it has one; else the env it builds).
std::string env_key(const YAML::Node& env, const std::string& file);
// Whether an `env:` section is the valve task (type valve, the default), which the valve-only
// commands (`eval --valve`, the controllers of a sweep) describe by its valve alone.
bool is_valve_section(const YAML::Node& env);

// The agent an experiment's `agent:` section names: its type, PAG with its base learner
// (pag_sac, pag_td3: different rows of a study); "?" without a type.
std::string agent_name(const YAML::Node& agent);
// An experiment's label in a study's tables: its `label`, else agent_name.
std::string experiment_label(const ExperimentConfig& c);
// The label a sweep gives a run: the experiment's label, or "label:variant" when its name is
// "<experiment>__<variant>" (sweep variants).
std::string run_label(const std::string& label, const std::string& name);

// A sweep job's row from its manifest tags: its `label` (sweep.cpp); in manifests written
// before labels, the agent, "agent:variant" for a sweep variant.
std::string tag_label(const nlohmann::json& tags);

// The safety numbers of one run.
struct RunSafety {
  double worst_ratio = 0.0;      // max over evaluations of eval MSE / guide's
  double worst_episode = 0.0;    // where
  double final_ratio = 0.0;      // the last evaluation's
  std::vector<int> above_guide;  // training episodes (1-based) costing more than the guide's
  // max over episodes K of (training cost summed to K) / (the guide's on the same references):
  // the conservative-exploration budget's ratio (Garcelon et al., AISTATS 2020), and its K
  double cumulative_ratio_max = 0.0;
  int cumulative_ratio_episode = 0;
  // eval MSE / guide's at the evaluation of episode `ratio_at` (the last one at or before it;
  // NaN if none), and that evaluation's episode
  double ratio_at = 0.0;
  double ratio_at_episode = 0.0;
};
RunSafety run_safety(const GuidedRun& r, int ratio_at = 100);

// Over the seeds of one (label, valve): per-run numbers, and how many runs ever exceed
// `bound` x the guide.
nlohmann::json safety_summary(const std::vector<GuidedRun>& runs, double bound, int resamples,
                              uint64_t seed, int ratio_at = 100);
// Cumulative training cost to each of `at` (mean, 95 % bootstrap CI over seeds, the guide's
// on the same references, per seed), "not measured" where the runs are shorter; and episodes to the
// guide's training cost (moving average over `window` episodes).
nlohmann::json cumulative_cost_summary(const std::vector<GuidedRun>& runs,
                                       const std::vector<int>& at, int window, int resamples,
                                       uint64_t seed);

}  // namespace valverl
