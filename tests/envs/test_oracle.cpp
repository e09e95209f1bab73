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
    MpcOracle oracle(valve.plant, valve.control_min, valve.control_max, 0.05);
    const double pi_cost = step_cost(name, [&](ValveEnv&, const Observation& x) { return pi.control(x); }, 4);
    const double oracle_cost = step_cost(
        name,
        [&](ValveEnv& env, const Observation&) {
          return oracle.control(dynamic_cast<SimulatedValve&>(env.backend()).state(), env.reference());
        },
        4);
    EXPECT_LT(oracle_cost, 0.8 * pi_cost) << name << ": oracle " << oracle_cost << " pi " << pi_cost;
  }
}

TEST(Oracle, StaysInTheControlRangeAndIsDeterministic) {
  const ValveParams valve = load_valve("valve3");
  MpcOracle a(valve.plant, valve.control_min, valve.control_max, 0.05);
  MpcOracle b(valve.plant, valve.control_min, valve.control_max, 0.05);
  PlantState s;
  for (double ref : {0.0, 0.3, 1.0}) {
    const double ua = a.control(s, ref), ub = b.control(s, ref);
    EXPECT_EQ(ua, ub);
    EXPECT_GE(ua, valve.control_min);
    EXPECT_LE(ua, valve.control_max);
  }
  // Asked for the rest position from rest, it applies no PWM worth the name.
  MpcOracle c(valve.plant, valve.control_min, valve.control_max, 0.05);
  EXPECT_LT(c.control(PlantState{}, 1.0), 0.1);
}

}  // namespace
}  // namespace valverl
