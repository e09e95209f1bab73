#include <gtest/gtest.h>

#include "agents/guides/pi_guide.h"
#include "envs/oracle.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"

namespace valverl {
namespace {

// Tracking cost of a controller over a few 5 s steps, same seed for both.
template <class Controller>
double step_cost(const std::string& valve_name, Controller&& control, uint64_t seed) {
  EnvConfig c;
  c.valve = valve_name;
  c.episode_steps = 100;
  c.initial = "rest";
  const ValveParams valve = load_valve(valve_name);
  ValveEnv env(c, valve, std::make_unique<SimulatedValve>(valve));
  double total = 0.0;
  for (int ep = 0; ep < 3; ++ep) {
    Observation x = env.reset(ep == 0 ? std::optional<uint64_t>(seed) : std::nullopt);
    for (;;) {
      const StepResult r = env.step(control(env, x));
      total += r.cost;
      if (r.truncated) break;
      x = r.observation;
    }
  }
  return total;
}

TEST(Oracle, BeatsThePaperPiOnSteps) {
  for (const char* name : {"valve1", "valve3"}) {
    const ValveParams valve = load_valve(name);
    const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
    MpcOracle oracle(valve.plant, valve.control_min, valve.control_max, kValvePeriodS);
    const double pi_cost = step_cost(
        name, [&](ValveEnv&, const Observation& x) { return pi.control(x); }, 4);
    const double oracle_cost = step_cost(
        name,
        [&](ValveEnv& env, const Observation&) {
          return oracle.control(dynamic_cast<SimulatedValve&>(env.backend()).state(),
                                env.reference());
        },
        4);
    EXPECT_LT(oracle_cost, 0.8 * pi_cost)
        << name << ": oracle " << oracle_cost << " pi " << pi_cost;
  }
}

TEST(Oracle, StaysInTheControlRangeAndIsDeterministic) {
  const ValveParams valve = load_valve("valve3");
  MpcOracle a(valve.plant, valve.control_min, valve.control_max, kValvePeriodS);
  MpcOracle b(valve.plant, valve.control_min, valve.control_max, kValvePeriodS);
  PlantState s;
  for (double ref : {0.0, 0.3, 1.0}) {
    const double ua = a.control(s, ref), ub = b.control(s, ref);
    EXPECT_EQ(ua, ub);
    EXPECT_GE(ua, valve.control_min);
    EXPECT_LE(ua, valve.control_max);
  }
  // Asked for the rest position from rest, it applies no PWM worth the name.
  MpcOracle c(valve.plant, valve.control_min, valve.control_max, kValvePeriodS);
  EXPECT_LT(c.control(PlantState{}, 1.0), 0.1);
}

// The plan is what the frozen plant then does, and no candidate the oracle starts from beats
// it: holding any PWM of the range, or kicking to either end first.
TEST(Oracle, ThePlanBeatsItsStartingCandidatesAndItsCostIsExact) {
  const ValveParams valve = load_valve("valve1");
  PlantParams frozen = valve.plant;
  frozen.friction_walk_std = 0.0;
  const ValvePlant plant(frozen);
  OracleConfig c;
  MpcOracle oracle(valve.plant, valve.control_min, valve.control_max, kValvePeriodS, c);
  auto cost_of = [&](const PlantState& s0, const std::vector<double>& u, double ref) {
    Rng unused(0);
    PlantState s = s0;
    double j = 0.0;
    for (double p : u) {
      s = plant.step(s, p, kValvePeriodS, unused);
      j += (plant.normalised_angle(s) - ref) * (plant.normalised_angle(s) - ref);
    }
    return j;
  };
  // A plate held half open, then asked to move both ways.
  PlantState s;
  Rng rng(3);
  const double hold = 0.35;
  for (int k = 0; k < 40; ++k) s = plant.step(s, hold, kValvePeriodS, rng);
  const double alpha0 = plant.normalised_angle(s);
  ASSERT_GT(alpha0, 0.3) << "hold " << hold;
  ASSERT_LT(alpha0, 0.75);
  for (double ref : {alpha0 - 0.25, alpha0 + 0.2}) {
    oracle.reset();
    oracle.control(s, ref);
    const std::vector<double> plan = oracle.plan();
    ASSERT_EQ(plan.size(), static_cast<std::size_t>(c.horizon));
    EXPECT_NEAR(oracle.planned_cost(), cost_of(s, plan, ref), 1e-12);
    for (int k = 0; k <= 16; ++k) {
      const double level = valve.control_min + (valve.control_max - valve.control_min) * k / 16;
      EXPECT_LE(oracle.planned_cost(), cost_of(s, std::vector<double>(c.horizon, level), ref))
          << level;
    }
    // A lower angle means a more open plate: the plan starts with more PWM than the hold,
    // and with less to close it.
    EXPECT_EQ(plan[0] > hold, ref < alpha0) << ref << " " << plan[0];
  }
}

}  // namespace
}  // namespace valverl
