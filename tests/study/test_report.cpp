// The report's pieces on their own: rows and columns from the sweep, the tables, the machine.
#include <gtest/gtest.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <fstream>
#include <string>

#include "study/report.h"

namespace valverl {
namespace {

nlohmann::json job(const std::string& kind, const nlohmann::json& tags) {
  return {{"kind", kind}, {"tags", tags}};
}

// A manifest as expand_sweep writes it: two experiments (their labels), then the controllers,
// each evaluated on two scenarios; the statistics hold the rows in their own (sorted) order.
nlohmann::json manifest() {
  nlohmann::json m = {{"jobs", nlohmann::json::array()}};
  for (const std::string label : {"td3", "pirl"}) {
    m["jobs"].push_back(job("train", {{"agent", label}, {"label", label}, {"valve", "valve1"}}));
    for (const std::string sc : {"track5s", "noisy"})
      m["jobs"].push_back(job("eval", {{"agent", label},
                                       {"label", label},
                                       {"valve", "valve1"},
                                       {"scenario", sc},
                                       {"schedule", "5s"},
                                       {"output_noise", sc == "noisy" ? 0.2 : 0.0},
                                       {"control_noise", 0.0}}));
  }
  for (const std::string type : {"pi", "oracle"})
    for (const std::string sc : {"track5s", "noisy"})
      m["jobs"].push_back(job(
          "eval", {{"agent", type}, {"valve", "valve1"}, {"scenario", sc}, {"schedule", "5s"}}));
  return m;
}

nlohmann::json stats() {
  nlohmann::json s = {{"final", nlohmann::json::array()}};
  double mse = 1e-3;
  for (const std::string a : {"oracle", "pi", "pirl", "td3"})
    for (const std::string sc : {"noisy", "track5s"})
      s["final"].push_back(
          {{"agent", a},
           {"valve", "valve1"},
           {"scenario", sc},
           {"mean", mse *= 1.5},
           {"ci_lo", mse},
           {"ci_hi", mse},
           {"n", 1},
           {"seed_set", a == "pi" || a == "oracle" ? "none" : "selection"},
           {"seeds", a == "pi" || a == "oracle" ? std::vector<int>{} : std::vector<int>{0}}});
  return s;
}

TEST(Report, RowsAndScenariosAreTheSweepsInItsOrder) {
  using Rows = std::vector<ReportRow>;
  EXPECT_EQ(
      report_rows(manifest(), stats()),
      (Rows{{"td3", "selection"}, {"pirl", "selection"}, {"pi", "none"}, {"oracle", "none"}}));
  EXPECT_EQ(report_scenarios(manifest(), stats()), (std::vector<std::string>{"track5s", "noisy"}));
  // A row the statistics hold that the manifest does not name comes last; a label of the
  // manifest without statistics is no row.
  nlohmann::json s = stats();
  s["final"].push_back({{"agent", "sac"},
                        {"valve", "valve1"},
                        {"scenario", "track5s"},
                        {"seed_set", "held-out"},
                        {"seeds", {10}}});
  s["final"].push_back({{"agent", "td3"},
                        {"valve", "valve1"},
                        {"scenario", "track5s"},
                        {"seed_set", "held-out"},
                        {"seeds", {10}}});
  nlohmann::json m = manifest();
  m["jobs"].push_back(job("train", {{"agent", "crossq"}, {"label", "crossq"}}));
  // A label's seed sets are rows of their own, selection first.
  EXPECT_EQ(report_rows(m, s), (Rows{{"td3", "selection"},
                                     {"td3", "held-out"},
                                     {"pirl", "selection"},
                                     {"pi", "none"},
                                     {"oracle", "none"},
                                     {"sac", "held-out"}}));
}

TEST(Report, TrackingTableHasOneRowPerLabelAndTheOraclesRatio) {
  const std::string t =
      tracking_table(stats(), report_rows(manifest(), stats()), "track5s", {"valve1"});
  const auto td3 = t.find("| TD3 | selection 0 |"), pirl = t.find("| PI-RL | selection 0 |"),
             pi = t.find("| PI | – |"), oracle = t.find("| oracle (MPC) | – |");
  ASSERT_NE(td3, std::string::npos) << t;
  EXPECT_LT(td3, pirl);
  EXPECT_LT(pirl, pi);
  EXPECT_LT(pi, oracle);
  EXPECT_NE(t.find("× oracle"), std::string::npos) << t;
  // A scenario the statistics lack has no rows.
  EXPECT_EQ(tracking_table(stats(), {{"td3", "selection"}}, "absent", {"valve1"}).find("| TD3 |"),
            std::string::npos);
}

TEST(Report, ProbabilitiesAreBetweenTheSweepsOwnRows) {
  nlohmann::json s = stats();
  s["probabilities"] = {{{"scenario", "track5s"},
                         {"seed_set", "held-out"},
                         {"seeds", {10, 11, 12}},
                         {"beats", {{"sac", {{"pi", 0.75}}}, {"pi", {{"sac", 0.25}}}}},
                         {"mse_over_oracle", {{"sac", 1.5}}}}};
  // A row of another seed set is no row of this comparison.
  const std::string t =
      probability_table(s, {{"sac", "selection"}, {"sac", "held-out"}, {"pi", "none"}});
  EXPECT_NE(t.find("Scenario `track5s`, held-out seeds 10-12:"), std::string::npos) << t;
  EXPECT_NE(t.find("| P(row beats column) | SAC | PI | MSE / oracle's |"), std::string::npos) << t;
  EXPECT_NE(t.find("| SAC | – | 0.75 | 1.50 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| PI | 0.25 | – | – |"), std::string::npos) << t;
}

TEST(Report, MachineIsReadWithoutAShell) {
  const std::string m = machine_description();
  utsname u{};
  ASSERT_EQ(uname(&u), 0);
  EXPECT_EQ(m.rfind(std::to_string(sysconf(_SC_NPROCESSORS_ONLN)) + " cores (", 0), 0u) << m;
  EXPECT_NE(m.find(std::string(u.sysname) + " " + u.release), std::string::npos) << m;
  EXPECT_NE(m.find("GiB memory"), std::string::npos) << m;
  // The model name is /proc/cpuinfo's, where the kernel gives one.
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) {
      const std::string model = line.substr(line.find_first_not_of(" \t", line.find(':') + 1));
      EXPECT_NE(m.find("(" + model + ")"), std::string::npos) << m;
      break;
    }
}

}  // namespace
}  // namespace valverl
