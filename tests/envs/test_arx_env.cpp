// The `arx` env (envs/arx_env.h): spec, observation layout, clamping, noise, presets, errors.
#include <gtest/gtest.h>

#include <cmath>

#include "agents/guides/guide.h"
#include "core/evaluation.h"
#include "core/observation_names.h"
#include "core/trainer.h"
#include "envs/arx_env.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"
#include "tests/common/error_message.h"

namespace valverl {
namespace {

std::unique_ptr<Env> arx(const std::string& yaml) {
  return make_env(EnvContext{YAML::Load(yaml), "arx.yaml", "env"});
}

std::string error(const std::string& yaml) {
  return testing::error_message([&] { arx(yaml); });
}

TEST(ArxEnv, PresetsAreThePapersModelsWithTheirPiGains) {
  struct Expected {
    const char* preset;
    double a, b1, b2, r0, r1, u_max;
  };
  for (const Expected& v : {Expected{"valve1", 0.78, -0.18, -0.23, -2.28, 1.83, 0.8},
                            Expected{"valve2", 0.74, -0.25, -0.41, -1.31, 1.01, 0.8},
                            Expected{"valve3", 0.83, -0.11, -0.23, -2.33, 1.96, 0.6}}) {
    SCOPED_TRACE(v.preset);
    auto env = arx(std::string("{type: arx, preset: ") + v.preset + "}");
    const EnvSpec& s = env->spec();
    EXPECT_EQ(s.name, std::string("arx(") + v.preset + ")");
    EXPECT_EQ(s.observation_names, (std::vector<std::string>{"reference", "previous_output",
                                                             "output", "previous_control"}));
    EXPECT_EQ(s.control.min, 0.0);
    EXPECT_EQ(s.control.max, v.u_max);
    EXPECT_EQ(s.meta("pi.r0", "test"), v.r0);
    EXPECT_EQ(s.meta("pi.r1", "test"), v.r1);
    EXPECT_EQ(s.meta("arx.a", "test"), v.a);
    EXPECT_EQ(s.meta("arx.b1", "test"), v.b1);
    EXPECT_EQ(s.meta("arx.b2", "test"), v.b2);
    EXPECT_EQ(s.period_s, 0.05);
    EXPECT_EQ(s.max_episode_steps, 100);
    // In the valve's units: at rest (u = 0) the output is 1.
    const auto& plant = dynamic_cast<ArxEnv&>(*env).plant();
    EXPECT_NEAR(plant.params().steady_output(0.0), 1.0, 1e-12);
    EXPECT_EQ(plant.params().output_min, 0.0);
    EXPECT_EQ(plant.params().output_max, 1.0);
  }
}

TEST(ArxEnv, HigherOrdersAppendTheirLagsAndTheObservationIsTheState) {
  const std::string yaml =
      "{type: arx, preset: none, a: [0.9, -0.3, 0.1], b: [0.2, 0.15, -0.05, 0.1], c: 0.05, "
      "control_min: -1, control_max: 1, reference_min: -0.5, reference_max: 0.5}";
  auto env = arx(yaml);
  const EnvSpec& s = env->spec();
  EXPECT_EQ(s.observation_names,
            (std::vector<std::string>{"reference", "previous_output", "output", "previous_control",
                                      "output[t-2]", "control[t-2]", "control[t-3]"}));
  // The valve's spelling finds the generic entries (core/observation_names.h).
  EXPECT_EQ(s.index("angle", "t"), s.index("output", "t"));
  EXPECT_EQ(s.index("previous_angle", "t"), 1);
  EXPECT_EQ(s.index("angle[t-2]", "t"), 4);
  EXPECT_EQ(s.find("angle[t-3]"), -1);
  // The first four are the valve's layout under the other spelling; the lags are not.
  const std::vector<std::string> first4(s.observation_names.begin(),
                                        s.observation_names.begin() + 4);
  EXPECT_TRUE(obs::same_entries(first4, valve_observation_names()));
  EXPECT_FALSE(obs::same_entries(s.observation_names, valve_observation_names()));
  EXPECT_FALSE(obs::same_entries({"reference", "output", "previous_output", "previous_control"},
                                 valve_observation_names()));
  EXPECT_FALSE(s.has_meta("pi.r0"));
  EXPECT_FALSE(s.has_meta("arx.a"));  // not the (1, 2) model the PI design is written for
  // Noise-free, the observation is the plant's whole state: y_{t+1} follows from x_t and u_t.
  const double a[] = {0.9, -0.3, 0.1}, b[] = {0.2, 0.15, -0.05, 0.1};
  Observation x = env->reset(3);
  Rng rng(8);
  for (int t = 0; t < 60; ++t) {
    const double u = rng.uniform(-1.0, 1.0);
    const int y = s.index("angle", "t"), y1 = s.index("previous_angle", "t"),
              y2 = s.index("angle[t-2]", "t");
    const int u1 = s.index("previous_control", "t"), u2 = s.index("control[t-2]", "t"),
              u3 = s.index("control[t-3]", "t");
    const double predicted = a[0] * x[y] + a[1] * x[y1] + a[2] * x[y2] + b[0] * u + b[1] * x[u1] +
                             b[2] * x[u2] + b[3] * x[u3] + 0.05;
    const StepResult r = env->step(u);
    ASSERT_NEAR(r.observation[y], predicted, 1e-12) << "step " << t;
    ASSERT_EQ(r.observation[u1], u);
    ASSERT_EQ(r.observation[u2], x[u1]);
    ASSERT_EQ(r.observation[y1], x[y]);
    x = r.observation;
  }
}

TEST(ArxEnv, ControlsOutsideUAreClampedAndCounted) {
  auto env = arx("{type: arx, preset: valve3}");
  env->reset(1);
  StepResult r = env->step(1.5);
  EXPECT_TRUE(r.info.clamped);
  EXPECT_EQ(r.info.control, 0.6);
  EXPECT_EQ(r.observation[3], 0.6);
  r = env->step(-0.2);
  EXPECT_EQ(r.info.control, 0.0);
  r = env->step(std::nan(""));
  EXPECT_EQ(r.info.control, 0.0);
  r = env->step(0.3);
  EXPECT_FALSE(r.info.clamped);
  EXPECT_EQ(r.info.clamp_count, 3);
}

TEST(ArxEnv, SensorNoiseIsWhatTheObservationAddsAndTheCostIgnores) {
  auto env = arx("{type: arx, preset: valve1, sensor_noise: 0.02}");
  env->reset(5);
  double sq = 0.0;
  const int n = 20000;
  for (int t = 0; t < n; ++t) {
    const StepResult r = env->step(0.3);
    const double e = r.observation[2] - r.info.true_output;
    EXPECT_EQ(r.info.observed_output, r.observation[2]);
    EXPECT_DOUBLE_EQ(r.cost, std::abs(r.info.output - r.info.reference));
    sq += e * e;
    if (r.truncated) env->reset();
  }
  EXPECT_NEAR(std::sqrt(sq / n), 0.02, 0.0006);
}

TEST(ArxEnv, SameSeedSameEpisodeAndReferencesIndependentOfTheController) {
  auto trace = [](Env& env, uint64_t seed, double gain) {
    std::vector<double> refs, outputs;
    Observation x = env.reset(seed);
    for (int e = 0; e < 2; ++e) {
      if (e) x = env.reset();
      for (;;) {
        const StepResult r = env.step(0.4 + gain * (x[2] - x[0]));
        refs.push_back(r.info.reference);
        outputs.push_back(r.info.observed_output);
        if (r.truncated) break;
        x = r.observation;
      }
    }
    return std::make_pair(refs, outputs);
  };
  const std::string yaml = "{type: arx, preset: valve2, schedule: '2.5s', episode_steps: 150}";
  auto a = arx(yaml), b = arx(yaml);
  EXPECT_EQ(trace(*a, 4, 0.5), trace(*b, 4, 0.5));
  EXPECT_EQ(trace(*a, 4, 0.5).first, trace(*b, 4, 2.0).first);
  EXPECT_NE(trace(*a, 4, 0.5).first, trace(*b, 5, 0.5).first);
}

// Every embedded valve is a preset: the paper's model of its valve, with its preset PI.
TEST(ArxEnv, ThePresetPiTracksEveryPresetAndTheResolvedConfigRebuildsIt) {
  for (const auto& preset : embedded_valve_names()) {
    SCOPED_TRACE(preset);
    auto env = arx("{type: arx, preset: " + preset + ", schedule: '5s', episode_steps: 400}");
    const auto guide =
        make_guide({YAML::Load("{type: pi, gains: preset}"), "test", "guide", env->spec()});
    const PolicyFn pi = [&](const Observation& x) { return guide->control(x); };
    const EvalResult e = evaluate(*env, pi, 3, 11);
    // Reference steps of up to 0.8 settle in ~1 s of each 5 s hold: a few 1e-3.
    EXPECT_LT(e.mse, 5e-3) << e.mse;
    EXPECT_EQ(e.clamp_count, 0);
    auto again = make_env(EnvContext{env->resolved_config(), "resolved", "env"});
    EXPECT_EQ(evaluate(*again, pi, 3, 11).mse, e.mse);
  }
}

// The period has no default: a spec that never set one is refused where it is read (here a
// PI designed for the env's sample time, eq. 1), naming the reader and the env.
TEST(ArxEnv, ASpecWithoutAPeriodIsRefusedWhereThePeriodIsRead) {
  EnvSpec spec = arx("{type: arx, preset: valve1}")->spec();
  EXPECT_EQ(spec.period("test"), 0.05);
  spec.period_s = EnvSpec{}.period_s;
  spec.name = "dc_motor";
  const std::string m = testing::error_message([&] {
    make_guide({YAML::Load("{type: pi, gains: design}"), "exp.yaml", "guide", spec});
  });
  EXPECT_NE(m.find("needs the control period of env 'dc_motor', which sets none"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("exp.yaml"), std::string::npos) << m;
}

TEST(ArxEnv, TheShippedExperimentLoads) {
  const std::string file = std::string(VALVERL_SOURCE_DIR) + "/experiments/td3_arx_valve1.yaml";
  const ExperimentConfig c = load_experiment(load_yaml_file(file), file);
  const EnvSpec spec = make_experiment_env(c, file)->spec();
  EXPECT_EQ(spec.name, "arx(valve1)");
  EXPECT_EQ(spec.meta("pi.r0", "test"), -2.28);
  EXPECT_EQ(c.episodes, 2500);
  EXPECT_EQ(c.agent["type"].as<std::string>(), "td3");
}

TEST(ArxEnv, BadConfigsNameTheKey) {
  std::string m = error("{type: arx, preset: valve9}");
  EXPECT_NE(m.find("arx.yaml: key 'env.preset': valve 'valve9'"), std::string::npos) << m;
  EXPECT_NE(m.find("or none"), std::string::npos) << m;
  m = error("{type: arx, b: []}");
  EXPECT_NE(m.find("arx.yaml: key 'env.b': is empty"), std::string::npos) << m;
  m = error("{type: arx, control_max: 0}");
  EXPECT_NE(m.find("key 'env.control_max'"), std::string::npos) << m;
  m = error("{type: arx, schedule: 'sine:4s,high=0.95'}");
  EXPECT_NE(m.find("key 'env.schedule.high': value 0.95 is above the reference range"),
            std::string::npos)
      << m;
  m = error("{type: arx, gain: 2}");
  EXPECT_NE(m.find("key 'env.gain': unknown key"), std::string::npos) << m;
  m = error("{type: arx, preset: none, pi_r0: 1}");
  EXPECT_NE(m.find("pi_r0 and pi_r1 go together"), std::string::npos) << m;
}

// Several inputs: b as one row per lag and one column per input.
const char* kTwoInputs =
    "{type: arx, preset: none, a: [0.8], b: [[0.05, 0.08], [0.03, 0.01], [0.02, 0.0]], c: 0.1, "
    "control_min: 0.0, control_max: 1.0, input_min: [0.2], input_max: [0.6], initial: rest}";

TEST(ArxEnv, AModelOfTwoInputsDeclaresAChannelEachAndObservesBothControls) {
  auto env = arx(kTwoInputs);
  const EnvSpec& s = env->spec();
  ASSERT_EQ(s.action_size(), 2);
  EXPECT_EQ(s.actions[0].name, "control");
  EXPECT_EQ(s.actions[1].name, "control.1");
  EXPECT_EQ(s.actions[1].range.min, 0.2);
  EXPECT_EQ(s.actions[1].range.max, 0.6);
  EXPECT_EQ(s.observation_names,
            (std::vector<std::string>{"reference", "previous_output", "output", "previous_control",
                                      "control[t-2]", "previous_control.1", "control.1[t-2]"}));
  // A model of order (1, 2) publishes the first input's column for a PI (this one, of three
  // lags, publishes none).
  EXPECT_FALSE(s.has_meta("arx.b1"));
  const auto two_lags = arx("{type: arx, preset: none, a: [0.8], b: [[0.05, 0.08], [0.03, 0.0]]}");
  EXPECT_EQ(two_lags->spec().meta("arx.b1", "test"), 0.05);
  EXPECT_EQ(two_lags->spec().meta("arx.b2", "test"), 0.03);
  // At rest each input at 0 clamped into its range (the second at 0.2), the output at
  // y_ss = (c + 0.2 (0.08 + 0.01)) / (1 - 0.8).
  Observation x = env->reset(1);
  EXPECT_NEAR(x[2], (0.1 + 0.2 * 0.09) / 0.2, 1e-12);
  EXPECT_EQ(x[5], 0.2);
  // One step by hand: y' = 0.8 y + sum_j b_j1 u1_{t-j} + sum_j b_j2 u2_{t-j} + c.
  const double y = x[2];
  const StepResult& r = env->step(Action{0.5, 0.9});  // the second clamped to 0.6
  EXPECT_TRUE(r.info.clamped);
  EXPECT_EQ(r.info.control, (Action{0.5, 0.6}));
  EXPECT_EQ(r.info.commanded_control, (Action{0.5, 0.9}));
  EXPECT_NEAR(r.info.output, 0.8 * y + 0.05 * 0.5 + 0.08 * 0.6 + 0.03 * 0.0 + 0.01 * 0.2 + 0.1,
              1e-12);
  EXPECT_EQ(r.observation[3], 0.5);  // previous_control
  EXPECT_EQ(r.observation[4], 0.0);  // control[t-2]
  EXPECT_EQ(r.observation[5], 0.6);  // previous_control.1
  EXPECT_EQ(r.observation[6], 0.2);  // control.1[t-2]
  EXPECT_THROW(env->step(Action{0.5}), std::invalid_argument);
  // The recorded config gives b back in rows and rebuilds the same env.
  const YAML::Node resolved = env->resolved_config();
  ASSERT_TRUE(resolved["b"][0].IsSequence());
  auto again = make_env(EnvContext{resolved, "resolved.yaml", "env"});
  EXPECT_EQ(again->spec().observation_names, s.observation_names);
  EXPECT_EQ(again->reset(1), env->reset(1));
}

TEST(ArxEnv, TheOneInputListFormIsOneInput) {
  auto a = arx("{type: arx, preset: none, a: [0.8], b: [0.05, 0.03], c: 0.1}");
  auto b = arx("{type: arx, preset: none, a: [0.8], b: [[0.05], [0.03]], c: 0.1}");
  EXPECT_EQ(a->spec().action_size(), 1);
  EXPECT_EQ(a->spec().observation_names, b->spec().observation_names);
  Observation xa = a->reset(4), xb = b->reset(4);
  for (int t = 0; t < 20; ++t) {
    EXPECT_EQ(xa, xb);
    xa = a->step(0.3).observation;
    xb = b->step(0.3).observation;
  }
}

TEST(ArxEnv, ABadMatrixOrInputRangeIsRefusedNamingTheKey) {
  EXPECT_NE(error("{type: arx, preset: none, b: [[0.1, 0.2], [0.3]]}")
                .find("arx.yaml: key 'env.b[1]': expected a row of 2 numbers"),
            std::string::npos);
  EXPECT_NE(error("{type: arx, preset: none, b: [[0.1, x]]}")
                .find("arx.yaml: key 'env.b[0][1]': value 'x' is not a number"),
            std::string::npos);
  EXPECT_NE(error("{type: arx, preset: none, b: [[0.1, 0.2]], input_min: [0, 0]}")
                .find("input_min': 2 entries; the model has 1 inputs after the first"),
            std::string::npos);
  EXPECT_NE(error("{type: arx, preset: none, b: [0.1], input_max: [1]}")
                .find("input_max': the model has one input (b is one list): give none"),
            std::string::npos);
  EXPECT_NE(error("{type: arx, preset: none, b: [[0.1, 0.2]], input_min: [0.5], input_max: [0.5]}")
                .find("input 2's range [0.5, 0.5] is empty"),
            std::string::npos);
  EXPECT_NE(error("{type: arx, preset: none, b: [[1, 1, 1, 1, 1, 1, 1, 1, 1]]}")
                .find("9 inputs (columns); valverl takes at most 8"),
            std::string::npos);
}

}  // namespace
}  // namespace valverl
