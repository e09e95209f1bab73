// The throughput benchmark's parts: the FLOP count from the shapes, the widths option, and a
// tiny measured run.
#include <gtest/gtest.h>

#include "core/config.h"
#include "study/throughput.h"

namespace valverl {
namespace {

// Actor 3 -> 4 -> 1, critics 4 -> 4 -> 1, batch 2, policy delay 2, counted by hand: a critic
// step is 576 FLOP (target actor 64, twin target critics 160, twin critics 160, their
// backward 192), an actor step 304 (every second step: 152), acting 32.
TEST(Throughput, FlopPerStepIsCountedFromTheShapes) {
  EXPECT_DOUBLE_EQ(td3_flop_per_step(3, {4}, 2, 2), 760.0);
  EXPECT_GT(td3_flop_per_step(3, {64, 64}, 256, 2), td3_flop_per_step(3, {64}, 256, 2));
}

TEST(Throughput, WidthsAreCheckedWithTheOptionsName) {
  EXPECT_EQ(parse_widths("64,32"), (std::vector<int>{64, 32}));
  for (const char* bad : {"64,x", "0", "5000", ""}) {
    try {
      parse_widths(bad);
      ADD_FAILURE() << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("--hidden"), std::string::npos) << e.what();
    }
  }
}

TEST(Throughput, ATinyRunMeasuresItsSteps) {
  ThroughputConfig c;
  c.steps = 40;
  c.learning_starts = 8;
  c.batch = 4;
  c.backend = "fast";
  c.hidden = {8};
  const ThroughputResult r = measure_throughput(c);
  EXPECT_EQ(r.backend, "fast");
  EXPECT_FALSE(r.describe.empty());
  EXPECT_GT(r.seconds, 0.0);
  EXPECT_GT(r.cpu_seconds, 0.0);
  EXPECT_DOUBLE_EQ(r.steps_per_s, 40 / r.seconds);
  EXPECT_DOUBLE_EQ(r.steps_per_cpu_s, 40 / r.cpu_seconds);
  c.agent = "sac";
  c.backend = "";
  c.seeds = 2;
  EXPECT_THROW(measure_throughput(c), ConfigError);  // its networks do not batch over seeds
}

}  // namespace
}  // namespace valverl
