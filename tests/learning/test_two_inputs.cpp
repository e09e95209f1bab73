// Learning quality (ctest label "learning"): on the two-input ARX plant of
// experiments/{td3,sac,crossq}_arx_two_inputs.yaml (a throttle with a bypass, the bypass needed
// for the upper references), each learner, read from its YAML and run through the trainer on a
// small budget, beats the experiment's guide, a PI acting on the throttle alone, by a margin.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include "agents/guides/guide.h"
#include "agents/runtime.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

// An experiment and its test-sized budget: TD3 and SAC are below a quarter of the PI's MSE by
// episode 20-30 (seed 0), CrossQ (policy delay 3) by episode 40-60.
struct Budget {
  const char* name;
  int episodes;
};
class TwoInputs : public ::testing::TestWithParam<Budget> {};

TEST_P(TwoInputs, TheLearnerBeatsAPiOnTheFirstInputAlone) {
  use_single_thread();
  const std::string name = GetParam().name;
  const std::string file = std::string(VALVERL_SOURCE_DIR) + "/experiments/" + name + ".yaml";
  YAML::Node root = load_yaml_file(file);
  apply_overrides(root, {"episodes=" + std::to_string(GetParam().episodes), "eval.every=10",
                         "checkpoint_every=0"});
  const ExperimentConfig c = load_experiment(root, file);

  // The bar on the same evaluation episodes (references, starts, sensor noise): the PI on the
  // throttle, the bypass held closed, as the experiment's guide section says.
  auto env = make_experiment_env(c, file, c.eval.schedule);
  ASSERT_EQ(env->spec().action_size(), 2);
  const auto pi = make_guide({experiment_guide(c), file, "guide", env->spec()});
  const double pi_mse = evaluate(
                            *env, [&](const Observation& x) { return pi->control_action(x); },
                            c.eval.episodes, c.eval.seed)
                            .mse;

  const fs::path dir = fs::temp_directory_path() / ("valverl_learn_" + name);
  const auto start = std::chrono::steady_clock::now();
  const TrainResult r = testing::train_run(c, file, dir);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_FALSE(r.diverged) << r.message;
  const auto mse = read_column((dir / "run.h5").string(), "tables/eval/mse");
  std::printf("%s, eval mse per evaluation:", name.c_str());
  for (double m : mse) std::printf(" %.5f", m);
  std::printf("\nthe PI on the throttle alone: %.5f; %d episodes trained in %.1f s\n", pi_mse,
              r.episodes, seconds);
  // The PI's error on the references it cannot reach (above 0.4, half of them) is most of its
  // MSE; a learner that opens the bypass there removes it.
  EXPECT_LT(r.final_eval.mse, 0.25 * pi_mse);
  EXPECT_LT(mse.back(), 0.25 * mse.front());  // it learned, from its untrained start
}

INSTANTIATE_TEST_SUITE_P(Learners, TwoInputs,
                         ::testing::Values(Budget{"td3_arx_two_inputs", 30},
                                           Budget{"sac_arx_two_inputs", 30},
                                           Budget{"crossq_arx_two_inputs", 60}),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace valverl
