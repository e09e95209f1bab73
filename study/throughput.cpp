#include "study/throughput.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <fstream>
#include <functional>
#include <sstream>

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
    if (!backend.empty()) {
      ctx.config["backend"] = backend;
      ctx.config["kernels"] = c.kernels;
      ctx.config["hidden"] = c.hidden;
    }
    if (agent_type == "pirl" || agent_type == "pag") ctx.guide = YAML::Load("{type: pi}");
    ctx.file = "--agent";
    ctx.spec = env->spec();
    ctx.seed = c.seed + k;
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

}  // namespace valverl
