// Env::step allocates nothing: every registered env (its test sections), with and without a
// guide's observation memory, and the trainer's loop around it with the guide acting. The
// count is of this binary's every operator new (replaced below), so a step that allocated
// anywhere (the observation, the plant's state, the schedule, the wrapper) fails here.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "core/agent.h"
#include "core/env.h"
#include "core/env_test_config.h"
#include "core/observation_memory.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// The replacements pair malloc with free throughout; GCC's check sees only the inlined
// new-expression and the free.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace valverl {
namespace {

constexpr int kSteps = 200;  // several episodes of the test sections (30 steps each)

struct Case {
  std::string env, section;
  YAML::Node guide;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  for (const auto& name : EnvRegistry::instance().names()) {
    const auto t = env_test_config(name);
    if (!t) continue;  // test_every_agent fails for it, named
    for (const auto& s : t->sections) out.push_back({name, s, YAML::Load(t->guide)});
  }
  return out;
}

std::unique_ptr<Env> build(const Case& c, const YAML::Node& memory_guide) {
  auto env = make_env({YAML::Load(c.section), "test", "env"});
  return with_guide_memory(std::move(env), memory_guide, "test");
}

// Allocations over kSteps steps of `env` under a constant control, after one warm-up
// episode (the first step sizes the env's result).
long step_allocations(Env& env) {
  const Action u = Action::filled(env.spec().action_size(),
                                  0.5 * (env.spec().control.min + env.spec().control.max));
  env.reset(7);
  for (;;)
    if (const StepResult& r = env.step(u); r.terminated || r.truncated) break;
  const long before = g_allocations.load();
  for (int k = 0; k < kSteps; ++k) {
    const StepResult& r = env.step(u);
    if (r.terminated || r.truncated) {
      // reset() returns a fresh observation (once an episode, not a step): outside the count.
      const long during = g_allocations.load();
      env.reset();
      g_allocations.store(during);
    }
  }
  return g_allocations.load() - before;
}

TEST(StepAllocations, EveryRegisteredEnvStepsWithoutAllocating) {
  const auto all = cases();
  ASSERT_FALSE(all.empty());
  for (const Case& c : all) {
    auto env = build(c, YAML::Node());
    EXPECT_EQ(step_allocations(*env), 0) << c.env << " " << c.section;
  }
}

TEST(StepAllocations, TheGuideMemoryWrapperStepsWithoutAllocating) {
  const YAML::Node pid = YAML::Load("{type: pid}");
  for (const Case& c : cases()) {
    auto env = build(c, pid);
    ASSERT_GT(env->spec().observation_size(),
              make_env({YAML::Load(c.section), "test", "env"})->spec().observation_size())
        << c.env << ": the pid guide's memory was not appended";
    EXPECT_EQ(step_allocations(*env), 0) << c.env << " " << c.section << " with pid memory";
  }
}

// The count sees what a step used to do: a copy of the result allocates its observation.
TEST(StepAllocations, TheCountSeesAFreshObservation) {
  for (const Case& c : cases()) {
    auto env = build(c, YAML::Node());
    env->reset(5);
    const long before = g_allocations.load();
    const StepResult copy = env->step(0.3);
    EXPECT_GE(g_allocations.load() - before, 1) << c.env;
    EXPECT_FALSE(copy.observation.empty());
  }
}

// The result is the env's own: one object, its observation's storage kept from step to step.
TEST(StepAllocations, TheResultIsTheEnvsOwnAndKeepsItsStorage) {
  for (const Case& c : cases()) {
    auto env = build(c, YAML::Node());
    env->reset(3);
    const StepResult& first = env->step(0.3);
    const double* storage = first.observation.data();
    const StepResult& second = env->step(0.4);
    EXPECT_EQ(&first, &second) << c.env;
    EXPECT_EQ(second.observation.data(), storage) << c.env;
  }
}

// The trainer's loop (core/trainer.cpp) with the guide agent acting: act, step, the transition
// copied into reused storage, observe. No allocation a step.
TEST(StepAllocations, TheTrainersLoopWithTheGuideAllocatesNothing) {
  for (const Case& c : cases()) {
    auto env = build(c, YAML::Node());
    AgentContext ctx;
    ctx.config = YAML::Load("{type: guide}");
    ctx.guide = c.guide;
    ctx.file = "test";
    ctx.spec = env->spec();
    auto agent = make_agent(ctx);
    Transition t;
    long allocations = 0;
    for (int episode = 0; episode < 4; ++episode) {
      t.x = env->reset(episode);
      const long before = g_allocations.load();
      for (;;) {
        const StepResult& r = env->step(agent->act(t.x, true));
        t.set_outcome(r);
        agent->observe(t);
        agent->update();
        if (r.terminated || r.truncated) break;
        std::swap(t.x, t.next_x);
      }
      // The first episode sizes the transition's vectors and the env's result.
      if (episode > 0) allocations += g_allocations.load() - before;
    }
    EXPECT_EQ(allocations, 0) << c.env << " " << c.section;
  }
}

}  // namespace
}  // namespace valverl
