// Learning quality (ctest label "learning"): on the two-input ARX plant of
// experiments/{td3,sac,crossq}_arx_two_inputs.yaml (a throttle with a bypass, the bypass needed
// for the upper references), each learner, read from its YAML and run through the trainer on a
// small budget, beats the experiment's guide, a PI acting on the throttle alone, by a margin;
// and PI-RL (pirl_arx_two_inputs.yaml), perturbing both channels, beats the PI it is guided by.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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
  const auto [r, mse] = testing::learning_run(c, file, dir, name);
  ASSERT_FALSE(r.diverged) << r.message;
  std::printf("the PI on the throttle alone: %.5f\n", pi_mse);
  // The PI's error on the references it cannot reach (above 0.4, half of them) is most of its
  // MSE; a learner that opens the bypass there removes it.
  EXPECT_LT(r.final_eval.mse, 0.25 * pi_mse);
  EXPECT_LT(mse.back(), 0.25 * mse.front());  // it learned, from its untrained start
}

// PI-RL on both channels (experiments/pirl_arx_two_inputs.yaml): the guide, a PI on the
// throttle with the bypass held half open, misses the references outside [0.2, 0.6]; the
// guided agent starts as it exactly (its actor's output layer at zero), perturbs both channels
// around its action and, moving the bypass, beats it by a margin (about 0.35 x its MSE by
// episode 20-30, seeds 0 and 1).
TEST(TwoInputsGuided, PiRlPerturbsBothChannelsAndBeatsThePiItIsGuidedBy) {
  use_single_thread();
  const std::string file =
      std::string(VALVERL_SOURCE_DIR) + "/experiments/pirl_arx_two_inputs.yaml";
  YAML::Node root = load_yaml_file(file);
  apply_overrides(root, {"episodes=30", "eval.every=10", "checkpoint_every=0"});
  const ExperimentConfig c = load_experiment(root, file);
  auto env = make_experiment_env(c, file, c.eval.schedule);
  ASSERT_EQ(env->spec().action_size(), 2);
  const auto pi = make_guide({experiment_guide(c), file, "guide", env->spec()});
  ASSERT_EQ(pi->control_action(env->reset(1))[1], 0.5);  // the bypass held half open
  const double pi_mse = evaluate(
                            *env, [&](const Observation& x) { return pi->control_action(x); },
                            c.eval.episodes, c.eval.seed)
                            .mse;

  const fs::path dir = fs::temp_directory_path() / "valverl_learn_pirl_arx_two_inputs";
  const auto [r, mse] = testing::learning_run(c, file, dir, "pirl_arx_two_inputs");
  ASSERT_FALSE(r.diverged) << r.message;
  std::printf("its guide, the PI on the throttle, the bypass at 0.5: %.5f\n", pi_mse);
  EXPECT_DOUBLE_EQ(mse.front(), pi_mse);  // untrained, it acts as its guide on both channels
  EXPECT_LT(r.final_eval.mse, 0.5 * pi_mse);

  // The trained policy moves the bypass off its held value: the references the throttle alone
  // cannot reach are what it gained.
  auto agent = make_experiment_agent(c, file, env->spec());
  agent->load_policy((dir / "policy.pt").string());
  double bypass_moved = 0.0;
  evaluate(
      *env,
      [&](const Observation& x) {
        const Action u = agent->act(x, false);
        bypass_moved = std::max(bypass_moved, std::abs(u[1] - 0.5));
        return u;
      },
      c.eval.episodes, c.eval.seed);
  std::printf("the bypass moved by up to %.3f from 0.5\n", bypass_moved);
  EXPECT_GT(bypass_moved, 0.1);
}

INSTANTIATE_TEST_SUITE_P(Learners, TwoInputs,
                         ::testing::Values(Budget{"td3_arx_two_inputs", 30},
                                           Budget{"sac_arx_two_inputs", 30},
                                           Budget{"crossq_arx_two_inputs", 60}),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace valverl
