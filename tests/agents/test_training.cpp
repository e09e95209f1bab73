// The trainer end to end on the simulated valve: tiny-budget runs of every agent, same seed
// -> same curve, resume == uninterrupted, divergence handling, bad configs, load_policy.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "core/run_log.h"
#include "core/trainer.h"
#include "envs/valve_env.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

std::string tiny_yaml(const std::string& agent, int episodes = 4) {
  return testing::tiny_yaml(agent, episodes, /*seed=*/3);
}

ExperimentConfig tiny(const std::string& agent, int episodes = 4) {
  return load_experiment(parse_yaml(tiny_yaml(agent, episodes), "tiny.yaml"), "tiny.yaml");
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("valverl_test_" + name);
  fs::remove_all(d);
  return d;
}

TrainResult run(const ExperimentConfig& c, const fs::path& dir, bool resume = false,
                int stop_after = -1) {
  TrainOptions o;
  o.out_dir = dir.string();
  o.resume = resume;
  o.progress = 0;
  o.stop_after = stop_after;
  return train(c, "tiny.yaml", o);
}

std::vector<double> column(const fs::path& dir, const std::string& ds) {
  return read_column((dir / "run.h5").string(), ds);
}

TEST(Trainer, TinyRunOfEveryAgent) {
  for (const auto& agent : AgentRegistry::instance().names()) {
    const fs::path dir = fresh_dir("every_" + agent);
    const TrainResult r = run(tiny(agent), dir);
    EXPECT_FALSE(r.diverged) << agent << ": " << r.message;
    EXPECT_EQ(r.episodes, 4);
    EXPECT_EQ(r.env_steps, 200);
    EXPECT_EQ(column(dir, "tables/train/cost").size(), 4u) << agent;
    EXPECT_EQ(column(dir, "tables/eval/mse").size(), 3u) << agent;  // episodes 0, 2, 4
    EXPECT_TRUE(fs::exists(dir / "policy.pt"));
    EXPECT_TRUE(fs::exists(dir / "config.yaml"));
    // Written in a staging directory and moved in, side files and all (core/trainer.cpp).
    EXPECT_FALSE(fs::exists(dir / ".policy.tmp")) << agent;
    if (agent == "pirl" || agent == "pag") EXPECT_TRUE(fs::exists(dir / "policy.pt.guided"));
    // The trained policy loads and scores what the trainer's last evaluation logged.
    const PolicyFn policy = load_policy(dir.string());
    const ExperimentConfig c = tiny(agent);
    auto env = make_experiment_env(c, "tiny.yaml");
    const EvalResult e = evaluate(*env, policy, c.eval.episodes, c.eval.seed);
    EXPECT_DOUBLE_EQ(e.mse, column(dir, "tables/eval/mse").back()) << agent;
  }
}

TEST(Trainer, LearningAgentsLogLossesAfterLearningStarts) {
  const fs::path dir = fresh_dir("losses");
  run(tiny("td3"), dir);
  const auto loss = column(dir, "tables/train/critic_loss");
  EXPECT_TRUE(std::isnan(loss[0]));  // 50 steps < learning_starts
  EXPECT_TRUE(std::isfinite(loss[3]));
  EXPECT_TRUE(std::isfinite(column(dir, "tables/train/q_mean")[3]));
}

TEST(Trainer, SameSeedSameLearningCurve) {
  const fs::path a = fresh_dir("seed_a"), b = fresh_dir("seed_b"), c = fresh_dir("seed_c");
  run(tiny("pirl"), a);
  run(tiny("pirl"), b);
  ExperimentConfig other = tiny("pirl");
  other.seed = 4;
  run(other, c);
  for (const char* col : {"tables/train/cost", "tables/train/critic_loss", "tables/eval/mse"}) {
    const auto x = column(a, col), y = column(b, col);
    ASSERT_EQ(x.size(), y.size());
    for (std::size_t i = 0; i < x.size(); ++i)
      if (!(std::isnan(x[i]) && std::isnan(y[i]))) {
        EXPECT_EQ(x[i], y[i]) << col << " row " << i;
      }
  }
  EXPECT_NE(column(a, "tables/train/cost"), column(c, "tables/train/cost"));
}

TEST(Trainer, ResumedRunEqualsUninterruptedRun) {
  const fs::path full = fresh_dir("resume_full"), part = fresh_dir("resume_part");
  const ExperimentConfig c = tiny("td3", 6);
  run(c, full);
  const TrainResult first = run(c, part, false, 3);  // interrupted after 3 episodes
  EXPECT_EQ(first.episodes, 3);
  EXPECT_FALSE(fs::exists(part / "policy.pt"));
  const TrainResult rest = run(c, part, true);
  EXPECT_EQ(rest.episodes, 6);
  for (const char* col : {"tables/train/episode", "tables/train/cost", "tables/train/critic_loss",
                          "tables/train/actor_loss", "tables/train/q_mean", "tables/eval/mse"}) {
    const auto x = column(full, col), y = column(part, col);
    ASSERT_EQ(x.size(), y.size()) << col;
    for (std::size_t i = 0; i < x.size(); ++i)
      if (!(std::isnan(x[i]) && std::isnan(y[i]))) {
        EXPECT_EQ(x[i], y[i]) << col << " row " << i;
      }
  }
}

TEST(Trainer, DivergenceStopsWithAClearMessageAndKeepsTheLog) {
  const fs::path dir = fresh_dir("diverge");
  auto root = parse_yaml(tiny_yaml("td3", 6), "tiny.yaml");
  root["agent"]["max_loss"] = 1e-12;  // any real loss "explodes"
  const TrainResult r = run(load_experiment(root, "tiny.yaml"), dir);
  EXPECT_TRUE(r.diverged);
  EXPECT_NE(r.message.find("diverged"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("max_loss"), std::string::npos) << r.message;
  // Learning starts at step 100, the last step of episode 2: only episode 1 completed.
  EXPECT_EQ(column(dir, "tables/train/cost").size(), 1u);
  EXPECT_FALSE(fs::exists(dir / "policy.pt"));
}

void expect_config_error(const std::string& yaml, const std::string& needle) {
  try {
    load_experiment(parse_yaml(yaml, "bad.yaml"), "bad.yaml");
    FAIL() << "no error for:\n" << yaml;
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Trainer, BadConfigsGiveClearErrors) {
  const std::string env = "env: {valve: valve1}\n";
  std::string registered;
  for (const auto& n : AgentRegistry::instance().names())
    registered += (registered.empty() ? "" : ", ") + n;
  expect_config_error(env + "agent: {type: nope}\n",
                      "unknown agent 'nope' (registered: " + registered + ")");
  expect_config_error(env + "agent: {type: pirl}\nguide: {type: lqr}\n", "unknown guide 'lqr'");
  expect_config_error(env + "agent: {type: td3, gamma: abc}\n", "agent.gamma");
  expect_config_error(env + "agent: {type: td3, gamma: abc}\n", "not a number");
  expect_config_error(env + "agent: {type: td3, gama: 0.9}\n", "gama");
  expect_config_error(env + "agent: {type: td3, batch_size: 0}\n", "out of range");
  expect_config_error(env + "agent: {type: td3, gamma: 1.0}\n", "must be < 1");
  expect_config_error(env + "agent: {gamma: 0.9}\n", "agent.type' is missing");
  expect_config_error(env, "agent");
  expect_config_error(env + "agent: {type: pirl, eta: 2}\n", "agent.eta");
  expect_config_error("env: {valve: valve1, initial: continue}\nagent: {type: td3}\n", "continue");
  expect_config_error(env + "agent: {type: td3}\nepisodes: many\n", "episodes");
  // Schedules are checked through their registry, against the env's reference range.
  expect_config_error("env: {valve: valve1, schedule: 'steps:1s,low=0.2'}\nagent: {type: td3}\n",
                      "bad.yaml: key 'env.schedule.low': unknown key");
  expect_config_error(
      env + "agent: {type: td3}\neval: {schedule: 'sine:4s,high=0.95'}\n",
      "bad.yaml: key 'eval.schedule.high': value 0.95 is above the reference range [0.1, 0.9]");
  expect_config_error(env + "agent: {type: td3}\neval: {schedule: hold}\n",
                      "bad.yaml: key 'eval.schedule': unknown schedule 'hold' (registered: ");
}

// Every experiment shipped in experiments/ loads; the paper's valve configs say their valve
// and the paper's discount.
TEST(Trainer, ShippedConfigsLoad) {
  int loaded = 0;
  for (const auto& entry :
       fs::directory_iterator(std::string(VALVERL_SOURCE_DIR) + "/experiments")) {
    if (entry.path().extension() != ".yaml") continue;
    const std::string file = entry.path().string(), stem = entry.path().stem().string();
    SCOPED_TRACE(file);
    const ExperimentConfig c = load_experiment(load_yaml_file(file), file);
    ++loaded;
    const auto at = stem.rfind("_valve");
    const std::string type = c.env["type"] ? c.env["type"].as<std::string>() : "valve";
    if (at != std::string::npos && type == "valve") {
      EXPECT_EQ(read_valve_env_config(c.env, file).valve, stem.substr(at + 1));
    }
    if (c.agent["gamma"]) {
      EXPECT_EQ(c.agent["gamma"].as<double>(), 0.99);
    }
  }
  EXPECT_GE(loaded, 16);
}

}  // namespace
}  // namespace valverl

namespace valverl {
namespace {

TEST(Guides, ScheduledPiIsRegisteredAndDrivesPiRl) {
  const fs::path dir = fresh_dir("scheduled");
  auto root = parse_yaml(tiny_yaml("pirl", 2), "tiny.yaml");
  root["guide"] =
      parse_yaml("{type: scheduled_pi, angles: [0.0, 1.0], scales: [1.0, 1.0]}", "tiny.yaml");
  const TrainResult r = run(load_experiment(root, "tiny.yaml"), dir);
  EXPECT_EQ(r.episodes, 2);
  // With unit scales it is the PI: PI-RL at zero perturbation scores the PI's MSE.
  auto root_pi = parse_yaml(tiny_yaml("pirl", 2), "tiny.yaml");
  const fs::path dir_pi = fresh_dir("scheduled_pi_ref");
  run(load_experiment(root_pi, "tiny.yaml"), dir_pi);
  EXPECT_EQ(column(dir, "tables/eval/mse")[0], column(dir_pi, "tables/eval/mse")[0]);
  root["guide"]["scales"] = parse_yaml("[1.0]", "tiny.yaml");
  expect_config_error(yaml_to_string(root), "one value per angle breakpoint");
}

}  // namespace
}  // namespace valverl

#include <nlohmann/json.hpp>

#include "cli/command.h"

namespace valverl {
namespace {

TEST(Curves, AggregatesRunsByAgentAndValve) {
  const fs::path dir = fresh_dir("curves");
  for (uint64_t seed : {0, 1}) {
    ExperimentConfig c = tiny("pirl");
    c.seed = seed;
    run(c, dir / ("pirl_" + std::to_string(seed)));
  }
  run(tiny("guide"), dir / "guide");
  std::vector<std::string> args = {"curves", dir.string(), "--json", "--smooth", "1"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  ::testing::internal::CaptureStdout();
  const int code = commands().at("curves").run(static_cast<int>(argv.size()), argv.data());
  const auto j = nlohmann::json::parse(::testing::internal::GetCapturedStdout());
  EXPECT_EQ(code, 0);
  ASSERT_EQ(j.size(), 2u);  // (valve1, guide), (valve1, pirl)
  const auto& pirl = j[1];
  EXPECT_EQ(pirl["agent"], "pirl");
  EXPECT_EQ(pirl["seeds"], 2);
  EXPECT_EQ(pirl["train_cost"]["mean"].size(), 4u);
  // The per-episode mean is the mean of the two seeds' costs.
  const auto a = column(dir / "pirl_0", "tables/train/cost"),
             b = column(dir / "pirl_1", "tables/train/cost");
  EXPECT_NEAR(pirl["train_cost"]["mean"][2].get<double>(), 0.5 * (a[2] + b[2]), 1e-12);
  EXPECT_LE(pirl["train_cost"]["lo"][2].get<double>(), pirl["train_cost"]["mean"][2].get<double>());
  // The default target is the guide's MSE, which PI-RL matches (not beats) at episode 0.
  EXPECT_DOUBLE_EQ(pirl["target_mse"].get<double>(),
                   column(dir / "guide", "tables/eval/mse").back());
}

// The safety ratio's denominator is the guide on the run's own references, exactly: PI-RL
// (zero-initialised output) at episode 0 *is* the guide, so the ratio is 1 to the bit; the
// guide run's training costs are the guide's training costs, episode by episode.
TEST(Curves, SafetyRatioAndCumulativeCostAgainstTheGuideOnTheSameReferences) {
  const fs::path dir = fresh_dir("safety");
  ExperimentConfig pirl = tiny("pirl", 6);
  run(pirl, dir / "pirl");
  ExperimentConfig guide = tiny("guide", 6);
  run(guide, dir / "guide");
  EXPECT_EQ(guide_evaluation(pirl, "tiny.yaml").mse, column(dir / "pirl", "tables/eval/mse")[0]);
  EXPECT_EQ(guide_evaluation(guide, "tiny.yaml").mse, column(dir / "guide", "tables/eval/mse")[0]);
  EXPECT_EQ(guide_training_costs(guide, "tiny.yaml", 6),
            column(dir / "guide", "tables/train/cost"));
  // Another seed meets other training references.
  ExperimentConfig other = guide;
  other.seed = 4;
  EXPECT_NE(guide_training_costs(other, "tiny.yaml", 6),
            column(dir / "guide", "tables/train/cost"));

  std::vector<std::string> args = {"curves", dir.string(), "--json"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(commands().at("curves").run(static_cast<int>(argv.size()), argv.data()), 0);
  const auto j = nlohmann::json::parse(::testing::internal::GetCapturedStdout());
  ASSERT_EQ(j.size(), 2u);
  const auto& g = j[0]["safety"];
  EXPECT_EQ(g["worst_ratio_max"].get<double>(), 1.0);
  EXPECT_TRUE(g["runs"][0]["train_episodes_above_guide"].empty());
  const auto& p = j[1]["safety"]["runs"][0];
  const auto mse = column(dir / "pirl", "tables/eval/mse");
  const double worst = *std::max_element(mse.begin(), mse.end());
  EXPECT_DOUBLE_EQ(p["worst_ratio"].get<double>(), worst / mse[0]);
  const auto cost = column(dir / "pirl", "tables/train/cost");
  const auto guide_cost = column(dir / "guide", "tables/train/cost");
  std::vector<int> above;
  for (int k = 0; k < 6; ++k)
    if (cost[k] > guide_cost[k]) above.push_back(k + 1);
  EXPECT_EQ(p["train_episodes_above_guide"].get<std::vector<int>>(), above);
  // Cumulative cost: only what the 6 episodes cover is measured.
  const auto& to = j[1]["cumulative_cost"]["to"];
  EXPECT_FALSE(to[0]["measured"].get<bool>());  // episode 50
}

}  // namespace
}  // namespace valverl
