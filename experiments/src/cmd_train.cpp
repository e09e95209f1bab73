// valverl train CONFIG.yaml: trains the agent an experiment file describes (agents/trainer.h).
// With --seeds, runs one worker process per seed (fork/exec of this binary, each single
// threaded), at most --jobs at a time, one run directory per seed. With --seeds --batched,
// trains the seeds in this process in lockstep (core/lockstep.h): each seed's trainer,
// replay, random streams, env and run directory as alone, its networks' calls in one pass
// over all seeds; each seed's run equals its single run bit for bit.
#include <fmt/format.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>

#include "agents/runtime.h"
#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/agent.h"
#include "core/evaluation.h"
#include "core/lockstep.h"
#include "core/run_log.h"
#include "core/trainer.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

std::vector<uint64_t> parse_seeds(const std::string& s) {
  std::vector<uint64_t> out;
  std::stringstream ss(s);
  std::string part;
  try {
    while (std::getline(ss, part, ',')) {
      const auto dash = part.find('-');
      if (dash == std::string::npos) {
        out.push_back(std::stoull(part));
      } else {
        const uint64_t lo = std::stoull(part.substr(0, dash)),
                       hi = std::stoull(part.substr(dash + 1));
        if (hi < lo || hi - lo > 10000) throw std::invalid_argument("range");
        for (uint64_t k = lo; k <= hi; ++k) out.push_back(k);
      }
    }
  } catch (const std::exception&) {
    throw ConfigError("--seeds: value '" + s + "' is not a list of seeds (e.g. 0-4 or 0,2,7)");
  }
  if (out.empty()) throw ConfigError("--seeds: no seeds in '" + s + "'");
  return out;
}

// Seed s's run directory: OUT/seed_s, or OUT with {seed} replaced (what the sweep names runs).
fs::path seed_dir(const std::string& out, uint64_t s) {
  const std::string key = "{seed}";
  const auto at = out.find(key);
  if (at == std::string::npos) return fs::path(out) / fmt::format("seed_{}", s);
  return out.substr(0, at) + std::to_string(s) + out.substr(at + key.size());
}

// A seed's final evaluation MSE from its run file, or "-".
std::string final_mse_text(const fs::path& run_dir) {
  try {
    const auto col = read_column((run_dir / "run.h5").string(), "tables/eval/mse");
    if (!col.empty()) return fmt::format("{:.6f}", col.back());
  } catch (const std::exception&) {
  }
  return "-";
}

// --seeds --batched: every seed's train() on its own lockstep fiber in this process.
int run_batched(int argc, char** argv, const cxxopts::ParseResult& r) {
  const auto seeds = parse_seeds(r["seeds"].as<std::string>());
  if (!r.count("out"))
    throw ConfigError("--seeds needs --out DIR (one run directory per seed under it)");
  if (!r.count("config")) throw ConfigError("missing CONFIG.yaml (see valverl train --help)");
  const std::string out = r["out"].as<std::string>();
  const std::string file = r["config"].as<std::string>();
  std::vector<ExperimentConfig> configs;
  std::vector<TrainOptions> options;
  for (const uint64_t s : seeds) {
    YAML::Node root = load_yaml_file(file);
    if (r.count("set")) apply_overrides(root, r["set"].as<std::vector<std::string>>());
    root["seed"] = s;
    if (r.count("episodes")) root["episodes"] = r["episodes"].as<int>();
    // load_experiment builds the agent once: one whose networks batch marks itself.
    const int marks = lockstep::batched_marks();
    configs.push_back(load_experiment(root, file));
    if (lockstep::batched_marks() == marks)
      throw ConfigError(
          file + ": --batched: agent '" + configs.back().agent["type"].as<std::string>() +
          "' does not train on the fast TD3 networks (agents/td3_fast.cpp), the only ones whose "
          "calls batch over seeds: td3, pirl and pag over td3 with plain ReLU MLP networks and "
          "backend auto or fast do. Drop --batched to run the seeds as worker processes");
    TrainOptions o;
    o.out_dir = seed_dir(out, s).string();
    o.resume = r.count("resume") > 0;
    o.command = command_line(argc, argv);
    o.progress = 0;
    options.push_back(o);
  }
  std::vector<TrainResult> results(seeds.size());
  std::vector<std::function<void()>> bodies;
  for (std::size_t k = 0; k < seeds.size(); ++k)
    bodies.push_back([&, k] { results[k] = train(configs[k], file, options[k]); });
  std::fprintf(stderr, "train: %zu seeds in lockstep in one process\n", seeds.size());
  const auto t0 = std::chrono::steady_clock::now();
  const auto errors = lockstep::run(std::move(bodies));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int worst = 0;
  int64_t steps = 0;
  std::printf("%-6s %-6s %s\n", "seed", "exit", "final eval mse");
  for (std::size_t k = 0; k < seeds.size(); ++k) {
    int code = 0;
    if (errors[k]) {
      code = 1;
      try {
        std::rethrow_exception(errors[k]);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "valverl train: seed %llu: %s\n",
                     static_cast<unsigned long long>(seeds[k]), e.what());
      }
    } else if (results[k].diverged) {
      code = 4;
      std::fprintf(stderr, "valverl train: seed %llu: %s\n",
                   static_cast<unsigned long long>(seeds[k]), results[k].message.c_str());
    }
    steps += results[k].env_steps;
    std::printf("%-6llu %-6d %s\n", static_cast<unsigned long long>(seeds[k]), code,
                final_mse_text(options[k].out_dir).c_str());
    worst = std::max(worst, code);
  }
  if (r.count("resume"))  // the runs' steps include those before the checkpoints
    std::printf("%zu seeds, resumed, in %.1f s\n", seeds.size(), wall);
  else
    std::printf("%zu seeds, %lld env steps in %.1f s: %.0f seed-steps/s\n", seeds.size(),
                static_cast<long long>(steps), wall, steps / wall);
  return worst;
}

int run_seeds(int argc, char** argv, const cxxopts::ParseResult& r) {
  const auto seeds = parse_seeds(r["seeds"].as<std::string>());
  const int jobs = std::max(1, r["jobs"].as<int>());
  if (!r.count("out"))
    throw ConfigError("--seeds needs --out DIR (one run directory per seed under it)");
  const fs::path out = r["out"].as<std::string>();
  if (out.string().find("{seed}") == std::string::npos) fs::create_directories(out);
  // The worker's arguments: ours minus --seeds/--jobs/--out, plus --seed S --out DIR/seed_S.
  std::vector<std::string> base;
  for (int i = 0; i < argc; ++i) {
    const std::string a = argv[i];
    auto takes_value = [&](const char* name) { return a == name; };
    if (takes_value("--seeds") || takes_value("--jobs") || takes_value("--out") ||
        takes_value("--seed")) {
      ++i;
      continue;
    }
    if (a.rfind("--seeds=", 0) == 0 || a.rfind("--jobs=", 0) == 0 || a.rfind("--out=", 0) == 0 ||
        a.rfind("--seed=", 0) == 0)
      continue;
    base.push_back(a);
  }
  std::map<pid_t, uint64_t> running;
  std::map<uint64_t, int> status;
  std::size_t next = 0;
  while (next < seeds.size() || !running.empty()) {
    while (next < seeds.size() && static_cast<int>(running.size()) < jobs) {
      const uint64_t s = seeds[next++];
      std::vector<std::string> args = {"valverl", "train"};
      args.insert(args.end(), base.begin() + 1, base.end());
      args.insert(args.end(), {"--seed", std::to_string(s), "--out",
                               seed_dir(out.string(), s).string(), "--quiet"});
      std::vector<char*> cargs;
      for (auto& a : args) cargs.push_back(a.data());
      cargs.push_back(nullptr);
      const pid_t pid = fork();
      if (pid < 0) throw std::runtime_error("fork failed");
      if (pid == 0) {
        execv("/proc/self/exe", cargs.data());
        std::perror("execv /proc/self/exe");
        _exit(127);
      }
      running[pid] = s;
      std::fprintf(stderr, "train: seed %llu started (pid %d)\n",
                   static_cast<unsigned long long>(s), pid);
    }
    int st = 0;
    const pid_t pid = waitpid(-1, &st, 0);
    if (pid < 0) break;
    const uint64_t s = running[pid];
    running.erase(pid);
    status[s] = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    std::fprintf(stderr, "train: seed %llu finished (exit %d)\n",
                 static_cast<unsigned long long>(s), status[s]);
  }
  int worst = 0;
  std::printf("%-6s %-6s %s\n", "seed", "exit", "final eval mse");
  for (const auto& [s, code] : status) {
    std::printf("%-6llu %-6d %s\n", static_cast<unsigned long long>(s), code,
                final_mse_text(seed_dir(out.string(), s)).c_str());
    worst = std::max(worst, code);
  }
  return worst;
}

int run_train(int argc, char** argv) {
  cxxopts::Options options("valverl train", "Train an agent described by an experiment YAML file");
  options.positional_help("CONFIG.yaml");
  options.add_options()("config", "Experiment file (experiments/<agent>_<valve>.yaml)",
                        cxxopts::value<std::string>())(
      "seed", "Seed of the run (overrides the file's)", cxxopts::value<uint64_t>())(
      "episodes", "Training budget in episodes (overrides the file's)", cxxopts::value<int>())(
      "out", "Run directory (with --seeds: the parent of one directory per seed)",
      cxxopts::value<std::string>())("set",
                                     "Override a key, e.g. --set agent.actor_lr=3e-4 (repeatable)",
                                     cxxopts::value<std::vector<std::string>>())(
      "resume", "Continue the run in --out from its last checkpoint")(
      "seeds", "Train several seeds, e.g. 0-4 or 0,3,5, in worker processes",
      cxxopts::value<std::string>())(
      "batched",
      "With --seeds: all seeds in this process, their networks' calls in one pass (TD3/PI-RL "
      "fast path)")("jobs", "Worker processes at a time with --seeds",
                    cxxopts::value<int>()->default_value("2"))("quiet", "No progress bar");
  options.parse_positional({"config"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  use_single_thread();
  if (r.count("batched") && !r.count("seeds"))
    throw ConfigError("--batched: needs --seeds (e.g. --seeds 0-4 --batched)");
  if (r.count("seeds"))
    return r.count("batched") ? run_batched(argc, argv, r) : run_seeds(argc, argv, r);

  YAML::Node root;
  std::string file;
  if (r.count("resume") && r.count("out") &&
      fs::exists(fs::path(r["out"].as<std::string>()) / "config.yaml")) {
    // A resumed run continues with the config it started with.
    file = (fs::path(r["out"].as<std::string>()) / "config.yaml").string();
    root = load_yaml_file(file);
  } else {
    if (!r.count("config")) throw ConfigError("missing CONFIG.yaml (see valverl train --help)");
    file = r["config"].as<std::string>();
    root = load_yaml_file(file);
  }
  if (r.count("set")) apply_overrides(root, r["set"].as<std::vector<std::string>>());
  if (r.count("seed")) root["seed"] = r["seed"].as<uint64_t>();
  if (r.count("episodes")) root["episodes"] = r["episodes"].as<int>();
  const ExperimentConfig c = load_experiment(root, file);

  TrainOptions opt;
  opt.out_dir =
      r.count("out") ? r["out"].as<std::string>() : fmt::format("runs/{}__seed{}", c.name, c.seed);
  opt.resume = r.count("resume") > 0;
  opt.command = command_line(argc, argv);
  opt.progress = r.count("quiet") ? 0 : -1;
  const TrainResult t = train(c, file, opt);
  if (t.diverged) {
    std::fprintf(stderr, "valverl train: %s\n", t.message.c_str());
    return 4;
  }
  const double pi = guide_evaluation(c, file).mse;
  std::printf("%s: %d episodes, %lld env steps, %.1f s -> %s\n", c.name.c_str(), t.episodes,
              static_cast<long long>(t.env_steps), t.wall_s, opt.out_dir.c_str());
  std::printf("eval (%d episodes, schedule %s, seed %llu): mse %.6f   guide mse %.6f\n",
              c.eval.episodes, c.eval.schedule.c_str(),
              static_cast<unsigned long long>(c.eval.seed), t.final_eval.mse, pi);
  if (!t.message.empty()) std::printf("%s\n", t.message.c_str());
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  std::printf("peak RSS %.1f MB\n", u.ru_maxrss / 1024.0);
  return 0;
}

}  // namespace
VALVERL_COMMAND(train, "Train an agent from an experiment file (one seed or several)", run_train);
}  // namespace valverl
