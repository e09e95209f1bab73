// valverl eval: runs a controller on an env (a valve, the ARX model, any registered env) and
// prints the paper's metric (section V).
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "agents/guides/guide.h"
#include "agents/runtime.h"
#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/evaluation.h"
#include "core/observation_memory.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "envs/oracle.h"
#include "envs/simulated_valve.h"
#include "study/guide_comparison.h"

namespace valverl {
namespace {

// The oracle's controls in an earlier evaluation, replayed while this one gives it the same
// inputs (plant state and reference, bit for bit): the oracle is deterministic, so it would
// plan the same controls again. Evaluations that differ only in what the oracle does not
// read (the output noise: it reads the plant's true state) so take no planning at all; at
// the first input that differs, the oracle catches up on the inputs so far (checking that
// it plans what was recorded) and plans from there. The file holds a header naming the
// oracle (plant, control range, period, config), then each step's inputs and control; it
// is written, atomically, by an evaluation that planned every step (none was there).
class OracleTrace {
 public:
  OracleTrace(std::string path, std::string header)
      : path_(std::move(path)), header_(std::move(header)) {
    std::ifstream in(path_, std::ios::binary);
    if (!in) {
      recording_ = true;  // nothing to replay: plan every step, and write the trace after
      return;
    }
    in.seekg(0, std::ios::end);
    const uint64_t length = static_cast<uint64_t>(in.tellg());
    in.seekg(0);
    uint64_t size = 0, steps = 0;
    in.read(reinterpret_cast<char*>(&size), sizeof size);
    // Sizes that the file cannot hold (a damaged trace) read as another oracle's: plan.
    if (!in || size != header_.size() || length < 2 * sizeof(uint64_t) + size) return;
    std::string found(size, '\0');
    in.read(found.data(), static_cast<std::streamsize>(size));
    in.read(reinterpret_cast<char*>(&steps), sizeof steps);
    if (!in || found != header_) return;  // another oracle's: plan every step
    if (length != 2 * sizeof(uint64_t) + size + steps * sizeof(Step)) return;
    recorded_.resize(steps);
    in.read(reinterpret_cast<char*>(recorded_.data()),
            static_cast<std::streamsize>(steps * sizeof(Step)));
    if (!in) recorded_.clear();
    replaying_ = !recorded_.empty();
  }

  double control(MpcOracle& oracle, const PlantState& state, double reference) {
    const Step now{state, reference, 0.0};
    if (replaying_) {
      if (t_ < recorded_.size() && same_inputs(recorded_[t_], now)) return recorded_[t_++].control;
      for (std::size_t i = 0; i < t_; ++i)
        if (oracle.control(recorded_[i].state, recorded_[i].reference) != recorded_[i].control)
          throw std::runtime_error(path_ + ": step " + std::to_string(i) +
                                   " plans another control than recorded (not this oracle's "
                                   "trace?)");
      replaying_ = false;
      std::fprintf(stderr, "oracle trace %s: replayed %zu steps, planning from there\n",
                   path_.c_str(), t_);
    }
    const double u = oracle.control(state, reference);
    if (recording_) recorded_.push_back({state, reference, u});
    return u;
  }

  // After the evaluation: writes the trace if this one planned it all.
  void finish() const {
    if (replaying_)
      std::fprintf(stderr, "oracle trace %s: replayed all %zu steps\n", path_.c_str(), t_);
    if (!recording_) return;
    const std::string tmp = path_ + ".tmp." + std::to_string(getpid());
    {
      std::ofstream out(tmp, std::ios::binary);
      const uint64_t size = header_.size(), steps = recorded_.size();
      out.write(reinterpret_cast<const char*>(&size), sizeof size);
      out.write(header_.data(), static_cast<std::streamsize>(size));
      out.write(reinterpret_cast<const char*>(&steps), sizeof steps);
      out.write(reinterpret_cast<const char*>(recorded_.data()),
                static_cast<std::streamsize>(steps * sizeof(Step)));
      if (!out) throw std::runtime_error(tmp + ": cannot write the oracle trace");
    }
    std::filesystem::rename(tmp, path_);
  }

 private:
  struct Step {
    PlantState state;
    double reference;
    double control;
  };
  static bool same_inputs(const Step& a, const Step& b) {
    return std::memcmp(&a.state, &b.state, sizeof(PlantState)) == 0 &&
           std::memcmp(&a.reference, &b.reference, sizeof(double)) == 0;
  }
  std::string path_, header_;
  std::vector<Step> recorded_;
  bool recording_ = false, replaying_ = false;
  std::size_t t_ = 0;
};

int run_eval(int argc, char** argv) {
  cxxopts::Options options("valverl eval",
                           "Evaluate a controller on an env (--valve, or --env FILE's `env:` "
                           "section as written): MSE, L2 and mean cost");
  add_env_options(options);
  options.add_options()(
      "controller",
      "Controller: a registered guide (pi, ...) or oracle (MPC on the simulator's true state)",
      cxxopts::value<std::string>()->default_value("pi"))(
      "policy",
      "Evaluate the trained agent of this run directory (valverl train --out) instead; without "
      "--env or --valve, on the env the run was trained on",
      cxxopts::value<std::string>())(
      "gains", "PI gains: preset (the paper's), design (pole placement on the paper's ARX)",
      cxxopts::value<std::string>()->default_value("preset"))(
      "oracle-set",
      "Oracle: set any key of its config, e.g. --oracle-set iterations=8 (repeatable; keys: "
      "envs/oracle.h)",
      cxxopts::value<std::vector<std::string>>())(
      "guide-set",
      "The controller (a registered guide): set any key of its section, e.g. --guide-set "
      "gains=design (repeatable; keys: valverl config --describe guide.TYPE)",
      cxxopts::value<std::vector<std::string>>())("r0", "PI gain r0 (with --r1: manual gains)",
                                                  cxxopts::value<double>())(
      "r1", "PI gain r1", cxxopts::value<double>())("episodes", "Number of episodes",
                                                    cxxopts::value<int>()->default_value("10"))(
      "seed", "Seed: same seed, same references and valve randomness for every controller",
      cxxopts::value<uint64_t>()->default_value("0"))("out", "HDF5 file for the per-step log",
                                                      cxxopts::value<std::string>())(
      "json", "Print one JSON object on stdout")(
      "json-out", "Also write that JSON object to this file (atomically)",
      cxxopts::value<std::string>())(
      "oracle-trace",
      "Oracle: replay the controls recorded in this file while the inputs are the same (an "
      "evaluation that differs only in output noise plans nothing), else plan and record them "
      "there",
      cxxopts::value<std::string>());
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  const int episodes = r["episodes"].as<int>();
  if (episodes < 1)
    throw ConfigError("--episodes: value " + std::to_string(episodes) +
                      " is out of range [1, inf)");
  const uint64_t seed = r["seed"].as<uint64_t>();

  // The env as its section is written (a valve, the ARX model, any registered type), the
  // options over it.
  // A run evaluated with neither --env nor --valve: the env it was trained on.
  EnvSection section = env_section_from_options(
      r, r.count("policy")
             ? (std::filesystem::path(r["policy"].as<std::string>()) / "config.yaml").string()
             : "");
  // A trained policy's observation is part of it: what its run observed (the supply too, if
  // it did), whatever valve and schedule this evaluation runs.
  std::shared_ptr<Agent> agent;
  std::vector<std::string> policy_observes;
  if (r.count("policy")) {
    use_single_thread();
    EnvSpec built_for;
    agent = load_agent(r["policy"].as<std::string>(), &built_for);
    policy_observes = built_for.observation_names;
    if (std::find(policy_observes.begin(), policy_observes.end(), "supply") !=
        policy_observes.end())
      section.node["observe_supply"] = true;
  }
  const std::string controller = r["controller"].as<std::string>();
  std::unique_ptr<Env> env = make_env(EnvContext{section.node, section.source, section.key});
  // A guide with memory (core/observation_memory.h) sees it appended to the observation, as in
  // training: the run's guide for a policy, the controller's section otherwise.
  Env* const plain_env = env.get();  // the wrapper below owns it
  if (r.count("policy")) {
    const std::string cfg =
        (std::filesystem::path(r["policy"].as<std::string>()) / "config.yaml").string();
    env = with_guide_memory(std::move(env), load_yaml_file(cfg)["guide"], cfg);
  } else if (controller != "oracle") {
    YAML::Node g(YAML::NodeType::Map);
    g["type"] = controller;
    if (r.count("guide-set")) apply_overrides(g, r["guide-set"].as<std::vector<std::string>>());
    env = with_guide_memory(std::move(env), g, "--controller/--guide-set", "controller");
  }
  if (r.count("policy") && env->spec().observation_names != policy_observes)
    throw ConfigError("--policy " + r["policy"].as<std::string>() + ": the policy observes [" +
                      fmt::format("{}", fmt::join(policy_observes, ", ")) + "], this env [" +
                      fmt::format("{}", fmt::join(env->spec().observation_names, ", ")) + "]");
  auto* venv = dynamic_cast<ValveEnv*>(plain_env);  // the valve task, if it is one
  const YAML::Node env_resolved = env->resolved_config();
  const std::string env_name = env_key(*env);
  const std::string schedule =
      env_resolved["schedule"] ? env_resolved["schedule"].as<std::string>() : "";

  if (r.count("oracle-trace") && (controller != "oracle" || r.count("policy")))
    throw ConfigError("--oracle-trace: only with --controller oracle");
  if (r.count("guide-set") && (controller == "oracle" || r.count("policy")))
    throw ConfigError("--guide-set: configures a guide controller (--oracle-set the oracle)");
  YAML::Node guide_node(YAML::NodeType::Map);
  guide_node["type"] = controller;
  PolicyFn policy;
  std::string described;
  std::unique_ptr<Guide> guide;
  std::unique_ptr<MpcOracle> oracle;
  std::unique_ptr<OracleTrace> trace;
  if (controller == "oracle") {
    // Privileged: the oracle reads the simulator's true state (envs/oracle.h).
    auto* sim = venv ? dynamic_cast<SimulatedValve*>(&venv->backend()) : nullptr;
    if (!sim)
      throw ConfigError(
          "--controller oracle needs the simulated valve (it reads the plant's state)");
    const ValveParams& valve = venv->valve();
    YAML::Node oc(YAML::NodeType::Map);
    if (r.count("oracle-set")) apply_overrides(oc, r["oracle-set"].as<std::vector<std::string>>());
    const auto cfg = read_config<OracleConfig>(oc, "--oracle-set", "oracle");
    guide_node = to_yaml(cfg);
    guide_node["type"] = "oracle";
    oracle = std::make_unique<MpcOracle>(valve.plant, valve.control_min, valve.control_max,
                                         env->period_s(), cfg);
    // The warm start carries over episodes: harmless, every step reopens the sampling spread.
    if (r.count("oracle-trace")) {
      const std::string header = yaml_to_string(to_yaml(valve.plant)) + "\ncontrol " +
                                 shortest_repr(valve.control_min) + " " +
                                 shortest_repr(valve.control_max) + "\nperiod " +
                                 shortest_repr(env->period_s()) + "\n" + yaml_to_string(guide_node);
      trace = std::make_unique<OracleTrace>(r["oracle-trace"].as<std::string>(), header);
      policy = [&, venv, sim](const Observation&) {
        return trace->control(*oracle, sim->state(), venv->reference());
      };
    } else {
      policy = [&, venv, sim](const Observation&) {
        return oracle->control(sim->state(), venv->reference());
      };
    }
    described = "oracle(" + cfg.describe() + ")";
  }
  if (controller == "pi") {
    guide_node["gains"] = r["gains"].as<std::string>();
    if (r.count("r0") != r.count("r1")) throw ConfigError("--r0 and --r1 go together");
    if (r.count("r0")) {
      guide_node["gains"] = "manual";
      guide_node["r0"] = r["r0"].as<double>();
      guide_node["r1"] = r["r1"].as<double>();
    }
  }
  if (r.count("guide-set"))
    apply_overrides(guide_node, r["guide-set"].as<std::vector<std::string>>());
  if (agent) {
    policy = [agent](const Observation& x) { return agent->act(x, false); };
    described = agent->describe();
    guide_node = YAML::Node(YAML::NodeType::Map);
    guide_node["policy"] = r["policy"].as<std::string>();
  } else if (!oracle) {
    guide =
        make_guide({guide_node, r.count("guide-set") ? "--controller/--guide-set" : "--controller",
                    "controller", env->spec()});
    policy = [&](const Observation& x) { return guide->control_action(x); };
    described = guide->describe();
  }

  YAML::Node resolved;
  resolved["command"] = "eval";
  resolved["env"] = env_resolved;
  resolved["controller"] = guide_node;
  resolved["controller_resolved"] = described;
  resolved["episodes"] = episodes;
  resolved["seed"] = seed;
  std::unique_ptr<RunLog> log;
  if (r.count("out")) {
    RunMeta meta{yaml_to_string(resolved), seed, command_line(argc, argv)};
    const auto& channels = env->spec().actions;
    for (std::size_t k = 1; k < channels.size(); ++k)
      meta.more_controls.push_back(channels[k].name);
    log = std::make_unique<RunLog>(RunLog::create(r["out"].as<std::string>(), meta));
  }
  const EvalResult e = evaluate(*env, policy, episodes, seed, log.get());
  if (trace) trace->finish();
  if (log) {
    log->append_row("eval", {{"episodes", double(e.episodes)},
                             {"mse", e.mse},
                             {"l2", e.l2},
                             {"mean_cost", e.mean_cost},
                             {"clamp_count", double(e.clamp_count)}});
    log->flush();
  }
  nlohmann::json result = {{"env", env_name},
                           {"controller", described},
                           {"schedule", schedule},
                           {"episodes", e.episodes},
                           {"steps", e.steps},
                           {"seed", seed},
                           {"mse", e.mse},
                           {"l2", e.l2},
                           {"mean_cost", e.mean_cost},
                           {"clamp_count", e.clamp_count}};
  if (venv) {
    result["valve"] = venv->valve().name;
    result["output_noise"] = venv->config().noise.output_std;
    result["control_noise"] = venv->config().noise.control_std;
  }
  if (r.count("json-out")) write_json_file(r["json-out"].as<std::string>(), result);
  if (r.count("json")) {
    print_json(result);
  } else {
    std::printf("%s, %s, schedule %s, %d episodes of %d steps, seed %llu\n",
                (venv ? venv->valve().name : env_name).c_str(), described.c_str(), schedule.c_str(),
                e.episodes, env->spec().max_episode_steps, static_cast<unsigned long long>(seed));
    std::printf("mse %.6f   l2 %.4f   mean_cost %.5f   clamped %lld\n", e.mse, e.l2, e.mean_cost,
                static_cast<long long>(e.clamp_count));
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(eval, "Evaluate a controller on an env (MSE, L2, mean cost)", run_eval);
}  // namespace valverl
