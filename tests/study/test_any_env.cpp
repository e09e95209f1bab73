// Everything after training takes any env, not only a valve: train, eval, a small sweep,
// stats, report and curves on the ARX model (experiments/td3_arx_valve1.yaml), each run
// keyed by its env's spec name and measured against its own guide.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "tests/common/run_cli.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

using testing::run_valverl;
using testing::write_file;

const std::string kExperiment =
    std::string(VALVERL_SOURCE_DIR) + "/experiments/td3_arx_valve1.yaml";
// A tiny budget of the shipped experiment.
const std::string kTiny =
    "--set episodes=3 --set 'agent.hidden=[8, 8]' --set agent.batch_size=16 "
    "--set agent.learning_starts=50 --set eval.every=1 --set eval.episodes=2";

nlohmann::json json_of(const std::string& text) {
  return nlohmann::json::parse(text.substr(text.find('{')));
}

TEST(AnyEnv, TrainEvalSweepStatsReportAndCurvesOnTheArxModel) {
  const fs::path d = testing::scratch_dir("any_env", "arx");
  auto r = run_valverl("train " + kExperiment + " " + kTiny + " --out " + (d / "run").string() +
                       " --quiet");
  ASSERT_EQ(r.code, 0) << r.text;

  // eval builds the env from the section as written, the options over it.
  r = run_valverl("eval --env " + kExperiment + " --controller pi --json");
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_EQ(json_of(r.text)["env"], "arx(valve1)");
  EXPECT_FALSE(json_of(r.text).contains("valve"));
  r = run_valverl("eval --policy " + (d / "run").string() + " --env " +
                  (d / "run" / "config.yaml").string() + " --schedule 5s --episodes 1 --json");
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_EQ(json_of(r.text)["steps"], 400);  // the 5 s schedule's 20 s, not training's 100
  // --guide-set configures the guide: the design gains are not the preset's.
  r = run_valverl("eval --env " + kExperiment + " --controller pi --guide-set gains=design --json");
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_NE(json_of(r.text)["controller"], "pi(r0=-2.2800, r1=1.8300)");
  r = run_valverl("eval --env " + kExperiment + " --guide-set no_such_key=1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.text.find("key 'controller.no_such_key': unknown key"), std::string::npos) << r.text;

  // A sweep: its runs are keyed arx(valve1), evaluated on their own env section.
  const std::string sweep =
      write_file(d / "s.yaml", "name: arx\nexperiments: [" + kExperiment +
                                   "]\nseeds: [0, 10]\nset: [episodes=3, 'agent.hidden=[8, 8]', "
                                   "agent.batch_size=16, agent.learning_starts=50, eval.every=1, "
                                   "eval.episodes=2]\nevaluations: [{name: track5s, schedule: 5s, "
                                   "episodes: 1}]\n");
  const fs::path out = d / "o";
  r = run_valverl("sweep " + sweep + " --out " + out.string() + " --dry-run");
  ASSERT_EQ(r.code, 0) << r.text;
  for (const auto& job : json_of(r.text)["jobs"]) {
    EXPECT_EQ(job["tags"]["valve"], "arx(valve1)") << job.dump();
    const auto args = job["args"].get<std::vector<std::string>>();
    EXPECT_EQ(std::find(args.begin(), args.end(), "--valve"), args.end()) << job.dump();
    EXPECT_EQ(std::find(args.begin(), args.end(), "--output-noise"), args.end()) << job.dump();
  }
  r = run_valverl("sweep " + sweep + " --out " + out.string() + " --jobs 2");
  ASSERT_EQ(r.code, 0) << r.text;

  r = run_valverl("stats " + out.string() + " --json --resamples 200");
  ASSERT_EQ(r.code, 0) << r.text;
  const auto s = json_of(r.text);
  ASSERT_EQ(s["final"].size(), 2u) << s["final"].dump();  // selection and held-out
  for (const auto& f : s["final"]) EXPECT_EQ(f["valve"], "arx(valve1)");
  // The reference is the run's own guide (the env's preset PI), on the run's eval set.
  r = run_valverl("eval --env " +
                  (out / "runs" / "td3_arx_valve1__seed0" / "config.yaml").string() +
                  " --controller pi --episodes 2 --seed 1000 --json");
  ASSERT_EQ(r.code, 0) << r.text;
  ASSERT_EQ(s["sample_efficiency"].size(), 2u);
  EXPECT_EQ(s["sample_efficiency"][0]["pi_mse"].get<double>(),
            json_of(r.text)["mse"].get<double>());
  EXPECT_TRUE(s["sample_efficiency"][0]["oracle_mse"].is_null());  // no simulated valve
  ASSERT_EQ(s["safety"].size(), 2u);
  EXPECT_EQ(s["safety"][0]["valve"], "arx(valve1)");

  r = run_valverl("report " + out.string());
  ASSERT_EQ(r.code, 0) << r.text;
  std::ifstream in(out / "report" / "report.md");
  const std::string md((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(md.find("| TD3 | held-out 10 | arx(valve1) |"), std::string::npos) << md;

  r = run_valverl("curves " + (out / "runs").string() + " --json");
  ASSERT_EQ(r.code, 0) << r.text;
  const auto c = nlohmann::json::parse(r.text.substr(r.text.find('[')));
  ASSERT_FALSE(c.empty());
  for (const auto& g : c) EXPECT_EQ(g["valve"], "arx(valve1)") << g.dump().substr(0, 200);
}

// The reference a run's episodes to the PI are counted against is the run's own guide, not
// the valve's preset gains.
TEST(AnyEnv, StatsMeasureARunAgainstItsOwnGuide) {
  const fs::path d = testing::scratch_dir("any_env", "own_guide");
  write_file(d / "t.yaml",
             "name: t\nepisodes: 2\nenv: {valve: valve1}\n"
             "agent: {type: td3, hidden: [8, 8], batch_size: 16, learning_starts: 50}\n"
             "guide: {type: pi, gains: design}\neval: {every: 1, episodes: 2, seed: 1000}\n");
  const std::string sweep =
      write_file(d / "s.yaml", "name: s\nexperiments: [t.yaml]\nseeds: [0]\n");
  auto r = run_valverl("sweep " + sweep + " --out " + (d / "o").string());
  ASSERT_EQ(r.code, 0) << r.text;
  r = run_valverl("stats " + (d / "o").string() + " --json --no-oracle --resamples 100");
  ASSERT_EQ(r.code, 0) << r.text;
  const double reference = json_of(r.text)["sample_efficiency"][0]["pi_mse"];
  auto eval = [&](const std::string& gains) {
    const auto e =
        run_valverl("eval --valve valve1 --episodes 2 --seed 1000 --json --gains " + gains);
    EXPECT_EQ(e.code, 0) << e.text;
    return json_of(e.text)["mse"].get<double>();
  };
  EXPECT_EQ(reference, eval("design"));
  EXPECT_NE(reference, eval("preset"));
}

}  // namespace
}  // namespace valverl
