#include "core/trainer.h"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/observation_memory.h"
#include "core/random.h"
#include "core/run_log.h"
#include "core/schedule.h"

namespace valverl {

namespace fs = std::filesystem;

namespace {

constexpr const char* kStateFile = "trainer_state.yaml";

void write_text_atomic(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream o(tmp, std::ios::trunc);
    o << text;
    if (!o) throw std::runtime_error("cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
}

// The policy and the files its agent writes beside it (POLICY.guided, POLICY.critics) are
// written in a staging directory, then renamed into place, the policy file last: each file is
// whole or absent after a crash, never half written (as with checkpoints).
void save_policy_atomic(const Agent& agent, const fs::path& dir) {
  const fs::path stage = dir / ".policy.tmp";
  fs::remove_all(stage);
  fs::create_directories(stage);
  agent.save_policy((stage / "policy.pt").string());
  for (const auto& f : fs::directory_iterator(stage))
    if (f.path().filename() != "policy.pt") fs::rename(f.path(), dir / f.path().filename());
  fs::rename(stage / "policy.pt", dir / "policy.pt");
  fs::remove(stage);
}

struct TrainerState {
  int episode = 0;  // completed training episodes
  int64_t env_steps = 0;
  double wall_s = 0.0;
  int64_t train_rows = 0, eval_rows = 0;
  std::string agent_file;
};

void save_state(const fs::path& dir, const TrainerState& s) {
  YAML::Node n;
  n["episode"] = s.episode;
  n["env_steps"] = s.env_steps;
  n["wall_s"] = s.wall_s;
  n["train_rows"] = s.train_rows;
  n["eval_rows"] = s.eval_rows;
  n["agent_file"] = s.agent_file;
  write_text_atomic(dir / kStateFile, yaml_to_string(n) + "\n");  // the commit point
}

TrainerState load_state(const fs::path& dir) {
  const YAML::Node n = load_yaml_file((dir / kStateFile).string());
  TrainerState s;
  s.episode = n["episode"].as<int>();
  s.env_steps = n["env_steps"].as<int64_t>();
  s.wall_s = n["wall_s"].as<double>();
  s.train_rows = n["train_rows"].as<int64_t>();
  s.eval_rows = n["eval_rows"].as<int64_t>();
  s.agent_file = n["agent_file"].as<std::string>();
  return s;
}

// A new checkpoint file, then the state file that names it (renamed into place: a crash at
// any point leaves the previous checkpoint intact), then the old file goes.
void checkpoint(Agent& agent, const fs::path& dir, TrainerState& s) {
  const std::string name = fmt::format("checkpoint-{:06d}.bin", s.episode);
  const fs::path tmp = dir / (name + ".tmp");
  agent.save_checkpoint(tmp.string());
  fs::rename(tmp, dir / name);
  const std::string previous = s.agent_file;
  s.agent_file = name;
  save_state(dir, s);
  if (!previous.empty() && previous != name) fs::remove(dir / previous);
}

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const int t = static_cast<int>(s);
  return t >= 3600 ? fmt::format("{}h{:02d}m", t / 3600, t / 60 % 60)
                   : fmt::format("{}m{:02d}s", t / 60, t % 60);
}

}  // namespace

uint64_t training_episode_seed(uint64_t run_seed, int episode) {
  return Rng(run_seed).split(0x1000 + static_cast<uint64_t>(episode)).next_u64();
}

std::unique_ptr<Env> make_experiment_env(const ExperimentConfig& c, const std::string& file,
                                         const std::string& eval_schedule) {
  YAML::Node env = c.env ? YAML::Clone(c.env) : YAML::Node(YAML::NodeType::Map);
  if (!eval_schedule.empty()) env["schedule"] = eval_schedule;
  // A guide with memory sees it in the observation, and so do the agent, its replay and its
  // critics (core/observation_memory.h).
  return with_guide_memory(make_env(EnvContext{env, file, "env"}), c.guide, file);
}

std::unique_ptr<Agent> make_experiment_agent(const ExperimentConfig& c, const std::string& file,
                                             const EnvSpec& spec) {
  AgentContext ctx;
  ctx.config = c.agent;
  ctx.guide = c.guide;
  ctx.file = file;
  ctx.spec = spec;
  ctx.seed = c.seed;
  return make_agent(ctx);
}

YAML::Node experiment_guide(const ExperimentConfig& c) {
  if (c.guide && c.guide.IsMap()) return c.guide;
  YAML::Node g(YAML::NodeType::Map);
  g["type"] = "pi";
  g["gains"] = "preset";
  return g;
}

namespace {
// An experiment without a guide is measured against the env's published PI, if it has one
// (a custom ARX model does not).
bool has_guide(const ExperimentConfig& c, const EnvSpec& spec) {
  return (c.guide && c.guide.IsMap()) || spec.has_meta("pi.r0");
}

std::unique_ptr<Agent> make_guide_agent(const ExperimentConfig& c, const std::string& file,
                                        const EnvSpec& spec) {
  AgentContext ctx;
  ctx.config = YAML::Node(YAML::NodeType::Map);
  ctx.config["type"] = "guide";
  ctx.guide = experiment_guide(c);
  ctx.file = file;
  ctx.spec = spec;
  ctx.seed = c.seed;
  return make_agent(ctx);
}
}  // namespace

EvalResult guide_evaluation(const ExperimentConfig& c, const std::string& file) {
  // As run_eval in train(): a fresh env with the evaluation's schedule, the same seed.
  auto env = make_experiment_env(c, file, c.eval.schedule);
  if (!has_guide(c, env->spec())) {
    EvalResult none;
    none.mse = none.l2 = none.mean_cost = std::numeric_limits<double>::quiet_NaN();
    return none;
  }
  auto guide = make_guide_agent(c, file, env->spec());
  return evaluate(
      *env, [&](const Observation& x) { return guide->act(x, false); }, c.eval.episodes,
      c.eval.seed);
}

std::vector<double> guide_training_costs(const ExperimentConfig& c, const std::string& file,
                                         int episodes) {
  std::vector<double> out;
  std::unique_ptr<Agent> guide;
  for (int k = 0; k < episodes; ++k) {
    // As one training episode in train(): a fresh env, reset with the episode's seed.
    auto env = make_experiment_env(c, file);
    if (!has_guide(c, env->spec()))
      return std::vector<double>(episodes, std::numeric_limits<double>::quiet_NaN());
    if (!guide) guide = make_guide_agent(c, file, env->spec());
    Observation x = env->reset(training_episode_seed(c.seed, k));
    double sum = 0.0;
    for (;;) {
      const StepResult& r = env->step(guide->act(x, false));
      sum += r.cost;
      if (r.terminated || r.truncated) break;
      x = r.observation;
    }
    out.push_back(sum);
  }
  return out;
}

ExperimentConfig load_experiment(const YAML::Node& root, const std::string& file) {
  auto c = read_config<ExperimentConfig>(root, file);
  const YAML::Node initial = c.env ? c.env["initial"] : YAML::Node();
  if (initial && initial.IsScalar() && initial.Scalar() == "continue")
    throw ConfigError(
        file +
        ": key 'env.initial': value 'continue' is not supported for training "
        "(each episode starts from its own seed, so that resuming is exact); use random or rest");
  // Build env, agent (and guide) once so that their sections are checked here, at the edge.
  const YAML::Node resolved = resolved_experiment(c, file);
  if (c.eval.schedule.empty()) return c;  // the env's own schedule
  // The evaluation's schedule, for the env's period, episode length and reference range.
  const EnvSpec spec = make_experiment_env(c, file)->spec();
  ScheduleContext sc;
  sc.period_s = spec.period(file + ": key 'eval.schedule'");
  sc.episode_steps = spec.max_episode_steps;
  const YAML::Node env = resolved["env"];
  if (env["reference_min"]) sc.reference_min = env["reference_min"].as<double>();
  if (env["reference_max"]) sc.reference_max = env["reference_max"].as<double>();
  sc.file = file;
  sc.key = "eval.schedule";
  make_schedule(c.eval.schedule, sc);
  return c;
}

YAML::Node resolved_experiment(const ExperimentConfig& c, const std::string& file) {
  const auto env = make_experiment_env(c, file);
  const auto agent = make_experiment_agent(c, file, env->spec());
  YAML::Node n = to_yaml(c);
  n["env"] = env->resolved_config();
  n["agent"] = agent->resolved_config();
  if (!c.guide || c.guide.IsNull()) n.remove("guide");
  if (c.label.empty()) n.remove("label");  // the agent's type: no label key in config.yaml
  return n;
}

TrainResult train(const ExperimentConfig& c, const std::string& file, const TrainOptions& opt) {
  using Clock = std::chrono::steady_clock;
  const fs::path dir = opt.out_dir;
  fs::create_directories(dir);
  const EnvSpec spec = make_experiment_env(c, file)->spec();
  auto agent = make_experiment_agent(c, file, spec);

  const YAML::Node resolved = resolved_experiment(c, file);
  const std::string resolved_text = yaml_to_string(resolved) + "\n";
  const fs::path log_path = dir / "run.h5";

  TrainerState state;
  std::unique_ptr<RunLog> log;
  if (opt.resume && fs::exists(dir / kStateFile)) {
    state = load_state(dir);
    agent->load_checkpoint((dir / state.agent_file).string());
    std::fprintf(stderr, "train: resuming %s from its checkpoint after episode %d\n", dir.c_str(),
                 state.episode);
    log = std::make_unique<RunLog>(RunLog::open_append(log_path.string()));
    // Rows logged after the checkpoint are dropped: they are about to be recomputed.
    log->truncate("train", state.train_rows);
    log->truncate("eval", state.eval_rows);
  } else {
    if (opt.resume)
      std::fprintf(stderr, "train: no checkpoint in %s, starting afresh\n", dir.c_str());
    log = std::make_unique<RunLog>(
        RunLog::create(log_path.string(), {resolved_text, c.seed, opt.command}));
    write_text_atomic(dir / "config.yaml", resolved_text);
  }
  log->set_attribute("agent", agent->describe());
  log->set_attribute("env", spec.name);
  log->set_attribute("agent_type", c.agent["type"].as<std::string>());
  log->set_attribute("name", c.name);

  const bool bar = opt.progress == 1 || (opt.progress == -1 && isatty(STDERR_FILENO));
  const PolicyFn greedy = [&](const Observation& x) { return agent->act(x, false); };
  TrainResult result;
  double last_eval_mse = std::numeric_limits<double>::quiet_NaN();
  double guide_mse = std::numeric_limits<double>::quiet_NaN();

  auto run_eval = [&](int episode) {
    // A fresh env each time: reset(seed) fixes the references and the valve's randomness,
    // but a reused backend would carry its plate state over from the last evaluation.
    auto eval_env = make_experiment_env(c, file, c.eval.schedule);
    const EvalResult e = evaluate(*eval_env, greedy, c.eval.episodes, c.eval.seed);
    log->append_row("eval", {{"episode", double(episode)},
                             {"env_steps", double(state.env_steps)},
                             {"mse", e.mse},
                             {"l2", e.l2},
                             {"mean_cost", e.mean_cost}});
    ++state.eval_rows;
    last_eval_mse = e.mse;
    result.final_eval = e;
    // The guide's MSE on these references, once per call (an agent with a guide only).
    if (std::isnan(guide_mse) && c.guide && c.guide.IsMap())
      guide_mse = guide_evaluation(c, file).mse;
    agent->on_evaluation({episode, state.env_steps, e.mse, guide_mse});
  };

  if (state.episode == 0 && state.eval_rows == 0) run_eval(0);  // the untrained policy
  const auto t0 = Clock::now();
  const double wall_before = state.wall_s;
  const int64_t steps_before = state.env_steps;
  double recent_cost = std::numeric_limits<double>::quiet_NaN();
  int done_this_call = 0;
  Transition transition;

  try {
    while (state.episode < c.episodes) {
      if (opt.stop_after >= 0 && done_this_call >= opt.stop_after) {
        result.message = fmt::format("stopped after {} episodes (as asked)", done_this_call);
        break;
      }
      // ---- one training episode -------------------------------------------------------
      // A fresh env per episode, seeded by the episode's index: the episode does not depend
      // on the plate state the last one left, so a resumed run repeats an uninterrupted one.
      auto env = make_experiment_env(c, file);
      // The transition's storage is reused from step to step (copies into vectors of the
      // observation's size allocate nothing).
      Transition& t = transition;
      t.x = env->reset(training_episode_seed(c.seed, state.episode));
      const Observation& x = t.x;
      double cost_sum = 0.0, critic_sum = 0.0, actor_sum = 0.0, q_sum = 0.0;
      int64_t critic_n = 0, actor_n = 0, steps = 0;
      for (;;) {
        const StepResult& r = env->step(agent->act(x, true));
        t.set_outcome(r);
        agent->observe(t);
        const UpdateStats s = agent->update();
        if (s.gradient_steps > 0) {
          critic_sum += s.critic_loss;
          q_sum += s.q_mean;
          ++critic_n;
          if (std::isfinite(s.actor_loss)) {
            actor_sum += s.actor_loss;
            ++actor_n;
          }
        }
        cost_sum += r.cost;
        ++steps;
        if (r.terminated || r.truncated) break;
        std::swap(t.x, t.next_x);
      }
      // ---- bookkeeping --------------------------------------------------------------------
      ++state.episode;
      ++done_this_call;
      state.env_steps += steps;
      state.wall_s = wall_before + std::chrono::duration<double>(Clock::now() - t0).count();
      const double nan = std::numeric_limits<double>::quiet_NaN();
      log->append_row("train", {{"episode", double(state.episode)},
                                {"env_steps", double(state.env_steps)},
                                {"cost", cost_sum},
                                {"mean_cost", cost_sum / steps},
                                {"wall_s", state.wall_s},
                                {"critic_loss", critic_n ? critic_sum / critic_n : nan},
                                {"actor_loss", actor_n ? actor_sum / actor_n : nan},
                                {"q_mean", critic_n ? q_sum / critic_n : nan}});
      ++state.train_rows;
      recent_cost = std::isfinite(recent_cost) ? 0.9 * recent_cost + 0.1 * cost_sum : cost_sum;
      if (state.episode % c.eval.every == 0 || state.episode == c.episodes) run_eval(state.episode);
      log->flush();
      if (c.checkpoint_every > 0 && state.episode % c.checkpoint_every == 0 &&
          state.episode < c.episodes)
        checkpoint(*agent, dir, state);
      if (bar) {
        const double dt = state.wall_s - wall_before;
        const double rate = dt > 0 ? (state.env_steps - steps_before) / dt : 0.0;
        const double eta =
            done_this_call ? dt / done_this_call * (c.episodes - state.episode) : NAN;
        std::fprintf(stderr,
                     "\r%s: episode %d/%d  %.0f steps/s  cost %.3f  eval mse %.5f  ETA %s   ",
                     c.name.c_str(), state.episode, c.episodes, rate, recent_cost, last_eval_mse,
                     format_duration(eta).c_str());
        std::fflush(stderr);
      }
    }
  } catch (const DivergenceError& e) {
    result.diverged = true;
    result.message = fmt::format(
        "diverged in training episode {} ({}); the log up to the last "
        "completed episode is kept in {}",
        state.episode + 1, e.what(), log_path.string());
    log->set_attribute("diverged", result.message);
    log->flush();
  }
  if (bar) std::fprintf(stderr, "\n");

  if (!result.diverged && state.episode >= c.episodes) {
    save_policy_atomic(*agent, dir);
    checkpoint(*agent, dir, state);
    log->set_attribute("final_eval_mse", fmt::format("{}", result.final_eval.mse));
  } else if (!result.diverged) {
    checkpoint(*agent, dir, state);  // interrupted on purpose: resumable
  }
  log->flush();
  result.episodes = state.episode;
  result.env_steps = state.env_steps;
  result.wall_s = state.wall_s;
  return result;
}

std::shared_ptr<Agent> load_agent(const std::string& run_dir, EnvSpec* spec) {
  const fs::path dir = run_dir;
  const fs::path cfg = dir / "config.yaml";
  if (!fs::exists(cfg)) throw ConfigError(run_dir + ": not a run directory (no config.yaml)");
  const YAML::Node root = load_yaml_file(cfg.string());
  const auto c = read_config<ExperimentConfig>(root, cfg.string());
  const EnvSpec built_for = make_experiment_env(c, cfg.string())->spec();
  if (spec) *spec = built_for;
  std::shared_ptr<Agent> agent = make_experiment_agent(c, cfg.string(), built_for);
  const fs::path policy = dir / "policy.pt";
  if (!fs::exists(policy))
    throw ConfigError(run_dir +
                      ": no policy.pt (the run has not finished; `valverl train --resume` it)");
  agent->load_policy(policy.string());
  return agent;
}

PolicyFn load_policy(const std::string& run_dir) {
  std::shared_ptr<Agent> agent = load_agent(run_dir);
  return [agent](const Observation& x) { return agent->act(x, false); };
}

}  // namespace valverl
