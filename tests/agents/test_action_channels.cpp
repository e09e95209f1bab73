// The action's channels: what every registered env declares, what an action of the wrong size
// does, the learners on an env of two channels, a guide on the channel it names, and what is
// refused at the edge (the fast kernels and the guided agent take one channel; runtime
// assurance identifies a single-input model).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "agents/guides/guide.h"
#include "agents/replay_buffer.h"
#include "core/action.h"
#include "core/agent.h"
#include "core/env.h"
#include "core/env_test_config.h"
#include "core/observation_names.h"
#include "tests/common/error_message.h"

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
    // The autograd path: the fast kernels hold one control column.
    EXPECT_NE(agent->describe().find("autograd"), std::string::npos) << agent->describe();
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

TEST(ActionChannels, TheFastKernelsRefuseSeveralChannelsSayingWhy) {
  for (const char* type : {"td3", "sac", "crossq"}) {
    const std::string m = error_message(
        [&] { make_agent(agent_context(std::string("{type: ") + type + ", backend: fast}")); });
    EXPECT_NE(m.find("two.yaml: key 'agent.backend': value 'fast' takes an env of one input "
                     "channel"),
              std::string::npos)
        << type << ": " << m;
    EXPECT_NE(m.find("env 'two_inputs' has 2 (use auto or autograd)"), std::string::npos) << m;
  }
}

TEST(ActionChannels, TheGuidedAgentPerturbsOneChannelAndRefusesSeveral) {
  for (const char* type : {"pirl", "pag"}) {
    const std::string m =
        error_message([&] { make_agent(agent_context(std::string("{type: ") + type + "}")); });
    EXPECT_NE(m.find("two.yaml: key 'agent.type': the guided agent '" + std::string(type) +
                     "' perturbs one input channel (its guide's); env 'two_inputs' has 2"),
              std::string::npos)
        << type << ": " << m;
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
