#include "study/tune_search.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <set>
#include <vector>

#include "core/config.h"
#include "core/trainer.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

// What a trial scores: a column of the run's `eval` table (docs/run-format.md).
struct TuneObjective {
  std::string metric = "mse";
  std::string direction = "minimize";
  int last = 1;

  template <class V>
  void visit(V& v) {
    v("metric", metric, "column of the runs' eval table", OneOf{"mse", "l2", "mean_cost"});
    v("direction", direction, "minimize or maximize the metric", OneOf{"minimize", "maximize"});
    v("last", last, "the objective averages the metric over this many last evaluations",
      Range{1, 1000});
  }
};

struct TuneSampler {
  std::string type = "tpe";
  int seed = 0;
  int n_startup_trials = 5;
  bool multivariate = false;

  template <class V>
  void visit(V& v) {
    v("type", type, "Optuna sampler", OneOf{"tpe", "random"});
    v("seed", seed, "sampler seed", Range{0, 2147483647});
    v("n_startup_trials", n_startup_trials, "random trials before TPE models the space (TPE)",
      Range{0, 1e6});
    v("multivariate", multivariate, "TPE over the joint space instead of per parameter");
  }
};

// Optuna's MedianPruner: a trial stops when its intermediate value is worse than the median
// of the earlier trials' at the same episode.
struct TunePruner {
  std::string type = "median";
  int n_startup_trials = 3;
  int n_warmup_steps = 0;
  int interval_steps = 1;

  template <class V>
  void visit(V& v) {
    v("type", type, "Optuna pruner (none: every trial runs its whole budget)",
      OneOf{"median", "none"});
    v("n_startup_trials", n_startup_trials, "trials that complete before any is pruned",
      Range{0, 1e6});
    v("n_warmup_steps", n_warmup_steps, "episodes of a trial before it may be pruned",
      Range{0, 1e9});
    v("interval_steps", interval_steps, "prune only every this many reports", Range{1, 1e6});
  }
};

struct TuneSearch {
  std::string name;        // the study's name (default: the file's stem)
  std::string experiment;  // relative to the search file
  int episodes = 100;
  int chunk = 25;
  std::vector<int> seeds{0};
  std::vector<std::string> set;
  TuneObjective objective;
  TuneSampler sampler;
  TunePruner pruner;
  YAML::Node params;

  template <class V>
  void visit(V& v) {
    v("name", name, "study name (default: the search file's stem)");
    v("experiment", experiment, "experiment file every trial trains, relative to this file");
    v("episodes", episodes, "training budget of each trial run", Range{1, 1e9});
    v("chunk", chunk,
      "episodes per resumable training chunk: the pruner sees the eval table after each",
      Range{1, 1e9});
    v("seeds", seeds, "training seeds of each trial (the objective is their mean)",
      Range{0, 2147483647});
    v("set", set, "overrides applied to every trial (key=value)");
    v("objective", objective, "what a trial scores");
    v("sampler", sampler, "how parameters are proposed");
    v("pruner", pruner, "how unpromising trials are stopped");
    v("params", params, "key path -> {type: float|int|categorical, low, high, log, step, choices}");
  }
};

[[noreturn]] void fail(const std::string& file, const std::string& key, const std::string& what) {
  throw ConfigError(file + ": key '" + key + "': " + what);
}

std::string scalar_text(const YAML::Node& n) {
  if (n.IsScalar()) return n.Scalar();
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

double number(const std::string& file, const std::string& key, const YAML::Node& n) {
  if (!n || !n.IsScalar()) fail(file, key, "is required (a number)");
  try {
    return n.as<double>();
  } catch (const YAML::Exception&) {
    fail(file, key, "value '" + n.Scalar() + "' is not a number");
  }
}

// Loads the experiment with `sets` applied, as `valverl train --set` does.
ExperimentConfig probe(const fs::path& experiment, const std::vector<std::string>& sets) {
  YAML::Node root = load_yaml_file(experiment.string());
  apply_overrides(root, sets);
  return load_experiment(root, experiment.string());
}

// One parameter's spec, checked and resolved (defaults filled in); each value it can take is
// loaded into the experiment once, so a key the agent does not have, or a bound outside the
// key's own range, is an error here and not in the middle of a study.
nlohmann::json resolve_param(const std::string& file, const std::string& key,
                             const YAML::Node& spec, const fs::path& experiment,
                             const std::vector<std::string>& fixed) {
  const std::string k = "params." + key;
  for (const char* forbidden : {"episodes", "seed", "name", "eval"})
    if (key == forbidden || key.rfind(std::string(forbidden) + ".", 0) == 0)
      fail(file, k,
           "cannot be searched: the budget, the seed and the evaluation are the study's, the "
           "same for every trial (set them with the top-level keys episodes, seeds, set)");
  if (!spec || !spec.IsMap())
    fail(file, k, "expected a mapping {type: float|int|categorical, ...}");
  static const std::set<std::string> known = {"type", "low", "high", "log", "step", "choices"};
  for (const auto& kv : spec)
    if (!known.count(kv.first.as<std::string>()))
      fail(file, k + "." + kv.first.as<std::string>(),
           "unknown key (known keys here: choices, high, log, low, step, type)");
  const std::string type = spec["type"] ? scalar_text(spec["type"]) : "";
  nlohmann::json p = {{"key", key}, {"type", type}};
  std::vector<std::string> probes;
  if (type == "float" || type == "int") {
    const double lo = number(file, k + ".low", spec["low"]);
    const double hi = number(file, k + ".high", spec["high"]);
    if (!(lo < hi))
      fail(file, k,
           "low (" + shortest_repr(lo) + ") must be below high (" + shortest_repr(hi) + ")");
    bool log = false;
    if (spec["log"]) try {
        log = spec["log"].as<bool>();
      } catch (const YAML::Exception&) {
        fail(file, k + ".log", "value '" + scalar_text(spec["log"]) + "' is not true or false");
      }
    if (log && !(lo > 0))
      fail(file, k + ".low", "value " + shortest_repr(lo) + " must be > 0 with log: true");
    p["log"] = log;
    if (type == "int") {
      if (lo != std::floor(lo) || hi != std::floor(hi))
        fail(file, k, "an int parameter needs integer low and high");
      const double step = spec["step"] ? number(file, k + ".step", spec["step"]) : 1.0;
      if (!(step >= 1) || step != std::floor(step))
        fail(file, k + ".step", "value " + shortest_repr(step) + " must be an integer >= 1");
      if (log && step != 1) fail(file, k + ".step", "must be 1 with log: true (Optuna's rule)");
      p["low"] = int64_t(lo), p["high"] = int64_t(hi), p["step"] = int64_t(step);
      probes = {std::to_string(int64_t(lo)), std::to_string(int64_t(hi))};
    } else {
      if (spec["step"]) fail(file, k + ".step", "is for int parameters only");
      p["low"] = lo, p["high"] = hi;
      probes = {shortest_repr(lo), shortest_repr(hi)};
    }
    if (spec["choices"]) fail(file, k + ".choices", "is for categorical parameters only");
  } else if (type == "categorical") {
    const YAML::Node c = spec["choices"];
    if (!c || !c.IsSequence() || c.size() == 0)
      fail(file, k + ".choices", "is required: a non-empty list of values");
    for (const char* other : {"low", "high", "log", "step"})
      if (spec[other]) fail(file, k + "." + other, "is for float and int parameters only");
    p["choices"] = nlohmann::json::array();
    for (const auto& v : c) {
      const std::string text = scalar_text(v);
      probes.push_back(text);
      // Optuna's choices are None, bool, int, float or str: a list choice (network widths)
      // travels as its YAML text, which --set parses back.
      if (v.IsScalar()) {
        try {
          const double d = v.as<double>();
          p["choices"].push_back(d == std::floor(d) &&
                                         text.find_first_of(".eE") == std::string::npos
                                     ? nlohmann::json(int64_t(d))
                                     : nlohmann::json(d));
          continue;
        } catch (const YAML::Exception&) {
        }
      }
      p["choices"].push_back(text);
    }
  } else {
    fail(file, k + ".type",
         "value '" + type + "' is not one of {float, int, categorical}" +
             (type.empty() ? " (missing)" : ""));
  }
  for (const auto& v : probes) {
    std::vector<std::string> sets = fixed;
    sets.push_back(key + "=" + v);
    try {
      probe(experiment, sets);
    } catch (const ConfigError& e) {
      fail(file, k, "value " + v + " is not accepted by the experiment: " + e.what());
    }
  }
  return p;
}

}  // namespace

nlohmann::json resolve_tune_search(const std::string& file, const TuneSearchRequest& req) {
  TuneSearch s = read_config<TuneSearch>(load_yaml_file(file), file);
  if (s.name.empty()) s.name = fs::path(file).stem().string();
  if (req.episodes) {
    s.episodes = *req.episodes;
    if (s.episodes < 1)
      throw ConfigError("--episodes: value " + std::to_string(s.episodes) + " must be >= 1");
  }
  if (s.experiment.empty()) fail(file, "experiment", "is required: the experiment file to tune");
  const fs::path experiment = fs::weakly_canonical(fs::absolute(file).parent_path() / s.experiment);
  if (!fs::exists(experiment))
    fail(file, "experiment", "file " + experiment.string() + " does not exist");
  if (s.seeds.empty()) fail(file, "seeds", "needs at least one seed");
  // The base experiment with the study's overrides must load by itself.
  ExperimentConfig base;
  try {
    base = probe(experiment, s.set);
  } catch (const ConfigError& e) {
    fail(file, "set",
         std::string("the experiment does not load with these overrides: ") + e.what());
  }
  if (s.chunk > s.episodes)
    fail(file, "chunk",
         "value " + std::to_string(s.chunk) + " exceeds episodes (" + std::to_string(s.episodes) +
             ")");
  if (s.episodes % s.chunk != 0)
    fail(file, "chunk",
         "value " + std::to_string(s.chunk) + " must divide episodes (" +
             std::to_string(s.episodes) + ")");
  if (s.chunk % base.eval.every != 0)
    fail(file, "chunk",
         "value " + std::to_string(s.chunk) +
             " must be a multiple of the experiment's eval.every (" +
             std::to_string(base.eval.every) + "), so that each chunk ends at an evaluation");
  if (s.objective.last > s.episodes / base.eval.every + 1)
    fail(file, "objective.last",
         "value " + std::to_string(s.objective.last) + " exceeds the run's evaluations (" +
             std::to_string(s.episodes / base.eval.every + 1) + ")");
  if (!s.params || !s.params.IsMap() || s.params.size() == 0)
    fail(file, "params", "is required: a mapping of key paths to their search spaces");

  nlohmann::json params = nlohmann::json::array();
  for (const auto& kv : s.params)
    params.push_back(resolve_param(file, kv.first.as<std::string>(), kv.second, experiment, s.set));

  const std::string out = fs::absolute(!req.out.empty() ? req.out : "runs/tune/" + s.name).string();
  const std::string storage = !req.storage.empty() ? req.storage : "sqlite:///" + out + "/study.db";
  if (storage.rfind("sqlite:///", 0) != 0 || storage.size() == 10)
    throw ConfigError("--storage: value '" + storage +
                      "' is not an SQLite URL (sqlite:///relative.db or sqlite:////abs/path.db)");
  const nlohmann::json resolved = {
      {"search_file", fs::absolute(file).string()},
      {"study_name", !req.study_name.empty() ? req.study_name : s.name},
      {"experiment", experiment.string()},
      {"episodes", s.episodes},
      {"chunk", s.chunk},
      {"seeds", s.seeds},
      {"fixed", s.set},
      {"objective",
       {{"metric", s.objective.metric},
        {"direction", s.objective.direction},
        {"last", s.objective.last}}},
      {"sampler",
       {{"type", s.sampler.type},
        {"seed", s.sampler.seed},
        {"n_startup_trials", s.sampler.n_startup_trials},
        {"multivariate", s.sampler.multivariate}}},
      {"pruner",
       {{"type", s.pruner.type},
        {"n_startup_trials", s.pruner.n_startup_trials},
        {"n_warmup_steps", s.pruner.n_warmup_steps},
        {"interval_steps", s.pruner.interval_steps}}},
      {"params", params},
      {"valverl", req.valverl},
      {"storage", storage},
      {"out", out},
      {"trials", req.trials},
      {"jobs", req.jobs}};
  return resolved;
}

}  // namespace valverl
