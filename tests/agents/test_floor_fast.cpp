// The arithmetic floor of `valverl bench train` (study/throughput.h) is a floor: the fast
// path's TD3 does not beat the core peak it is measured against, and the peak's assumed FMA
// units are not fewer than a timed FMA loop shows. And the FLOP counts of the learners.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "core/env.h"
#include "envs/valve_env.h"
#include "study/throughput.h"

namespace valverl {
namespace {

TEST(FloorFast, Td3ReadsAtMost100PercentOfTheCorePeak) {
  const CorePeak p = core_peak();
  std::printf(
      "core peak %.1f GFLOP/s (%s): fma %.1f (%d lanes, %.2f GHz), loop %.1f, dense %.1f, "
      "sparse %.1f, sgemm %.1f\n",
      p.gflops, p.source.c_str(), p.fma_gflops, p.lanes, p.clock_ghz, p.loop_gflops, p.dense_gflops,
      p.sparse_gflops, p.sgemm_gflops);
  for (double v : {p.fma_gflops, p.loop_gflops, p.dense_gflops, p.sparse_gflops, p.sgemm_gflops})
    EXPECT_GT(v, 0.0);
  EXPECT_GE(p.gflops, std::max({p.fma_gflops, p.loop_gflops, p.dense_gflops, p.sparse_gflops}));
  // A loop of independent FMAs above lanes x 2 x units x clock would mean more FMA units than
  // assumed (5 %: the clock's measurement).
  EXPECT_LE(p.loop_gflops, 1.05 * p.fma_gflops);
  ThroughputConfig c;  // TD3, 2 x 64, batch 256: the benchmark's shapes
  c.steps = 3000;
  const ThroughputResult r = measure_throughput(c);
  EnvConfig ec;
  ec.valve = c.valve;
  const int obs = make_env(ec, "test")->spec().observation_size();
  const double flop = learner_flop_per_step("td3", "", obs, c.hidden, c.batch);
  const double gflops = r.steps_per_cpu_s * flop / 1e9;
  std::printf("td3: %.0f steps per CPU second, %.1f GFLOP/s counted dense: %.1f %% of the peak\n",
              r.steps_per_cpu_s, gflops, 100.0 * gflops / p.gflops);
  EXPECT_LE(gflops, p.gflops);
}

// Shapes small enough to count by hand: obs 3, one hidden layer of 4, batch 2. Per layer a
// product is 2 n in out; SAC's actor is 3 -> 4 -> 2 (80 a forward on 2 rows, 32 an input
// gradient, 40 on one row), a critic 4 -> 4 -> 1 (80, 16). SAC: the target's actor forward 80,
// the target twins 160, the critic step 160 + 2 (80 + 16), the actor step 80 + 2 x 160 + 80 +
// 32, acting 40: 1144. PAG adds the twins at the guide's action: 160.
TEST(FloorFast, FlopCountsOfTheLearners) {
  EXPECT_DOUBLE_EQ(learner_flop_per_step("td3", "", 3, {4}, 2), td3_flop_per_step(3, {4}, 2, 2));
  EXPECT_DOUBLE_EQ(learner_flop_per_step("pirl", "", 3, {4}, 2), 760.0);
  EXPECT_DOUBLE_EQ(learner_flop_per_step("pag", "", 3, {4}, 2), 760.0 + 160.0);
  EXPECT_DOUBLE_EQ(learner_flop_per_step("sac", "", 3, {4}, 2), 1144.0);
  EXPECT_DOUBLE_EQ(learner_flop_per_step("pag", "sac", 3, {4}, 2), 1144.0 + 160.0);
  EXPECT_GT(learner_flop_per_step("crossq", "", 3, {4}, 2), 0.0);
  EXPECT_EQ(learner_flop_per_step("unknown", "", 3, {4}, 2), 0.0);
}

}  // namespace
}  // namespace valverl
