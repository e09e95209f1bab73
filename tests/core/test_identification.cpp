#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "core/identification.h"
#include "core/random.h"

namespace valverl {
namespace {

TEST(Prbs, IsMaximalLengthAndBalanced) {
  PrbsConfig c;
  c.length = 1023;
  const std::vector<double> u = prbs(c);
  ASSERT_EQ(u.size(), 1023u);
  int high = 0;
  for (double x : u) {
    EXPECT_TRUE(std::abs(x - 0.21) < 1e-12 || std::abs(x - 0.11) < 1e-12);
    high += x > 0.16;
  }
  EXPECT_EQ(high, 512);  // a maximal-length sequence has 2^(n-1) ones in a period
  // Period 1023: the sequence repeats exactly after one period and not before.
  c.length = 2046;
  const std::vector<double> two = prbs(c);
  for (int t = 0; t < 1023; ++t) EXPECT_EQ(two[t], two[t + 1023]);
  // Runs of length 10 at most (register length).
  int run = 1, longest = 1;
  for (int t = 1; t < 1023; ++t) longest = std::max(longest, run = u[t] == u[t - 1] ? run + 1 : 1);
  EXPECT_EQ(longest, 10);
}

TEST(Arx, RecoversAKnownModelFromPrbsData) {
  const double a = 0.78, b1 = -0.18, b2 = -0.23;
  const std::vector<double> u = prbs({});
  std::vector<double> alpha(u.size(), 0.6);
  Rng rng(3);
  for (std::size_t t = 2; t < u.size(); ++t) {
    alpha[t] = 0.6 + a * (alpha[t - 1] - 0.6) + b1 * (u[t - 1] - 0.16) + b2 * (u[t - 2] - 0.16) +
               0.001 * rng.normal();
  }
  const ArxModel m = fit_arx(alpha, u);
  EXPECT_NEAR(m.a, a, 0.01);
  EXPECT_NEAR(m.b1, b1, 0.01);
  EXPECT_NEAR(m.b2, b2, 0.01);
  EXPECT_NEAR(m.rmse, 0.001, 0.0002);
}

// The sample time the paper's valves were identified at (section II-A).
constexpr double kPeriod = 0.05;

struct PaperValve {
  double a, b1, b2;
};
class PiDesignTest : public ::testing::TestWithParam<PaperValve> {};

// The design's promise on the ARX model: zeta = 1 means no overshoot, and the 10-90 % rise
// time is the one asked for (within one 50 ms sample).
TEST_P(PiDesignTest, MeetsRiseTimeWithoutOvershoot) {
  const ArxModel m{GetParam().a, GetParam().b1, GetParam().b2};
  for (double rise : {0.4, 0.8, 1.5}) {
    const PiDesign d = design_pi(m, 1.0, rise, kPeriod);
    const StepMetrics s = arx_step_response(m, d.gains, kPeriod);
    EXPECT_NEAR(s.rise_time_s, rise, kPeriod + 1e-3) << "t_R " << rise;
    EXPECT_LT(s.overshoot, 0.005) << "t_R " << rise;
    EXPECT_NEAR(s.final_value, 1.0, 1e-6);  // integral action: no steady-state error
    EXPECT_LT(std::abs(d.third_pole), d.dominant_pole_radius);  // the double pole dominates
  }
}

TEST_P(PiDesignTest, UnderdampedDesignOvershootsAsZetaSays) {
  const ArxModel m{GetParam().a, GetParam().b1, GetParam().b2};
  const PiDesign d = design_pi(m, 0.5, 0.8, kPeriod);
  const StepMetrics s = arx_step_response(m, d.gains, kPeriod);
  // A pure second-order system with zeta = 0.5 overshoots 16.3 %; the third pole shifts it.
  EXPECT_GT(s.overshoot, 0.08);
  EXPECT_LT(s.overshoot, 0.25);
}

INSTANTIATE_TEST_SUITE_P(PaperValves, PiDesignTest,
                         ::testing::Values(PaperValve{0.78, -0.18, -0.23},
                                           PaperValve{0.74, -0.25, -0.41},
                                           PaperValve{0.83, -0.11, -0.23}));

}  // namespace
}  // namespace valverl
