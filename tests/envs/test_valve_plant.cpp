// Physical properties of the throttle plant (envs/valve_plant.h), on every valve of the family.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "envs/valve_params.h"
#include "envs/valve_plant.h"

namespace valverl {
namespace {

constexpr double kPeriod = 0.05;  // the bench's sample time (section II-A)

// The plant with its randomness switched off, so that a property is the physics' alone.
PlantParams deterministic(PlantParams p) {
  p.sensor_noise = 0.0;
  p.friction_trial_std = 0.0;
  p.friction_walk_std = 0.0;
  p.winding_temp_spread = 0.0;
  return p;
}

class PlantTest : public ::testing::TestWithParam<std::string> {
 protected:
  ValveParams valve_ = load_valve(GetParam());
};

// The plate never leaves [0, travel], whatever the PWM and wherever it starts.
TEST_P(PlantTest, StopsRespectedAtEveryPwm) {
  const ValvePlant plant(valve_.plant);
  Rng rng(1);
  for (int k = 0; k <= 20; ++k) {
    const double u = 0.05 * k;
    for (double start : {0.0, 0.5, 1.0}) {
      PlantState s = plant.rest_state();
      s.theta = start * valve_.plant.travel;
      plant.begin_episode(s, rng);
      for (int t = 0; t < 60; ++t) {
        s = plant.step(s, u, kPeriod, rng);
        ASSERT_GE(s.theta, 0.0) << "u " << u;
        ASSERT_LE(s.theta, valve_.plant.travel) << "u " << u;
        const double a = plant.sensor_reading(s, rng);
        ASSERT_GE(a, 0.0);
        ASSERT_LE(a, 1.0);
      }
    }
  }
}

// No energy blow-up: speed and current stay under their physical bounds at any constant
// PWM, including 0 and 1, and under the harshest input (0 <-> 1 every period).
// |w| <= V / Km is the no-load speed at full voltage (spring and friction only slow the
// plate); |i| <= 2 V / R bounds the current with that back-EMF.
TEST_P(PlantTest, BoundedSpeedAndCurrentAtAnyPwm) {
  const PlantParams& p = valve_.plant;
  const ValvePlant plant(p);
  const double max_speed = p.supply_voltage / p.torque_constant;
  const double max_current = 2.0 * p.supply_voltage / p.resistance;
  Rng rng(2);
  for (int mode = 0; mode <= 21; ++mode) {
    PlantState s = plant.rest_state();
    plant.begin_episode(s, rng);
    for (int t = 0; t < 200; ++t) {
      const double u = mode <= 20 ? 0.05 * mode : (t % 2 ? 1.0 : 0.0);
      s = plant.step(s, u, kPeriod, rng);
      ASSERT_TRUE(std::isfinite(s.theta) && std::isfinite(s.omega) && std::isfinite(s.current));
      ASSERT_LE(std::abs(s.omega), max_speed) << "mode " << mode << " t " << t;
      ASSERT_LE(std::abs(s.current), max_current) << "mode " << mode << " t " << t;
    }
  }
}

// The steady current for PWM u (the plate at rest): i = u V / R.
double steady_current(const ValvePlant& plant, const PlantState& s, double u) {
  return u * plant.params().supply_voltage / plant.resistance(s);
}

// Karnopp stiction: a net torque below breakaway leaves the plate exactly where it is; one
// above breakaway moves it. Checked in both directions at several angles.
TEST_P(PlantTest, StictionHoldsBelowBreakaway) {
  const PlantParams p = deterministic(valve_.plant);
  const ValvePlant plant(p);
  Rng rng(3);
  for (double x : {0.2, 0.5, 0.8}) {
    for (double dir : {1.0, -1.0}) {
      for (double share : {0.8, 1.2}) {
        PlantState s = plant.rest_state();
        s.theta = x * p.travel;
        const double breakaway =
            (p.stiction_ratio + (p.stiction_ratio_stop - p.stiction_ratio) * x * x) *
            plant.coulomb(s, dir);
        const double torque = plant.spring_torque(s.theta) + dir * share * breakaway;
        const double u = torque * p.resistance / (p.torque_constant * p.supply_voltage);
        s.pwm = u;
        s.current = steady_current(plant, s, u);
        for (int t = 0; t < 40; ++t) s = plant.step(s, u, kPeriod, rng);
        if (share < 1.0) {
          EXPECT_EQ(s.theta, x * p.travel) << "x " << x << " dir " << dir;
        } else {
          EXPECT_GT(dir * (s.theta - x * p.travel), 1e-3) << "x " << x << " dir " << dir;
        }
      }
    }
  }
}

// At PWM 0 the preloaded spring returns the plate from the stop to rest (limp-home).
TEST_P(PlantTest, SpringReturnsToRestAtZeroPwm) {
  const ValvePlant plant(valve_.plant);
  Rng rng(4);
  PlantState s = plant.rest_state();
  plant.begin_episode(s, rng);
  s.theta = valve_.plant.travel;
  for (int t = 0; t < 40; ++t) s = plant.step(s, 0.0, kPeriod, rng);
  EXPECT_EQ(s.theta, 0.0);
  EXPECT_DOUBLE_EQ(plant.normalised_angle(s), 1.0);
}

// Halving the internal step changes the 50 ms trajectory little: the 1 ms step is converged.
TEST_P(PlantTest, IntegrationStepConvergence) {
  constexpr double kMaxDeviation = 0.005;  // normalised angle, worst sample
  constexpr double kRmsDeviation = 0.001;
  auto trajectory = [&](double dt) {
    PlantParams p = deterministic(valve_.plant);
    p.internal_dt = dt;
    const ValvePlant plant(p);
    Rng rng(5);
    PlantState s = plant.rest_state();
    std::vector<double> out;
    // A staircase up and down, then fast switching around the PRBS centre.
    for (int t = 0; t < 400; ++t) {
      const double u = t < 200 ? 0.05 * std::min(t / 10, 20 - t / 10) * valve_.paper.pwm_max / 0.5
                               : (((t * 7919) >> 3) % 2 ? 0.21 : 0.11);
      s = plant.step(s, u, kPeriod, rng);
      out.push_back(plant.normalised_angle(s));
    }
    return out;
  };
  const auto coarse = trajectory(1e-3), fine = trajectory(0.5e-3);
  double worst = 0.0, sq = 0.0;
  for (size_t t = 0; t < coarse.size(); ++t) {
    const double d = std::abs(coarse[t] - fine[t]);
    worst = std::max(worst, d);
    sq += d * d;
  }
  EXPECT_LE(worst, kMaxDeviation);
  EXPECT_LE(std::sqrt(sq / coarse.size()), kRmsDeviation);
}

// Self-heating: holding the plate at the stop warms the winding towards P R_th; at PWM 0 it
// cools back. Warmer winding, higher resistance, less current for the same PWM.
TEST_P(PlantTest, WindingHeatsUnderLoadAndCools) {
  const PlantParams p = deterministic(valve_.plant);
  const ValvePlant plant(p);
  Rng rng(6);
  PlantState s = plant.rest_state();
  const double u = valve_.control_max;
  for (int t = 0; t < 600; ++t) s = plant.step(s, u, kPeriod, rng);  // 30 s
  const double hot = s.winding_rise;
  const double steady = std::pow(u * p.supply_voltage, 2) / p.resistance * p.thermal_resistance;
  EXPECT_GT(hot, 0.2 * steady);
  EXPECT_LT(hot, steady);
  EXPECT_GT(plant.resistance(s), p.resistance);
  for (int t = 0; t < 600; ++t) s = plant.step(s, 0.0, kPeriod, rng);
  EXPECT_LT(s.winding_rise, 0.7 * hot);
}

// Friction varies from episode to episode (lognormal, sigma_trial) and within an episode
// (an Ornstein-Uhlenbeck walk with stationary std sigma_walk that does not drift away).
TEST_P(PlantTest, FrictionVariesBetweenAndWithinEpisodes) {
  const PlantParams& p = valve_.plant;
  const ValvePlant plant(p);
  Rng rng(7);
  constexpr int kEpisodes = 2000;
  double sum = 0.0, sq = 0.0;
  PlantState s = plant.rest_state();
  for (int e = 0; e < kEpisodes; ++e) {
    plant.begin_episode(s, rng);
    sum += s.friction_trial;
    sq += s.friction_trial * s.friction_trial;
  }
  const double trial_std = std::sqrt(sq / kEpisodes - std::pow(sum / kEpisodes, 2));
  EXPECT_NEAR(trial_std, p.friction_trial_std, 0.1 * p.friction_trial_std);
  // The walk over 2000 s (400 correlation times at 5 s): its std is the stationary one.
  sum = sq = 0.0;
  constexpr int kSteps = 40000;
  for (int t = 0; t < kSteps; ++t) {
    s = plant.step(s, 0.0, kPeriod, rng);
    sum += s.friction_walk;
    sq += s.friction_walk * s.friction_walk;
  }
  const double walk_std = std::sqrt(sq / kSteps - std::pow(sum / kSteps, 2));
  EXPECT_NEAR(walk_std, p.friction_walk_std, 0.25 * p.friction_walk_std);
  EXPECT_NEAR(s.friction_scale, std::exp(s.friction_trial + s.friction_walk), 1e-12);
}

// Same generator state, same trajectory (the plant draws only from the generator it is given).
TEST_P(PlantTest, DeterministicForAGivenSeed) {
  const ValvePlant plant(valve_.plant);
  auto run = [&](uint64_t seed) {
    Rng rng(seed);
    PlantState s = plant.rest_state();
    plant.begin_episode(s, rng);
    std::vector<double> out;
    for (int t = 0; t < 300; ++t) {
      s = plant.step(s, 0.1 + 0.002 * t, kPeriod, rng);
      out.push_back(plant.sensor_reading(s, rng));
    }
    return out;
  };
  EXPECT_EQ(run(11), run(11));
  EXPECT_NE(run(11), run(12));
}

// The supply varies from episode to episode, uniform in V (1 +/- s_V), and a higher supply
// opens the valve further at the same PWM; with s_V = 0 (the paper's valves) the plant draws
// nothing for it, so that their random streams are those of the plant before the key existed.
TEST_P(PlantTest, SupplyVariesBetweenEpisodesOnlyWhereItIsSpread) {
  PlantParams p = deterministic(valve_.plant);
  ASSERT_EQ(p.supply_spread, 0.0);
  {
    const ValvePlant fixed(p);
    Rng a(5), b(5);
    PlantState s = fixed.rest_state();
    fixed.begin_episode(s, a);
    EXPECT_EQ(s.supply_scale, 1.0);
    b.normal();   // the episode's friction level,
    b.normal();   // its walk's start,
    b.uniform();  // the winding's start temperature: nothing more
    EXPECT_EQ(a.uniform(), b.uniform());
  }
  p.supply_spread = 0.2;
  const ValvePlant plant(p);
  Rng rng(9);
  double lo = 2.0, hi = 0.0, sum = 0.0;
  constexpr int kEpisodes = 2000;
  double angle_lo = 0.0, angle_hi = 0.0;
  for (int e = 0; e < kEpisodes; ++e) {
    PlantState s = plant.rest_state();
    plant.begin_episode(s, rng);
    lo = std::min(lo, s.supply_scale);
    hi = std::max(hi, s.supply_scale);
    sum += s.supply_scale;
    if (e < 200 && (s.supply_scale < 0.9 || s.supply_scale > 1.1)) {
      for (int t = 0; t < 100; ++t) s = plant.step(s, 0.3, kPeriod, rng);
      (s.supply_scale < 1.0 ? angle_lo : angle_hi) = s.theta;
    }
  }
  EXPECT_GE(lo, 0.8);
  EXPECT_LE(hi, 1.2);
  EXPECT_LT(lo, 0.81);
  EXPECT_GT(hi, 1.19);
  EXPECT_NEAR(sum / kEpisodes, 1.0, 0.01);
  EXPECT_GT(angle_hi, angle_lo + 0.01);  // more volts, more torque against the spring
}

INSTANTIATE_TEST_SUITE_P(Valves, PlantTest, ::testing::Values("valve1", "valve2", "valve3"));

}  // namespace
}  // namespace valverl

namespace valverl {
namespace {

// The sensor reports multiples of 1 / (levels - 1) in [0, 1], noisy around the true angle.
TEST(PlantSensor, QuantisedNoisyAndClipped) {
  PlantParams p = load_valve("valve1").plant;
  const ValvePlant plant(p);
  Rng rng(8);
  PlantState s = plant.rest_state();
  s.theta = 0.4 * p.travel;
  const double levels = p.sensor_levels - 1;
  double sum = 0.0, sq = 0.0;
  constexpr int kSamples = 20000;
  for (int k = 0; k < kSamples; ++k) {
    const double a = plant.sensor_reading(s, rng);
    ASSERT_NEAR(a * levels, std::round(a * levels), 1e-9);
    sum += a;
    sq += a * a;
  }
  const double mean = sum / kSamples, sd = std::sqrt(sq / kSamples - mean * mean);
  EXPECT_NEAR(mean, 0.6, 1e-3);
  EXPECT_NEAR(sd, std::sqrt(p.sensor_noise * p.sensor_noise + 1.0 / (12.0 * levels * levels)),
              5e-4);
  s.theta = 0.0;  // at rest the noisy reading is clipped at 1
  for (int k = 0; k < 100; ++k) ASSERT_LE(plant.sensor_reading(s, rng), 1.0);
}

TEST(PlantParamsConfig, InternalStepMustDivideThePeriod) {
  EXPECT_THROW(read_config<PlantParams>(YAML::Load("internal_dt: 0.0003"), "test.yaml"),
               ConfigError);
  EXPECT_NO_THROW(read_config<PlantParams>(YAML::Load("internal_dt: 0.00025"), "test.yaml"));
  EXPECT_THROW(read_config<PlantParams>(YAML::Load("stiction_ratio_stop: 9"), "test.yaml"),
               ConfigError);
}

}  // namespace
}  // namespace valverl

namespace valverl {
namespace {

// With the friction walk off, step() draws nothing: rollouts on a copy of the plant are exact.
TEST(PlantRandomness, StepDrawsOnlyForTheFrictionWalk) {
  PlantParams p = load_valve("valve1").plant;
  p.friction_walk_std = 0.0;
  const ValvePlant plant(p);
  Rng rng(9);
  const Rng before = rng;
  PlantState s = plant.rest_state();
  for (int t = 0; t < 50; ++t) s = plant.step(s, 0.3, kPeriod, rng);
  EXPECT_EQ(rng.state().s, before.state().s);
}

}  // namespace
}  // namespace valverl
