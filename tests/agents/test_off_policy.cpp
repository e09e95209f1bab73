// The off-policy base (agents/off_policy.h), over every registered base learner: one rule for
// the network sections, one checkpoint envelope (old formats load or are refused by name and
// version), and the guided agent's safety mechanisms through the base's Q-function interface.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>

#include "agents/guided.h"
#include "agents/guides/pi_guide.h"
#include "agents/networks/network.h"
#include "agents/off_policy.h"
#include "agents/serialize.h"
#include "agents/td3.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> base_learners() {
  auto names = BaseLearnerRegistry::instance().names();
  EXPECT_GE(names.size(), 3u);  // td3, sac, crossq at least
  return names;
}

AgentContext context(const std::string& agent, uint64_t seed = 3) {
  AgentContext ctx;
  ctx.config = YAML::Load(agent);
  ctx.guide = YAML::Load("{type: pi, gains: preset}");
  ctx.file = "exp.yaml";
  ctx.spec = valve_spec(load_valve("valve1"));
  ctx.seed = seed;
  return ctx;
}

// The hidden widths of the actor and the critics as the agent describes them ("actor=mlp(8x8,").
std::pair<std::string, std::string> widths(const Agent& a) {
  const std::string d = a.describe();
  std::smatch m;
  EXPECT_TRUE(
      std::regex_search(d, m, std::regex(R"(actor=\w+\(([0-9x]+),.*critic=\w+\(([0-9x]+),)")))
      << d;
  return {m[1], m[2]};
}

TEST(OffPolicy, NetworkSectionsResolveByOneRuleForEveryAlgorithm) {
  // Each side: its own key, else `network`, else the default network with `hidden`.
  const std::vector<std::tuple<std::string, std::string, std::string>> cases = {
      {"network: {hidden: [8, 8]}", "8x8", "8x8"},
      {"hidden: [6]", "6", "6"},
      {"actor_network: {hidden: [5]}, network: {hidden: [7]}", "5", "7"},
      {"actor_network: {hidden: [5]}, hidden: [9]", "5", "9"},
      {"critic_network: {hidden: [4]}, hidden: [9]", "9", "4"},
      {"actor_network: {hidden: [5]}, critic_network: {hidden: [4]}, network: {hidden: [7]}", "5",
       "4"},
  };
  for (const auto& name : base_learners())
    for (const auto& [keys, actor, critic] : cases) {
      const auto agent = make_agent(context("{type: " + name + ", " + keys + "}"));
      EXPECT_EQ(widths(*agent), std::make_pair(actor, critic)) << name << ": " << keys;
    }
}

// Every base learner with every registered network on each side: it trains to finite
// losses, or it refuses the network at construction, naming the file, the key and the networks
// it takes (a network with batch statistics under an algorithm that acts in training mode).
std::vector<double> feed(Agent& a, Rng& rng, int steps);
TEST(OffPolicy, ABatchStatisticsNetworkRunsOrIsRefusedByKeyForEveryAlgorithm) {
  for (const auto& name : base_learners())
    for (const auto& net : NetworkRegistry::instance().names())
      for (const std::string key : {"network", "actor_network", "critic_network"}) {
        const std::string keys = ", batch_size: 8, buffer_size: 400, learning_starts: 20, " + key +
                                 ": {type: " + net + ", hidden: [8, 8]}}";
        std::unique_ptr<Agent> agent;
        std::string refused;
        try {
          agent = make_agent(context("{type: " + name + keys));
        } catch (const ConfigError& e) {
          refused = e.what();
        }
        const std::string where = name + ", " + key + ": " + net;
        if (agent) {
          Rng rng(5);
          const auto seen = feed(*agent, rng, 40);
          for (std::size_t k = 3 * 20; k < seen.size(); ++k)  // after learning starts
            EXPECT_TRUE(std::isfinite(seen[k])) << where << ", value " << k;
          continue;
        }
        EXPECT_NE(name, "crossq") << refused;  // it takes every network
        EXPECT_NE(refused.find("exp.yaml: key 'agent." + key + ".type'"), std::string::npos)
            << where << ": " << refused;
        const auto takes = refused.find(" takes: ");
        ASSERT_NE(takes, std::string::npos) << where << ": " << refused;
        EXPECT_NE(refused.find("mlp", takes), std::string::npos) << where << ": " << refused;
      }
}

// Fills a learner with transitions and updates; returns what it measured.
std::vector<double> feed(Agent& a, Rng& rng, int steps) {
  std::vector<double> seen;
  for (int k = 0; k < steps; ++k) {
    const Observation x{rng.uniform(0.1, 0.9), rng.uniform(0, 1), rng.uniform(0, 1),
                        rng.uniform(0, 0.8)};
    const Observation nx{rng.uniform(0.1, 0.9), rng.uniform(0, 1), rng.uniform(0, 1),
                         rng.uniform(0, 0.8)};
    const double u = a.act(x, true)[0];
    a.observe({x, u, std::abs(x[0] - x[2]), nx, k % 23 == 22, k % 10 == 9});
    const UpdateStats s = a.update();
    seen.insert(seen.end(), {u, s.critic_loss, s.q_mean});
  }
  return seen;
}

std::string tiny(const std::string& name) {
  return "{type: " + name +
         ", hidden: [8, 8], batch_size: 8, buffer_size: 400, learning_starts: 20}";
}

TEST(OffPolicy, EveryCheckpointContinuesBitForBitThroughTheEnvelope) {
  const fs::path path = fs::temp_directory_path() / "valverl_off_policy.ckpt";
  for (const auto& name : base_learners()) {
    auto a = make_agent(context(tiny(name), 4)), b = make_agent(context(tiny(name), 9));
    Rng rng(5);
    feed(*a, rng, 50);
    a->save_checkpoint(path.string());
    b->load_checkpoint(path.string());
    Rng rng_b = rng;
    EXPECT_EQ(feed(*a, rng, 30), feed(*b, rng_b, 30)) << name;
  }
  fs::remove(path);
}

// The envelope's first fields, as off_policy.cpp writes them.
void write_head(std::ostream& o, uint32_t version, const std::string& algorithm) {
  put(o, uint64_t{0x544b434c52564c56ULL});
  put(o, version);
  put(o, static_cast<uint64_t>(algorithm.size()));
  o.write(algorithm.data(), static_cast<std::streamsize>(algorithm.size()));
}

std::string load_error(Agent& a, const fs::path& p) {
  try {
    a.load_checkpoint(p.string());
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no ConfigError";
}

TEST(OffPolicy, AnotherVersionOrAlgorithmIsRefusedByNameAndVersion) {
  const fs::path p = fs::temp_directory_path() / "valverl_off_policy_v.ckpt";
  auto a = make_agent(context(tiny("td3")));
  {
    std::ofstream o(p, std::ios::binary);
    write_head(o, 7, "td3");
  }
  std::string e = load_error(*a, p);
  EXPECT_NE(e.find(p.string()), std::string::npos) << e;
  EXPECT_NE(e.find("format version 7"), std::string::npos) << e;
  {
    std::ofstream o(p, std::ios::binary);
    write_head(o, 1, "sac");
  }
  e = load_error(*a, p);
  EXPECT_NE(e.find("of agent 'sac'"), std::string::npos) << e;
  // SAC's checkpoints before the envelope were LibTorch archives (zip files): refused by name.
  auto sac = make_agent(context(tiny("sac")));
  {
    std::ofstream o(p, std::ios::binary);
    o << "PK\x03\x04 an archive";
  }
  e = load_error(*sac, p);
  EXPECT_NE(e.find(p.string()), std::string::npos) << e;
  EXPECT_NE(e.find("format version 0"), std::string::npos) << e;
  fs::remove(p);
}

std::string read_bytes(const fs::path& p) {
  std::ifstream i(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(i), std::istreambuf_iterator<char>()};
}
void write_bytes(const fs::path& p, const std::string& s) {
  std::ofstream o(p, std::ios::binary | std::ios::trunc);
  o.write(s.data(), static_cast<std::streamsize>(s.size()));
}

// A real checkpoint, damaged: cut short, or with a length field (the agent's name, the
// algorithm blob, the buffer's next slot) overwritten. Each is a ConfigError naming the file,
// never a huge allocation, a crash or a silent load.
TEST(OffPolicy, ADamagedCheckpointIsRefusedNamingTheFile) {
  const fs::path good = fs::temp_directory_path() / "valverl_off_policy_good.ckpt";
  const fs::path bad = fs::temp_directory_path() / "valverl_off_policy_bad.ckpt";
  for (const auto& name : base_learners()) {
    auto a = make_agent(context(tiny(name)));
    Rng rng(5);
    feed(*a, rng, 30);
    a->save_checkpoint(good.string());
    const std::string file = read_bytes(good);
    // The envelope: magic (8), version (4), name length (8), name, blob length (8), blob, ...
    const std::size_t name_len_at = 12, blob_len_at = name_len_at + 8 + name.size();
    uint64_t blob_len = 0;
    std::memcpy(&blob_len, file.data() + blob_len_at, 8);
    const std::size_t tail_at = blob_len_at + 8 + blob_len;  // generator, counters, buffer
    ASSERT_LT(tail_at, file.size()) << name;
    auto with = [&](std::size_t at, uint64_t v) {
      std::string s = file;
      std::memcpy(s.data() + at, &v, 8);
      return s;
    };
    const std::size_t buffer_at = tail_at + sizeof(Rng::State) + 16;
    const std::vector<std::pair<std::string, std::string>> damaged = {
        {"empty", ""},
        {"cut in the name", file.substr(0, name_len_at + 10)},
        {"cut in the blob", file.substr(0, blob_len_at + 8 + blob_len / 2)},
        {"cut in the counters", file.substr(0, tail_at + 4)},
        {"cut in the buffer", file.substr(0, file.size() - 100)},
        {"name length 2^62", with(name_len_at, uint64_t{1} << 62)},
        {"blob length 2^62", with(blob_len_at, uint64_t{1} << 62)},
        {"blob length -1", with(blob_len_at, ~uint64_t{0})},
        {"blob length 2^39", with(blob_len_at, uint64_t{1} << 39)},
        {"buffer next slot 10^12", with(buffer_at + 16, uint64_t{1000000000000})},
    };
    for (const auto& [what, bytes] : damaged) {
      write_bytes(bad, bytes);
      auto b = make_agent(context(tiny(name), 9));
      const std::string e = load_error(*b, bad);
      EXPECT_NE(e.find(bad.string()), std::string::npos) << name << ", " << what << ": " << e;
    }
  }
  fs::remove(good);
  fs::remove(bad);
}

// TD3's checkpoints of format version 0 (no envelope: its magic "VALVTD31", the networks, the
// generator, the counters, the last two losses, the buffer) load. The fixture is a real one,
// written by valverl before the envelope existed: tests/agents/data/pirl_v0.ckpt is the
// checkpoint of a 30-episode PI-RL run of experiments/pirl_paper_valve1.yaml with hidden
// [48, 48] (the firmware tests' training run, agent section below), and pirl_v0_policy.pt
// (+ .guided) the policy that run saved beside it, read by LibTorch alone.
TEST(OffPolicy, ATd3CheckpointOfVersion0Loads) {
  const std::string data = std::string(VALVERL_SOURCE_DIR) + "/tests/agents/data/";
  const std::string agent =
      "{type: pirl, hidden: [48, 48], buffer_size: 250000, zero_init_output: true, eta: 0.5}";
  {
    std::ifstream f(data + "pirl_v0.ckpt", std::ios::binary);
    uint64_t magic = 0;
    get(f, magic);
    ASSERT_EQ(magic, 0x31334454564c4156ULL) << "the fixture is not of format version 0";
  }
  auto from_checkpoint = make_agent(context(agent, 4));
  from_checkpoint->load_checkpoint(data + "pirl_v0.ckpt");
  auto from_policy = make_agent(context(agent, 9));
  from_policy->load_policy(data + "pirl_v0_policy.pt");
  auto fresh = make_agent(context(agent, 4));
  int moved = 0;
  Rng rng(5);
  for (int k = 0; k < 20; ++k) {
    const Observation x{rng.uniform(0.1, 0.9), rng.uniform(0, 1), rng.uniform(0, 1),
                        rng.uniform(0, 0.8)};
    // The networks came from the file: the policy the run saved with them, bit for bit.
    EXPECT_EQ(from_checkpoint->act(x, false)[0], from_policy->act(x, false)[0]) << k;
    moved += from_checkpoint->act(x, false)[0] != fresh->act(x, false)[0];
  }
  EXPECT_GT(moved, 10);  // and they are not the initial networks (the run trained 2000 steps)
  // The counters and the buffer: 3000 env steps of the run, so learning continues at once.
  EXPECT_FALSE(std::isnan(from_checkpoint->update().critic_loss));
  EXPECT_TRUE(std::isnan(fresh->update().critic_loss));
}

// ---- the guided agent's mechanisms over every base ---------------------------------------

struct Guided {
  std::shared_ptr<GuidedMap> map;
  std::unique_ptr<OffPolicyAgent> base;
};
Guided guided_base(const std::string& name, uint64_t seed, TargetMix mix = nullptr) {
  const AgentContext ctx = context(tiny(name), seed);
  auto guide = make_guide({ctx.guide, ctx.file, "guide", ctx.spec});
  BetaSchedule fixed;
  fixed.initial = 0.0;
  Guided g;
  g.map = std::make_shared<GuidedMap>(std::move(guide), 0.5, fixed, ctx.spec.control, 4);
  g.base = BaseLearnerRegistry::instance().create(name, "test", ctx, g.map, std::move(mix));
  return g;
}

TEST(GuidedOverEveryBase, CriticWarmupLeavesTheActorAlone) {
  const Observation probe{0.4, 0.5, 0.45, 0.3};
  for (const auto& name : base_learners()) {
    Guided g = guided_base(name, 2);
    g.base->set_critic_warmup(40);
    const double u0 = g.base->act(probe, false)[0];
    Rng rng(3);
    for (int k = 0; k < 60; ++k) {  // gradient steps 1..40 after learning_starts 20
      feed(*g.base, rng, 1);
      if (g.base->gradient_steps() <= 40) {
        EXPECT_EQ(g.base->act(probe, false)[0], u0) << name;
      }
    }
    feed(*g.base, rng, 20);
    EXPECT_NE(g.base->act(probe, false)[0], u0) << name << ": the actor never stepped";
  }
}

TEST(GuidedOverEveryBase, QFilterActsAsTheGuideWhereTheCriticsSayNo) {
  for (const auto& name : base_learners()) {
    Guided g = guided_base(name, 6);
    Rng rng(6);
    feed(*g.base, rng, 40);  // critics with an opinion
    int gated = 0, perturbed = 0;
    for (int k = 0; k < 300; ++k) {
      const Observation x{rng.uniform(0.1, 0.9), rng.uniform(0, 1), rng.uniform(0, 1),
                          rng.uniform(0, 0.8)};
      g.base->set_action_filter(nullptr);
      const double u_actor = g.base->act(x, false)[0];
      g.base->set_action_filter(q_filter(*g.base, *g.map));
      const double u = g.base->act(x, false)[0];
      const double u_guide = g.map->to_control(x, 0.0);
      std::vector<float> xf(x.begin(), x.end());
      float q_actor, q_guide, ua = static_cast<float>(u_actor), ug = static_cast<float>(u_guide);
      g.base->q_value(xf.data(), &ua, 1, &q_actor);
      g.base->q_value(xf.data(), &ug, 1, &q_guide);
      if (q_actor < q_guide) {
        EXPECT_EQ(u, u_actor) << name;
        ++perturbed;
      } else {
        EXPECT_EQ(u, u_guide) << name;
        ++gated;
      }
    }
    EXPECT_GT(gated, 5) << name;
    EXPECT_GT(perturbed, 5) << name;
  }
}

// Every base hands a filter the same quantity, its deterministic action (TD3 pi(x), SAC and
// CrossQ tanh(mu(x))), exploring or not; and explores after it with one draw whichever action
// the filter returns, so that its choice leaves the random stream where it was.
TEST(GuidedOverEveryBase, EveryBaseFiltersItsDeterministicActionAndDrawsOnce) {
  const Observation x{0.4, 0.5, 0.45, 0.3};
  const auto keep = [](const Observation&, const float*, float*) {};
  for (const auto& name : base_learners()) {
    Guided g = guided_base(name, 8);
    Rng rng(8);
    feed(*g.base, rng, 40);  // past learning_starts 20
    std::vector<float> seen;
    g.base->set_action_filter(
        [&](const Observation&, const float*, float* a) { seen.push_back(a[0]); });
    g.base->act(x, false)[0];
    g.base->act(x, true)[0];
    ASSERT_EQ(seen.size(), 2u) << name;
    EXPECT_EQ(seen[1], seen[0]) << name << ": exploring, the filter saw another action";

    Guided a = guided_base(name, 8), b = guided_base(name, 8);
    Rng ra(8), rb(8);
    feed(*a.base, ra, 40);
    feed(*b.base, rb, 40);
    a.base->set_action_filter(keep);
    b.base->set_action_filter([](const Observation&, const float*, float* a) { a[0] = 0.0f; });
    a.base->act(x, true)[0];
    b.base->act(x, true)[0];  // the guide's action instead of the learner's
    b.base->set_action_filter(keep);
    EXPECT_EQ(a.base->act(x, true)[0], b.base->act(x, true)[0]) << name << ": the streams parted";
  }
}

TEST(GuidedOverEveryBase, TargetMixingChangesWhatTheCriticsLearn) {
  const Observation x{0.4, 0.5, 0.45, 0.3};
  for (const auto& name : base_learners()) {
    auto q_after = [&](TargetMix mix) {
      Guided g = guided_base(name, 8, std::move(mix));
      Rng rng(8);
      feed(*g.base, rng, 60);
      std::vector<float> xf(x.begin(), x.end());
      float u = 0.3f, q;
      g.base->q_value(xf.data(), &u, 1, &q);
      return q;
    };
    // lambda = 1 at a guide control far from the actor's: y bootstraps from Q(x', 0.55).
    const TargetMix guide_next = [](const float*, int n, float* lambda, float* u) {
      for (int i = 0; i < n; ++i) lambda[i] = 1.0f, u[i] = 0.55f;
    };
    EXPECT_EQ(q_after(nullptr), q_after(nullptr)) << name;  // deterministic
    EXPECT_NE(q_after(guide_next), q_after(nullptr)) << name;
  }
}

TEST(GuidedOverEveryBase, TrustRegionAndWarmupAndFilterFromYamlOnEveryBase) {
  const fs::path policy = fs::temp_directory_path() / "valverl_guided_every_base.pt";
  for (const auto& name : base_learners()) {
    auto a = make_agent(
        context("{type: pag, base: " + name +
                ", hidden: [8, 8], batch_size: 8, buffer_size: 400, learning_starts: 20, "
                "beta: {initial: 0}, critic_warmup: 10, q_filter: true, target_mixing: 1, "
                "trust_region: {step: 0.25, initial: 0.5}}"));
    Rng rng(4);
    feed(*a, rng, 40);
    a->on_evaluation({1, 40, 1.0, 2.0});  // better than the guide: S(U) opens to 0.75
    a->save_policy(policy.string());
    EXPECT_DOUBLE_EQ(read_guided_acting_state(policy.string())->open, 0.75) << name;
    EXPECT_TRUE(fs::exists(policy.string() + ".critics")) << name;  // the Q-filter's critics
    a->on_evaluation({2, 40, 3.0, 2.0});                            // worse: back to 0.5
    a->save_policy(policy.string());
    EXPECT_DOUBLE_EQ(read_guided_acting_state(policy.string())->open, 0.5) << name;
    // The reloaded policy acts as the agent: the actor, the critics the filter reads, beta.
    auto b = make_agent(
        context("{type: pag, base: " + name +
                    ", hidden: [8, 8], batch_size: 8, buffer_size: 400, learning_starts: 20, "
                    "beta: {initial: 0}, critic_warmup: 10, q_filter: true, target_mixing: 1, "
                    "trust_region: {step: 0.25, initial: 0.5}}",
                99));
    b->load_policy(policy.string());
    for (int k = 0; k < 20; ++k) {
      const Observation x{rng.uniform(0.1, 0.9), rng.uniform(0, 1), rng.uniform(0, 1),
                          rng.uniform(0, 0.8)};
      EXPECT_EQ(b->act(x, false)[0], a->act(x, false)[0]) << name;
    }
  }
  for (const char* suffix : {"", ".critics", ".guided"}) fs::remove(policy.string() + suffix);
}

}  // namespace
}  // namespace valverl
