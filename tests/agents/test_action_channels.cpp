// The action's channels: what every registered env declares, what an action of the wrong size
// does, and what is refused at the edge for an env of several channels (the learners and
// guides drive one; runtime assurance identifies a single-input model).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <stdexcept>

#include "agents/guides/guide.h"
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

TEST(ActionChannels, LearnersAndGuidesOfOneChannelRefuseSeveral) {
  for (const char* type : {"td3", "sac", "crossq"}) {
    const std::string m =
        error_message([&] { make_agent(agent_context(std::string("{type: ") + type + "}")); });
    EXPECT_NE(m.find("two.yaml: key 'agent.type': agent '" + std::string(type) +
                     "' acts on one input channel; env 'two_inputs' has 2"),
              std::string::npos)
        << m;
  }
  for (const char* type : {"pirl", "pag", "guide"}) {
    const std::string m =
        error_message([&] { make_agent(agent_context(std::string("{type: ") + type + "}")); });
    EXPECT_NE(m.find("two.yaml: key 'guide.type': guide 'pi' drives one input channel; env "
                     "'two_inputs' has 2"),
              std::string::npos)
        << type << ": " << m;
  }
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
