// Training throughput (`valverl bench train`): any agent on a valve env, one env step and one
// gradient step per step after learning_starts, in one thread; rates per wall and per CPU
// second of the training thread (on a shared machine the wall clock measures the neighbours
// too). Beside the rate, the arithmetic floor of TD3-shaped agents: the FLOP of one step
// counted from the shapes over this machine's SGEMM peak, measured in the same process.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace valverl {

struct ThroughputConfig {
  std::string agent = "td3";
  std::string backend;              // td3/pirl: fast or autograd or auto; "" = the agent's default
  std::string kernels = "native";   // td3/pirl fast path: native or blas
  std::vector<int> hidden{64, 64};  // td3/pirl hidden widths (with a backend)
  int64_t steps = 20000;            // measured steps
  int64_t learning_starts = 1000;   // random steps before them
  int batch = 256;
  std::string valve = "valve1";
  uint64_t seed = 0;
  // > 0: that many agents (seeds seed, seed + 1, ...) each on its own env, in lockstep in this
  // thread (core/lockstep.h); the rates then count seed-steps.
  int seeds = 0;
};

struct ThroughputResult {
  std::string backend, describe;
  double seconds = 0, steps_per_s = 0, cpu_seconds = 0, steps_per_cpu_s = 0, recent_cost = 0;
};

// Throws ConfigError for seeds > 0 with an agent whose networks do not batch.
ThroughputResult measure_throughput(const ThroughputConfig& c);

// FLOP of one training step of TD3 / PI-RL, counted from the shapes: 2 per multiply-add of
// the matrix products (bias, activations, Adam and the env left out).
double td3_flop_per_step(int obs, const std::vector<int>& hidden, int batch, int policy_delay);
// GFLOP per CPU-second of one thread's sgemm on 512 x 512 x 512.
double sgemm_peak_gflops();
// CPU time of the calling thread [s].
double thread_cpu_s();
// This process's peak resident memory [MB].
double peak_rss_mb();
// /proc/loadavg's three averages.
std::string load_average();
// "64,64" as widths; throws ConfigError naming --hidden.
std::vector<int> parse_widths(const std::string& s);

}  // namespace valverl
