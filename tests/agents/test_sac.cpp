// SAC: the cost sign on a bandit, the Bellman target (terminal, PAG's mix), same seed ->
// same numbers, checkpoint and policy round trips, config errors, a tiny run through the
// trainer on valve 1.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include "agents/sac.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

EnvSpec spec(int obs) {
  EnvSpec s;
  s.name = "test";
  for (int k = 0; k < obs; ++k) s.observation_names.push_back("x" + std::to_string(k));
  s.control = {0.0, 0.8};
  return s;
}

SacConfig small() {
  SacConfig c;
  c.network = parse_yaml("{hidden: [16, 16]}", "test.yaml");
  c.batch_size = 16;
  c.buffer_size = 500;
  c.learning_starts = 20;
  return c;
}

std::unique_ptr<SacAgent> make(const SacConfig& c, uint64_t seed, int obs = 4,
                               TargetMix mix = nullptr) {
  AgentContext ctx;
  ctx.file = "test.yaml";
  ctx.spec = spec(obs);
  ctx.seed = seed;
  return std::make_unique<SacAgent>(c, ctx, nullptr, std::move(mix));
}

Observation random_obs(Rng& rng, int obs = 4) {
  Observation x(obs);
  for (auto& v : x) v = rng.uniform(0.0, 1.0);
  return x;
}

// Fills the buffer from a fixed stream and runs `steps` act/observe/update rounds; the
// numbers it saw (controls, losses) for comparison.
std::vector<double> drive(SacAgent& agent, int steps, uint64_t data_seed) {
  Rng rng(data_seed);
  std::vector<double> seen;
  for (int k = 0; k < steps; ++k) {
    const Observation x = random_obs(rng), nx = random_obs(rng);
    const double u = agent.act(x, true)[0];
    agent.observe({x, u, std::abs(x[0] - x[2]), nx, k % 17 == 0, k % 10 == 9});
    const UpdateStats s = agent.update();
    seen.insert(seen.end(), {u, s.critic_loss, s.actor_loss, s.q_mean, agent.alpha()});
  }
  return seen;
}

void expect_same(const std::vector<double>& a, const std::vector<double>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(std::isnan(a[i]) && std::isnan(b[i]))) {
      ASSERT_EQ(a[i], b[i]) << "entry " << i;
    }
}

// One-step episodes with c = |u - 0.3|: minimising the cost (not maximising it) drives the
// deterministic control to 0.3.
TEST(Sac, MinimisesTheCostOnABandit) {
  torch::set_num_threads(1);
  SacConfig c = small();
  c.batch_size = 64;
  c.actor_lr = c.critic_lr = 3e-3;
  c.initial_alpha = 0.01;
  c.target_entropy = -3.0;
  auto agent = make(c, 0, 1);
  const Observation x = {0.5};
  for (int k = 0; k < 1500; ++k) {
    const double u = agent->act(x, true)[0];
    agent->observe({x, u, std::abs(u - 0.3), x, true, false});
    agent->update();
  }
  EXPECT_NEAR(agent->act(x, false)[0], 0.3, 0.05);
}

TEST(Sac, TargetStopsAtTerminalsAndMixesTheGuideAtTheNextState) {
  SacConfig c = small();
  c.batch_size = 4;
  // lambda = 1 for the first two rows: the target is c + gamma max Q'(x', u_g'), no entropy.
  const float u_guide = 0.37f;
  auto mix = [&](const float*, int n, float* lambda, float* ug) {
    for (int i = 0; i < n; ++i) {
      lambda[i] = i < 2 ? 1.0f : 0.0f;
      ug[i] = u_guide;
    }
  };
  auto agent = make(c, 2, 4, mix);
  ReplayBuffer::Batch batch(4, 4);
  Rng rng(9);
  for (auto& v : batch.x) v = static_cast<float>(rng.uniform());
  for (auto& v : batch.next_x) v = static_cast<float>(rng.uniform());
  batch.u = {0.1f, 0.2f, 0.3f, 0.4f};
  batch.cost = {0.5f, 0.25f, 0.125f, 0.0625f};
  batch.not_terminal = {1.0f, 0.0f, 0.0f, 1.0f};
  float y[4], q[4];
  agent->critic_target(batch.view(), y);
  const std::vector<float> ug(4, u_guide);
  agent->q_value(batch.next_x.data(), ug.data(), 4, q);  // max Q' of the target critics
  EXPECT_FLOAT_EQ(y[0], 0.5f + 0.99f * q[0]);
  EXPECT_EQ(y[1], 0.25f);  // terminal: the cost alone
  EXPECT_EQ(y[2], 0.125f);
  EXPECT_NE(y[3], 0.0625f);  // bootstraps through the soft value
}

// The small config on each path (agents/sac_nets.h).
SacConfig small_on(const char* backend) {
  SacConfig c = small();
  c.backend = backend;
  return c;
}

// policy_delay k: the actor and the temperature step on every k-th gradient step only (TD3's
// delayed policy updates); 1, the default, is SAC's own (every other test here).
TEST(Sac, ThePolicyDelaySkipsTheActorAndTheTemperatureBetweenItsSteps) {
  for (const std::string backend : {"fast", "autograd"}) {
    SCOPED_TRACE(backend);
    SacConfig c = small();
    c.backend = backend;
    c.policy_delay = 2;
    auto agent = make(c, 1);
    ASSERT_EQ(std::string(agent->backend()), backend);
    Rng rng(5);
    int gradient_steps = 0, actor_steps = 0;
    double alpha = agent->alpha();
    for (int k = 0; k < 60; ++k) {
      const Observation x = random_obs(rng), nx = random_obs(rng);
      agent->observe({x, agent->act(x, true)[0], std::abs(x[0] - x[2]), nx, false, false});
      const UpdateStats s = agent->update();
      if (s.gradient_steps == 0) continue;
      ++gradient_steps;
      const bool stepped = !std::isnan(s.actor_loss);
      EXPECT_EQ(stepped, gradient_steps % 2 == 0) << "gradient step " << gradient_steps;
      EXPECT_EQ(agent->alpha() != alpha, stepped) << "gradient step " << gradient_steps;
      alpha = agent->alpha();
      actor_steps += stepped;
    }
    EXPECT_GE(gradient_steps, 30);
    EXPECT_EQ(actor_steps, gradient_steps / 2);
  }
}

TEST(Sac, SameSeedSameNumbers) {
  torch::set_num_threads(1);
  for (const char* backend : {"fast", "autograd"}) {
    SCOPED_TRACE(backend);
    const SacConfig c = small_on(backend);
    auto a = make(c, 5), b = make(c, 5), other = make(c, 6);
    ASSERT_STREQ(a->backend(), backend);
    const auto x = drive(*a, 80, 1), y = drive(*b, 80, 1), z = drive(*other, 80, 1);
    expect_same(x, y);
    EXPECT_NE(x, z);
  }
}

TEST(Sac, CheckpointRoundTripContinuesBitForBit) {
  for (const char* backend : {"fast", "autograd"}) {
    SCOPED_TRACE(backend);
    const fs::path path = fs::temp_directory_path() / "valverl_test_sac.ckpt";
    auto a = make(small_on(backend), 3);
    drive(*a, 50, 1);
    a->save_checkpoint(path.string());
    const auto rest_a = drive(*a, 40, 2);
    auto b = make(small_on(backend), 4);  // another seed: everything must come from the file
    b->load_checkpoint(path.string());
    expect_same(rest_a, drive(*b, 40, 2));
  }
}

TEST(Sac, ReloadedPolicyActsIdentically) {
  for (const char* backend : {"fast", "autograd"}) {
    SCOPED_TRACE(backend);
    const fs::path path = fs::temp_directory_path() / "valverl_test_sac_policy.pt";
    auto a = make(small_on(backend), 3);
    drive(*a, 60, 1);
    a->save_policy(path.string());
    auto b = make(small_on(backend), 8);
    Rng rng(4);
    const Observation probe = random_obs(rng);
    EXPECT_NE(a->act(probe, false)[0], b->act(probe, false)[0]);
    b->load_policy(path.string());
    for (int k = 0; k < 100; ++k) {
      const Observation x = random_obs(rng);
      ASSERT_EQ(a->act(x, false)[0], b->act(x, false)[0]);
    }
  }
}

// A policy saved by one path acts the same loaded by the other (policy.pt is the LibTorch
// module on both: `valverl eval` and the exports read it whichever path trained it).
TEST(Sac, PolicyFileIsTheSameOnBothPaths) {
  const fs::path path = fs::temp_directory_path() / "valverl_test_sac_policy_both.pt";
  auto fast = make(small_on("fast"), 3);
  drive(*fast, 60, 1);
  fast->save_policy(path.string());
  auto autograd = make(small_on("autograd"), 8);
  autograd->load_policy(path.string());
  Rng rng(4);
  for (int k = 0; k < 100; ++k) {
    const Observation x = random_obs(rng);
    ASSERT_NEAR(fast->act(x, false)[0], autograd->act(x, false)[0], 1e-6);
  }
}

void expect_config_error(const std::string& agent_yaml,
                         std::initializer_list<const char*> needles) {
  AgentContext ctx;
  ctx.config = parse_yaml(agent_yaml, "bad.yaml");
  ctx.file = "bad.yaml";
  ctx.spec = spec(4);
  try {
    make_agent(ctx);
    FAIL() << "no error for " << agent_yaml;
  } catch (const ConfigError& e) {
    for (const char* n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what();
  }
}

TEST(Sac, ConfigErrorsNameTheKey) {
  expect_config_error("{type: sac, gamma: 1.0}", {"bad.yaml", "agent.gamma", "must be < 1"});
  expect_config_error("{type: sac, tau: 2}", {"agent.tau", "out of range [0, 1]"});
  expect_config_error("{type: sac, alpha: 0.2}", {"agent", "alpha", "unknown key"});
  expect_config_error("{type: sac, initial_alpha: 0}", {"agent.initial_alpha", "out of range"});
  expect_config_error("{type: sac, critic_network: {hidden: [0]}}",
                      {"bad.yaml", "agent.critic_network.hidden[0]", "out of range"});
  expect_config_error("{type: sac, network: {type: lstm}}",
                      {"agent.network.type", "unknown network 'lstm'", "mlp"});
}

TEST(Sac, HiddenIsShorthandForAnMlp) {
  expect_config_error("{type: sac, hidden: [8], network: {hidden: [8]}}",
                      {"agent.hidden", "either `hidden` or `network`"});
  SacConfig c = small();
  c.network = YAML::Node();
  c.hidden = {12, 10};
  const YAML::Node n = make(c, 1)->resolved_config();
  EXPECT_EQ(n["actor_network"]["hidden"].as<std::vector<int>>(), (std::vector<int>{12, 10}));
  EXPECT_EQ(n["critic_network"]["hidden"].as<std::vector<int>>(), (std::vector<int>{12, 10}));
  EXPECT_FALSE(n["hidden"]);
}

TEST(Sac, ResolvedConfigNamesBothNetworks) {
  auto a = make(small(), 1);
  const YAML::Node n = a->resolved_config();
  EXPECT_EQ(n["actor_network"]["hidden"][0].as<int>(), 16);
  EXPECT_EQ(n["critic_network"]["type"].as<std::string>(), "mlp");
  EXPECT_FALSE(n["network"]);
}

// Through the trainer on valve 1: a tiny budget runs, logs losses once learning starts, the
// saved policy scores what the last evaluation logged, and a resumed run repeats an
// uninterrupted one.
ExperimentConfig tiny_sac(int episodes) {
  const std::string yaml = "name: tiny_sac\nseed: 3\nepisodes: " + std::to_string(episodes) +
                           "\ncheckpoint_every: 2\nenv: {valve: valve1, episode_steps: 50}\n"
                           "agent: {type: sac, network: {hidden: [16, 16]}, batch_size: 32, "
                           "learning_starts: 100, buffer_size: 5000}\n"
                           "eval: {every: 2, episodes: 2, seed: 7}\n";
  return load_experiment(parse_yaml(yaml, "tiny.yaml"), "tiny.yaml");
}

TrainResult run(const ExperimentConfig& c, const fs::path& dir, bool resume = false,
                int stop_after = -1) {
  return testing::train_run(c, "tiny.yaml", dir, resume, stop_after);
}

std::vector<double> column(const fs::path& dir, const std::string& name) {
  return read_column((dir / "run.h5").string(), name);
}

TEST(Sac, TinyTrainingRunOnValve1) {
  const ExperimentConfig c = tiny_sac(4);
  const fs::path dir = fs::temp_directory_path() / "valverl_test_sac_tiny";
  const TrainResult r = run(c, dir);
  ASSERT_FALSE(r.diverged) << r.message;
  EXPECT_EQ(r.episodes, 4);
  const auto loss = column(dir, "tables/train/critic_loss");
  ASSERT_EQ(loss.size(), 4u);
  EXPECT_TRUE(std::isnan(loss[0]));
  EXPECT_TRUE(std::isfinite(loss[3]));
  auto env = make_experiment_env(c, "tiny.yaml", c.eval.schedule);
  EXPECT_DOUBLE_EQ(evaluate(*env, load_policy(dir.string()), c.eval.episodes, c.eval.seed).mse,
                   column(dir, "tables/eval/mse").back());
}

TEST(Sac, DamagedFilesNameThemselves) {
  const fs::path bad = fs::temp_directory_path() / "valverl_test_sac_damaged.bin";
  {
    std::ofstream o(bad, std::ios::trunc);
    o << "not a checkpoint";
  }
  auto a = make(small(), 1);
  for (bool policy : {false, true}) {
    try {
      policy ? a->load_policy(bad.string()) : a->load_checkpoint(bad.string());
      FAIL() << "no error";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("damaged"), std::string::npos) << e.what();
    }
  }
}

// SAC as PAG's base learner (agents/guided.h): one registration line, then the guided agent
// trains through the trainer.
TEST(Sac, IsABaseLearnerForPag) {
  const std::string yaml =
      "name: tiny_pag_sac\nseed: 3\nepisodes: 2\ncheckpoint_every: 2\n"
      "env: {valve: valve1, episode_steps: 50}\n"
      "agent: {type: pag, base: sac, hidden: [16, 16], batch_size: 32, learning_starts: 60, "
      "buffer_size: 5000}\nguide: {type: pi}\neval: {every: 2, episodes: 1, seed: 7}\n";
  const ExperimentConfig c = load_experiment(parse_yaml(yaml, "tiny.yaml"), "tiny.yaml");
  const fs::path dir = fs::temp_directory_path() / "valverl_test_pag_sac";
  const TrainResult r = run(c, dir);
  ASSERT_FALSE(r.diverged) << r.message;
  EXPECT_EQ(r.episodes, 2);
  EXPECT_TRUE(std::isfinite(column(dir, "tables/train/critic_loss").back()));
  EXPECT_NE(load_agent(dir.string())->describe().find("sac("), std::string::npos);
}

TEST(Sac, ResumedRunEqualsUninterruptedRun) {
  const ExperimentConfig c = tiny_sac(6);
  const fs::path full = fs::temp_directory_path() / "valverl_test_sac_full";
  const fs::path part = fs::temp_directory_path() / "valverl_test_sac_part";
  run(c, full);
  EXPECT_EQ(run(c, part, false, 3).episodes, 3);  // interrupted after 3 episodes
  EXPECT_EQ(run(c, part, true).episodes, 6);
  for (const char* col : {"tables/train/cost", "tables/train/critic_loss",
                          "tables/train/actor_loss", "tables/train/q_mean", "tables/eval/mse"}) {
    SCOPED_TRACE(col);
    expect_same(column(full, col), column(part, col));
  }
}

}  // namespace
}  // namespace valverl
