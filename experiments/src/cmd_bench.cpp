// valverl bench train: training throughput of any agent (study/throughput.h), the same work
// as the peers' TD3 (docs/speed.md): one env step and one gradient step (batch 256, 2 x 64
// networks for every learner) per step after learning_starts, one thread, with the
// arithmetic floor beside it (the rate if the products ran at this core's peak, nothing else).
// Several agents in one invocation run in turns, round after round, so that a neighbour's
// load hits each of them alike:
//   valverl bench train --agent td3,sac,pag:sac,crossq --rounds 3
#include <algorithm>
#include <cstdio>
#include <sstream>
#include <vector>

#include "agents/runtime.h"
#include "agents/td3.h"
#include "cli/cli_common.h"
#include "cli/command.h"
#include "study/throughput.h"

namespace valverl {
namespace {

// One agent of the list: `pag:sac` is pag over sac.
struct Entry {
  std::string agent, base, backend;
  std::string label() const {
    return agent + (base.empty() ? "" : ":" + base) + (backend.empty() ? "" : " " + backend);
  }
};

std::vector<Entry> parse_agents(const std::string& list, const std::string& backend) {
  std::vector<Entry> out;
  std::stringstream in(list);
  std::string item;
  while (std::getline(in, item, ',')) {
    Entry e;
    const auto colon = item.find(':');
    e.agent = item.substr(0, colon);
    if (colon != std::string::npos) e.base = item.substr(colon + 1);
    if (e.agent.empty() || (colon != std::string::npos && e.base.empty()))
      throw ConfigError("--agent: '" + list + "' is not a list like td3,sac,pag:sac,crossq");
    if (!e.base.empty() && e.agent != "pag")
      throw ConfigError("--agent: '" + item + "': only pag takes a base learner (pag:BASE)");
    const std::string arithmetic = arithmetic_of(e.agent, e.base);
    // Only TD3- and SAC-based agents have a backend key; the others run as they are.
    const bool has_backend = arithmetic == "td3" || arithmetic == "sac";
    if (!has_backend || backend == "auto") {
      out.push_back(e);
    } else if (backend == "both") {
      for (const char* b : {"fast", "autograd"}) out.push_back({e.agent, e.base, b});
    } else {
      out.push_back({e.agent, e.base, backend});
    }
  }
  if (out.empty()) throw ConfigError("--agent: empty");
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int run_bench(int argc, char** argv) {
  cxxopts::Options options("valverl bench",
                           "Benchmarks. `valverl bench train`: training throughput");
  options.positional_help("train");
  options.add_options()("what", "What to measure: train",
                        cxxopts::value<std::string>()->default_value("train"))(
      "agent",
      "Registered agents, comma-separated, run in turns (td3, pirl, sac, crossq, pag, "
      "pag:BASE for pag over BASE)",
      cxxopts::value<std::string>()->default_value("td3"))(
      "rounds", "Times the list runs, in turns (the rates: median over the rounds)",
      cxxopts::value<int>()->default_value("1"))(
      "backend", "td3/sac arithmetic: auto, fast, autograd, or both (fast then autograd, same run)",
      cxxopts::value<std::string>()->default_value("auto"))(
      "kernels", "td3's fast path's products: native (agents/fast/simd.h) or blas",
      cxxopts::value<std::string>()->default_value("native"))(
      "hidden", "hidden widths of every agent's actor and critics",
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
      "json", "Print one JSON object (an array for several agents, backends or rounds)");
  options.parse_positional({"what"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (r["what"].as<std::string>() != "train")
    throw ConfigError("bench: unknown benchmark '" + r["what"].as<std::string>() +
                      "' (available: train)");
  use_single_thread();
  if (r["steps"].as<int64_t>() < 1) throw ConfigError("--steps: must be >= 1");
  const int rounds = r["rounds"].as<int>();
  if (rounds < 1 || rounds > 100) throw ConfigError("--rounds: must be in [1, 100]");
  const std::string b = r["backend"].as<std::string>();
  if (b != "auto" && b != "fast" && b != "autograd" && b != "both")
    throw ConfigError("--backend: value '" + b + "' is not one of auto, fast, autograd, both");
  const std::string kern = r["kernels"].as<std::string>();
  if (kern != "blas" && kern != "native")
    throw ConfigError("--kernels: value '" + kern + "' is not one of blas, native");
  const std::vector<Entry> entries = parse_agents(r["agent"].as<std::string>(), b);
  ThroughputConfig c;
  c.kernels = kern;
  c.hidden = parse_widths(r["hidden"].as<std::string>());
  c.steps = r["steps"].as<int64_t>();
  c.learning_starts = r["learning-starts"].as<int64_t>();
  c.batch = r["batch"].as<int>();
  c.valve = r["valve"].as<std::string>();
  c.seed = r["seed"].as<uint64_t>();
  const int seeds = r["seeds"].as<int>();
  if (seeds < 0 || seeds > 1000) throw ConfigError("--seeds: must be in [0, 1000]");
  c.seeds = seeds;

  const std::string load_before = load_average();
  // results[e][k]: entry e in round k.
  std::vector<std::vector<ThroughputResult>> results(entries.size());
  for (int k = 0; k < rounds; ++k)
    for (std::size_t e = 0; e < entries.size(); ++e) {
      c.agent = entries[e].agent;
      c.base = entries[e].base;
      c.backend = entries[e].backend;
      results[e].push_back(measure_throughput(c));
    }
  const std::string load_after = load_average();

  EnvConfig ec;
  ec.valve = c.valve;
  const int obs = make_env(ec, "--valve")->spec().observation_size();
  const CorePeak peak = core_peak();
  std::vector<double> flop(entries.size()), floor_rate(entries.size());
  for (std::size_t e = 0; e < entries.size(); ++e) {
    flop[e] = learner_flop_per_step(entries[e].agent, entries[e].base, obs, c.hidden, c.batch);
    floor_rate[e] = flop[e] > 0 ? peak.gflops * 1e9 / flop[e] : 0.0;
  }
  auto pct = [&](std::size_t e, double rate) {
    return floor_rate[e] > 0 ? 100.0 * rate / floor_rate[e] : 0.0;
  };

  if (r.count("json")) {
    nlohmann::json all = nlohmann::json::array();
    for (std::size_t e = 0; e < entries.size(); ++e)
      for (int k = 0; k < rounds; ++k) {
        const ThroughputResult& m = results[e][k];
        const std::string arithmetic = arithmetic_of(entries[e].agent, entries[e].base);
        all.push_back({{"agent", entries[e].agent},
                       {"base", entries[e].base},
                       {"backend", m.backend},
                       {"round", k},
                       {"steps", c.steps},
                       {"learning_starts", c.learning_starts},
                       {"batch", c.batch},
                       {"hidden", c.hidden},
                       {"threads", 1},
                       {"seeds", seeds},
                       {"seconds", m.seconds},
                       {"steps_per_s", m.steps_per_s},
                       {"cpu_seconds", m.cpu_seconds},
                       {"steps_per_cpu_s", m.steps_per_cpu_s},
                       {"peak_rss_mb", peak_rss_mb()},
                       {"blas", blas_in_use()},
                       {"kernels", arithmetic == "td3" ? kern : ""},
                       {"flop_per_step", flop[e]},
                       {"peak_gflops", peak.gflops},
                       {"peak_source", peak.source},
                       {"isa", peak.isa},
                       {"fma_peak_gflops", peak.fma_gflops},
                       {"fma_loop_gflops", peak.loop_gflops},
                       {"native_dense_gflops", peak.dense_gflops},
                       {"native_sparse_gflops", peak.sparse_gflops},
                       {"sgemm_peak_gflops", peak.sgemm_gflops},
                       {"clock_ghz", peak.clock_ghz},
                       {"measured_clock_ghz", peak.measured_ghz},
                       {"cpufreq_max_ghz", peak.cpufreq_ghz},
                       {"lanes", peak.lanes},
                       {"fma_units", peak.fma_units},
                       {"floor_steps_per_s", floor_rate[e]},
                       {"pct_of_floor", pct(e, m.steps_per_cpu_s)},
                       {"load_before", load_before},
                       {"load_after", load_after},
                       {"describe", m.describe}});
      }
    print_json(all.size() == 1 ? all[0] : all);
    return 0;
  }
  std::printf("batch %d, hidden %s (every agent), %lld steps after %lld random ones, 1 thread",
              c.batch, r["hidden"].as<std::string>().c_str(), static_cast<long long>(c.steps),
              static_cast<long long>(c.learning_starts));
  std::printf(rounds > 1 ? ", %d rounds in turns\n" : "\n", rounds);
  if (seeds > 0) std::printf("seeds: %d in lockstep (rates: seed-steps)\n", seeds);
  std::printf("blas: %s\n", blas_in_use().c_str());
  std::printf("kernels: %s\n", kern.c_str());
  std::printf("peak_rss_mb: %.1f\n", peak_rss_mb());
  std::printf("load average: %s before, %s after (2 cores shared: compare CPU-time rates)\n",
              load_before.c_str(), load_after.c_str());
  std::printf(
      "core peak, GFLOP per CPU second (study/throughput.h): fma %.1f (%d lanes x 2 x %d FMA "
      "units x %.2f GHz; clock measured %.2f, cpufreq max %.2f), fma loop %.1f, native 256x64x64 "
      "dense %.1f, ReLU-sparse %.1f (half the units dead, FLOP counted dense), sgemm %.1f\n",
      peak.fma_gflops, peak.lanes, peak.fma_units, peak.clock_ghz, peak.measured_ghz,
      peak.cpufreq_ghz, peak.loop_gflops, peak.dense_gflops, peak.sparse_gflops, peak.sgemm_gflops);
  std::printf("peak_gflops: %.1f (the largest: %s; isa %s)\n", peak.gflops, peak.source.c_str(),
              peak.isa.c_str());
  if (entries.size() == 1 && rounds == 1) {
    // One result: plain `key: value` lines (benchmarks/compare_learners.sh greps them).
    const ThroughputResult& m = results[0][0];
    if (flop[0] > 0) {
      std::printf("flop_per_step: %.2f MFLOP (counted from the shapes, dense)\n", flop[0] / 1e6);
      std::printf("floor_steps_per_s: %.1f\n", floor_rate[0]);
    }
    std::printf("agent: %s\n", m.describe.c_str());
    std::printf("recent episode cost: %.3f\n", m.recent_cost);
    std::printf("steps_per_cpu_s: %.1f   (CPU time of the training thread)\n", m.steps_per_cpu_s);
    std::printf("steps_per_s: %.1f\n", m.steps_per_s);
    if (floor_rate[0] > 0)
      std::printf("pct_of_floor: %.1f   (steps per CPU second / floor)\n",
                  pct(0, m.steps_per_cpu_s));
    return 0;
  }
  // A table: the median over the rounds, the range beside it; x first = against the first row.
  std::printf("\n%-22s %11s %17s %10s %8s %8s %7s  %s\n", "agent", "steps/cpu-s", "range",
              "steps/s", "MFLOP", "% floor", "x first", "runs on");
  double first = 0.0;
  for (std::size_t e = 0; e < entries.size(); ++e) {
    std::vector<double> cpu, wall;
    for (const auto& m : results[e]) {
      cpu.push_back(m.steps_per_cpu_s);
      wall.push_back(m.steps_per_s);
    }
    const double rate = median(cpu);
    if (e == 0) first = rate;
    char range[64];
    std::snprintf(range, sizeof range, "%.0f-%.0f", *std::min_element(cpu.begin(), cpu.end()),
                  *std::max_element(cpu.begin(), cpu.end()));
    std::printf("%-22s %11.1f %17s %10.1f %8.2f %8.1f %7.2f  %s\n", entries[e].label().c_str(),
                rate, range, median(wall), flop[e] / 1e6, pct(e, rate), rate / first,
                results[e][0].describe.c_str());
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(bench, "Benchmarks: `bench train` measures training throughput", run_bench);
}  // namespace valverl
