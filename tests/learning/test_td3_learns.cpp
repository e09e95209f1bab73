// Learning quality (ctest label "learning"): TD3 and PI-RL, through the real trainer, solve a
// small deterministic linear tracking task within a fixed budget.
//
//   y_{t+1} = 0.7 y_t + 0.3 u_t / 0.8,   u in U = [0, 0.8],   cost |y_{t+1} - ref|
//
// One random reference per 50-step episode, a random start. A constant control scores a
// mean cost of ~0.2; tracking it well needs a state-dependent policy.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/random.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

// An env that is not a valve: its own config, its own spec, no valve anywhere.
struct LinearTrackingConfig {
  std::string type = "linear_tracking";
  int episode_steps = 50;
  double reference_min = 0.2, reference_max = 0.8;
  template <class V>
  void visit(V& v) {
    v("type", type, "env type");
    v("episode_steps", episode_steps, "steps per episode", Range{1, 1e6});
    v("reference_min", reference_min, "lowest reference", Range{0.0, 1.0});
    v("reference_max", reference_max, "highest reference", Range{0.0, 1.0});
  }
};

class LinearTrackingEnv : public Env {
 public:
  explicit LinearTrackingEnv(const LinearTrackingConfig& c) : c_(c) {
    spec_.name = "linear";
    spec_.observation_names = {"reference", "previous_angle", "angle", "previous_control"};
    spec_.set_actions({{"control", {0.0, 0.8}}});
    spec_.max_episode_steps = c.episode_steps;
  }
  Observation reset(std::optional<uint64_t> seed) override {
    if (seed) rng_.reseed(*seed);
    ref_ = rng_.uniform(c_.reference_min, c_.reference_max);
    y_ = y_prev_ = rng_.uniform(0.0, 1.0);
    u_prev_ = 0.0;
    t_ = 0;
    return {ref_, y_prev_, y_, u_prev_};
  }
  const StepResult& step(const Action& a) override {
    const double u = control_range().clamp(a[0]);
    y_prev_ = y_;
    y_ = 0.7 * y_ + 0.3 * u / 0.8;
    u_prev_ = u;
    ++t_;
    StepResult& r = result_;
    r.cost = std::abs(y_ - ref_);
    r.observation = {ref_, y_prev_, y_, u_prev_};
    r.truncated = t_ >= c_.episode_steps;
    r.info.control = u;
    r.info.output = y_;
    r.info.reference = ref_;
    r.info.step = t_;
    return r;
  }
  const EnvSpec& spec() const override { return spec_; }
  YAML::Node resolved_config() const override { return to_yaml(c_); }

 private:
  LinearTrackingConfig c_;
  EnvSpec spec_;
  Rng rng_;
  StepResult result_;
  double ref_ = 0.5, y_ = 0.5, y_prev_ = 0.5, u_prev_ = 0.0;
  int t_ = 0;
};

VALVERL_REGISTER(EnvRegistry, "linear_tracking", [](const EnvContext& ctx) -> std::unique_ptr<Env> {
  return std::make_unique<LinearTrackingEnv>(
      read_config<LinearTrackingConfig>(ctx.config, ctx.file, ctx.key));
});

double constant_policy_mse(const ExperimentConfig& c, double u) {
  auto env = make_experiment_env(c, "learn.yaml");
  return evaluate(
             *env, [u](const Observation&) { return u; }, c.eval.episodes, c.eval.seed)
      .mse;
}

ExperimentConfig task(const std::string& agent_yaml) {
  const std::string yaml =
      "name: linear\nseed: 1\nepisodes: 120\ncheckpoint_every: 0\n"
      "env: {type: linear_tracking, episode_steps: 50, reference_min: 0.2, reference_max: 0.8}\n" +
      agent_yaml + "eval: {every: 20, episodes: 20, seed: 5}\n";
  return load_experiment(parse_yaml(yaml, "learn.yaml"), "learn.yaml");
}

TEST(Learning, Td3SolvesLinearTrackingWithinBudget) {
  const ExperimentConfig c = task("agent: {type: td3, learning_starts: 500}\n");
  const fs::path dir = fs::temp_directory_path() / "valverl_learn_td3";
  const TrainResult r = testing::train_run(c, "learn.yaml", dir);
  ASSERT_FALSE(r.diverged) << r.message;
  const double constant = constant_policy_mse(c, 0.4);
  const auto mse = read_column((dir / "run.h5").string(), "tables/eval/mse");
  std::printf("TD3 eval mse per evaluation:");
  for (double m : mse) std::printf(" %.5f", m);
  std::printf("\nconstant u=0.4 mse %.5f\n", constant);
  EXPECT_LT(r.final_eval.mse, 0.1 * constant);
  EXPECT_LT(r.final_eval.mse, 0.004);
  EXPECT_LT(mse.back(), 0.2 * mse.front());  // it learned, from its untrained start
}

TEST(Learning, PiRlImprovesOnAWeakGuide) {
  // A deliberately sluggish PI (manual gains: integral action 0.05 per step) on the same task:
  // PI-RL must beat it.
  const std::string guide = "guide: {type: pi, gains: manual, r0: 0.3, r1: -0.25}\n";
  const ExperimentConfig c = task("agent: {type: pirl, learning_starts: 500}\n" + guide);
  const fs::path dir = fs::temp_directory_path() / "valverl_learn_pirl";
  const TrainResult r = testing::train_run(c, "learn.yaml", dir);
  ASSERT_FALSE(r.diverged) << r.message;
  const auto mse = read_column((dir / "run.h5").string(), "tables/eval/mse");
  std::printf("PI-RL eval mse per evaluation (first = the guide):");
  for (double m : mse) std::printf(" %.5f", m);
  std::printf("\n");
  EXPECT_LT(mse.back(), 0.7 * mse.front());
}

}  // namespace
}  // namespace valverl
