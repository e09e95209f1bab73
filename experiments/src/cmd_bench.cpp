// valverl bench train: training throughput of TD3 / PI-RL, the same work as
// ../shared/peers/td3_reference.py: one env step and one gradient step (batch 256, 2 x 64
// networks) per step after learning_starts, one thread.
#include <fmt/format.h>
#include <sys/resource.h>

#include <chrono>
#include <ctime>
#include <cstdio>

#include "agents/runtime.h"
#include "core/agent.h"
#include "experiments/src/cli_common.h"
#include "experiments/src/command.h"

namespace valverl {
namespace {

// CPU time of this thread: on a shared machine the wall clock measures the neighbours too.
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // kilobytes on Linux
}

int run_bench(int argc, char** argv) {
  cxxopts::Options options("valverl bench", "Benchmarks. `valverl bench train`: training throughput");
  options.positional_help("train");
  options.add_options()
    ("what", "What to measure: train", cxxopts::value<std::string>()->default_value("train"))
    ("agent", "td3 or pirl", cxxopts::value<std::string>()->default_value("td3"))
    ("steps", "Measured steps (after learning_starts)", cxxopts::value<int64_t>()->default_value("20000"))
    ("learning-starts", "Random steps before the measured ones", cxxopts::value<int64_t>()->default_value("1000"))
    ("batch", "Batch size", cxxopts::value<int>()->default_value("256"))
    ("valve", "Valve", cxxopts::value<std::string>()->default_value("valve1"))
    ("seed", "Seed", cxxopts::value<uint64_t>()->default_value("0"))
    ("json", "Print one JSON object");
  options.parse_positional({"what"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (r["what"].as<std::string>() != "train")
    throw ConfigError("bench: unknown benchmark '" + r["what"].as<std::string>() + "' (available: train)");
  use_single_thread();
  const std::string agent_type = r["agent"].as<std::string>();
  const int64_t steps = r["steps"].as<int64_t>(), starts = r["learning-starts"].as<int64_t>();
  if (steps < 1) throw ConfigError("--steps: must be >= 1");

  EnvConfig ec;
  ec.valve = r["valve"].as<std::string>();
  auto env = make_env(ec, "--valve");
  AgentContext ctx;
  ctx.config = YAML::Node(YAML::NodeType::Map);
  ctx.config["type"] = agent_type;
  ctx.config["batch_size"] = r["batch"].as<int>();
  ctx.config["learning_starts"] = starts;
  ctx.config["buffer_size"] = std::max<int64_t>(steps + starts, 1);
  ctx.file = "--agent";
  ctx.spec = env->spec();
  ctx.seed = r["seed"].as<uint64_t>();
  auto agent = make_agent(ctx);

  using Clock = std::chrono::steady_clock;
  Observation x = env->reset(ctx.seed);
  Clock::time_point t0;
  double cpu0 = 0.0;
  double episode_cost = 0.0, last_costs = 0.0;
  int episodes = 0;
  for (int64_t step = 0; step < steps + starts; ++step) {
    if (step == starts) {
      t0 = Clock::now();
      cpu0 = thread_cpu_s();
    }
    const double u = agent->act(x, true);
    const StepResult s = env->step(u);
    agent->observe({x, s.info.control, s.cost, s.observation, s.terminated, s.truncated});
    agent->update();
    episode_cost += s.cost;
    x = s.observation;
    if (s.terminated || s.truncated) {
      ++episodes;
      last_costs = 0.9 * last_costs + 0.1 * episode_cost;
      episode_cost = 0.0;
      x = env->reset();
    }
  }
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  const double sps = steps / dt;
  const double cpu = thread_cpu_s() - cpu0;
  if (r.count("json")) {
    print_json({{"agent", agent_type}, {"steps", steps}, {"learning_starts", starts},
                {"batch", r["batch"].as<int>()}, {"threads", 1}, {"seconds", dt},
                {"steps_per_s", sps}, {"cpu_seconds", cpu}, {"steps_per_cpu_s", steps / cpu}, {"peak_rss_mb", peak_rss_mb()}, {"blas", blas_in_use()},
                {"describe", agent->describe()}});
  } else {
    std::printf("agent %s (%s), batch %d, %lld steps after %lld random ones, 1 thread\n",
                agent_type.c_str(), agent->describe().c_str(), r["batch"].as<int>(),
                static_cast<long long>(steps), static_cast<long long>(starts));
    std::printf("blas: %s\n", blas_in_use().c_str());
    std::printf("peak_rss_mb: %.1f\n", peak_rss_mb());
    std::printf("recent episode cost: %.3f\n", last_costs);
    std::printf("steps_per_cpu_s: %.1f   (CPU time of the training thread)\n", steps / cpu);
    std::printf("steps_per_s: %.1f\n", sps);
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(bench, "Benchmarks: `bench train` measures training throughput", run_bench);
}  // namespace valverl
