// The action's channels: what every registered env declares, what an action of the wrong size
// does, the learners on an env of two channels, a guide on the channel it names, and what is
// refused at the edge (runtime assurance identifies a single-input model); the fast kernels
// and the guided agent on every channel.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "agents/fast/simd.h"
#include "agents/guided.h"
#include "agents/guides/guide.h"
#include "agents/guides/pi_guide.h"
#include "agents/replay_buffer.h"
#include "core/action.h"
#include "core/agent.h"
#include "core/env.h"
#include "core/env_test_config.h"
#include "core/observation_names.h"
#include "core/run_log.h"
#include "tests/common/error_message.h"
#include "tests/common/run_cli.h"

namespace valverl {
namespace {

using testing::error_message;

TEST(ActionChannels, TheValvesDeclarePwmAndTheArxEnvControl) {
  for (const auto& [type, channel] :
       {std::pair<std::string, std::string>{"valve", "pwm"}, {"arx", obs::kControl}}) {
    const auto t = env_test_config(type);
    ASSERT_TRUE(t) << type;
    for (const auto& section : t->sections) {
      const auto env = make_env({YAML::Load(section), "test", "env"});
      const EnvSpec& s = env->spec();
      ASSERT_EQ(s.action_size(), 1) << section;
      ASSERT_EQ(s.actions.size(), 1u) << section;
      EXPECT_EQ(s.actions[0].name, channel) << section;
      EXPECT_EQ(s.actions[0].range.min, s.control.min) << section;
      EXPECT_EQ(s.actions[0].range.max, s.control.max) << section;
      EXPECT_EQ(s.find_action(channel), 0);
      EXPECT_EQ(s.find_action("nonexistent"), -1);
    }
  }
}

TEST(ActionChannels, EveryEnvRefusesAnActionOfAnotherSize) {
  for (const auto& name : EnvRegistry::instance().names()) {
    const auto t = env_test_config(name);
    if (!t || t->sections.empty()) continue;
    const auto env = make_env({YAML::Load(t->sections.front()), "test", "env"});
    env->reset(1);
    const std::string m = error_message<std::invalid_argument>([&] {
      env->step(Action{0.1, 0.2});
    });
    EXPECT_NE(m.find("an action of 2 channels"), std::string::npos) << name << ": " << m;
    EXPECT_NO_THROW(env->step(Action::filled(env->spec().action_size(), 0.1))) << name;
  }
}

TEST(ActionChannels, TheActionHoldsAtMostItsDocumentedChannels) {
  Action a = Action::filled(kMaxActionSize, 0.25);
  EXPECT_EQ(a.size(), kMaxActionSize);
  volatile int too_many = kMaxActionSize + 1;  // a run-time size, as an env's would be
  EXPECT_NE(
      error_message<std::invalid_argument>([&] { Action::filled(too_many, 0); }).find("at most 8"),
      std::string::npos);
  EnvSpec s;
  s.name = "wide";
  std::vector<ActionChannel> many(kMaxActionSize + 1, ActionChannel{"c", {0.0, 1.0}});
  EXPECT_NE(error_message<std::invalid_argument>([&] {
              s.set_actions(many);
            }).find("declares 9 input channels; valverl takes 1 to 8"),
            std::string::npos);
  const Action one = 0.3;
  EXPECT_EQ(one.size(), 1);
  EXPECT_EQ(one[0], 0.3);
  EXPECT_EQ(one, Action{0.3});
  EXPECT_NE(one, (Action{0.3, 0.0}));
}

// A two-input plant's spec, as an env of the valve's observation layout would publish it.
EnvSpec two_input_spec() {
  EnvSpec s;
  s.name = "two_inputs";
  s.observation_names = {"reference", "previous_output", "output", "previous_control"};
  s.set_actions({{"control.0", {0.0, 0.8}}, {"control.1", {0.0, 0.8}}});
  s.period_s = 0.05;
  s.metadata = {{"pi.r0", 0.1}, {"pi.r1", -0.05}};
  return s;
}

AgentContext agent_context(const std::string& agent) {
  AgentContext ctx;
  ctx.config = YAML::Load(agent);
  ctx.guide = YAML::Load("{type: pi}");
  ctx.file = "two.yaml";
  ctx.spec = two_input_spec();
  return ctx;
}

// The two-input ARX plant of experiments/*_arx_two_inputs.yaml, small.
const char* kTwoInputArx =
    "{type: arx, preset: none, a: [0.8], b: [[0.05, 0.08], [0.03, 0.0]], c: 0.0, "
    "control_min: 0.0, control_max: 1.0, input_min: [0.2], input_max: [0.6], "
    "episode_steps: 20}";

TEST(ActionChannels, TheLearnersActOnEveryChannelWithinItsRange) {
  const auto env = make_env({YAML::Load(kTwoInputArx), "two.yaml", "env"});
  for (const char* type : {"td3", "sac", "crossq"}) {
    AgentContext ctx = agent_context(std::string("{type: ") + type +
                                     ", batch_size: 16, learning_starts: 30, buffer_size: 500}");
    ctx.spec = env->spec();
    const auto agent = make_agent(ctx);
    // backend auto: the fast kernels, sized from the spec.
    EXPECT_NE(agent->describe().find("fast"), std::string::npos) << agent->describe();
    Transition t;
    t.x = env->reset(3);
    UpdateStats s;
    for (int k = 0; k < 60; ++k) {
      const Action u = agent->act(t.x, true);
      ASSERT_EQ(u.size(), 2) << type;
      EXPECT_TRUE(u[0] >= 0.0 && u[0] <= 1.0) << type << " " << u;
      EXPECT_TRUE(u[1] >= 0.2 && u[1] <= 0.6) << type << " " << u;
      const StepResult& r = env->step(u);
      t.set_outcome(r);
      agent->observe(t);
      s = agent->update();
      t.x = r.truncated ? env->reset() : r.observation;
    }
    EXPECT_GT(s.gradient_steps, 0) << type;
    EXPECT_TRUE(std::isfinite(s.critic_loss)) << type;
    const Action greedy = agent->act(t.x, false);
    EXPECT_EQ(greedy, agent->act(t.x, false)) << type;  // deterministic
    if (std::string(type) != "td3")  // SAC's and CrossQ's default target entropy is -|A|
      EXPECT_EQ(agent->resolved_config()["target_entropy"].as<double>(), -2.0) << type;
  }
}

TEST(ActionChannels, TheFastKernelsAreSizedFromTheSpec) {
  for (const char* type : {"td3", "sac", "crossq"}) {
    const auto agent =
        make_agent(agent_context(std::string("{type: ") + type + ", backend: fast}"));
    EXPECT_NE(agent->describe().find("fast"), std::string::npos) << agent->describe();
  }
}

// The fast kernels on two channels train to the same bits on every instruction set this CPU
// has (simd.h: VALVERL_ISA picks the kernel table), as on one: the two-input experiments, run
// by the binary, give identical train and eval tables under plain and each vector ISA.
TEST(ActionChannels, TwoChannelRunsAreTheSameBitsOnEveryIsa) {
  std::vector<std::string> isas{"plain"};
  for (simd::Isa isa : {simd::Isa::avx2, simd::Isa::avx512}) try {
      simd::kernels(isa);
      isas.push_back(simd::isa_name(isa));
    } catch (const std::runtime_error&) {
      std::printf("this CPU lacks %s: not compared\n", simd::isa_name(isa));
    }
  const auto dir = testing::scratch_dir("action_channels", "isa");
  for (const char* learner : {"td3", "sac", "crossq"}) {
    std::vector<std::vector<double>> tables;
    for (const std::string& isa : isas) {
      const std::string out = (dir / (std::string(learner) + "_" + isa)).string();
      const auto r = testing::run_valverl(
          "train " + std::string(VALVERL_SOURCE_DIR) + "/experiments/" + learner +
              "_arx_two_inputs.yaml --set episodes=13 --set eval.every=13 "
              "--set checkpoint_every=0 --quiet --out " +
              out,
          "VALVERL_ISA=" + isa);
      ASSERT_EQ(r.code, 0) << r.text;
      std::vector<double> all;
      for (const char* column : {"tables/train/critic_loss", "tables/train/actor_loss",
                                 "tables/train/cost", "tables/eval/mse"}) {
        const auto c = read_column(out + "/run.h5", column);
        all.insert(all.end(), c.begin(), c.end());
      }
      tables.push_back(all);
    }
    for (std::size_t i = 1; i < isas.size(); ++i) {
      ASSERT_EQ(tables[i].size(), tables[0].size());
      EXPECT_EQ(std::memcmp(tables[i].data(), tables[0].data(), sizeof(double) * tables[0].size()),
                0)
          << learner << ": " << isas[i] << " differs from plain";
    }
  }
  std::filesystem::remove_all(dir);
}

// The guided map on two channels: u_k = clamp_U_k(guide_k(x) + (1 - beta) phi |U_k| / 2 a_k),
// the guide's action being the PI on the channel it drives and the held value on the other.
TEST(ActionChannels, TheGuidedMapPerturbsEveryChannelAroundTheGuidesAction) {
  const auto env = make_env({YAML::Load(kTwoInputArx), "two.yaml", "env"});
  const EnvSpec& spec = env->spec();
  std::shared_ptr<Guide> guide =
      make_guide({YAML::Load("{type: pi, gains: manual, r0: 0.3, r1: -0.25, hold: [0.4]}"),
                  "two.yaml", "guide", spec});
  BetaSchedule none;
  none.initial = 0.0;
  GuidedMap map(guide, 0.5, none, action_ranges(spec), spec.observation_size());
  ASSERT_EQ(map.channels(), 2);
  EXPECT_DOUBLE_EQ(map.search_half_width(0), 0.25);  // 0.5 x |[0, 1]| / 2
  EXPECT_DOUBLE_EQ(map.search_half_width(1), 0.1);   // 0.5 x |[0.2, 0.6]| / 2
  const Observation x = env->reset(2);
  const Action g = guide->control_action(x);
  ASSERT_EQ(g[1], 0.4);
  const double a[2] = {0.5, -0.6};
  Action u;
  map.to_control(x, a, u);
  ASSERT_EQ(u.size(), 2);
  EXPECT_DOUBLE_EQ(u[0], std::clamp(g[0] + 0.25 * 0.5, 0.0, 1.0));
  EXPECT_DOUBLE_EQ(u[1], 0.4 - 0.1 * 0.6);
  const double far[2] = {-1.0, 1.0};  // past the bypass's range: clamped to it
  map.to_control(x, far, u);
  EXPECT_DOUBLE_EQ(u[1], 0.5);
  // The batch form (the critics' path) agrees in float, with du/da = phi |U_k| / 2.
  std::vector<float> xf(x.begin(), x.end()), xs = xf;
  xs.insert(xs.end(), xf.begin(), xf.end());
  const float af[4] = {0.5f, -0.6f, -1.0f, 1.0f};
  float ub[4], du[4];
  map.to_control(xs.data(), af, 2, ub, du);
  for (int i = 0; i < 2; ++i) {
    const double* ai = i == 0 ? a : far;
    map.to_control(x, ai, u);
    for (int k = 0; k < 2; ++k) EXPECT_NEAR(ub[2 * i + k], u[k], 1e-6) << i << " " << k;
    EXPECT_FLOAT_EQ(du[2 * i], 0.25f);
    EXPECT_FLOAT_EQ(du[2 * i + 1], 0.1f);
  }
  float gb[4];
  map.guide_batch(xs.data(), 2, gb);  // PAG's target mixing: the guide's action, a row each
  EXPECT_NEAR(gb[0], g[0], 1e-6);
  EXPECT_EQ(gb[1], 0.4f);
  EXPECT_EQ(gb[3], 0.4f);
}

// PI-RL and PAG over every base learner act, learn and stay within each channel's S(U) on a
// two-input env, with the Q-filter and target mixing on; untrained, PI-RL is its guide.
TEST(ActionChannels, TheGuidedAgentActsAndLearnsOnEveryChannel) {
  const auto env = make_env({YAML::Load(kTwoInputArx), "two.yaml", "env"});
  const YAML::Node guide_section = YAML::Load("{type: pi, gains: design, hold: [0.4]}");
  const auto pi = make_guide({guide_section, "two.yaml", "guide", env->spec()});
  const std::string replay = "batch_size: 16, learning_starts: 30, buffer_size: 500";
  std::vector<std::string> agents = {"{type: pirl, eta: 0.5, q_filter: true, " + replay + "}"};
  for (const auto& base : BaseLearnerRegistry::instance().names())
    agents.push_back("{type: pag, base: " + base + ", phi: 0.5, beta: {initial: 0}, " +
                     "target_mixing: 1, q_filter: true, " + replay + "}");
  for (const auto& section : agents) {
    AgentContext ctx = agent_context(section);
    ctx.spec = env->spec();
    ctx.guide = guide_section;
    const auto agent = make_agent(ctx);
    Transition t;
    t.x = env->reset(3);
    if (section.find("pirl") != std::string::npos)
      EXPECT_EQ(agent->act(t.x, false), pi->control_action(t.x));  // zero output layer
    UpdateStats s;
    for (int k = 0; k < 60; ++k) {
      const Action u = agent->act(t.x, true);
      const Action g = pi->control_action(t.x);
      ASSERT_EQ(u.size(), 2) << section;
      EXPECT_TRUE(u[0] >= 0.0 && u[0] <= 1.0 && std::abs(u[0] - g[0]) <= 0.25 + 1e-9)
          << section << " " << u << " around " << g;
      EXPECT_TRUE(u[1] >= 0.2 && u[1] <= 0.6 && std::abs(u[1] - 0.4) <= 0.1 + 1e-9)
          << section << " " << u;
      const StepResult& r = env->step(u);
      t.set_outcome(r);
      agent->observe(t);
      s = agent->update();
      t.x = r.truncated ? env->reset() : r.observation;
    }
    EXPECT_GT(s.gradient_steps, 0) << section;
    EXPECT_TRUE(std::isfinite(s.critic_loss)) << section;
    // Greedy, the Q-filter gives the learner's action or the guide's on every channel.
    const Action greedy = agent->act(t.x, false);
    EXPECT_EQ(greedy, agent->act(t.x, false)) << section;
  }
}

TEST(ActionChannels, AGuideDrivesTheChannelItsConfigNamesAndHoldsTheOthers) {
  const EnvSpec spec = two_input_spec();
  const Observation x = {0.5, 0.4, 0.45, 0.3};
  // Default: the first channel, the other at rest (0 clamped into [0, 0.8]).
  const auto first = make_guide({YAML::Load("{type: pi}"), "two.yaml", "guide", spec});
  const double pi = 0.3 - 0.1 * 0.45 + 0.05 * 0.4 + 0.05 * 0.5;  // eq. 1 on channel 0
  EXPECT_DOUBLE_EQ(first->control_action(x)[0], pi);
  EXPECT_EQ(first->control_action(x)[1], 0.0);
  // The second channel, the first held at 0.25; its previous control (previous_control.1) is
  // the one the PI integrates from.
  EnvSpec two = spec;
  two.observation_names.push_back("previous_control.1");
  const Observation x2 = {0.5, 0.4, 0.45, 0.3, 0.6};
  const auto second = make_guide(
      {YAML::Load("{type: pi, channel: control.1, hold: [0.25]}"), "two.yaml", "guide", two});
  const Action u2 = second->control_action(x2);
  ASSERT_EQ(u2.size(), 2);
  EXPECT_EQ(u2[0], 0.25);
  EXPECT_DOUBLE_EQ(u2[1], 0.6 - 0.1 * 0.45 + 0.05 * 0.4 + 0.05 * 0.5);
  // The guide agent acts with every channel.
  AgentContext ctx = agent_context("{type: guide}");
  ctx.spec = spec;
  EXPECT_EQ(make_agent(ctx)->act(x, false).size(), 2);
  // Bad keys: a channel it lacks, a held value outside its range, the wrong count.
  EXPECT_NE(error_message([&] {
              make_guide({YAML::Load("{type: pi, channel: bypass}"), "two.yaml", "guide", spec});
            })
                .find("two.yaml: key 'guide.channel': env 'two_inputs' has no input channel "
                      "'bypass' (it has: control.0, control.1)"),
            std::string::npos);
  EXPECT_NE(error_message([&] {
              make_guide({YAML::Load("{type: pi, hold: [0.9]}"), "two.yaml", "guide", spec});
            })
                .find("two.yaml: key 'guide.hold[0]': value 0.9 is outside channel 'control.1''s "
                      "range [0, 0.8]"),
            std::string::npos);
  EXPECT_NE(error_message([&] {
              make_guide({YAML::Load("{type: pi, hold: [0.1, 0.2]}"), "two.yaml", "guide", spec});
            }).find("two.yaml: key 'guide.hold': expected a list of 1 values"),
            std::string::npos);
}

// `gains: design` on channel k places the poles on input k's model: the ARX's column k of b.
// The bypass's column of kTwoInputArx is b1 = 0.08, b2 = 0: with b2 = 0 the placement
// (core/identification.cpp) is z^2 - (1 + a - b1 r0) z + (a + b1 r1) = z^2 + d1 z + d0, so
// r0 = (1 + a + d1) / b1 and r1 = (d0 - a) / b1; zeta = 1 puts both poles at p = exp(-w_n T),
// w_n = 3.358 / t_R (d1 = -2p, d0 = p^2).
TEST(ActionChannels, AGuideOnAFurtherChannelDesignsFromThatInputsColumn) {
  const auto env = make_env({YAML::Load(kTwoInputArx), "two.yaml", "env"});
  const EnvSpec& spec = env->spec();
  EXPECT_EQ(spec.meta("arx.b1.1", "test"), 0.08);
  EXPECT_EQ(spec.meta("arx.b2.1", "test"), 0.0);
  auto gains = [&](const std::string& section) {
    const auto g = make_guide({YAML::Load(section), "two.yaml", "guide", spec});
    const auto* pi = dynamic_cast<const PiGuide*>(g.get());
    EXPECT_NE(pi, nullptr);
    return pi ? pi->gains() : PiGains{};
  };
  const double a = 0.8, b1 = 0.08, T = 0.05, t_rise = 0.8;
  const double p = std::exp(-3.358 / t_rise * T);
  const double r0 = (1.0 + a - 2.0 * p) / b1, r1 = (p * p - a) / b1;
  const PiGains bypass = gains("{type: pi, gains: design, channel: control.1, hold: [0.5]}");
  EXPECT_NEAR(bypass.r0, r0, 1e-9);
  EXPECT_NEAR(bypass.r1, r1, 1e-9);
  // The throttle's, from its own column (b1 = 0.05, b2 = 0.03), as the design gives it.
  const PiGains throttle = gains("{type: pi, gains: design, channel: control, hold: [0.3]}");
  ArxModel m;
  m.a = 0.8;
  m.b1 = 0.05;
  m.b2 = 0.03;
  const PiGains want = design_pi(m, 1.0, t_rise, T).gains;
  EXPECT_DOUBLE_EQ(throttle.r0, want.r0);
  EXPECT_DOUBLE_EQ(throttle.r1, want.r1);
  EXPECT_GT(std::abs(throttle.r0 - r0), 0.1);  // the hand values tell the columns apart
  // And the bypass's PI closes its own loop: on the plant with the throttle held, its
  // closed-loop step settles at the reference.
  ArxModel own;
  own.a = a;
  own.b1 = b1;
  EXPECT_NEAR(arx_step_response(own, bypass, T).final_value, 1.0, 1e-6);
}

TEST(ActionChannels, TheReplayBufferKeepsEveryChannel) {
  ReplayBuffer buffer(8, 2, 3);
  Transition t;
  t.x = {1.0, 2.0};
  t.next_x = {3.0, 4.0};
  t.u = {0.1, 0.2, 0.3};
  t.cost = 0.5;
  buffer.add(t);
  const Transition back = buffer.at(0);
  EXPECT_EQ(back.u.size(), 3);
  for (int k = 0; k < 3; ++k) EXPECT_FLOAT_EQ(back.u[k], t.u[k]);
  EXPECT_FLOAT_EQ(back.cost, 0.5);
  ReplayBuffer::Batch batch(4, 2, 3);
  Rng rng(1);
  buffer.sample(rng, batch.view());
  for (int i = 0; i < 4; ++i) {
    EXPECT_FLOAT_EQ(batch.u[3 * i + 2], 0.3f);
    EXPECT_FLOAT_EQ(batch.cost[i], 0.5f);
    EXPECT_FLOAT_EQ(batch.not_terminal[i], 1.0f);
  }
  std::stringstream io;
  buffer.save(io);
  ReplayBuffer loaded(8, 2, 3);
  loaded.load(io);
  EXPECT_FLOAT_EQ(loaded.at(0).u[1], 0.2f);
  t.u = 0.1;  // one channel in a buffer of three
  EXPECT_NE(error_message<std::invalid_argument>([&] {
              buffer.add(t);
            }).find("a transition's control has 1 channels, the buffer 3"),
            std::string::npos);
}

TEST(ActionChannels, RuntimeAssuranceRefusesAnEnvOfSeveralChannelsNamingItsKey) {
  const std::string m =
      error_message([] { make_agent(agent_context("{type: pirl, assurance: {enabled: true}}")); });
  EXPECT_NE(m.find("two.yaml: key 'agent.assurance.enabled': runtime assurance takes an env of "
                   "one input channel; env 'two_inputs' has 2"),
            std::string::npos)
      << m;
}

}  // namespace
}  // namespace valverl
