// Batched seeds (`valverl train --seeds --batched`, core/lockstep.h): every agent whose
// networks batch trains each seed in lockstep exactly as alone, bit for bit; every other
// agent is refused with a ConfigError that says why.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>

#include "core/lockstep.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "envs/valve_env.h"
#include "tests/common/run_cli.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

std::string tiny_yaml(const std::string& agent, const std::string& extra) {
  return testing::tiny_yaml(agent, /*episodes=*/6, /*seed=*/0, extra);
}

ExperimentConfig with_seed(const std::string& yaml, uint64_t seed) {
  YAML::Node root = parse_yaml(yaml, "tiny.yaml");
  root["seed"] = seed;
  return load_experiment(root, "tiny.yaml");
}

TrainOptions options(const fs::path& dir) {
  TrainOptions o;
  o.out_dir = dir.string();
  o.progress = 0;
  return o;
}

std::vector<double> column(const fs::path& dir, const std::string& ds) {
  return read_column((dir / "run.h5").string(), ds);
}

// Whether building the experiment's agent built networks that batch.
bool batches(const std::string& yaml) {
  const int before = lockstep::batched_marks();
  with_seed(yaml, 0);
  return lockstep::batched_marks() > before;
}

TEST(Lockstep, CallsOfAllRunsRunInOnePassRoundByRound) {
  std::vector<std::string> trace;
  auto body = [&](const std::string& name, int calls) {
    return [&trace, name, calls] {
      for (int k = 0; k < calls; ++k) {
        trace.push_back(name + " works");
        lockstep::kernel([&] { trace.push_back(name + " call " + std::to_string(k)); });
      }
      if (name == "b") throw std::runtime_error("b fails");
    };
  };
  const auto errors = lockstep::run({body("a", 2), body("b", 1), body("c", 2)});
  const std::vector<std::string> expected = {"a works",  "b works",  "c works", "a call 0",
                                             "b call 0", "c call 0", "a works", "c works",
                                             "a call 1", "c call 1"};
  EXPECT_EQ(trace, expected);
  ASSERT_EQ(errors.size(), 3u);
  EXPECT_FALSE(errors[0]);
  EXPECT_TRUE(errors[1]);  // b's exception ends b only
  EXPECT_FALSE(errors[2]);
  EXPECT_FALSE(lockstep::active());
  bool ran = false;
  lockstep::kernel([&] { ran = true; });  // outside run(): at once
  EXPECT_TRUE(ran);
}

TEST(BatchedSeeds, EachSeedEqualsItsSingleRunBitForBit) {
  int batched_agents = 0;
  for (const auto& agent : AgentRegistry::instance().names())
    for (const std::string extra : {"", ", kernels: blas"}) {
      if (!extra.empty() && agent != "td3" && agent != "pirl") continue;
      const std::string yaml = tiny_yaml(agent, extra);
      if (!batches(yaml)) continue;
      ++batched_agents;
      const fs::path root = testing::scratch_dir("batched", agent + (extra.empty() ? "" : "_blas"));
      const std::vector<uint64_t> seeds = {0, 1, 2};
      std::vector<ExperimentConfig> configs;
      for (uint64_t s : seeds) {
        configs.push_back(with_seed(yaml, s));
        train(configs.back(), "tiny.yaml", options(root / ("single_" + std::to_string(s))));
      }
      std::vector<std::function<void()>> bodies;
      for (std::size_t k = 0; k < seeds.size(); ++k)
        bodies.push_back([&, k] {
          train(configs[k], "tiny.yaml", options(root / ("batched_" + std::to_string(seeds[k]))));
        });
      for (const auto& e : lockstep::run(std::move(bodies))) EXPECT_FALSE(e) << agent;
      for (uint64_t s : seeds) {
        const fs::path a = root / ("single_" + std::to_string(s)),
                       b = root / ("batched_" + std::to_string(s));
        for (const char* ds : {"tables/train/cost", "tables/train/critic_loss",
                               "tables/train/actor_loss", "tables/eval/mse"}) {
          const auto x = column(a, ds), y = column(b, ds);
          ASSERT_EQ(x.size(), y.size()) << agent << extra << " seed " << s << " " << ds;
          for (std::size_t i = 0; i < x.size(); ++i) {
            if (std::isnan(x[i]) && std::isnan(y[i])) continue;  // no actor step yet
            EXPECT_EQ(x[i], y[i]) << agent << extra << " seed " << s << " " << ds << "[" << i
                                  << "]";
          }
        }
      }
      // The seeds' runs differ from each other (the test would pass on copies otherwise).
      EXPECT_NE(column(root / "batched_0", "tables/train/cost").back(),
                column(root / "batched_1", "tables/train/cost").back());
    }
  EXPECT_GE(batched_agents, 3);  // td3 and pirl, on both kernels, at least
}

// Stopped after 3 of 6 episodes and resumed, in lockstep both times: the uninterrupted runs.
TEST(BatchedSeeds, ResumedBatchEqualsUninterruptedBatch) {
  const std::string yaml = tiny_yaml("pirl", "");
  const fs::path root = testing::scratch_dir("batched", "resume");
  const std::vector<uint64_t> seeds = {0, 1};
  auto batch = [&](const std::string& name, bool resume, int stop_after) {
    std::vector<std::function<void()>> bodies;
    for (uint64_t s : seeds)
      bodies.push_back([&, s] {
        TrainOptions o = options(root / (name + std::to_string(s)));
        o.resume = resume;
        o.stop_after = stop_after;
        train(with_seed(yaml, s), "tiny.yaml", o);
      });
    for (const auto& e : lockstep::run(std::move(bodies))) EXPECT_FALSE(e);
  };
  batch("full_", false, -1);
  batch("cut_", false, 3);
  EXPECT_EQ(column(root / "cut_0", "tables/train/cost").size(), 3u);
  batch("cut_", true, -1);
  for (uint64_t s : seeds)
    for (const char* ds : {"tables/train/cost", "tables/eval/mse"})
      EXPECT_EQ(column(root / ("full_" + std::to_string(s)), ds),
                column(root / ("cut_" + std::to_string(s)), ds))
          << "seed " << s << " " << ds;
}

TEST(BatchedSeeds, CliWritesOneRunDirectoryPerSeedAndRefusesAgentsThatDoNotBatch) {
  const fs::path d = testing::scratch_dir("batched", "cli");
  const auto td3 = testing::write_file(d / "td3.yaml", tiny_yaml("td3", ""));
  auto r = testing::run_valverl("train " + td3 + " --seeds 4,5 --batched --episodes 2 --out " +
                                (d / "runs").string());
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_NE(r.text.find("seed-steps/s"), std::string::npos) << r.text;
  for (const char* s : {"seed_4", "seed_5"})
    EXPECT_TRUE(fs::exists(d / "runs" / s / "policy.pt")) << r.text;
  // {seed} in --out names each seed's directory (the sweep's layout).
  r = testing::run_valverl("train " + td3 + " --seeds 6 --batched --episodes 1 --out " +
                           (d / "named__seed{seed}").string());
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(fs::exists(d / "named__seed6" / "run.h5"));
  // Every registered agent whose networks do not batch is refused, naming the key.
  for (const auto& agent : AgentRegistry::instance().names()) {
    const std::string yaml = tiny_yaml(agent, "");
    if (batches(yaml)) continue;
    const auto f = testing::write_file(d / (agent + ".yaml"), yaml);
    r = testing::run_valverl("train " + f + " --seeds 0-1 --batched --out " + (d / agent).string());
    EXPECT_NE(r.code, 0) << agent;
    EXPECT_NE(r.text.find("--batched: agent '" + agent + "'"), std::string::npos) << r.text;
    EXPECT_FALSE(fs::exists(d / agent / "seed_0" / "run.h5")) << agent;
  }
  r = testing::run_valverl("train " + td3 + " --batched --out " + (d / "x").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.text.find("--batched: needs --seeds"), std::string::npos) << r.text;
}

}  // namespace
}  // namespace valverl
