// Reference schedules (core/schedule.h, envs/schedules/): every registered one, then each
// one's own behaviour.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>

#include "core/schedule.h"
#include "tests/common/error_message.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

ScheduleContext context(int steps = 400, double lo = 0.1, double hi = 0.9) {
  ScheduleContext c;
  c.period_s = 0.05;
  c.episode_steps = steps;
  c.reference_min = lo;
  c.reference_max = hi;
  c.file = "test.yaml";
  c.key = "env.schedule";
  return c;
}

// The references of one episode, steps 0..episode_steps (the last one is what the final,
// truncated observation shows).
std::vector<double> episode(Schedule& s, Rng& rng, int steps) {
  std::vector<double> out;
  for (int t = 0; t <= steps; ++t) out.push_back(s.reference(t, rng));
  return out;
}
std::vector<double> episode(const std::string& spec, const ScheduleContext& ctx,
                            uint64_t seed = 1) {
  Rng rng(seed);
  return episode(*make_schedule(spec, ctx), rng, ctx.episode_steps);
}

std::string message(const std::function<void()>& f) {
  return testing::error_message(f, "(no ConfigError)");
}

fs::path write_file(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("valverl_schedules_" + name);
  std::ofstream(p) << text;
  return p;
}

// A schedule that needs a key without a default gets it here; every other one is built from
// its bare name. A new schedule with a required key fails below until it is added.
std::string bare_spec(const std::string& name) {
  static const fs::path csv = write_file("every.csv", "time,reference\n0,0.2\n1,0.8\n2.5,0.4\n");
  if (name == "csv") return "csv:" + csv.string();
  return name;
}

TEST(Schedules, TheRegistryHoldsTheDocumentedOnes) {
  const auto names = ScheduleRegistry::instance().names();
  const std::set<std::string> got(names.begin(), names.end());
  for (const char* n : {"random", "steps", "5s", "2.5s", "ramp", "sine", "chirp", "csv"})
    EXPECT_TRUE(got.count(n)) << n;
}

TEST(Schedules, EveryRegisteredScheduleStaysInRangeAndIsDeterministic) {
  std::ifstream doc_file(std::string(VALVERL_SOURCE_DIR) + "/docs/schedules.md");
  const std::string docs((std::istreambuf_iterator<char>(doc_file)), {});
  for (const std::string& name : ScheduleRegistry::instance().names()) {
    SCOPED_TRACE(name);
    EXPECT_NE(docs.find("`" + name), std::string::npos) << "docs/schedules.md does not describe it";
    for (const ScheduleContext& ctx : {context(400), context(100, 0.2, 0.85)}) {
      const std::string spec = bare_spec(name);
      auto s = make_schedule(spec, ctx);
      EXPECT_FALSE(s->describe().empty());
      Rng rng(7), rng_again(7);
      const auto a = episode(*s, rng, ctx.episode_steps);
      const auto b = episode(*make_schedule(spec, ctx), rng_again, ctx.episode_steps);
      EXPECT_EQ(a, b) << "same rng, same references";
      for (std::size_t t = 0; t < a.size(); ++t) {
        ASSERT_TRUE(std::isfinite(a[t])) << "step " << t;
        ASSERT_GE(a[t], ctx.reference_min) << "step " << t;
        ASSERT_LE(a[t], ctx.reference_max) << "step " << t;
      }
      // Its resolved config is a spec that builds the same schedule.
      const YAML::Node resolved = s->resolved_config();
      ASSERT_TRUE(resolved.IsMap());
      ASSERT_TRUE(resolved["type"]);
      Rng rng_resolved(7);
      EXPECT_EQ(episode(*make_schedule(resolved, ctx), rng_resolved, ctx.episode_steps), a)
          << yaml_to_string(resolved);
      // A second episode restarts the schedule: a deterministic one repeats itself, a random
      // one draws afresh from the stream.
      const bool random = episode(spec, ctx, 1) != episode(spec, ctx, 2);
      const auto second = episode(*s, rng, ctx.episode_steps);
      EXPECT_EQ(second == a, !random);
    }
    // Unknown keys are errors naming the key path.
    EXPECT_NE(message([&] {
                make_schedule(bare_spec(name) + ",no_such_key=1", context());
              }).find("env.schedule"),
              std::string::npos);
  }
}

// Only a schedule whose references depend on the generator may draw from it: the others
// leave the env's reference stream as they found it.
TEST(Schedules, DeterministicSchedulesNeverTouchTheGenerator) {
  for (const std::string& name : ScheduleRegistry::instance().names()) {
    SCOPED_TRACE(name);
    auto s = make_schedule(bare_spec(name), context());
    Rng rng(11);
    const Rng::State before = rng.state();
    bool drew = false;
    for (int t = 0; t <= 400; ++t) {
      s->reference(t, rng);
      drew = drew || rng.state().s != before.s;
    }
    EXPECT_EQ(drew,
              episode(bare_spec(name), context(), 1) != episode(bare_spec(name), context(), 2));
  }
}

// ---- steps, random and their aliases --------------------------------------------------------

TEST(Schedules, StepsDrawsANewReferenceEveryPeriod) {
  for (const auto& [spec, every] : std::map<std::string, int>{{"steps:1.5s", 30},
                                                              {"steps:0.05s", 1},
                                                              {"steps:200ms", 4},
                                                              {"steps:5s", 100},
                                                              {"steps:2.5s", 50}}) {
    SCOPED_TRACE(spec);
    const auto r = episode(spec, context(400));
    for (int t = 1; t <= 400; ++t) {
      if (t % every == 0)
        EXPECT_NE(r[t], r[t - 1]) << "step " << t;
      else
        EXPECT_EQ(r[t], r[t - 1]) << "step " << t;
    }
  }
  // One uniform draw per change, in order, from the caller's generator.
  Rng rng(5);
  const auto r = episode("steps:1.5s", context(90), 5);
  EXPECT_EQ(r[0], rng.uniform(0.1, 0.9));
  EXPECT_EQ(r[30], rng.uniform(0.1, 0.9));
  EXPECT_EQ(r[60], rng.uniform(0.1, 0.9));
  EXPECT_EQ(r[90], rng.uniform(0.1, 0.9));
}

TEST(Schedules, TheOldNamesAreAliasesOfSteps) {
  EXPECT_EQ(episode("5s", context(400)), episode("steps:5s", context(400)));
  EXPECT_EQ(episode("2.5s", context(400)), episode("steps:2.5s", context(400)));
  EXPECT_EQ(episode("steps", context(400)), episode("steps:5s", context(400)));
  EXPECT_EQ(make_schedule("2.5s", context())->describe(), "steps:2.5s");
  EXPECT_NE(message([] { make_schedule("5s:2s", context()); }).find("takes no argument"),
            std::string::npos);
}

TEST(Schedules, RandomHoldsOneReferencePerEpisode) {
  const auto r = episode("random", context(100));
  for (int t = 1; t < 100; ++t) EXPECT_EQ(r[t], r[0]);
  EXPECT_NE(r[100], r[0]);  // drawn after the last step (test_schedule_compat.cpp)
  EXPECT_EQ(episode("random", context(100)), episode("steps:5s", context(100)));
}

TEST(Schedules, StepsRejectsAPeriodThatIsNoWholeNumberOfSamples) {
  const std::string m = message([] { make_schedule("steps:0.12s", context()); });
  EXPECT_NE(m.find("test.yaml: key 'env.schedule.period_s': value 0.12s is not a whole number"),
            std::string::npos)
      << m;
  EXPECT_NE(message([] { make_schedule("steps:0s", context()); }).find("period_s"),
            std::string::npos);
  EXPECT_NE(
      message([] { make_schedule("steps:fast", context()); }).find("value 'fast' is not a number"),
      std::string::npos);
}

// ---- sine, chirp, ramp ------------------------------------------------------------------------

TEST(Schedules, SineSpansItsBandWithItsPeriod) {
  // Period 4 s = 80 samples: the peaks fall on samples 20 and 60.
  const auto r = episode("sine:4s", context(400));
  EXPECT_NEAR(r[0], 0.5, 1e-12);
  EXPECT_NEAR(r[20], 0.9, 1e-12);
  EXPECT_NEAR(r[60], 0.1, 1e-12);
  for (int t = 0; t + 80 <= 400; ++t) EXPECT_NEAR(r[t + 80], r[t], 1e-12) << t;
  EXPECT_NEAR(*std::max_element(r.begin(), r.end()), 0.9, 1e-12);
  EXPECT_NEAR(*std::min_element(r.begin(), r.end()), 0.1, 1e-12);

  const auto band = episode("sine:4s,low=0.3,high=0.6,phase_deg=90", context(400));
  EXPECT_NEAR(band[0], 0.6, 1e-12);
  EXPECT_NEAR(band[40], 0.3, 1e-12);
  for (double y : band) {
    EXPECT_GE(y, 0.3);
    EXPECT_LE(y, 0.6);
  }
  // The band must lie in the task's reference range.
  const std::string m = message([] { make_schedule("sine:4s,low=0.05", context()); });
  EXPECT_NE(m.find("key 'env.schedule.low': value 0.05 is below the reference range [0.1, 0.9]"),
            std::string::npos)
      << m;
  EXPECT_NE(message([] { make_schedule("sine:0.05s", context()); }).find("Nyquist"),
            std::string::npos);
}

TEST(Schedules, SineRandomPhaseDrawsOncePerEpisode) {
  Rng rng(9), expected(9);
  auto s = make_schedule("sine:2s,random_phase=true", context(40));
  const double phase = expected.uniform(0.0, 2.0 * 3.14159265358979323846);
  EXPECT_NEAR(s->reference(0, rng), 0.5 + 0.4 * std::sin(phase), 1e-12);
  EXPECT_EQ(rng.state().s, expected.state().s);
  EXPECT_NEAR(s->reference(10, rng),
              0.5 + 0.4 * std::sin(2 * 3.14159265358979323846 * 0.25 + phase), 1e-12);
  EXPECT_EQ(rng.state().s, expected.state().s);  // no draw after step 0
}

TEST(Schedules, ChirpSweepsItsFrequency) {
  // f from 0.25 to 1.25 Hz over 4 s: phase(tau) = 2 pi (0.25 tau + tau^2 / 8).
  const auto r = episode("chirp:4s,f0_hz=0.25,f1_hz=1.25", context(160));
  const double pi = 3.14159265358979323846;
  for (int t : {0, 7, 40, 80}) {
    const double tau = t * 0.05;
    EXPECT_NEAR(r[t], 0.5 + 0.4 * std::sin(2 * pi * (0.25 * tau + tau * tau / 8)), 1e-12) << t;
  }
  // After the sweep: 1.25 Hz, a period of 16 samples.
  for (int t = 80; t + 16 <= 160; ++t) EXPECT_NEAR(r[t + 16], r[t], 1e-9) << t;
  const std::string m = message([] { make_schedule("chirp,f1_hz=11", context()); });
  EXPECT_NE(m.find("key 'env.schedule.f1_hz': value 11 is above the Nyquist frequency 10 Hz"),
            std::string::npos)
      << m;
}

TEST(Schedules, RampIsLinearThenHoldsRestartsOrReverses) {
  const auto hold = episode("ramp", context(100));  // over the episode, from 0.1 to 0.9
  for (int t = 0; t <= 100; ++t) EXPECT_NEAR(hold[t], 0.1 + 0.8 * t / 100.0, 1e-12) << t;
  const auto down = episode("ramp:1s,from=0.7,to=0.3", context(40));
  EXPECT_NEAR(down[10], 0.5, 1e-12);
  EXPECT_NEAR(down[20], 0.3, 1e-12);
  EXPECT_NEAR(down[40], 0.3, 1e-12);
  const auto saw = episode("ramp:1s,after=restart", context(40));
  EXPECT_NEAR(saw[30], saw[10], 1e-12);
  EXPECT_NEAR(saw[20], 0.1, 1e-12);
  const auto tri = episode("ramp:1s,after=reverse", context(40));
  EXPECT_NEAR(tri[20], 0.9, 1e-12);
  EXPECT_NEAR(tri[30], 0.5, 1e-12);
  EXPECT_NEAR(tri[40], 0.1, 1e-12);
  EXPECT_NE(message([] {
              make_schedule("ramp,after=bounce", context());
            }).find("value 'bounce' is not one of {hold, restart, reverse}"),
            std::string::npos);
}

// ---- csv ------------------------------------------------------------------------------------

TEST(Schedules, CsvInterpolatesBetweenRows) {
  const fs::path f =
      write_file("traj.csv", "# a test trajectory\ntime,reference\n0.5,0.2\n1.5,0.6\n\n2.0, 0.4\n");
  const auto lin = episode("csv:" + f.string(), context(60));
  EXPECT_DOUBLE_EQ(lin[0], 0.2);     // before the first row: the first reference
  EXPECT_DOUBLE_EQ(lin[10], 0.2);    // t = 0.5 s
  EXPECT_NEAR(lin[20], 0.4, 1e-12);  // t = 1.0 s, half-way to 0.6
  EXPECT_NEAR(lin[30], 0.6, 1e-12);
  EXPECT_NEAR(lin[35], 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(lin[60], 0.4);  // after the last row: the last reference
  YAML::Node mapping;
  mapping["type"] = "csv";
  mapping["file"] = f.string();
  mapping["interpolation"] = "previous";
  Rng rng;
  const auto prev = episode(*make_schedule(mapping, context(60)), rng, 60);
  EXPECT_DOUBLE_EQ(prev[29], 0.2);
  EXPECT_DOUBLE_EQ(prev[30], 0.6);
  EXPECT_DOUBLE_EQ(prev[39], 0.6);
  EXPECT_DOUBLE_EQ(prev[40], 0.4);
}

TEST(Schedules, ABadCsvFileIsNamedWithItsLine) {
  auto error = [](const std::string& name, const std::string& text) {
    const fs::path f = write_file(name, text);
    return message([&] { make_schedule("csv:" + f.string(), context()); });
  };
  std::string m = error("words.csv", "time,reference\n0,0.2\n1,high\n");
  EXPECT_NE(m.find("words.csv: line 3: expected two numbers 'time,reference', got '1,high'"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("key 'env.schedule' in test.yaml"), std::string::npos) << m;
  m = error("order.csv", "0,0.2\n1,0.3\n1,0.4\n");
  EXPECT_NE(m.find("order.csv: line 3: time 1 is not after the previous row's 1"),
            std::string::npos)
      << m;
  m = error("range.csv", "0,0.2\n1,0.95\n");
  EXPECT_NE(m.find("range.csv: line 2: reference 0.95 is outside the reference range [0.1, 0.9]"),
            std::string::npos)
      << m;
  m = error("three.csv", "0,0.2,0.3\n");
  EXPECT_NE(m.find("three.csv: line 1: expected two numbers"), std::string::npos) << m;
  m = error("empty.csv", "time,reference\n# nothing\n");
  EXPECT_NE(m.find("empty.csv: no time,reference rows"), std::string::npos) << m;
  m = message([] { make_schedule("csv:/no/such/file.csv", context()); });
  EXPECT_NE(m.find("/no/such/file.csv: cannot open the file"), std::string::npos) << m;
  m = message([] { make_schedule("csv", context()); });
  EXPECT_NE(m.find("key 'env.schedule.file': is missing"), std::string::npos) << m;
}

// ---- the grammar ----------------------------------------------------------------------------

TEST(Schedules, StringAndMappingSpecsAgree) {
  const YAML::Node mapping = YAML::Load("{type: sine, period_s: 3, low: 0.3, high: 0.7}");
  Rng rng;
  const auto from_mapping = episode(*make_schedule(mapping, context()), rng, 400);
  EXPECT_EQ(episode("sine:3s,low=0.3,high=0.7", context()), from_mapping);
  EXPECT_EQ(episode(" sine : 3000ms , low = 0.3 , high=0.7", context()), from_mapping);
  EXPECT_EQ(episode("sine,period_s=3,low=0.3,high=0.7", context()), from_mapping);
  EXPECT_EQ(episode("{type: sine, period_s: 3, low: 0.3, high: 0.7}", context()), from_mapping);
  Rng rng2;
  EXPECT_EQ(episode(*make_schedule(YAML::Load("sine:3s,low=0.3,high=0.7"), context()), rng2, 400),
            from_mapping);  // a YAML scalar is a string spec
}

TEST(Schedules, BadSpecsSayWhatIsAllowed) {
  std::string m = message([] { make_schedule("bogus:1s", context()); });
  EXPECT_NE(m.find("test.yaml: key 'env.schedule': unknown schedule 'bogus' (registered: "),
            std::string::npos)
      << m;
  for (const auto& n : ScheduleRegistry::instance().names())
    EXPECT_NE(m.find(n), std::string::npos) << n;
  m = message([] { make_schedule("random:3", context()); });
  EXPECT_NE(m.find("schedule 'random' takes no argument"), std::string::npos) << m;
  m = message([] { make_schedule("sine:4s,period_s=2", context()); });
  EXPECT_NE(m.find("'period_s' is given twice"), std::string::npos) << m;
  m = message([] { make_schedule("sine:4s,low", context()); });
  EXPECT_NE(m.find("expected key=value after ','"), std::string::npos) << m;
  m = message([] { make_schedule("sine:", context()); });
  EXPECT_NE(m.find("nothing after ':'"), std::string::npos) << m;
  m = message([] { make_schedule("sine:4s,amplitude=0.3", context()); });
  EXPECT_NE(m.find("key 'env.schedule.amplitude': unknown key (known keys here: "),
            std::string::npos)
      << m;
  m = message([] { make_schedule(YAML::Load("{period_s: 4}"), context()); });
  EXPECT_NE(m.find("needs `type:`"), std::string::npos) << m;
  m = message([] { make_schedule(YAML::Load("{type: sine, period_s: [4]}"), context()); });
  EXPECT_NE(m.find("key 'env.schedule.period_s': expected a single value"), std::string::npos) << m;
}

}  // namespace
}  // namespace valverl

namespace valverl {
namespace {

// A schedule dates its samples by the env's period: a caller that never set it is told so,
// with the file and key of the spec, instead of getting some other env's period.
TEST(Schedules, AContextWithoutAPeriodIsRefused) {
  ScheduleContext c = context();
  c.period_s = std::numeric_limits<double>::quiet_NaN();
  c.file = "exp.yaml";
  c.key = "eval.schedule";
  for (const std::string spec : {"random", "sine:4s", "{type: ramp}"}) {
    const std::string m = message([&] { make_schedule(spec, c); });
    EXPECT_NE(m.find("exp.yaml: key 'eval.schedule': built without a control period"),
              std::string::npos)
        << spec << ": " << m;
  }
  EXPECT_NE(message([] { make_schedule("random", ScheduleContext{}); }).find("control period"),
            std::string::npos);
}

}  // namespace
}  // namespace valverl
