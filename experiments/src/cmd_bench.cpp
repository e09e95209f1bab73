// valverl bench train: training throughput of any agent (study/throughput.h), the same work
// as the peers' TD3 (docs/speed.md): one env step and one gradient step (batch 256, 2 x 64
// networks) per step after learning_starts, one thread, with the arithmetic floor beside it
// (the rate if the products ran at this machine's SGEMM peak, nothing else).
#include <cstdio>
#include <vector>

#include "agents/runtime.h"
#include "agents/td3.h"
#include "cli/cli_common.h"
#include "cli/command.h"
#include "study/throughput.h"

namespace valverl {
namespace {

int run_bench(int argc, char** argv) {
  cxxopts::Options options("valverl bench",
                           "Benchmarks. `valverl bench train`: training throughput");
  options.positional_help("train");
  options.add_options()("what", "What to measure: train",
                        cxxopts::value<std::string>()->default_value("train"))(
      "agent", "A registered agent (td3, pirl, sac, pag, ...)",
      cxxopts::value<std::string>()->default_value("td3"))(
      "backend",
      "td3/pirl arithmetic: auto, fast, autograd, or both (fast then autograd, same run)",
      cxxopts::value<std::string>()->default_value("auto"))(
      "kernels", "td3/pirl fast path's products: native (agents/fast/simd.h) or blas",
      cxxopts::value<std::string>()->default_value("native"))(
      "hidden", "td3/pirl hidden widths of actor and critics",
      cxxopts::value<std::string>()->default_value("64,64"))(
      "steps", "Measured steps (after learning_starts)",
      cxxopts::value<int64_t>()->default_value("20000"))(
      "learning-starts", "Random steps before the measured ones",
      cxxopts::value<int64_t>()->default_value("1000"))(
      "batch", "Batch size", cxxopts::value<int>()->default_value("256"))(
      "valve", "Valve", cxxopts::value<std::string>()->default_value("valve1"))(
      "seed", "Seed", cxxopts::value<uint64_t>()->default_value("0"))(
      "seeds",
      "Train N seeds at once in lockstep in this process (train --seeds --batched); rates are "
      "seed-steps",
      cxxopts::value<int>()->default_value("0"))(
      "json", "Print one JSON object (an array with --backend both)");
  options.parse_positional({"what"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (r["what"].as<std::string>() != "train")
    throw ConfigError("bench: unknown benchmark '" + r["what"].as<std::string>() +
                      "' (available: train)");
  use_single_thread();
  if (r["steps"].as<int64_t>() < 1) throw ConfigError("--steps: must be >= 1");
  const std::string b = r["backend"].as<std::string>();
  if (b != "auto" && b != "fast" && b != "autograd" && b != "both")
    throw ConfigError("--backend: value '" + b + "' is not one of auto, fast, autograd, both");
  const std::string kern = r["kernels"].as<std::string>();
  if (kern != "blas" && kern != "native")
    throw ConfigError("--kernels: value '" + kern + "' is not one of blas, native");
  const std::string agent_type = r["agent"].as<std::string>();
  // Only TD3-based agents have a backend key; the others run as they are.
  const bool has_backend = agent_type == "td3" || agent_type == "pirl";
  std::vector<std::string> backends;
  if (!has_backend)
    backends = {""};
  else if (b == "both")
    backends = {"fast", "autograd"};
  else
    backends = {b};
  ThroughputConfig c;
  c.agent = agent_type;
  c.kernels = kern;
  if (has_backend) c.hidden = parse_widths(r["hidden"].as<std::string>());
  c.steps = r["steps"].as<int64_t>();
  c.learning_starts = r["learning-starts"].as<int64_t>();
  c.batch = r["batch"].as<int>();
  c.valve = r["valve"].as<std::string>();
  c.seed = r["seed"].as<uint64_t>();

  const std::string load_before = load_average();
  std::vector<ThroughputResult> results;
  const int seeds = r["seeds"].as<int>();
  if (seeds < 0 || seeds > 1000) throw ConfigError("--seeds: must be in [0, 1000]");
  c.seeds = seeds;
  for (const auto& backend : backends) {
    c.backend = backend;
    results.push_back(measure_throughput(c));
  }
  const std::string load_after = load_average();
  // The floor: TD3-based agents only (their shapes are known here).
  double flop = 0.0, peak = 0.0;
  if (has_backend) {
    EnvConfig ec;
    ec.valve = c.valve;
    const int obs = make_env(ec, "--valve")->spec().observation_size();
    flop = td3_flop_per_step(obs, c.hidden, c.batch, Td3Config{}.policy_delay);
    peak = sgemm_peak_gflops();
  }
  const double floor_rate = flop > 0 ? peak * 1e9 / flop : 0.0;
  if (r.count("json")) {
    nlohmann::json all = nlohmann::json::array();
    for (const auto& m : results)
      all.push_back(
          {{"agent", agent_type},
           {"backend", m.backend},
           {"steps", r["steps"].as<int64_t>()},
           {"learning_starts", r["learning-starts"].as<int64_t>()},
           {"batch", r["batch"].as<int>()},
           {"threads", 1},
           {"seeds", seeds},
           {"seconds", m.seconds},
           {"steps_per_s", m.steps_per_s},
           {"cpu_seconds", m.cpu_seconds},
           {"steps_per_cpu_s", m.steps_per_cpu_s},
           {"peak_rss_mb", peak_rss_mb()},
           {"blas", blas_in_use()},
           {"kernels", has_backend ? kern : ""},
           {"flop_per_step", flop},
           {"sgemm_peak_gflops", peak},
           {"floor_steps_per_s", floor_rate},
           {"pct_of_floor", floor_rate > 0 ? 100.0 * m.steps_per_cpu_s / floor_rate : 0.0},
           {"load_before", load_before},
           {"load_after", load_after},
           {"describe", m.describe}});
    print_json(results.size() == 1 ? all[0] : all);
    return 0;
  }
  std::printf("agent %s, batch %d, %lld steps after %lld random ones, 1 thread\n",
              agent_type.c_str(), r["batch"].as<int>(),
              static_cast<long long>(r["steps"].as<int64_t>()),
              static_cast<long long>(r["learning-starts"].as<int64_t>()));
  if (seeds > 0) std::printf("seeds: %d in lockstep (rates: seed-steps)\n", seeds);
  std::printf("blas: %s\n", blas_in_use().c_str());
  if (has_backend) std::printf("kernels: %s\n", kern.c_str());
  std::printf("peak_rss_mb: %.1f\n", peak_rss_mb());
  std::printf("load average: %s before, %s after (2 cores shared: compare CPU-time rates)\n",
              load_before.c_str(), load_after.c_str());
  if (flop > 0) {
    std::printf("flop_per_step: %.2f MFLOP (counted from the shapes)\n", flop / 1e6);
    std::printf("sgemm_peak_gflops: %.1f (one thread, 512^3, per CPU second)\n", peak);
    std::printf("floor_steps_per_s: %.1f\n", floor_rate);
  }
  for (const auto& m : results) {
    // One result: plain `key: value` lines (benchmarks/compare_td3.sh greps them).
    const std::string p = results.size() > 1 ? m.backend + " " : "";
    std::printf("%sagent: %s\n", p.c_str(), m.describe.c_str());
    std::printf("%srecent episode cost: %.3f\n", p.c_str(), m.recent_cost);
    std::printf("%ssteps_per_cpu_s: %.1f   (CPU time of the training thread)\n", p.c_str(),
                m.steps_per_cpu_s);
    std::printf("%ssteps_per_s: %.1f\n", p.c_str(), m.steps_per_s);
    if (floor_rate > 0)
      std::printf("%spct_of_floor: %.1f   (steps per CPU second / floor)\n", p.c_str(),
                  100.0 * m.steps_per_cpu_s / floor_rate);
  }
  if (results.size() == 2)
    std::printf("fast / autograd: %.2fx (CPU time)\n",
                results[0].steps_per_cpu_s / results[1].steps_per_cpu_s);
  return 0;
}

}  // namespace
VALVERL_COMMAND(bench, "Benchmarks: `bench train` measures training throughput", run_bench);
}  // namespace valverl
