// The guided map and agent (agents/guided.h): beta follows its ramp at every env step, the
// trust region reopens from its floor, and the acting state (one versioned record) survives
// checkpoints, policies and resumed runs, with plain errors for damaged or foreign files.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <vector>

#include "agents/guided.h"
#include "agents/guides/pi_guide.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"
#include "tests/common/error_message.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

const Observation kX{0.4, 0.5, 0.45, 0.3};

AgentContext pirl_context(const std::string& agent) {
  AgentContext ctx;
  ctx.config = YAML::Load(agent);
  ctx.guide = YAML::Load("{type: pi, gains: preset}");
  ctx.file = "exp.yaml";
  ctx.spec = valve_spec(load_valve("valve1"));
  ctx.seed = 2;
  return ctx;
}

// The control's offset from the guide at one state.
double offset(Agent& agent, const AgentContext& ctx) {
  const auto guide = make_guide({ctx.guide, ctx.file, "guide", ctx.spec});
  return agent.act(kX, false)[0] - guide->control(kX);
}

std::string message_of(const std::function<void()>& f) {
  return testing::error_message(f, "no ConfigError");
}

// Only the ramp's boundaries recompute beta; the value at every step is the schedule's, also
// after a jump back (a loaded checkpoint) and after a restored policy beta.
TEST(GuidedMap, BetaIsTheSchedulesAtEveryEnvStep) {
  const ValveParams valve = load_valve("valve1");
  auto guide =
      std::make_shared<PiGuide>(PiGains{valve.paper.r0, valve.paper.r1}, valve.control_range());
  BetaSchedule ramp;
  ramp.initial = 1.0;
  ramp.decay = 0.7;
  ramp.every_steps = 7;
  ramp.min = 0.05;
  GuidedMap map(guide, 0.5, ramp, valve.control_range(), 4);
  EXPECT_EQ(map.beta(), ramp.at(0));
  for (int64_t n = 0; n <= 120; ++n) {
    map.on_env_step(n);
    ASSERT_EQ(map.beta(), ramp.at(n)) << n;
  }
  EXPECT_EQ(map.beta(), ramp.min);  // the ramp ran into its floor
  map.on_env_step(10);
  EXPECT_EQ(map.beta(), ramp.at(10));
  map.restore_beta(0.42);
  EXPECT_EQ(map.beta(), 0.42);
  map.on_env_step(10);  // the same ramp step as before the restore: recomputed all the same
  EXPECT_EQ(map.beta(), ramp.at(10));
}

// The region that closed in issue 12's ablation reopens: after bad evaluations it stays at its
// floor (the actor still acts, a little, so the next evaluation is evidence), and good ones
// widen it to the whole S(U). Fails if the region closes for good.
TEST(TrustRegion, ReopensFromItsFloorMultiplicatively) {
  const std::string net = "{type: pirl, hidden: [16, 16], zero_init_output: false";
  const AgentContext whole = pirl_context(net + "}");
  const AgentContext trust = pirl_context(
      net + ", trust_region: {growth: 2, shrink: 0.25, floor: 0.05, initial: 0.1, ratio: 1}}");
  auto full = make_agent(whole);
  auto agent = make_agent(trust);
  const double s = offset(*full, whole);  // the whole S(U) open; same seed: the same actor
  ASSERT_NE(s, 0.0);
  EXPECT_NEAR(offset(*agent, trust), 0.1 * s, 1e-9);
  agent->on_evaluation({0, 0, 1.0, 1.0});  // equal to the guide's: holds
  EXPECT_NEAR(offset(*agent, trust), 0.1 * s, 1e-9);
  for (int k = 0; k < 5; ++k) agent->on_evaluation({5 * k, 500 * k, 3.0, 1.0});
  EXPECT_NEAR(offset(*agent, trust), 0.05 * s, 1e-9);  // at the floor, not closed
  const double expected[] = {0.1, 0.2, 0.4, 0.8, 1.0, 1.0};
  for (double open : expected) {
    agent->on_evaluation({30, 3000, 0.9, 1.0});
    EXPECT_NEAR(offset(*agent, trust), open * s, 1e-9);
  }
}

TEST(TrustRegion, AdditiveRuleReopensFromAFloorToo) {
  const AgentContext ctx = pirl_context(
      "{type: pirl, hidden: [16, 16], zero_init_output: false, "
      "trust_region: {step: 0.25, initial: 0.25, floor: 0.05}}");
  auto agent = make_agent(ctx);
  const double quarter = offset(*agent, ctx);
  agent->on_evaluation({5, 500, 2.0, 1.0});
  agent->on_evaluation({10, 1000, 2.0, 1.0});
  EXPECT_NEAR(offset(*agent, ctx), 0.2 * quarter, 1e-9);  // 0.05 of S(U), not 0
  agent->on_evaluation({15, 1500, 0.5, 1.0});
  EXPECT_NEAR(offset(*agent, ctx), 1.2 * quarter, 1e-9);  // 0.30
}

TEST(TrustRegion, ConfigErrorsNameTheKey) {
  for (const char* bad : {"{step: 0.2, growth: 2}", "{growth: 2, initial: 0}",
                          "{growth: 2, shrink: 1}", "{step: 0.2, initial: 0.1, floor: 0.2}"}) {
    SCOPED_TRACE(bad);
    const std::string m = message_of(
        [&] { make_agent(pirl_context(std::string("{type: pirl, trust_region: ") + bad + "}")); });
    EXPECT_NE(m.find("trust_region"), std::string::npos) << m;
    EXPECT_NE(m.find("exp.yaml"), std::string::npos) << m;
  }
}

// One record at the end of the checkpoint and as the policy's companion file.
TEST(GuidedActingState, SurvivesCheckpointAndPolicyAndNamesDamagedFiles) {
  const AgentContext ctx = pirl_context(
      "{type: pirl, hidden: [16, 16], zero_init_output: false, "
      "trust_region: {growth: 2, initial: 0.1, floor: 0.05}}");
  auto agent = make_agent(ctx);
  agent->on_evaluation({5, 500, 0.5, 1.0});  // open 0.2
  const fs::path dir = fs::temp_directory_path() / "valverl_guided_state";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string ckpt = (dir / "c.bin").string(), pol = (dir / "p.pt").string();
  agent->save_checkpoint(ckpt);
  agent->save_policy(pol);
  ASSERT_TRUE(fs::exists(pol + ".guided"));
  auto a = make_agent(ctx), b = make_agent(ctx);
  a->load_checkpoint(ckpt);
  b->load_policy(pol);
  EXPECT_EQ(a->act(kX, false)[0], agent->act(kX, false)[0]);
  EXPECT_EQ(b->act(kX, false)[0], agent->act(kX, false)[0]);
  // The open fraction itself came back: one more good evaluation doubles it in both.
  agent->on_evaluation({10, 1000, 0.5, 1.0});
  a->on_evaluation({10, 1000, 0.5, 1.0});
  EXPECT_EQ(a->act(kX, false)[0], agent->act(kX, false)[0]);

  // Another version of the record: named, with both versions.
  {
    std::fstream f(pol + ".guided", std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(2 * sizeof(double));
    const uint32_t v = 99;
    f.write(reinterpret_cast<const char*>(&v), sizeof v);
  }
  std::string m = message_of([&] { make_agent(ctx)->load_policy(pol); });
  EXPECT_NE(m.find(pol + ".guided"), std::string::npos) << m;
  EXPECT_NE(m.find("version 99"), std::string::npos) << m;
  // A companion file that is not a record.
  {
    std::ofstream f(pol + ".guided", std::ios::binary | std::ios::trunc);
    f << "beta: 0.3";
  }
  m = message_of([&] { make_agent(ctx)->load_policy(pol); });
  EXPECT_NE(m.find(pol + ".guided"), std::string::npos) << m;
  // A checkpoint from before the record (the base learner's part alone): a trust region's
  // state cannot be guessed, so it is an error naming the file.
  fs::resize_file(ckpt, fs::file_size(ckpt) - 28);
  m = message_of([&] { make_agent(ctx)->load_checkpoint(ckpt); });
  EXPECT_NE(m.find(ckpt), std::string::npos) << m;
  EXPECT_NE(m.find("retrain"), std::string::npos) << m;
  // Without a trust region the same file loads (a scheduled beta follows the env steps).
  EXPECT_NO_THROW(
      make_agent(pirl_context("{type: pirl, hidden: [16, 16]}"))->load_checkpoint(ckpt));
  fs::remove_all(dir);
}

// Policies saved before the record (e.g. the learners_300 study) have `POLICY.guided.yaml`.
TEST(GuidedActingState, PoliciesFromBeforeTheRecordStillLoad) {
  const AgentContext ctx = pirl_context(
      "{type: pag, base: td3, hidden: [16, 16], beta: {initial: 1, decay: 0.5, every_steps: 10}}");
  auto agent = make_agent(ctx);
  const fs::path dir = fs::temp_directory_path() / "valverl_guided_legacy";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string pol = (dir / "policy.pt").string();
  agent->save_policy(pol);
  fs::remove(pol + ".guided");
  {
    std::ofstream f(pol + ".guided.yaml");
    f << "# the guided map's acting state for policy.pt\nbeta: 0.25\n";
  }
  auto old = make_agent(ctx);
  old->load_policy(pol);
  EXPECT_NE(old->describe().find("beta=0.25"), std::string::npos) << old->describe();
  fs::remove(pol + ".guided.yaml");
  const std::string m = message_of([&] { make_agent(ctx)->load_policy(pol); });
  EXPECT_NE(m.find(pol + ".guided"), std::string::npos) << m;
  fs::remove_all(dir);
}

// Resumed runs equal uninterrupted ones: PI-RL with the reopening trust region (its state
// comes from the evaluations, so only the record can restore it), PAG over SAC (the record
// after a LibTorch archive), and PI-RL on both channels of a two-input plant.
TEST(GuidedActingState, ResumedRunsEqualUninterruptedRuns) {
  struct Case {
    std::string agent, env, guide;
  };
  const std::string valve = "{valve: valve1, episode_steps: 30}";
  const std::vector<Case> cases = {
      {"{type: pirl, hidden: [16, 16], batch_size: 16, learning_starts: 40, buffer_size: 2000, "
       "zero_init_output: false, trust_region: {growth: 2, initial: 0.1, floor: 0.05}}",
       valve, "{type: pi}"},
      {"{type: pag, base: sac, hidden: [16, 16], batch_size: 16, learning_starts: 40, "
       "buffer_size: 2000, beta: {initial: 1, decay: 0.5, every_steps: 60}}",
       valve, "{type: pi}"},
      {"{type: pirl, hidden: [16, 16], batch_size: 16, learning_starts: 40, buffer_size: 2000, "
       "zero_init_output: false}",
       "{type: arx, preset: none, a: [0.8], b: [[0.05, 0.08], [0.03, 0.0]], c: 0.0, "
       "control_min: 0.0, control_max: 1.0, input_min: [0.0], input_max: [1.0], "
       "episode_steps: 30}",
       "{type: pi, gains: design, hold: [0.5]}"}};
  for (const Case& k : cases) {
    SCOPED_TRACE(k.agent + " on " + k.env);
    const std::string yaml =
        "name: resume\nseed: 3\nepisodes: 6\ncheckpoint_every: 1\nenv: " + k.env +
        "\nagent: " + k.agent + "\nguide: " + k.guide +
        "\neval: {every: 1, episodes: 1, seed: 7}\n";
    const ExperimentConfig c = load_experiment(parse_yaml(yaml, "resume.yaml"), "resume.yaml");
    const fs::path full = fs::temp_directory_path() / "valverl_guided_full";
    const fs::path part = fs::temp_directory_path() / "valverl_guided_part";
    auto run = [&](const fs::path& dir, bool resume, int stop_after) {
      return testing::train_run(c, "resume.yaml", dir, resume, stop_after);
    };
    ASSERT_FALSE(run(full, false, -1).diverged);
    EXPECT_EQ(run(part, false, 3).episodes, 3);
    EXPECT_EQ(run(part, true, -1).episodes, 6);
    for (const char* col : {"tables/train/cost", "tables/eval/mse"}) {
      SCOPED_TRACE(col);
      const auto a = read_column((full / "run.h5").string(), col);
      const auto b = read_column((part / "run.h5").string(), col);
      EXPECT_EQ(a, b);
    }
    fs::remove_all(full);
    fs::remove_all(part);
  }
}

}  // namespace
}  // namespace valverl
