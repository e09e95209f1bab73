// The calibration targets of issue 2 on the simulated family (envs/valves/*.yaml), measured
// with the same procedures the CLI and the bench use (envs/procedures.h).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "envs/procedures.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

constexpr double kTolA = 0.04;        // |a - a_paper|, mean over 5 seeds
constexpr double kTolB = 0.05;        // |b - b_paper|
constexpr double kTolClosing = 0.05;  // |closing PWM - PWM_MAX|
constexpr double kMinGap = 0.03;      // the hysteresis must be visible, not sensor noise (0.003)
// "For a given PWM input, the resulting angles vary significantly between each trial"
// (section II-B): mean over the free levels of the std over the 5 repeats, 3x the sensor noise.
constexpr double kMinSpread = 0.01;
constexpr double kMinGapAsymmetry = 0.15;  // |gap_low - gap_high| / (gap_low + gap_high)
constexpr int kSeeds = 5;

StaircaseConfig staircase_for(const ValveParams& v) {
  StaircaseConfig c;
  c.pwm_max = std::min(1.0, v.paper.pwm_max + 0.10);  // above PWM_MAX, to see where it closes
  return c;
}

class CalibrationTest : public ::testing::TestWithParam<std::string> {
 protected:
  ValveParams valve_ = load_valve(GetParam());
};

TEST_P(CalibrationTest, IdentificationRecoversThePapersArxModel) {
  double a = 0, b1 = 0, b2 = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    SimulatedValve sim(valve_);
    Rng rng(seed);
    const ArxModel m = run_identification(sim, rng, IdentificationConfig{}).model;
    a += m.a / kSeeds;
    b1 += m.b1 / kSeeds;
    b2 += m.b2 / kSeeds;
  }
  EXPECT_NEAR(a, valve_.paper.a, kTolA);
  EXPECT_NEAR(b1, valve_.paper.b1, kTolB);
  EXPECT_NEAR(b2, valve_.paper.b2, kTolB);
  // The latency's signature in the paper's models: the older command weighs more.
  EXPECT_GT(std::abs(b2), std::abs(b1));
}

TEST_P(CalibrationTest, StaircaseClosesAtPwmMaxWithAsymmetricHysteresisAndSpread) {
  SimulatedValve sim(valve_);
  Rng rng(101);
  const StaircaseResult s = run_staircase(sim, rng, staircase_for(valve_));
  ASSERT_FALSE(std::isnan(s.closing_pwm)) << "the plate never reached the stop";
  EXPECT_NEAR(s.closing_pwm, valve_.paper.pwm_max, kTolClosing + 1e-9);
  // Up branch above the down branch (the plate lags its equilibrium in both directions).
  EXPECT_GT(s.max_gap, kMinGap);
  EXPECT_GT(s.gap_low, 0.0);
  EXPECT_GT(s.gap_high, 0.0);
  // Asymmetric: the two ends of the loop differ (the plate lingers longer at the driven stop
  // than at rest) or its width changes along the range. Valve 2's width is nearly uniform and
  // valve 3's lags can tie, so either signature counts; each valve shows at least one.
  ASSERT_FALSE(std::isnan(s.stop_lag) || std::isnan(s.rest_lag));
  EXPECT_TRUE(s.stop_lag > s.rest_lag || std::abs(s.gap_asymmetry) > kMinGapAsymmetry)
      << "stop lag " << s.stop_lag << " rest lag " << s.rest_lag << " gap asymmetry " << s.gap_asymmetry;
  EXPECT_GT(s.spread_mean_std, kMinSpread);
}

// Without latency the identified model loses |b2| > |b1|: the latency term is what produces
// it, not an artefact of the fit.
TEST_P(CalibrationTest, LatencyIsWhatMakesB2Dominate) {
  ValveParams v = valve_;
  v.plant.latency_s = 0.0;
  SimulatedValve sim(v);
  Rng rng(1);
  const ArxModel m = run_identification(sim, rng, IdentificationConfig{}).model;
  EXPECT_LT(std::abs(m.b2), std::abs(m.b1));
}

INSTANTIATE_TEST_SUITE_P(Valves, CalibrationTest, ::testing::Values("valve1", "valve2", "valve3"));

// ---- the procedures themselves ---------------------------------------------------------------

TEST(Procedures, SameSeedSameRecords) {
  const ValveParams v = load_valve("valve1");
  auto staircase = [&](uint64_t seed) {
    SimulatedValve sim(v);
    Rng rng(seed);
    StaircaseConfig c;
    c.repeats = 2;
    return run_staircase(sim, rng, c);
  };
  const StaircaseResult a = staircase(7), b = staircase(7), c = staircase(8);
  ASSERT_EQ(a.records.size(), b.records.size());
  bool differs = false;
  for (size_t k = 0; k < a.records.size(); ++k) {
    ASSERT_EQ(a.records[k].angle, b.records[k].angle) << k;
    ASSERT_EQ(a.records[k].pwm, b.records[k].pwm) << k;
    differs = differs || a.records[k].angle != c.records[k].angle;
  }
  EXPECT_TRUE(differs);
  auto identify = [&](uint64_t seed) {
    SimulatedValve sim(v);
    Rng rng(seed);
    return run_identification(sim, rng, IdentificationConfig{});
  };
  const auto i1 = identify(3), i2 = identify(3);
  EXPECT_EQ(i1.model.a, i2.model.a);
  EXPECT_EQ(i1.model.b1, i2.model.b1);
  EXPECT_EQ(i1.model.b2, i2.model.b2);
}

TEST(Procedures, StaircaseShapeAndBookkeeping) {
  const ValveParams v = load_valve("valve1");
  SimulatedValve sim(v);
  Rng rng(1);
  StaircaseConfig c;
  c.pwm_max = 0.65;
  c.repeats = 2;
  c.hold_samples = 10;
  const StaircaseResult s = run_staircase(sim, rng, c);
  ASSERT_EQ(s.levels.size(), 14u);  // 0, 0.05, ..., 0.65
  EXPECT_NEAR(s.levels.back(), 0.65, 1e-12);
  EXPECT_EQ(s.records.size(), 2u * 27u * 10u);  // 14 up + 13 down levels per repeat
  EXPECT_EQ(s.records.front().branch, 0);
  EXPECT_EQ(s.records.back().branch, 1);
  EXPECT_EQ(s.records.back().pwm, 0.0);
  EXPECT_EQ(s.records.back().repeat, 1);
  // The top level is shared by both branches.
  EXPECT_EQ(s.up.back(), s.down.back());
}

// A backend that is a known ARX system (eq. 2) with an operating-point offset: holding u for
// a period gives alpha_{t+1} = a alpha_t + b1 u_t + b2 u_{t-1} + c. Identification must find it.
class ArxBackend : public ValveBackend {
 public:
  static constexpr double kA = 0.8, kB1 = -0.2, kB2 = -0.3, kOffset = 0.27;
  void begin_episode(Rng&) override {}
  ValveSample apply(double pwm, Rng&) override {
    alpha_ = kA * alpha_ + kB1 * pwm + kB2 * previous_ + kOffset;
    previous_ = pwm;
    return {alpha_, alpha_, pwm, 0};
  }
  void rest() override {}
  std::string describe() const override { return "arx double"; }

 private:
  double alpha_ = 1.0, previous_ = 0.0;
};

TEST(Procedures, IdentificationRecoversAKnownArxBackend) {
  constexpr double kTol = 0.01;
  ArxBackend arx;
  Rng rng(1);
  const ArxModel m = run_identification(arx, rng, IdentificationConfig{}).model;
  EXPECT_NEAR(m.a, ArxBackend::kA, kTol);
  EXPECT_NEAR(m.b1, ArxBackend::kB1, kTol);
  EXPECT_NEAR(m.b2, ArxBackend::kB2, kTol);
}

}  // namespace
}  // namespace valverl

namespace valverl {
namespace {

// The whole task on the simulator: same seed, same episode, bit for bit.
TEST(SimulatedEnv, SameSeedSameEpisode) {
  const ValveParams v = load_valve("valve2");
  auto run = [&](uint64_t seed) {
    EnvConfig c;
    c.valve = "valve2";
    c.noise.output_std = 0.01;
    c.noise.control_std = 0.01;
    ValveEnv env(c, v, std::make_unique<SimulatedValve>(v));
    std::vector<double> out;
    Observation x = env.reset(seed);
    for (int t = 0; t < 100; ++t) {
      const StepResult r = env.step(0.1 + 0.5 * ((t / 10) % 2));
      out.push_back(r.observation[valve_obs::kAngle]);
      out.push_back(r.info.true_output);
    }
    return out;
  };
  EXPECT_EQ(run(3), run(3));
  EXPECT_NE(run(3), run(4));
}

}  // namespace
}  // namespace valverl
