// The calibration targets (envs/calibration.h) on the simulated family (envs/valves/*.yaml),
// measured with the same procedures the CLI and the bench use (envs/procedures.h) and judged by the
// acceptance rule `valverl calibrate` applies (envs/calibration.h).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "envs/calibration.h"
#include "envs/procedures.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

std::string failures(const CalibrationVerdict& v) {
  std::string s;
  for (const auto& f : v.failures) s += "\n  " + f;
  return s;
}

// The evaluation `valverl calibrate --valve NAME` reports (CalibrationSetup's defaults: ARX over
// seeds 1..5, one staircase of 5 repeats from seed 101 up to PWM_MAX + 0.10), judged by the
// rule the command applies.
class CalibrationTest : public ::testing::TestWithParam<std::string> {
 protected:
  ValveParams valve_ = load_valve(GetParam());
};

TEST_P(CalibrationTest, IdentificationRecoversThePapersArxModel) {
  CalibrationSetup setup;
  setup.staircase_repeats = 0;
  const CalibrationEvaluation e = evaluate_calibration(valve_, setup);
  ASSERT_EQ(e.models.size(), 5u);
  const CalibrationVerdict v = judge_calibration(e, valve_.paper);
  EXPECT_TRUE(v.arx) << failures(v);
  // The latency's signature in the paper's models: the older command weighs more.
  EXPECT_GT(std::abs(e.b2), std::abs(e.b1));
}

TEST_P(CalibrationTest, StaircaseClosesAtPwmMaxWithAsymmetricHysteresisAndSpread) {
  const CalibrationEvaluation e = evaluate_calibration(valve_, CalibrationSetup{});
  const CalibrationVerdict v = judge_calibration(e, valve_.paper);
  EXPECT_TRUE(v.closing) << failures(v);
  EXPECT_TRUE(v.hysteresis) << failures(v);
  EXPECT_TRUE(v.spread) << failures(v);
  EXPECT_TRUE(v.ok()) << failures(v);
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

// ---- the calibration library: rule, objective, optimiser ------------------------------------

// An evaluation that meets every target of `paper` by a margin.
CalibrationEvaluation on_target(const PaperValues& paper) {
  CalibrationEvaluation e;
  e.models.resize(5);
  e.a = paper.a;
  e.b1 = paper.b1;
  e.b2 = paper.b2;
  StaircaseResult& s = e.staircase;
  s.closing_pwm = paper.pwm_max;
  s.closing_crossing = paper.pwm_max - kCalibrationClosingAim;
  s.max_gap = 2 * kCalibrationMinGap;
  s.gap_low = s.gap_high = kCalibrationMinGap;
  s.stop_lag = 0.1;
  s.rest_lag = 0.05;
  s.spread_mean_std = 2 * kCalibrationMinSpread;
  return e;
}

TEST(CalibrationRule, EachTargetAtItsToleranceAndJustBeyond) {
  const PaperValues paper = load_valve("valve1").paper;
  EXPECT_TRUE(judge_calibration(on_target(paper), paper).ok());
  auto judged = [&](auto change) {
    CalibrationEvaluation e = on_target(paper);
    change(e);
    return judge_calibration(e, paper);
  };
  EXPECT_TRUE(judged([&](auto& e) { e.a = paper.a + 0.99 * kCalibrationTolA; }).arx);
  EXPECT_FALSE(judged([&](auto& e) { e.a = paper.a - 1.01 * kCalibrationTolA; }).arx);
  EXPECT_FALSE(judged([&](auto& e) { e.b2 = paper.b2 + 1.01 * kCalibrationTolB; }).arx);
  EXPECT_FALSE(judged([](auto& e) { e.models.clear(); }).arx);
  EXPECT_TRUE(judged([&](auto& e) {
                e.staircase.closing_pwm = paper.pwm_max + kCalibrationTolClosing;
              }).closing);
  EXPECT_FALSE(judged([&](auto& e) {
                 e.staircase.closing_pwm = paper.pwm_max + 2 * kCalibrationTolClosing;
               }).closing);
  EXPECT_FALSE(judged([](auto& e) { e.staircase.closing_pwm = NAN; }).closing);
  EXPECT_FALSE(judged([](auto& e) { e.staircase.max_gap = 0.5 * kCalibrationMinGap; }).hysteresis);
  EXPECT_FALSE(judged([](auto& e) { e.staircase.gap_low = 0.0; }).hysteresis);
  // Symmetric ends and a uniform width: no asymmetry; a width that changes restores it.
  const auto tie = judged([](auto& e) { e.staircase.rest_lag = e.staircase.stop_lag; });
  EXPECT_FALSE(tie.hysteresis);
  EXPECT_FALSE(tie.ok());
  EXPECT_EQ(tie.failures.size(), 1u);
  EXPECT_TRUE(judged([](auto& e) {
                e.staircase.rest_lag = e.staircase.stop_lag;
                e.staircase.gap_asymmetry = 2 * kCalibrationMinGapAsymmetry;
              }).hysteresis);
  EXPECT_FALSE(judged([](auto& e) { e.staircase.stop_lag = NAN; }).hysteresis);
  EXPECT_FALSE(judged([](auto& e) { e.staircase.spread_mean_std = 0.0; }).spread);
}

TEST(CalibrationObjective, ZeroOnTargetOnePerToleranceOff) {
  const PaperValues paper = load_valve("valve2").paper;
  CalibrationEvaluation e = on_target(paper);
  EXPECT_NEAR(calibration_objective(e, paper, true), 0.0, 1e-18);
  e.a += kCalibrationTolA;
  EXPECT_NEAR(calibration_objective(e, paper, true), 1.0, 1e-9);
  e.staircase.closing_crossing += kCalibrationTolClosing;
  EXPECT_NEAR(calibration_objective(e, paper, true), 2.0, 1e-9);
  EXPECT_NEAR(calibration_objective(e, paper, false), 1.0, 1e-9);
  e.staircase.closing_crossing = NAN;  // never reached the stop
  EXPECT_NEAR(calibration_objective(e, paper, true), 101.0, 1e-9);
  e.b1 = NAN;
  EXPECT_EQ(calibration_objective(e, paper, true), 1e9);
}

TEST(CalibrationSearch, NelderMeadFindsTheMinimumInsideAndOnTheBox) {
  // A shifted, badly scaled quadratic: the minimum (0.3, -0.2) inside the box, then outside.
  auto f = [](const std::vector<double>& x) {
    return (x[0] - 0.3) * (x[0] - 0.3) + 10 * (x[1] + 0.2) * (x[1] + 0.2);
  };
  int evals = 0, progress_calls = 0;
  auto x = nelder_mead(
      f, {1.0, 1.0}, {0.1, 0.1}, {-2, -2}, {2, 2}, 400, 1e-12,
      [&](int, double) { ++progress_calls; }, &evals);
  EXPECT_NEAR(x[0], 0.3, 1e-4);
  EXPECT_NEAR(x[1], -0.2, 1e-4);
  EXPECT_LE(evals, 400 + 2);  // the last iteration may finish its shrink or expansion
  EXPECT_GT(progress_calls, 0);
  x = nelder_mead(f, {1.0, 1.0}, {0.1, 0.1}, {0.5, 0.0}, {2, 2}, 400, 1e-12, {}, nullptr);
  EXPECT_NEAR(x[0], 0.5, 1e-4);  // clamped to the box
  EXPECT_NEAR(x[1], 0.0, 1e-4);
}

TEST(CalibrationSearch, ImprovesTheObjectiveAndNamesUnknownParameters) {
  // A valve knocked off its calibration: a short search on a cheap setup must recover some J.
  ValveParams v = load_valve("valve1");
  v.plant.viscous = calibration_free_parameters().at("viscous").hi;
  CalibrationSearch s;
  s.free = {"viscous"};
  s.seeds = 2;
  s.staircase_repeats = 3;
  s.max_evals = 12;
  const CalibrationSearchResult r = search_calibration(v, s);
  EXPECT_LT(r.objective_after, r.objective_before);
  EXPECT_LT(r.valve.plant.viscous, v.plant.viscous);
  EXPECT_EQ(r.best.size(), 1u);
  s.free = {"viscosity"};
  try {
    search_calibration(v, s);
    ADD_FAILURE() << "an unknown parameter was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown parameter 'viscosity' (known: "),
              std::string::npos)
        << e.what();
  }
}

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
