// `valverl config --describe`: the keys of every registered plug-in, as a user reads them. The
// registries are iterated here, so a new plug-in is checked the moment it registers.
#include <gtest/gtest.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "agents/guided.h"
#include "agents/guides/guide.h"
#include "agents/networks/network.h"
#include "core/agent.h"
#include "core/env.h"
#include "core/schedule.h"
#include "tests/common/run_cli.h"

namespace valverl {
namespace {

using valverl::testing::run_valverl;

struct Kind {
  std::string name;
  std::vector<std::string> names;
  std::function<bool(const std::string&)> documented;
};

template <class R>
Kind kind(const std::string& name) {
  return {name, R::instance().names(),
          [](const std::string& n) { return R::instance().documentation(n).has_value(); }};
}

std::vector<Kind> kinds() {
  return {kind<EnvRegistry>("env"),          kind<AgentRegistry>("agent"),
          kind<BaseLearnerRegistry>("base"), kind<GuideRegistry>("guide"),
          kind<NetworkRegistry>("network"),  kind<ScheduleRegistry>("schedule")};
}

TEST(ConfigDescribe, EveryRegisteredNameIsDocumentedInTextAndJson) {
  const auto text = run_valverl("config --describe");
  ASSERT_EQ(text.code, 0) << text.text;
  const auto json = run_valverl("config --describe --json");
  ASSERT_EQ(json.code, 0) << json.text;
  const auto j = nlohmann::json::parse(json.text);
  for (const char* own : {"experiment", "eval"}) {
    EXPECT_NE(text.text.find(std::string(own) + "  ("), std::string::npos) << own;
    EXPECT_TRUE(j.contains(own)) << own;
  }
  int sections = 0;
  for (const Kind& k : kinds()) {
    ASSERT_FALSE(k.names.empty()) << k.name;
    for (const std::string& n : k.names) {
      const std::string section = k.name + "." + n;
      ++sections;
      EXPECT_NE(text.text.find("\n" + section + "  ("), std::string::npos) << section;
      ASSERT_TRUE(j.contains(section)) << section;
      // Every plug-in the binary holds registered its config's documentation with it.
      EXPECT_TRUE(k.documented(n)) << section << " registered without documentation";
      EXPECT_TRUE(j[section]["documented"].get<bool>()) << section;
      for (const auto& key : j[section]["keys"])
        EXPECT_FALSE(key["doc"].get<std::string>().empty());
    }
  }
  EXPECT_EQ(j.size(), sections + 2u);  // nothing but the registries and the experiment's own
}

TEST(ConfigDescribe, KnownKeysShowDefaultRangeAndDoc) {
  const auto td3 = run_valverl("config --describe agent.td3 --json");
  ASSERT_EQ(td3.code, 0) << td3.text;
  const auto j = nlohmann::json::parse(td3.text);
  ASSERT_EQ(j.size(), 1u);
  auto key = [](const nlohmann::json& section, const std::string& name) {
    for (const auto& k : section["keys"])
      if (k["key"] == name) return k;
    ADD_FAILURE() << "no key " << name;
    return nlohmann::json();
  };
  const auto gamma = key(j["agent.td3"], "gamma");
  EXPECT_EQ(gamma["default"], "0.99");
  EXPECT_EQ(gamma["allowed"], "[0, 1]");
  EXPECT_EQ(gamma["doc"], "discount factor");
  const auto network = key(j["agent.td3"], "network");
  EXPECT_TRUE(network["default"].is_null());
  EXPECT_EQ(network["section"], "network.*");

  // Plain text: the row of a nested key, and the section pointer.
  const auto env = run_valverl("config --describe env.valve");
  ASSERT_EQ(env.code, 0) << env.text;
  EXPECT_NE(env.text.find("noise.output_std"), std::string::npos) << env.text;
  EXPECT_NE(env.text.find("section (see env.hardware)"), std::string::npos) << env.text;
  const auto pag = run_valverl("config --describe agent.pag");
  EXPECT_NE(pag.text.find("beta.decay"), std::string::npos) << pag.text;
  EXPECT_NE(pag.text.find("note: every other key"), std::string::npos) << pag.text;
  // A whole kind, and one key of a section.
  const auto networks = run_valverl("config --describe network --json");
  ASSERT_EQ(networks.code, 0) << networks.text;
  EXPECT_EQ(nlohmann::json::parse(networks.text).size(),
            NetworkRegistry::instance().names().size());
  const auto one = run_valverl("config --describe agent.sac.gamma");
  ASSERT_EQ(one.code, 0) << one.text;
  EXPECT_NE(one.text.find("gamma"), std::string::npos);
  EXPECT_EQ(one.text.find("actor_lr"), std::string::npos) << one.text;
}

// The channel keys make_guide reads for every guide (agents/guides/guide.h) are documented
// with each guide's own keys, in the registry and in what `--describe` prints.
TEST(ConfigDescribe, EveryGuideListsTheChannelKeys) {
  const auto o = run_valverl("config --describe guide --json");
  ASSERT_EQ(o.code, 0) << o.text;
  const auto j = nlohmann::json::parse(o.text);
  ASSERT_EQ(j.size(), GuideRegistry::instance().names().size());
  for (const std::string& name : GuideRegistry::instance().names()) {
    const auto doc = GuideRegistry::instance().documentation(name);
    ASSERT_TRUE(doc) << name;
    for (const char* key : {"channel", "hold"}) {
      int in_registry = 0, printed = 0;
      for (const auto& row : doc->keys) in_registry += row.key == key;
      for (const auto& row : j["guide." + name]["keys"]) printed += row["key"] == key;
      EXPECT_EQ(in_registry, 1) << name << ": " << key;
      EXPECT_EQ(printed, 1) << name << ": " << key;
    }
  }
}

TEST(ConfigDescribe, BadSectionIsAnErrorListingTheValidOnes) {
  const auto o = run_valverl("config --describe agent.td4");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("unknown section 'agent.td4' (valid: experiment, eval, env, agent"),
            std::string::npos)
      << o.text;
  for (const std::string& n : AgentRegistry::instance().names())
    EXPECT_NE(o.text.find("agent." + n), std::string::npos) << n;
  EXPECT_EQ(run_valverl("config").code, 2);  // nothing asked
}

}  // namespace
}  // namespace valverl
