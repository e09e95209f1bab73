// Tests driven by the registries (STYLE.md, 14): every registered agent trains a tiny budget
// on every registered env's test sections (core/env_test_config.h: each embedded valve, the
// ARX model of each) with the env's own guide, and its saved policy, reloaded, acts as the
// trained agent did; every registered guide, with its defaults and its examples, drives every
// env. A new agent, guide, env or valve is tested the moment it registers.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "agents/guides/guide.h"
#include "core/agent.h"
#include "core/env_test_config.h"
#include "core/observation_memory.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "envs/valve_params.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

// One env section to try, with the guide its env registered beside it.
struct EnvCase {
  std::string section, guide;
};

// Every registered env's test sections; an env run elsewhere (the bench) has none here, and
// an env that registered no test config fails EveryEnv.RegistersATestConfig.
std::vector<EnvCase> env_cases() {
  std::vector<EnvCase> out;
  for (const auto& name : EnvRegistry::instance().names()) {
    const auto t = env_test_config(name);
    if (!t) continue;
    for (const auto& s : t->sections) out.push_back({s, t->guide});
  }
  return out;
}

// The suite's check of the env registry, on a list of names so that a test can show it fails
// for an env without a test config.
void expect_test_configs(const std::vector<std::string>& envs) {
  for (const auto& name : envs) {
    const auto t = env_test_config(name);
    EXPECT_TRUE(t.has_value())
        << "env '" << name
        << "' registers no VALVERL_ENV_TEST (core/env_test_config.h): the tests that iterate "
           "the env registry cannot run it";
    if (!t) continue;
    if (t->elsewhere.empty()) {
      EXPECT_FALSE(t->sections.empty())
          << "env '" << name << "': its VALVERL_ENV_TEST lists no sections";
      EXPECT_FALSE(t->guide.empty()) << "env '" << name << "': its VALVERL_ENV_TEST names no guide";
    } else {
      EXPECT_TRUE(t->sections.empty()) << "env '" << name << "' is tested elsewhere and here";
    }
  }
}

TEST(EveryEnv, RegistersATestConfig) {
  const auto envs = EnvRegistry::instance().names();
  ASSERT_GE(envs.size(), 3u);  // valve, arx, hardware at least
  expect_test_configs(envs);
  for (const auto& name : envs) {
    const auto t = env_test_config(name);
    if (t && !t->elsewhere.empty())
      std::printf("env '%s' is run by %s\n", name.c_str(), t->elsewhere.c_str());
  }
}

// A newly registered env without a test config fails the suite's check, with its name. The
// registration stays for the rest of this process (a registry has no removal): this test comes
// after RegistersATestConfig, and env_cases() skips an env without sections.
TEST(EveryEnv, AnEnvWithoutATestConfigFailsTheSuiteNamingIt) {
  EnvRegistry::instance().add("dc_motor", [](const EnvContext&) -> std::unique_ptr<Env> {
    throw ConfigError("dc_motor: registered by the test only");
  });
  EXPECT_NONFATAL_FAILURE(expect_test_configs(EnvRegistry::instance().names()),
                          "env 'dc_motor' registers no VALVERL_ENV_TEST");
}

// The agent's defaults, so that the tiny budget is set only through keys the agent has.
YAML::Node defaults_of(const std::string& agent, const EnvSpec& spec, const std::string& guide) {
  AgentContext ctx;
  ctx.config = YAML::Load("{type: " + agent + "}");
  ctx.guide = YAML::Load(guide);
  ctx.file = "defaults";
  ctx.spec = spec;
  return make_agent(ctx)->resolved_config();
}

std::string tiny_agent(const std::string& agent, const YAML::Node& defaults,
                       const std::string& extra = "") {
  std::string a = "{type: " + agent + extra;
  if (defaults["hidden"])
    a += ", hidden: [8, 8]";
  else if (defaults["actor_network"])
    a += ", network: {hidden: [8, 8]}";
  for (const auto& [key, value] : std::vector<std::pair<const char*, const char*>>{
           {"batch_size", "16"},
           {"learning_starts", "40"},
           {"buffer_size", "1000"},
           // A ramp that is over within the tiny budget: the reloaded policy must act with the
           // beta it was saved with, not the schedule's start.
           {"beta", "{initial: 1, decay: 0.5, every_steps: 20}"}})
    if (defaults[key]) a += std::string(", ") + key + ": " + value;
  return a + "}";
}

TEST(EveryAgent, TrainsOnEveryEnvAndItsReloadedPolicyActsTheSame) {
  const auto agents = AgentRegistry::instance().names();
  ASSERT_GE(agents.size(), 4u);  // td3, pirl, pag, sac, guide at least
  const auto envs = env_cases();
  ASSERT_FALSE(envs.empty());
  for (const auto& [env, guide] : envs) {
    const auto spec = with_guide_memory(make_env(EnvContext{YAML::Load(env), "every.yaml", "env"}),
                                        YAML::Load(guide), "every.yaml")
                          ->spec();
    for (const auto& agent : agents) {
      const YAML::Node defaults = defaults_of(agent, spec, guide);
      // With the Q-filter on, the policy acts on its target critics too: they must come back
      // with it (tau 1, so that they move from the initial weights a fresh agent would have).
      for (const std::string extra : {"", ", q_filter: true, tau: 1"}) {
        if (!extra.empty() && !defaults["q_filter"]) continue;
        SCOPED_TRACE(agent + extra + " on " + env);
        const std::string yaml =
            "name: every\nseed: 1\nepisodes: 3\ncheckpoint_every: 0\nenv: " + env +
            "\nagent: " + tiny_agent(agent, defaults, extra) + "\nguide: " + guide +
            "\neval: {every: 3, episodes: 2, seed: 9}\n";
        const ExperimentConfig c = load_experiment(parse_yaml(yaml, "every.yaml"), "every.yaml");
        const fs::path dir = fs::temp_directory_path() / ("valverl_every_" + agent);
        const TrainResult r = testing::train_run(c, "every.yaml", dir);
        ASSERT_FALSE(r.diverged) << r.message;
        ASSERT_EQ(r.episodes, 3);
        // The reloaded policy scores exactly what the trained agent scored at its last evaluation.
        const PolicyFn policy = load_policy(dir.string());
        auto eval_env = make_experiment_env(c, "every.yaml", c.eval.schedule);
        const double mse = evaluate(*eval_env, policy, c.eval.episodes, c.eval.seed).mse;
        EXPECT_EQ(mse, read_column((dir / "run.h5").string(), "tables/eval/mse").back());
        fs::remove_all(dir);
      }
    }
  }
}

// The controls of a guide over one episode of `e` (reset with seed 3), each within U, and the
// guide's batch form on the same observations agreeing with them.
std::vector<double> drive(Env& e, const Guide& guide) {
  const EnvSpec& spec = e.spec();
  Observation x = e.reset(3);
  std::vector<float> rows;
  std::vector<double> scalar;
  for (int t = 0; t < 30; ++t) {
    const double u = guide.control(x);
    EXPECT_TRUE(spec.control.contains(u)) << u;
    rows.insert(rows.end(), x.begin(), x.end());
    scalar.push_back(u);
    const StepResult s = e.step(u);
    if (s.truncated || s.terminated) break;
    x = s.observation;
  }
  std::vector<float> batch(scalar.size());
  guide.control_batch(rows.data(), static_cast<int>(scalar.size()), spec.observation_size(),
                      batch.data());
  for (std::size_t i = 0; i < scalar.size(); ++i) EXPECT_NEAR(batch[i], scalar[i], 1e-5) << i;
  return scalar;
}

// Every guide with its defaults and with each of its registered examples (agents/guides/
// guide.h), on every env, the env carrying the guide's memory if it declares one (core/
// observation_memory.h): an example's keys must change what the guide computes.
TEST(EveryGuide, DrivesEveryEnvWithinUWithItsDefaultsAndExamplesAndItsBatchFormAgrees) {
  const auto envs = env_cases();
  ASSERT_FALSE(envs.empty());
  auto controls = [](const std::string& env, const std::string& guide) {
    auto e = with_guide_memory(make_env(EnvContext{YAML::Load(env), "every.yaml", "env"}),
                               YAML::Load(guide), "every.yaml");
    return drive(*e, *make_guide({YAML::Load(guide), "every.yaml", "guide", e->spec()}));
  };
  for (const auto& name : GuideRegistry::instance().names()) {
    const auto& examples = guide_examples(name);
    EXPECT_FALSE(examples.empty())
        << "guide '" << name << "' registers no VALVERL_GUIDE_EXAMPLES (agents/guides/guide.h)";
    for (const auto& c : envs) {
      SCOPED_TRACE(name + " on " + c.section);
      const auto defaults = controls(c.section, "{type: " + name + "}");
      for (const auto& example : examples) {
        SCOPED_TRACE(example);
        EXPECT_NE(controls(c.section, example), defaults) << "the example's keys change nothing";
      }
    }
  }
}

}  // namespace
}  // namespace valverl
