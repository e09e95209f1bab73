#include "study/throughput.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <fstream>
#include <functional>
#include <sstream>

#include "agents/crossq.h"
#include "agents/fast/simd.h"
#include "agents/td3.h"
#include "core/agent.h"
#include "core/config.h"
#include "core/env.h"
#include "core/lockstep.h"
#include "envs/valve_env.h"

// Fortran BLAS (the one the fast path's blas kernels call).
extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n,
                       const int* k, const float* alpha, const float* a, const int* lda,
                       const float* b, const int* ldb, const float* beta, float* c, const int* ldc);

namespace valverl {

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

namespace {

// Cycles per CPU second of this thread: a chain of dependent adds, 8 per iteration (the
// loop's own counter runs beside it), one cycle each.
double measured_clock_ghz() {
  auto chain = [](int64_t iters) {
    uint64_t v = 0;
    for (int64_t i = 0; i < iters; ++i) {
#if defined(__x86_64__)
      asm volatile(
          "add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\t"
          "add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0"
          : "+r"(v));
#elif defined(__aarch64__)
      asm volatile(
          "add %0, %0, #1\n\tadd %0, %0, #1\n\tadd %0, %0, #1\n\tadd %0, %0, #1\n\t"
          "add %0, %0, #1\n\tadd %0, %0, #1\n\tadd %0, %0, #1\n\tadd %0, %0, #1"
          : "+r"(v));
#else
      return 0.0;
#endif
    }
    return static_cast<double>(v);
  };
  chain(1 << 20);  // up to speed
  double best = 0.0;
  for (int k = 0; k < 5; ++k) {  // the fastest of 5: a preempted slice only slows one
    const int64_t iters = 20'000'000;
    const double t0 = thread_cpu_s();
    const double adds = chain(iters);
    const double t = thread_cpu_s() - t0;
    if (adds > 0 && t > 0) best = std::max(best, adds / t / 1e9);
  }
  return best;
}

double cpufreq_max_ghz() {
  std::ifstream f("/sys/devices/system/cpu/cpu0/cpufreq/cpuinfo_max_freq");
  double khz = 0.0;
  return f >> khz ? khz / 1e6 : 0.0;
}

// GFLOP per CPU second of `flop` FLOP done by f, the best of 5 runs of about 0.1 s.
template <class F>
double best_rate(double flop, F&& f) {
  f();
  double best = 0.0;
  for (int k = 0; k < 5; ++k) {
    int reps = 0;
    const double t0 = thread_cpu_s();
    double t = 0.0;
    while ((t = thread_cpu_s() - t0) < 0.1) {
      f();
      ++reps;
    }
    best = std::max(best, flop * reps / t / 1e9);
  }
  return best;
}

}  // namespace

CorePeak core_peak() {
  CorePeak p;
  const simd::Kernels& k = simd::kernels();
  p.isa = simd::isa_name(simd::best_isa());
  p.lanes = k.width;
  p.measured_ghz = measured_clock_ghz();
  p.cpufreq_ghz = cpufreq_max_ghz();
  p.clock_ghz = std::max(p.measured_ghz, p.cpufreq_ghz);
  p.fma_gflops = p.lanes * 2.0 * p.fma_units * p.clock_ghz;
  const int64_t iters = 1 << 16;
  volatile float sink = 0.0f;
  p.loop_gflops = best_rate(12.0 * iters * p.lanes * 2, [&] { sink = k.fma_loop(iters); });
  // The 64 x 64 hidden layer of the benchmark's networks on a batch of 256.
  const int m = 256, n = 64, kk = 64;
  std::vector<float> a(m * kk), b(kk * n), c(m * n), bias(n, 0.01f);
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = 0.001f * static_cast<float>(i % 97);
  for (std::size_t i = 0; i < b.size(); ++i) b[i] = 0.01f * static_cast<float>(i % 13) - 0.06f;
  const double flop = 2.0 * m * n * kk;
  auto product = [&](bool sparse) {
    k.gemm(m, n, kk, a.data(), kk, 1, b.data(), n, c.data(), n, bias.data(), true, sparse);
  };
  p.dense_gflops = best_rate(flop, [&] { product(false); });
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < kk; j += 2) a[i * kk + j] = 0.0f;  // half the units dead
  p.sparse_gflops = best_rate(flop, [&] { product(true); });
  p.sgemm_gflops = sgemm_peak_gflops();
  p.gflops = 0.0;
  for (auto [v, name] : {std::pair{p.fma_gflops, "fma"}, std::pair{p.loop_gflops, "loop"},
                         std::pair{p.dense_gflops, "dense"}, std::pair{p.sparse_gflops, "sparse"},
                         std::pair{p.sgemm_gflops, "sgemm"}})
    if (v > p.gflops) {
      p.gflops = v;
      p.source = name;
    }
  (void)sink;
  return p;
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
namespace {
// The layer sizes of a network on `in` inputs with `out` outputs.
std::vector<int> layer_sizes(int in, const std::vector<int>& hidden, int out) {
  std::vector<int> s{in};
  s.insert(s.end(), hidden.begin(), hidden.end());
  s.push_back(out);
  return s;
}
// 2 n in out per layer, from the first (a forward or the weight gradient) or the second (an
// input gradient: the first layer's is not needed).
double products(const std::vector<int>& s, int n, bool first_layer) {
  double f = 0.0;
  for (std::size_t l = first_layer ? 0 : 1; l + 1 < s.size(); ++l) f += 2.0 * n * s[l] * s[l + 1];
  return f;
}
}  // namespace

double td3_flop_per_step(int obs, const std::vector<int>& hidden, int batch, int policy_delay) {
  const auto actor = layer_sizes(obs, hidden, 1), critic = layer_sizes(obs + 1, hidden, 1);
  const int n = batch;
  const double critic_step = products(actor, n, true) + 2 * products(critic, n, true) +
                             2 * products(critic, n, true) +
                             2 * (products(critic, n, true) + products(critic, n, false));
  const double actor_step = products(actor, n, true) + products(critic, n, true) +
                            products(critic, n, true) + products(actor, n, true) +
                            products(actor, n, false);
  return critic_step + actor_step / policy_delay + products(actor, 1, true);
}

std::string arithmetic_of(const std::string& agent, const std::string& base) {
  if (agent == "pirl") return "td3";
  if (agent == "pag") return base.empty() ? "td3" : base;
  return agent;
}

// SAC (agents/sac.cpp), every step: the actor's forward on x' (the target's a'), the target
// twins' forward, the twins' forward and backward (weights and inputs), then the actor step:
// the actor's forward on x, both twins' forward and backward to their input (the actor
// minimises max(Q1, Q2)), the actor's backward. Its actor outputs (mu, s): 2 outputs.
// CrossQ (agents/crossq.cpp): the twins' forward and backward on 2n rows (x and x' in one
// batch-renormalised pass), the actor's forward on x'; every policy_delay steps the actor
// step as SAC's. PAG (agents/guided.h) adds the target twins on the guide's next action (its
// target mix; on by default for pag, off for pirl).
double learner_flop_per_step(const std::string& agent, const std::string& base, int obs,
                             const std::vector<int>& hidden, int batch) {
  const std::string a = arithmetic_of(agent, base);
  const int n = batch;
  const auto critic = layer_sizes(obs + 1, hidden, 1);
  const double twins_forward = 2 * products(critic, n, true);
  const double mix = agent == "pag" ? twins_forward : 0.0;
  if (a == "td3") return td3_flop_per_step(obs, hidden, batch, Td3Config{}.policy_delay) + mix;
  const auto actor = layer_sizes(obs, hidden, 2);
  const double actor_forward = products(actor, n, true);
  const double sac_actor_step =
      actor_forward + 2 * twins_forward + products(actor, n, true) + products(actor, n, false);
  const double act = products(actor, 1, true);
  if (a == "sac") {
    const double critic_step =
        twins_forward + 2 * (products(critic, n, true) + products(critic, n, false));
    return actor_forward + twins_forward + critic_step + sac_actor_step + act + mix;
  }
  if (a == "crossq") {
    const double joint = 2 * (2 * products(critic, 2 * n, true) + products(critic, 2 * n, false));
    return actor_forward + joint + sac_actor_step / CrossQConfig{}.policy_delay + act + mix;
  }
  return 0.0;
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

ThroughputResult measure_throughput(const ThroughputConfig& c) {
  const std::string& backend = c.backend;
  const int seeds = c.seeds;
  using Clock = std::chrono::steady_clock;
  const std::string& agent_type = c.agent;
  const int64_t steps = c.steps, starts = c.learning_starts;
  ThroughputResult out;
  std::vector<double> recent(std::max(seeds, 1), 0.0);
  Clock::time_point t0;
  double cpu0 = 0.0;
  auto one = [&](int k) {
    EnvConfig ec;
    ec.valve = c.valve;
    auto env = make_env(ec, "--valve");
    AgentContext ctx;
    ctx.config = YAML::Node(YAML::NodeType::Map);
    ctx.config["type"] = agent_type;
    ctx.config["batch_size"] = c.batch;
    ctx.config["learning_starts"] = starts;
    ctx.config["buffer_size"] = std::max<int64_t>(steps + starts, 1);
    ctx.config["hidden"] = c.hidden;  // every learner on the same shapes
    const std::string arithmetic = arithmetic_of(agent_type, c.base);
    if (agent_type == "pag" && !c.base.empty()) ctx.config["base"] = c.base;
    if (!backend.empty() && (arithmetic == "td3" || arithmetic == "sac"))
      ctx.config["backend"] = backend;
    if (arithmetic == "td3") ctx.config["kernels"] = c.kernels;
    if (agent_type == "pirl" || agent_type == "pag") ctx.guide = YAML::Load("{type: pi}");
    ctx.file = "--agent";
    ctx.spec = env->spec();
    ctx.seed = c.seed + k;
    auto agent = make_agent(ctx);
    // The trainer's loop (core/trainer.cpp): one transition whose storage is reused.
    Transition t;
    t.x = env->reset(ctx.seed);
    double episode_cost = 0.0;
    for (int64_t step = 0; step < steps + starts; ++step) {
      if (step == starts) {  // in lockstep: the last seed to get here starts the clock
        t0 = Clock::now();
        cpu0 = thread_cpu_s();
      }
      const StepResult& st = env->step(agent->act(t.x, true));
      t.set_outcome(st);
      agent->observe(t);
      agent->update();
      episode_cost += st.cost;
      if (st.terminated || st.truncated) {
        recent[k] = 0.9 * recent[k] + 0.1 * episode_cost;
        episode_cost = 0.0;
        t.x = env->reset();
      } else {
        std::swap(t.x, t.next_x);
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

}  // namespace valverl
