#include <gtest/gtest.h>

#include <set>

#include "envs/simulated_valve.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

EnvConfig config(const std::string& schedule = "random", int steps = 100) {
  EnvConfig c;
  c.valve = "valve1";
  c.schedule = schedule;
  c.episode_steps = steps;
  return c;
}

std::vector<double> rollout(Env& env, uint64_t seed, double (*policy)(const Observation&),
                            int episodes) {
  std::vector<double> trace;
  for (int e = 0; e < episodes; ++e) {
    Observation x = env.reset(e == 0 ? std::optional<uint64_t>(seed) : std::nullopt);
    for (;;) {
      const StepResult r = env.step(policy(x));
      trace.insert(trace.end(), {r.observation[valve_obs::kReference],
                                 r.observation[valve_obs::kAngle], r.cost});
      if (r.truncated || r.terminated) break;
      x = r.observation;
    }
  }
  return trace;
}

double constant_policy(const Observation&) { return 0.2; }
double bang_policy(const Observation& x) {
  return x[valve_obs::kAngle] > x[valve_obs::kReference] ? 0.5 : 0.0;
}

// The valve keeps the paper's names (section II-C); the generic ones (core/observation_names.h)
// find the same entries, so a guide written for any plant reads it.
TEST(ValveEnv, KeepsThePapersNamesAndAnswersToTheGenericOnes) {
  const EnvSpec s = valve_spec(load_valve("valve1"));
  EXPECT_EQ(s.observation_names,
            (std::vector<std::string>{"reference", "previous_angle", "angle", "previous_control"}));
  EXPECT_EQ(s.index("output", "t"), valve_obs::kAngle);
  EXPECT_EQ(s.index("previous_output", "t"), valve_obs::kPreviousAngle);
  EXPECT_EQ(s.find("output[t-2]"), -1);
  EXPECT_EQ(s.find("supply"), -1);
}

TEST(ValveEnv, SameSeedSameNumbers) {
  auto a = make_env(config(), "test"), b = make_env(config(), "test");
  EXPECT_EQ(rollout(*a, 11, bang_policy, 3), rollout(*b, 11, bang_policy, 3));
  EXPECT_NE(rollout(*a, 11, bang_policy, 1), rollout(*a, 12, bang_policy, 1));
}

TEST(ValveEnv, ReferencesDoNotDependOnTheController) {
  EnvConfig c = config("2.5s", 400);
  auto a = make_env(c, "test"), b = make_env(c, "test");
  const auto ta = rollout(*a, 5, constant_policy, 2), tb = rollout(*b, 5, bang_policy, 2);
  ASSERT_EQ(ta.size(), tb.size());
  for (std::size_t i = 0; i < ta.size(); i += 3) ASSERT_EQ(ta[i], tb[i]) << "step " << i / 3;
}

TEST(ValveEnv, PiecewiseScheduleChangesEveryHold) {
  auto env = make_env(config("5s", 400), "test");
  env->reset(3);
  std::set<double> refs;
  int changes = 0;
  double last = -1;
  for (int t = 1; t <= 400; ++t) {
    const StepResult r = env->step(0.2);
    if (r.observation[valve_obs::kReference] != last && last >= 0) {
      ++changes;
      EXPECT_EQ(t % 100, 0) << "reference changed at step " << t;
    }
    last = r.observation[valve_obs::kReference];
    EXPECT_GE(last, 0.1);
    EXPECT_LE(last, 0.9);
    EXPECT_EQ(r.truncated, t == 400);
    EXPECT_FALSE(r.terminated);
  }
  EXPECT_EQ(changes, 4);  // at steps 100, 200, 300 and (for the next observation) 400
}

TEST(ValveEnv, ControlsOutsideTheRangeAreClampedAndCounted) {
  auto env = make_env(config(), "test");
  env->reset(1);
  StepResult r = env->step(1.5);
  EXPECT_TRUE(r.info.clamped);
  EXPECT_DOUBLE_EQ(r.info.control[0], 0.8);
  EXPECT_DOUBLE_EQ(r.observation[valve_obs::kPreviousControl], 0.8);
  r = env->step(-0.1);
  EXPECT_DOUBLE_EQ(r.info.control[0], 0.0);
  r = env->step(0.3);
  EXPECT_FALSE(r.info.clamped);
  r = env->step(std::nan(""));
  EXPECT_TRUE(r.info.clamped);
  EXPECT_DOUBLE_EQ(r.info.control[0], 0.0);
  EXPECT_EQ(r.info.clamp_count, 3);
  env->reset();
  EXPECT_EQ(env->step(0.3).info.clamp_count, 0);
}

TEST(ValveEnv, Valve3HasItsOwnRange) {
  EnvConfig c = config();
  c.valve = "valve3";
  auto env = make_env(c, "test");
  EXPECT_DOUBLE_EQ(env->control_range().max, 0.6);
  env->reset(0);
  EXPECT_DOUBLE_EQ(env->step(0.7).info.control[0], 0.6);
}

TEST(ValveEnv, InjectedNoiseDisturbsTheObservationNotTheCost) {
  EnvConfig c = config();
  c.noise.output_std = 0.1;
  c.noise.control_std = 0.05;
  auto env = make_env(c, "test");
  env->reset(2);
  double obs_dev = 0, ctl_dev = 0;
  for (int t = 0; t < 99; ++t) {
    const StepResult r = env->step(0.2);
    obs_dev += std::abs(r.observation[valve_obs::kAngle] - r.info.output);
    ctl_dev += std::abs(r.info.applied_control[0] - r.info.control[0]);
    EXPECT_DOUBLE_EQ(r.cost, std::abs(r.info.output - r.observation[valve_obs::kReference]));
  }
  EXPECT_NEAR(obs_dev / 99, 0.1 * std::sqrt(2 / M_PI), 0.02);  // E|N(0, s)| = s sqrt(2/pi)
  EXPECT_NEAR(ctl_dev / 99, 0.05 * std::sqrt(2 / M_PI), 0.01);
}

TEST(ValveEnv, ObservationCarriesThePreviousAngle) {
  auto env = make_env(config(), "test");
  Observation x = env->reset(4);
  for (int t = 0; t < 10; ++t) {
    const StepResult r = env->step(0.3);
    EXPECT_DOUBLE_EQ(r.observation[valve_obs::kPreviousAngle], x[valve_obs::kAngle]);
    x = r.observation;
  }
}

// observe_supply: the episode's supply over the nominal as a fifth entry, "supply", the same
// for the whole episode, drawn anew for the next on a vehicle valve; nothing else changes.
TEST(ValveEnv, ObservingTheSupplyAppendsTheEpisodesSupply) {
  EnvConfig c = config();
  c.valve = "valve1_vehicle";
  auto plain = make_env(c, "test");
  c.observe_supply = true;
  auto observed = make_env(c, "test");
  ASSERT_EQ(observed->spec().observation_names.back(), "supply");
  ASSERT_EQ(observed->spec().observation_size(), plain->spec().observation_size() + 1);
  std::set<double> supplies;
  for (int e = 0; e < 5; ++e) {
    const auto seed = e == 0 ? std::optional<uint64_t>(8) : std::nullopt;
    Observation x = observed->reset(seed), y = plain->reset(seed);
    ASSERT_EQ(x.size(), 5u);
    const double supply = x.back();
    EXPECT_GE(supply, 6.0 / 11.0 - 1e-9);  // 6-16 V on 11 V nominal
    EXPECT_LE(supply, 16.0 / 11.0 + 1e-9);
    supplies.insert(supply);
    for (int t = 0; t < 20; ++t) {
      const StepResult r = observed->step(0.3), q = plain->step(0.3);
      EXPECT_EQ(r.observation.back(), supply);
      EXPECT_EQ(std::vector<double>(r.observation.begin(), r.observation.end() - 1), q.observation);
      EXPECT_EQ(r.cost, q.cost);
    }
  }
  EXPECT_EQ(supplies.size(), 5u);
  // A backend that does not know its supply (the bench) cannot observe it.
  struct NoSupply : SimulatedValve {
    using SimulatedValve::SimulatedValve;
    std::optional<double> supply_scale() const override { return std::nullopt; }
  };
  const ValveParams v = load_valve("valve1");
  EXPECT_THROW(ValveEnv(c, v, std::make_unique<NoSupply>(v)), ConfigError);
}

TEST(ValveEnv, UnknownValveOrEnvTypeIsAClearError) {
  EnvConfig c = config();
  c.valve = "valve9";
  try {
    make_env(c, "exp.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("valve9"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("valve1"), std::string::npos);
  }
  c = config();
  c.type = "gym";
  try {
    make_env(c, "exp.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(
        std::string(e.what()).find("exp.yaml: key 'env.type': unknown env 'gym' (registered: "),
        std::string::npos)
        << e.what();
  }
}

TEST(ValveParams, EmbeddedValvesLoadAndBadFilesAreClear) {
  const std::vector<std::string> names = embedded_valve_names();
  EXPECT_GE(names.size(), 3u);  // the paper's three, at least
  for (const auto& v : names) EXPECT_EQ(load_valve(v).name, v);
  EXPECT_THROW(parse_valve("name: x\ncontrol_max: 1.5\n", "bad.yaml"), ConfigError);
  try {
    parse_valve("name: x\nplant: {spring_preload: -1}\n", "bad.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "bad.yaml: key 'plant.spring_preload': value -1 is out of range"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(parse_valve("name: x\ncontrol_min: 0.5\ncontrol_max: 0.4\n", "bad.yaml"),
               ConfigError);
  EXPECT_THROW(parse_valve("name: x\nplant: {sprng: 1}\n", "bad.yaml"), ConfigError);
}

// The PI preset an env publishes (what `gains: preset` and PI-RL's guide use): the paper's,
// unless the valve file has a `pi:` block of its own (the variant valves' tuned PIs).
TEST(ValveParams, ThePiPresetIsTheValvesOwnWhereItHasOne) {
  const ValveParams paper = parse_valve("name: x\npaper: {r0: -2.28, r1: 1.83}\n", "p.yaml");
  EXPECT_EQ(valve_metadata(paper).at("pi.r0"), -2.28);
  EXPECT_EQ(valve_metadata(paper).at("pi.r1"), 1.83);
  const ValveParams own = parse_valve(
      "name: x\npaper: {r0: -2.28, r1: 1.83}\npi: {r0: -1.5, r1: 1.0, tuned_by: grid}\n", "o.yaml");
  EXPECT_EQ(valve_metadata(own).at("pi.r0"), -1.5);
  EXPECT_EQ(valve_metadata(own).at("pi.r1"), 1.0);
  EXPECT_EQ(own.paper.r0, -2.28);  // the paper's numbers stay the paper's
  EXPECT_THROW(parse_valve("name: x\npi: {r0: -1000}\n", "bad.yaml"), ConfigError);
}

// A valve file of one's own can start from a shipped valve (`base: valve1.yaml` with no such
// file beside it is the embedded valve 1), and the shipped variants are their base valve with
// the keys they list.
TEST(ValveParams, AValveFileCanStartFromAnotherValve) {
  const ValveParams mine = parse_valve(
      "base: valve1.yaml\nname: mine\nplant: {sensor_noise: 0.01}\n", "/nowhere/mine.yaml");
  const ValveParams v1 = load_valve("valve1");
  EXPECT_EQ(mine.name, "mine");
  EXPECT_EQ(mine.plant.sensor_noise, 0.01);
  EXPECT_EQ(mine.plant.inertia, v1.plant.inertia);  // the rest of valve 1's plant mapping
  EXPECT_EQ(mine.paper.r0, v1.paper.r0);
  const ValveParams vehicle = load_valve("valve2_vehicle");
  const ValveParams v2 = load_valve("valve2");
  EXPECT_EQ(vehicle.plant.supply_spread, 0.454545);
  EXPECT_EQ(vehicle.plant.latency_s, v2.plant.latency_s);
  EXPECT_EQ(vehicle.plant.coulomb_closing, v2.plant.coulomb_closing);
  EXPECT_THROW(parse_valve("base: valve9.yaml\n", "/nowhere/x.yaml"), ConfigError);
}

}  // namespace
}  // namespace valverl

namespace valverl {
namespace {
// reset(seed) defines the episode whatever ran on the env before.
TEST(ValveEnv, SeededResetForgetsThePast) {
  EnvConfig c;
  c.valve = "valve1";
  auto fresh = make_env(c, "test"), used = make_env(c, "test");
  used->reset(99);
  for (int t = 0; t < 50; ++t) used->step(0.7);  // leave the plate at the stop
  EXPECT_EQ(rollout(*fresh, 5, bang_policy, 2), rollout(*used, 5, bang_policy, 2));
}
}  // namespace
}  // namespace valverl
