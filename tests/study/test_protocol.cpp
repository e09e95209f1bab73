// The study's seed protocol on a real tiny sweep: rows of stats and report pool one seed set
// (selection or held-out) and say which; the sweep file and the command line override the
// default sets.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "study/guide_comparison.h"
#include "study/protocol.h"
#include "study/report.h"
#include "study/study_stats.h"
#include "study/sweep.h"
#include "tests/common/error_message.h"
#include "tests/common/run_cli.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

using testing::write_file;

TEST(Protocol, SeedListsReadAndPrintAsAUserWritesThem) {
  EXPECT_EQ(parse_seed_list("10-12,3, 5", "x"), (std::vector<int>{3, 5, 10, 11, 12}));
  EXPECT_EQ(seed_list_text({12, 3, 10, 11, 5}), "3, 5, 10-12");
  EXPECT_EQ(seed_list_text(parse_seed_list(seed_list_text({0, 1, 2, 7}), "x")), "0-2, 7");
  for (const char* bad : {"", "a", "4-2", "1,,2", "-3", "99999999999"}) {
    const std::string e = testing::error_message([&] { parse_seed_list(bad, "--held-out-seeds"); });
    EXPECT_NE(e.find("--held-out-seeds: value '" + std::string(bad) + "'"), std::string::npos) << e;
  }
  const SeedProtocol p;  // the defaults: chosen on 0-4, reported on 10-19
  EXPECT_EQ(p.role(0), "selection");
  EXPECT_EQ(p.role(4), "selection");
  EXPECT_EQ(p.role(10), "held-out");
  EXPECT_EQ(p.role(19), "held-out");
  EXPECT_EQ(p.role(7), "other");
  const std::string e = testing::error_message(
      [] { make_protocol("0-4", "--selection-seeds", "3-12", "--held-out-seeds"); });
  EXPECT_NE(e.find("--held-out-seeds: seed 3 is also a selection seed (0-4)"), std::string::npos)
      << e;
}

TEST(Protocol, ASweepFileSetsItAndABadOneIsAClearError) {
  const fs::path d = testing::scratch_dir("protocol", "file");
  write_file(d / "t.yaml", "name: t\nagent: {type: td3}\n");
  const std::string ok = write_file(d / "ok.yaml",
                                    "name: s\nexperiments: [t.yaml]\nseeds: [0, 20]\n"
                                    "selection_seeds: 20\nheld_out_seeds: 0-3\n");
  const SweepConfig s = load_sweep(ok);
  EXPECT_EQ(s.protocol.selection, std::vector<int>{20});
  EXPECT_EQ(s.protocol.held_out, (std::vector<int>{0, 1, 2, 3}));
  const Manifest m = expand_sweep(s, ok, (d / "o").string(), {});
  EXPECT_EQ(m.to_json()["protocol"]["held_out_seeds"], (std::vector<int>{0, 1, 2, 3}));
  const std::string overlap = write_file(
      d / "bad.yaml", "name: s\nexperiments: [t.yaml]\nselection_seeds: 0-4\nheld_out_seeds: 4\n");
  std::string e = testing::error_message([&] { load_sweep(overlap); });
  EXPECT_NE(e.find(overlap + ": key 'held_out_seeds': seed 4 is also a selection seed"),
            std::string::npos)
      << e;
  const std::string bad =
      write_file(d / "bad2.yaml", "name: s\nexperiments: [t.yaml]\nselection_seeds: zero\n");
  e = testing::error_message([&] { load_sweep(bad); });
  EXPECT_NE(e.find(bad + ": key 'selection_seeds': value 'zero' is not a list of seeds"),
            std::string::npos)
      << e;
}

// The MSE an evaluation job of the sweep wrote.
double eval_mse(const fs::path& sweep_dir, const std::string& id) {
  std::ifstream in(sweep_dir / "evals" / (id + ".json"));
  return nlohmann::json::parse(in)["mse"].get<double>();
}

const nlohmann::json* find_row(const nlohmann::json& section, const std::string& agent,
                               const std::string& set) {
  for (const auto& e : section)
    if (e["agent"] == agent && e["seed_set"] == set) return &e;
  return nullptr;
}

TEST(Protocol, StatsAndReportNeverPoolSelectionAndHeldOutSeeds) {
  const fs::path d = testing::scratch_dir("protocol", "sweep");
  write_file(d / "t.yaml",
             "name: t\nepisodes: 2\nenv: {valve: valve1}\n"
             "agent: {type: td3, hidden: [8, 8], batch_size: 16, learning_starts: 50}\n"
             "eval: {every: 1, episodes: 1, seed: 1000}\n");
  const std::string sweep = write_file(d / "s.yaml",
                                       "name: s\nexperiments: [t.yaml]\nseeds: [0, 1, 10]\n"
                                       "evaluations: [{name: track5s, schedule: 5s, episodes: 1}]\n"
                                       "controllers: {types: [pi], valves: [valve1]}\n");
  const fs::path out = d / "o";
  auto r = testing::run_valverl("sweep " + sweep + " --out " + out.string() + " --jobs 2");
  ASSERT_EQ(r.code, 0) << r.text;

  StatsOptions o;
  o.reference_controllers = false;
  o.resamples = 200;
  const nlohmann::json s = sweep_statistics(out.string(), o);
  // Seeds 0 and 1 are selection, 10 held-out: two rows, each the mean of its own seeds only.
  const auto* sel = find_row(s["final"], "td3", "selection");
  const auto* held = find_row(s["final"], "td3", "held-out");
  ASSERT_TRUE(sel && held) << s["final"].dump();
  EXPECT_EQ((*sel)["seeds"], (std::vector<int>{0, 1}));
  EXPECT_EQ((*sel)["n"], 2);
  EXPECT_DOUBLE_EQ((*sel)["mean"].get<double>(),
                   (eval_mse(out, "t__seed0__track5s") + eval_mse(out, "t__seed1__track5s")) / 2);
  EXPECT_EQ((*held)["seeds"], std::vector<int>{10});
  EXPECT_EQ((*held)["mean"].get<double>(), eval_mse(out, "t__seed10__track5s"));
  const auto* pi = find_row(s["final"], "pi", kNoTrainingSeed);
  ASSERT_TRUE(pi);
  EXPECT_EQ((*pi)["seeds"].size(), 0u);
  for (const char* section : {"across_valves", "sample_efficiency", "safety", "cumulative_cost"}) {
    ASSERT_TRUE(find_row(s[section], "td3", "selection")) << section;
    ASSERT_TRUE(find_row(s[section], "td3", "held-out")) << section;
    // cumulative_cost keeps "seeds" as the count, its list in "seed_list"
    const auto& row = *find_row(s[section], "td3", "held-out");
    EXPECT_EQ(row[std::string(section) == "cumulative_cost" ? "seed_list" : "seeds"],
              std::vector<int>{10})
        << section;
  }
  EXPECT_EQ((*find_row(s["safety"], "td3", "selection"))["runs"].size(), 2u);
  // One comparison per scenario and seed set, each of its set's learners and the controllers.
  ASSERT_EQ(s["probabilities"].size(), 2u) << s["probabilities"].dump();
  for (const auto& p : s["probabilities"]) {
    EXPECT_TRUE(p["beats"].contains("td3") && p["beats"].contains("pi")) << p.dump();
    const std::vector<int> seeds =
        p["seed_set"] == "held-out" ? std::vector<int>{10} : std::vector<int>{0, 1};
    EXPECT_EQ(p["seeds"], seeds) << p.dump();
  }

  // The text form says it too, as does the report's every table.
  r = testing::run_valverl("stats " + out.string() + " --no-oracle --resamples 200");
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_NE(r.text.find("protocol: selection seeds 0-4, held-out seeds 10-19"), std::string::npos)
      << r.text;
  EXPECT_NE(r.text.find("selection 0-1"), std::string::npos) << r.text;
  EXPECT_NE(r.text.find("held-out 10"), std::string::npos) << r.text;
  const std::string md = build_report(out.string(), s, "valverl report").markdown;
  for (const char* row :
       {"| TD3 | selection 0-1 |", "| TD3 | held-out 10 |", "| PI | – |",
        "| TD3 | selection 0-1 | valve1 |", "| TD3 | held-out 10 | valve1 |",
        "| TD3 | valve1 | held-out 10 |", "Scenario `track5s`, held-out seeds 10:",
        "Scenario `track5s`, selection seeds 0-1:", "TD3 (held-out 10)"})
    EXPECT_NE(md.find(row), std::string::npos) << row << "\n" << md;

  // curves, which reads runs without a manifest, groups them by seed set too.
  r = testing::run_valverl("curves " + (out / "runs").string() + " --json");
  ASSERT_EQ(r.code, 0) << r.text;
  const auto curves = nlohmann::json::parse(r.text.substr(r.text.find('[')));
  ASSERT_EQ(curves.size(), 2u) << r.text.substr(0, 400);
  EXPECT_EQ(curves[0]["seed_set"], "held-out");
  EXPECT_EQ(curves[0]["seed_list"], std::vector<int>{10});
  EXPECT_EQ(curves[1]["seed_set"], "selection");
  EXPECT_EQ(curves[1]["seeds"], 2);

  // The command line's protocol over the sweep's: seeds 1 and 10 held out, 0 chosen on.
  r = testing::run_valverl("stats " + out.string() +
                           " --no-oracle --resamples 200 --json --selection-seeds 0 "
                           "--held-out-seeds 1,10");
  ASSERT_EQ(r.code, 0) << r.text;
  const auto cli = nlohmann::json::parse(r.text.substr(r.text.find('{')));
  ASSERT_TRUE(find_row(cli["final"], "td3", "held-out"));
  EXPECT_EQ((*find_row(cli["final"], "td3", "held-out"))["seeds"], (std::vector<int>{1, 10}));
  r = testing::run_valverl("stats " + out.string() + " --selection-seeds 0-4 --held-out-seeds 4");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.text.find("--held-out-seeds: seed 4 is also a selection seed"), std::string::npos)
      << r.text;

  // One comparison table from sweeps: a row per sweep x label x seed set, each run against
  // its own guide (here the same sweep twice: rows come from the sweeps, not a list).
  const fs::path cmp = d / "cmp";
  r = testing::run_valverl("report --compare " + out.string() + " " + out.string() + " --out " +
                           cmp.string());
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_NE(r.text.find("| s (valve1) | TD3 | held-out 10 | "), std::string::npos) << r.text;
  const auto c = nlohmann::json::parse(std::ifstream(cmp / "comparison.json"));
  ASSERT_EQ(c["rows"].size(), 4u) << c.dump();
  const auto& row = c["rows"][1];
  ASSERT_EQ(row["seed_set"], "held-out");
  const GuidedRun g = read_guided_run((out / "runs" / "t__seed10" / "run.h5").string());
  double cost = 0, guide = 0, worst = 0;
  for (std::size_t k = 0; k < g.train_cost.size(); ++k) {
    cost += g.train_cost[k];
    guide += g.guide_train_cost[k];
    worst = std::max(worst, cost / guide);
  }
  EXPECT_DOUBLE_EQ(row["cumulative_ratio_max"].get<double>(), worst);
  const double worst_eval =
      *std::max_element(g.eval_mse.begin(), g.eval_mse.end()) / g.guide_eval_mse;
  EXPECT_DOUBLE_EQ(row["worst_ratio"].get<double>(), worst_eval);
  EXPECT_EQ(row["runs_above_bound"], worst_eval > 1.2 ? 1 : 0);
  EXPECT_DOUBLE_EQ(row["tracking"]["track5s"]["mean"].get<double>(),
                   eval_mse(out, "t__seed10__track5s"));
  // 2 episodes: the costs to 50, 100 and 500 are not measured, the eval ratio is its last.
  for (const auto& t : row["cost_to"]) EXPECT_FALSE(t["measured"].get<bool>());
  EXPECT_DOUBLE_EQ(row["ratio_at"]["mean"].get<double>(), g.eval_mse.back() / g.guide_eval_mse);
  std::ifstream md_in(cmp / "comparison.md");
  const std::string md_cmp((std::istreambuf_iterator<char>(md_in)),
                           std::istreambuf_iterator<char>());
  EXPECT_NE(md_cmp.find("| · valve1 | TD3 | held-out 10 |"), std::string::npos) << md_cmp;
  r = testing::run_valverl("report --compare " + out.string() + " --out " + out.string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.text.find("is one of the compared sweeps"), std::string::npos) << r.text;

  // The sweep file's protocol, as its manifest records it: seed 10 chosen on, 0-1 held out.
  const std::string other =
      write_file(d / "s2.yaml",
                 "name: s\nexperiments: [t.yaml]\nseeds: [0, 1, 10]\nselection_seeds: 10\n"
                 "held_out_seeds: 0-1\nevaluations: [{name: track5s, schedule: 5s, episodes: 1}]\n"
                 "controllers: {types: [pi], valves: [valve1]}\n");
  const nlohmann::json m = expand_sweep(load_sweep(other), other, out.string(), {}).to_json();
  std::ofstream(out / "manifest.json") << m.dump();
  const nlohmann::json s2 = sweep_statistics(out.string(), o);
  ASSERT_TRUE(find_row(s2["final"], "td3", "held-out"));
  EXPECT_EQ((*find_row(s2["final"], "td3", "held-out"))["seeds"], (std::vector<int>{0, 1}));
  EXPECT_EQ((*find_row(s2["final"], "td3", "selection"))["seeds"], std::vector<int>{10});
}

}  // namespace
}  // namespace valverl
