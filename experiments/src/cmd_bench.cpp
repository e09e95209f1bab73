// valverl bench train: training throughput of any agent (TD3 / PI-RL on either path), the same
// work as ../shared/peers/td3_reference.py: one env step and one gradient step (batch 256,
// 2 x 64 networks) per step after learning_starts, one thread. Beside the rate: the FLOP of
// one step counted from the shapes, this machine's SGEMM peak measured in the same process,
// and so the arithmetic floor (the rate if the products ran at that peak, nothing else).
#include <fmt/format.h>
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <functional>
#include <sstream>
#include <vector>

#include "agents/runtime.h"
#include "agents/td3.h"
#include "core/agent.h"
#include "core/lockstep.h"
#include "experiments/src/cli_common.h"
#include "experiments/src/command.h"

// Fortran BLAS (the one the fast path's blas kernels call).
extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n,
                       const int* k, const float* alpha, const float* a, const int* lda,
                       const float* b, const int* ldb, const float* beta, float* c, const int* ldc);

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

std::string load_average() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

// GFLOP per CPU-second of one thread's sgemm on 512 x 512 x 512 (large enough for BLAS's
// best kernel, small enough to stay in L2): the peak the arithmetic floor is measured by.
double sgemm_peak_gflops() {
  const int n = 512;
  std::vector<float> a(n * n, 0.5f), b(n * n, 0.25f), c(n * n, 0.0f);
  const float one = 1.0f, zero = 0.0f;
  auto once = [&] {
    sgemm_("N", "N", &n, &n, &n, &one, a.data(), &n, b.data(), &n, &zero, c.data(), &n);
  };
  once();  // warm the caches and BLAS's buffers
  int reps = 0;
  const double t0 = thread_cpu_s();
  double t = 0.0;
  while ((t = thread_cpu_s() - t0) < 0.5) {
    once();
    ++reps;
  }
  return 2.0 * n * n * n * reps / t / 1e9;
}

// FLOP of one training step of TD3 / PI-RL, counted from the shapes: 2 per multiply-add of
// the matrix products (bias, activations, Adam and the env are left out: the floor is what
// the products alone would cost at the SGEMM peak).
//   critic step (every step):  target actor forward, twin target critics forward, twin
//                              critics forward, twin critics backward (weights and inputs
//                              except the first layer's input);
//   actor step (every policy_delay steps): actor forward, Q1 forward, Q1 backward to its
//                              input only, actor backward (weights);
//   act: the actor's forward on one row.
double td3_flop_per_step(int obs, const std::vector<int>& hidden, int batch, int policy_delay) {
  auto sizes = [&](int in) {
    std::vector<int> s{in};
    s.insert(s.end(), hidden.begin(), hidden.end());
    s.push_back(1);
    return s;
  };
  const auto actor = sizes(obs), critic = sizes(obs + 1);
  auto products = [](const std::vector<int>& s, int n, bool first_layer) {
    double f = 0.0;
    for (std::size_t l = first_layer ? 0 : 1; l + 1 < s.size(); ++l) f += 2.0 * n * s[l] * s[l + 1];
    return f;
  };
  const int n = batch;
  const double critic_step = products(actor, n, true) + 2 * products(critic, n, true) +
                             2 * products(critic, n, true) +
                             2 * (products(critic, n, true) + products(critic, n, false));
  const double actor_step = products(actor, n, true) + products(critic, n, true) +
                            products(critic, n, true) + products(actor, n, true) +
                            products(actor, n, false);
  return critic_step + actor_step / policy_delay + products(actor, 1, true);
}

std::vector<int> parse_widths(const std::string& s) {
  std::vector<int> out;
  std::stringstream in(s);
  std::string part;
  while (std::getline(in, part, ',')) {
    try {
      out.push_back(std::stoi(part));
    } catch (const std::exception&) {
      throw ConfigError("--hidden: '" + s + "' is not a list of widths like 64,64");
    }
    if (out.back() < 1 || out.back() > 4096)
      throw ConfigError("--hidden: width " + part + " is not in [1, 4096]");
  }
  if (out.empty()) throw ConfigError("--hidden: empty");
  return out;
}

struct BenchResult {
  std::string backend, describe;
  double seconds = 0, steps_per_s = 0, cpu_seconds = 0, steps_per_cpu_s = 0, recent_cost = 0;
};

// One agent on one env: `starts` random steps, then `steps` measured steps of one env step
// and one gradient step each. With `seeds` > 0, that many agents (seeds seed, seed + 1, ...)
// each on its own env, in lockstep in this thread (core/lockstep.h: their networks' calls
// in one pass), the rates then counting seed-steps (steps summed over the seeds). The
// random steps make no network calls, so every seed has done its own before the clock
// starts.
BenchResult measure(const cxxopts::ParseResult& r, const std::string& backend, int seeds) {
  using Clock = std::chrono::steady_clock;
  const std::string agent_type = r["agent"].as<std::string>();
  const int64_t steps = r["steps"].as<int64_t>(), starts = r["learning-starts"].as<int64_t>();
  BenchResult out;
  std::vector<double> recent(std::max(seeds, 1), 0.0);
  Clock::time_point t0;
  double cpu0 = 0.0;
  auto one = [&](int k) {
    EnvConfig ec;
    ec.valve = r["valve"].as<std::string>();
    auto env = make_env(ec, "--valve");
    AgentContext ctx;
    ctx.config = YAML::Node(YAML::NodeType::Map);
    ctx.config["type"] = agent_type;
    ctx.config["batch_size"] = r["batch"].as<int>();
    ctx.config["learning_starts"] = starts;
    ctx.config["buffer_size"] = std::max<int64_t>(steps + starts, 1);
    if (!backend.empty()) {
      ctx.config["backend"] = backend;
      ctx.config["kernels"] = r["kernels"].as<std::string>();
      ctx.config["hidden"] = parse_widths(r["hidden"].as<std::string>());
    }
    if (agent_type == "pirl" || agent_type == "pag") ctx.guide = YAML::Load("{type: pi}");
    ctx.file = "--agent";
    ctx.spec = env->spec();
    ctx.seed = r["seed"].as<uint64_t>() + k;
    auto agent = make_agent(ctx);
    Observation x = env->reset(ctx.seed);
    double episode_cost = 0.0;
    for (int64_t step = 0; step < steps + starts; ++step) {
      if (step == starts) {  // in lockstep: the last seed to get here starts the clock
        t0 = Clock::now();
        cpu0 = thread_cpu_s();
      }
      const double u = agent->act(x, true);
      const StepResult st = env->step(u);
      agent->observe({x, st.info.control, st.cost, st.observation, st.terminated, st.truncated});
      agent->update();
      episode_cost += st.cost;
      x = st.observation;
      if (st.terminated || st.truncated) {
        recent[k] = 0.9 * recent[k] + 0.1 * episode_cost;
        episode_cost = 0.0;
        x = env->reset();
      }
    }
    if (k == 0) out.describe = agent->describe();
  };
  if (seeds == 0) {
    one(0);
  } else {
    const int marks = lockstep::batched_marks();
    std::vector<std::function<void()>> bodies;
    for (int k = 0; k < seeds; ++k) bodies.push_back([&, k] { one(k); });
    for (const auto& e : lockstep::run(std::move(bodies)))
      if (e) std::rethrow_exception(e);
    if (lockstep::batched_marks() == marks)
      throw ConfigError("--seeds: agent '" + agent_type +
                        "' does not train on the fast TD3 networks, the only ones that batch");
  }
  out.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  out.cpu_seconds = thread_cpu_s() - cpu0;
  const double total = static_cast<double>(std::max(seeds, 1)) * steps;
  out.steps_per_s = total / out.seconds;
  out.steps_per_cpu_s = total / out.cpu_seconds;
  out.recent_cost = recent[0];
  out.backend = backend.empty() ? "default" : backend;
  return out;
}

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

  const std::string load_before = load_average();
  std::vector<BenchResult> results;
  const int seeds = r["seeds"].as<int>();
  if (seeds < 0 || seeds > 1000) throw ConfigError("--seeds: must be in [0, 1000]");
  for (const auto& backend : backends) results.push_back(measure(r, backend, seeds));
  const std::string load_after = load_average();
  // The floor: TD3-based agents only (their shapes are known here).
  double flop = 0.0, peak = 0.0;
  if (has_backend) {
    EnvConfig ec;
    ec.valve = r["valve"].as<std::string>();
    const int obs = make_env(ec, "--valve")->spec().observation_size();
    flop = td3_flop_per_step(obs, parse_widths(r["hidden"].as<std::string>()), r["batch"].as<int>(),
                             Td3Config{}.policy_delay);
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
