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
  std::string base;                 // pag's base learner ("" = its default, td3)
  std::string backend;              // td3/sac arithmetic: fast, autograd or auto; "" = default
  std::string kernels = "native";   // td3's fast path: native or blas
  std::vector<int> hidden{64, 64};  // hidden widths of every network (the default network's)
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

// The learner whose arithmetic an agent runs: pag's base (td3 by default), td3 for pirl, else
// the agent itself.
std::string arithmetic_of(const std::string& agent, const std::string& base);

// FLOP of one training step of TD3 / PI-RL, counted from the shapes: 2 per multiply-add of
// the matrix products (bias, activations, Adam and the env left out).
double td3_flop_per_step(int obs, const std::vector<int>& hidden, int batch, int policy_delay);
// The same for any agent of the benchmark (td3, pirl, sac, crossq, pag over any of them with
// its target mix); 0 for an agent it does not know.
double learner_flop_per_step(const std::string& agent, const std::string& base, int obs,
                             const std::vector<int>& hidden, int batch);
// GFLOP per CPU-second of one thread's sgemm on 512 x 512 x 512.
double sgemm_peak_gflops();

// The arithmetic floor's peak: what one core can do at most, in GFLOP per CPU second, the
// largest of
//   fma      lanes x 2 FLOP x FMA units x clock: lanes of the widest vector the native
//            kernels run (agents/fast/simd.h), 2 FMA units (not readable from the CPU: the
//            most an x86 core has at its widest vector, so the peak errs high; on AArch64 the
//            portable path's 8 lanes are two NEON registers, the widest cores' four pipes), the
//            clock measured by a chain of dependent integer adds (one a cycle on every
//            x86-64 and AArch64 core; boost clocks included, which the VM's "cpu MHz" is not)
//            or cpufreq's cpuinfo_max_freq, whichever is higher;
//   loop     12 chains of vector FMAs timed (simd::Kernels::fma_loop);
//   dense    the native kernels' 256 x 64 x 64 product with bias and ReLU, dense A;
//   sparse   the same with half of A's columns zero (a ReLU's dead units), which the kernels
//            skip: FLOP counted dense, so it can pass the others;
//   sgemm    the installed sgemm's 512^3 (sgemm_peak_gflops).
// Every rate is counted on dense FLOP, so no step of a learner whose products run on these
// kernels can beat it: TD3 reads at most 100 % on any machine.
struct CorePeak {
  double gflops = 0;  // the largest below
  double fma_gflops = 0, loop_gflops = 0, dense_gflops = 0, sparse_gflops = 0, sgemm_gflops = 0;
  double clock_ghz = 0;     // the higher of the measured and cpufreq's maximum
  double measured_ghz = 0;  // the add chain's
  double cpufreq_ghz = 0;   // cpuinfo_max_freq (0: not readable)
  int lanes = 0, fma_units = 2;
  std::string isa, source;  // source: the name of the largest
};
CorePeak core_peak();
// CPU time of the calling thread [s].
double thread_cpu_s();
// This process's peak resident memory [MB].
double peak_rss_mb();
// /proc/loadavg's three averages.
std::string load_average();
// "64,64" as widths; throws ConfigError naming --hidden.
std::vector<int> parse_widths(const std::string& s);

}  // namespace valverl
