// Learning quality (ctest label "learning"): TD3 with the paper's settings, read from
// experiments/td3_arx_valve1.yaml and run through the trainer on a small budget, beats the
// paper's PI on the ARX model of valve 1 that PI was designed on (section III-A).
#include <gtest/gtest.h>

#include <filesystem>

#include "agents/guides/guide.h"
#include "agents/runtime.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

TEST(Learning, Td3BeatsThePapersPiOnTheValve1ArxModel) {
  use_single_thread();
  const std::string file = std::string(VALVERL_SOURCE_DIR) + "/experiments/td3_arx_valve1.yaml";
  YAML::Node root = load_yaml_file(file);
  // The paper's agent and task; only the budget is cut (2500 episodes take minutes; the 100 here,
  // ~10 s).
  apply_overrides(root, {"episodes=100", "eval.every=25", "checkpoint_every=0"});
  const ExperimentConfig c = load_experiment(root, file);

  // The bar: the paper's PI (its published gains, which the env publishes) on the same
  // evaluation episodes: same references, same starts, same sensor noise.
  auto env = make_experiment_env(c, file, c.eval.schedule);
  const auto pi = make_guide({YAML::Load("{type: pi, gains: preset}"), file, "guide", env->spec()});
  const double pi_mse =
      evaluate(
          *env, [&](const Observation& x) { return pi->control(x); }, c.eval.episodes, c.eval.seed)
          .mse;

  const fs::path dir = fs::temp_directory_path() / "valverl_learn_td3_arx";
  const auto [r, mse] = testing::learning_run(c, file, dir, "TD3 on arx(valve1)");
  ASSERT_FALSE(r.diverged) << r.message;
  std::printf("the paper's PI: %.5f\n", pi_mse);
  EXPECT_LT(r.final_eval.mse, pi_mse);
  EXPECT_LT(mse.back(), 0.2 * mse.front());  // it learned, from its untrained start
}

}  // namespace
}  // namespace valverl
