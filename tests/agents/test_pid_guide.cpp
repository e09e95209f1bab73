// The `pid` guide (agents/guides/pid_guide.h), a guide with memory: its derivative filter's
// state is an observation entry the trainer's env appends (core/observation_memory.h). The
// guide matches a PID that keeps the filter itself, its state starts again each episode, and
// its action at a stored next observation (PAG's critic target) is the one it took there.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "agents/guides/guide.h"
#include "agents/guides/pid_guide.h"
#include "core/evaluation.h"
#include "core/observation_memory.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "tests/common/error_message.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

constexpr const char* kEnv = "{type: arx, preset: valve1, episode_steps: 40}";
constexpr const char* kPid = "{type: pid, kd: 0.05, derivative_filter_s: 0.1}";

std::unique_ptr<Env> memory_env(const std::string& guide = kPid) {
  return with_guide_memory(make_env(EnvContext{YAML::Load(kEnv), "pid.yaml", "env"}),
                           YAML::Load(guide), "pid.yaml");
}

std::unique_ptr<Guide> pid_on(const Env& env, const std::string& guide = kPid) {
  return make_guide({YAML::Load(guide), "pid.yaml", "guide", env.spec()});
}

// The same PID written as a controller that keeps its filter's state, on the env's own
// observation (no memory entry): D_t = a D_{t-1} - c (y_t - y_{t-1}), velocity form.
class StatefulPid {
 public:
  explicit StatefulPid(const EnvSpec& s) : spec_(s) {
    const double T = s.period_s, Tf = 0.1, kd = 0.05;
    kp_ = -s.meta("pi.r1", "test");
    ki_t_ = s.meta("pi.r0", "test") + s.meta("pi.r1", "test");
    a_ = Tf / (Tf + T);
    c_ = kd / (Tf + T);
  }
  void reset() { d_ = 0.0; }
  double control(const Observation& x) {
    const double y = x[spec_.index("output", "t")], yp = x[spec_.index("previous_output", "t")];
    const double d = a_ * d_ - c_ * (y - yp);
    const double u = x[spec_.index("previous_control", "t")] - kp_ * (y - yp) +
                     ki_t_ * (x[spec_.index("reference", "t")] - y) + d - d_;
    d_ = d;
    return spec_.control.clamp(u);
  }

 private:
  EnvSpec spec_;
  double kp_, ki_t_, a_, c_, d_ = 0.0;
};

struct Transition {
  Observation x, x_next;
  double u;
};

// One episode under the guide: its transitions as a replay buffer stores them.
std::vector<Transition> episode(Env& env, const Guide& guide, std::optional<uint64_t> seed) {
  std::vector<Transition> out;
  Observation x = env.reset(seed);
  for (;;) {
    const double u = guide.control(x);
    const StepResult r = env.step(u);
    out.push_back({x, r.observation, u});
    if (r.truncated || r.terminated) break;
    x = r.observation;
  }
  return out;
}

TEST(PidGuide, TheMemoryIsOneEntryAppendedToTheEnvsObservation) {
  auto env = memory_env();
  auto plain = make_env(EnvContext{YAML::Load(kEnv), "pid.yaml", "env"});
  std::vector<std::string> names = plain->spec().observation_names;
  names.push_back("pid.previous_derivative");
  EXPECT_EQ(env->spec().observation_names, names);
  // Without its memory the guide is refused, naming the entry it needs.
  const std::string m = testing::error_message([&] { pid_on(*plain); });
  EXPECT_NE(m.find("'pid.previous_derivative'"), std::string::npos) << m;
  // Guides without memory leave the env as it is.
  EXPECT_EQ(with_guide_memory(make_env(EnvContext{YAML::Load(kEnv), "pid.yaml", "env"}),
                              YAML::Load("{type: pi}"), "pid.yaml")
                ->spec()
                .observation_names,
            plain->spec().observation_names);
}

// The guide, a function of the augmented observation, is the stateful PID step for step, over
// two episodes of one env: the filter starts again at each reset.
TEST(PidGuide, MatchesAPidThatKeepsItsFilterAndItsStateResetsEachEpisode) {
  auto env = memory_env();
  auto plain = make_env(EnvContext{YAML::Load(kEnv), "pid.yaml", "env"});
  const auto guide = pid_on(*env);
  StatefulPid reference(plain->spec());
  const int d = env->spec().index("pid.previous_derivative", "t");
  for (int e = 0; e < 2; ++e) {
    SCOPED_TRACE("episode " + std::to_string(e));
    const auto seed = e == 0 ? std::optional<uint64_t>(5) : std::nullopt;
    Observation x = env->reset(seed), xp = plain->reset(seed);
    reference.reset();
    EXPECT_EQ(x[d], 0.0);  // the filter's state at reset, whatever the last episode left
    bool moved = false;
    for (int t = 0;; ++t) {
      const double u = guide->control(x);
      ASSERT_NEAR(u, reference.control(xp), 1e-12) << "step " << t;
      const StepResult r = env->step(u), rp = plain->step(u);
      moved = moved || r.observation[d] != 0.0;
      if (r.truncated) break;
      x = r.observation;
      xp = rp.observation;
    }
    EXPECT_TRUE(moved) << "the derivative never acted: the test shows nothing";
  }
  // A second episode from the same seed repeats the first exactly: no state carried over.
  auto again = memory_env();
  const auto first = episode(*again, *guide, 9), second = episode(*again, *guide, 9);
  ASSERT_EQ(first.size(), second.size());
  for (std::size_t t = 0; t < first.size(); ++t) EXPECT_EQ(first[t].u, second[t].u) << t;
}

// PAG's critic target evaluates the guide at stored next observations x' (agents/guided.h),
// in batch: at each x' it gives exactly the control the guide took at the next step, since the
// filter's state is stored in x'.
TEST(PidGuide, TheGuideAtAStoredNextObservationIsTheActionItTookThere) {
  auto env = memory_env();
  const auto guide = pid_on(*env);
  std::vector<Transition> replay = episode(*env, *guide, 4);
  const auto more = episode(*env, *guide, std::nullopt);
  replay.insert(replay.end(), more.begin(), more.end());
  const int n = env->spec().observation_size();
  std::vector<float> rows;
  for (const auto& tr : replay) rows.insert(rows.end(), tr.x_next.begin(), tr.x_next.end());
  std::vector<float> batch(replay.size());
  guide->control_batch(rows.data(), static_cast<int>(replay.size()), n, batch.data());
  int compared = 0;
  for (std::size_t i = 0; i + 1 < replay.size(); ++i) {
    if (replay[i + 1].x != replay[i].x_next) continue;  // the episode's end
    EXPECT_EQ(guide->control(replay[i].x_next), replay[i + 1].u) << i;
    EXPECT_NEAR(batch[i], replay[i + 1].u, 1e-5) << i;
    ++compared;
  }
  EXPECT_EQ(compared, static_cast<int>(replay.size()) - 2);
}

// The shipped experiment trains from YAML through the real trainer (a few episodes), the
// policy observing the memory entry, and its reloaded policy acts as the trained agent did.
TEST(PidGuide, TheShippedPirlOverThePidTrainsFromYaml) {
  const std::string file = std::string(VALVERL_SOURCE_DIR) + "/experiments/pirl_pid_arx.yaml";
  YAML::Node root = load_yaml_file(file);
  root["episodes"] = 4;
  root["checkpoint_every"] = 0;
  root["agent"]["learning_starts"] = 150;
  root["agent"]["batch_size"] = 32;
  root["agent"]["hidden"] = YAML::Load("[16, 16]");
  root["eval"] = YAML::Load("{every: 2, episodes: 2, seed: 9, schedule: random}");
  const ExperimentConfig c = load_experiment(root, file);
  EXPECT_EQ(make_experiment_env(c, file)->spec().observation_names.back(),
            "pid.previous_derivative");
  const fs::path dir = fs::temp_directory_path() / "valverl_pid_arx";
  const TrainResult r = testing::train_run(c, file, dir);
  ASSERT_FALSE(r.diverged) << r.message;
  ASSERT_EQ(r.episodes, 4);
  const PolicyFn policy = load_policy(dir.string());
  auto eval_env = make_experiment_env(c, file, c.eval.schedule);
  EXPECT_EQ(evaluate(*eval_env, policy, c.eval.episodes, c.eval.seed).mse,
            read_column((dir / "run.h5").string(), "tables/eval/mse").back());
  fs::remove_all(dir);
}

}  // namespace
}  // namespace valverl
