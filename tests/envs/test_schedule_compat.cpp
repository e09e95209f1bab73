// Bit-for-bit compatibility of the reference schedules that published numbers depend on:
// `random`, `5s` and `2.5s` must draw the same numbers from the env's reference stream, in
// the same order, as the valve task's own reference code did, which the published studies
// used.
//
// The expected values were printed by that code with this program run as a test of
// tests_envs:
//
//   for each case: EnvConfig c; c.valve = "valve1"; c.schedule = schedule;
//     c.episode_steps = steps; auto env = make_env(c, "dump");
//     for e in 0..2: x = env->reset(e == 0 ? seed : nullopt); print {e, 0, x.reference};
//       step with control 0.3 until truncated; print {e, t, reference} whenever it changes
//
// (printf "%.17g"), and are hard-coded here. Three episodes per case: the second and third
// continue the generator after a seeded reset, so the start-PWM draws between episodes and
// the draw after the last step are pinned too. Control, plant and noise do not touch the
// reference stream, so the control 0.3 is arbitrary.
#include <gtest/gtest.h>

#include <optional>
#include <vector>

#include "envs/valve_env.h"

namespace valverl {
namespace {

struct Change {
  int episode, step;
  double reference;  // from this step on, until the next change
};
struct Case {
  const char* schedule;
  int episode_steps;
  uint64_t seed;
  std::vector<Change> changes;
};

const std::vector<Case>& cases() {
  static const std::vector<Case> kCases = {
      {"random",
       100,
       7,
       {{0, 0, 0.89043681262686192},
        {0, 100, 0.326720942334015},
        {1, 0, 0.12471041964320567},
        {1, 100, 0.81535708352077574},
        {2, 0, 0.67426795594465039},
        {2, 100, 0.53487889540335898}}},
      {"5s",
       400,
       7,
       {{0, 0, 0.89043681262686192},
        {0, 100, 0.326720942334015},
        {0, 200, 0.55682375952750007},
        {0, 300, 0.12471041964320567},
        {0, 400, 0.81535708352077574},
        {1, 0, 0.67426795594465039},
        {1, 100, 0.53487889540335898},
        {1, 200, 0.20639563632218991},
        {1, 300, 0.18001222481356338},
        {1, 400, 0.22693110074737685},
        {2, 0, 0.13329191737021812},
        {2, 100, 0.84348355014734488},
        {2, 200, 0.25892842298122976},
        {2, 300, 0.68287221567886258},
        {2, 400, 0.87503462970792567}}},
      {"2.5s", 400, 7, {{0, 0, 0.89043681262686192},   {0, 50, 0.326720942334015},
                        {0, 100, 0.55682375952750007}, {0, 150, 0.12471041964320567},
                        {0, 200, 0.81535708352077574}, {0, 250, 0.68245702291061294},
                        {0, 300, 0.67426795594465039}, {0, 350, 0.53487889540335898},
                        {0, 400, 0.20639563632218991}, {1, 0, 0.22693110074737685},
                        {1, 50, 0.26896681900813524},  {1, 100, 0.13329191737021812},
                        {1, 150, 0.84348355014734488}, {1, 200, 0.25892842298122976},
                        {1, 250, 0.68287221567886258}, {1, 300, 0.87503462970792567},
                        {1, 350, 0.4003818434660229},  {1, 400, 0.58362498223435944},
                        {2, 0, 0.87068616666967813},   {2, 50, 0.12024751360421711},
                        {2, 100, 0.62037341320193939}, {2, 150, 0.6159636647919331},
                        {2, 200, 0.36165440977082663}, {2, 250, 0.12768979004400904},
                        {2, 300, 0.28672701384331167}, {2, 350, 0.36299665909761714},
                        {2, 400, 0.81951842812527453}}},
      {"2.5s",
       130,
       1000,
       {{0, 0, 0.45349455698369034},
        {0, 50, 0.19305795699490647},
        {0, 100, 0.33451010890073773},
        {1, 0, 0.16079700375787909},
        {1, 50, 0.17587025001801823},
        {1, 100, 0.3693350768544571},
        {2, 0, 0.60070472428926092},
        {2, 50, 0.38392308326035296},
        {2, 100, 0.74971887066344223}}},
  };
  return kCases;
}

TEST(ScheduleCompatibility, RandomAnd5sAnd2_5sDrawTheReferencesTheyAlwaysDrew) {
  for (const Case& k : cases()) {
    SCOPED_TRACE(std::string(k.schedule) + ", " + std::to_string(k.episode_steps) + " steps");
    EnvConfig c;
    c.valve = "valve1";
    c.schedule = k.schedule;
    c.episode_steps = k.episode_steps;
    auto env = make_env(c, "test");
    std::size_t next = 0;
    double expected = 0.0;
    auto check = [&](int episode, int step, double got) {
      if (next < k.changes.size() && k.changes[next].episode == episode &&
          k.changes[next].step == step)
        expected = k.changes[next++].reference;
      ASSERT_EQ(got, expected) << "episode " << episode << ", step " << step;
    };
    for (int e = 0; e < 3; ++e) {
      const Observation x = env->reset(e == 0 ? std::optional<uint64_t>(k.seed) : std::nullopt);
      check(e, 0, x[valve_obs::kReference]);
      for (int t = 1; t <= k.episode_steps; ++t)
        check(e, t, env->step(0.3).observation[valve_obs::kReference]);
    }
    EXPECT_EQ(next, k.changes.size());
  }
}

}  // namespace
}  // namespace valverl
