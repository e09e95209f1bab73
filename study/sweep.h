// Sweeps: a grid of experiments x seeds, trained and then evaluated, as a manifest of jobs
// that worker processes (or MPI ranks, or Slurm array tasks) run. Schema of a sweep file:
//
//   name: robustness
//   experiments: [../td3_valve1.yaml, ../pirl_valve1.yaml]  # relative to this file
//   grid: {agent.tau: [0.005, 0.01]}     # key path -> values, crossed with the experiments
//   variants:                             # named override sets (an ablation), crossed too
//     paper: []
//     warmup: [agent.critic_warmup=2000]
//   seeds: [0, 1, 2, 3, 4]
//   selection_seeds: 0-4                  # the protocol (study/protocol.h): rows of stats and
//   held_out_seeds: 10-19                 # report pool one set; these are the defaults
//   set: [eval.every=50]                  # overrides applied to every training run
//   evaluations:                          # every trained policy is evaluated on each
//     - {name: track5s, schedule: 5s, episodes: 10, seed: 1000}
//     - {name: out_noise_0.2, schedule: 5s, output_noise: 0.2}
//   controllers: {types: [pi, oracle], valves: [valve1, valve2, valve3]}  # evaluated too
//   batch_seeds: false                    # true: the runs that differ only in their seed
//                                         # train in one `train --seeds --batched` process
//
// A run's id is <experiment>[__<variant>][__<key>=<value>]*__seed<N>, and a variant's runs
// are named <experiment name>__<variant> (what `curves` and `stats` group them by); an evaluation's
// is <run id>__<evaluation name>; a controller's <type>_<valve>__<evaluation name>.
#pragma once

#include <yaml-cpp/yaml.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/config.h"
#include "core/schedule.h"
#include "envs/valve_plant.h"
#include "study/protocol.h"

namespace valverl {

struct SweepEvaluation {
  std::string name = "track5s";
  std::string schedule = "5s";
  int episodes = 10;
  int steps = 0;  // 0: the schedule's default (100 for random, 400 for 5s and 2.5s)
  double output_noise = 0.0;
  double control_noise = 0.0;
  uint64_t seed = 1000;  // the same references for every agent and seed

  template <class V>
  void visit(V& v) {
    v("name", name, "scenario name");
    v("schedule", schedule, "reference schedule (docs/schedules.md)");
    v("episodes", episodes, "evaluation episodes", Range{1, 1e6});
    v("steps", steps, "steps per episode (0: schedule default)", Range{0, 1e7});
    v("output_noise", output_noise, "std of noise on the observed angle", Range{0.0, 1.0});
    v("control_noise", control_noise, "std of noise on the applied PWM", Range{0.0, 1.0});
    v("seed", seed, "evaluation seed", Range{0, 1e18});
  }
  void validate(const YamlReader& r) const {
    ScheduleContext ctx;  // the valves' period and length; the evaluated env checks it again
    ctx.period_s = kValvePeriodS;
    ctx.episode_steps = steps > 0 ? steps : 400;
    ctx.file = r.file();
    ctx.key = r.key_path("schedule");
    make_schedule(schedule, ctx);
  }
};

struct SweepControllers {
  std::vector<std::string> types;   // non-learning controllers (pi, oracle, ...)
  std::vector<std::string> valves;  // evaluated on these valves

  template <class V>
  void visit(V& v) {
    v("types", types, "controllers evaluated without training (eval --controller)");
    v("valves", valves, "valves they are evaluated on");
  }
};

struct SweepConfig {
  std::string name = "sweep";
  std::vector<std::string> experiments;
  YAML::Node grid;
  YAML::Node variants;
  std::vector<int> seeds{0};
  std::vector<std::string> set;
  YAML::Node evaluations;
  SweepControllers controllers;
  bool batch_seeds = false;
  std::string selection_seeds, held_out_seeds;  // empty: SeedProtocol's defaults
  SeedProtocol protocol;                        // the two above, read by load_sweep

  template <class V>
  void visit(V& v) {
    v("name", name, "sweep name");
    v("experiments", experiments, "experiment files, relative to the sweep file");
    v("grid", grid, "key path -> list of values, crossed with the experiments");
    v("variants", variants,
      "name -> list of key=value overrides (an ablation's configurations), crossed with the "
      "experiments");
    v("seeds", seeds, "training seeds", Range{0, 2147483647});
    v("set", set, "overrides applied to every training run (key=value)");
    v("evaluations", evaluations, "evaluation scenarios of every trained policy and controller");
    v("controllers", controllers, "non-learning controllers to evaluate");
    v("batch_seeds", batch_seeds,
      "train the runs that differ only in their seed in one --batched process (TD3, PI-RL and "
      "PAG over TD3 on the fast path; others fail with the reason in the log)");
    v("selection_seeds", selection_seeds,
      "the seeds configurations are chosen on, e.g. 0-4 (empty: 0-4); valverl stats and report "
      "never pool them with others");
    v("held_out_seeds", held_out_seeds,
      "the seeds results are reported on, which nothing is chosen on, e.g. 10-19 (empty: 10-19)");
  }
};

struct SweepJob {
  std::string id;
  std::string kind;               // "train" or "eval"
  std::string group;              // the unit of sharding: a training run and its evaluations
  std::vector<std::string> args;  // valverl arguments
  std::string done;               // the file whose existence means the job is done
  std::string after;              // id of the job that must be done first ("" = none)
  // id of a job of the same phase to let finish first, whatever its result ("" = none): the
  // oracle's evaluations of one valve, schedule and seed replay the first one's trace.
  std::string wait_for;
  std::string log;
  nlohmann::json tags;  // agent, valve, seed, scenario, noise, grid values: for statistics
  // batch_seeds: the train jobs with the same `batch` run as one process with `batch_args`,
  // in which "{seeds}" becomes the list of those not done yet; each keeps its own run
  // directory, id and done file.
  std::string batch;
  std::vector<std::string> batch_args;
  // A training run's work, estimated for the order the pool starts them in (longest first)
  // and nothing else: its gradient steps x the FLOP of one (study/throughput.h). 0 for an
  // evaluation.
  double cost = 0;
};

struct Manifest {
  std::string name;
  std::string dir;
  std::vector<SweepJob> jobs;
  std::vector<std::string> groups;  // in order; Slurm task k and MPI sharding use this order
  SeedProtocol protocol;            // recorded for valverl stats and report
  nlohmann::json to_json() const;
};

struct SweepOverrides {
  std::vector<std::string> set;  // --set for every training run
  int episodes = -1;             // --episodes for every training run
};

SweepConfig load_sweep(const std::string& path);
// Expands the sweep into its jobs, with paths under `dir`.
Manifest expand_sweep(const SweepConfig& sweep, const std::string& sweep_path,
                      const std::string& dir, const SweepOverrides& overrides);

}  // namespace valverl
