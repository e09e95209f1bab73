// The command line as a user meets it: exit codes and messages of the real binary.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/run_log.h"
#include "tests/common/run_cli.h"

namespace {

using Output = valverl::testing::CliOutput;
Output run(const std::string& args) { return valverl::testing::run_valverl(args); }

TEST(Cli, VersionAndHelp) {
  EXPECT_EQ(run("--version").code, 0);
  const Output help = run("--help");
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.text.find("eval"), std::string::npos);
  const Output eval_help = run("eval --help");
  EXPECT_EQ(eval_help.code, 0);
  EXPECT_NE(eval_help.text.find("--schedule"), std::string::npos);
  EXPECT_NE(run("frobnicate").code, 0);
}

// A --set value keeps its commas (cxxopts would split it into broken overrides).
TEST(Cli, SetValuesKeepTheirCommas) {
  const auto dir = std::filesystem::temp_directory_path() / "valverl_test_cli_commas";
  std::filesystem::remove_all(dir);
  const Output o = run("train " + std::string(VALVERL_SOURCE_DIR) +
                       "/experiments/td3_valve1.yaml --episodes 1 --set agent.hidden=[16,8] "
                       "--set eval.episodes=1 --out " +
                       dir.string() + " --quiet");
  ASSERT_EQ(o.code, 0) << o.text;
  const YAML::Node config = YAML::LoadFile((dir / "config.yaml").string());
  EXPECT_EQ(config["agent"]["hidden"].as<std::vector<int>>(), (std::vector<int>{16, 8}));
  std::filesystem::remove_all(dir);
}

// A policy that observed the supply (env.observe_supply) is evaluated observing it, whatever
// the valve named on the command line: its evaluation scores what its run's last one did.
TEST(Cli, EvalOfAPolicyObservesWhatItsRunObserved) {
  const auto dir = std::filesystem::temp_directory_path() / "valverl_test_cli_supply";
  std::filesystem::remove_all(dir);
  Output o = run("train " + std::string(VALVERL_SOURCE_DIR) +
                 "/experiments/td3_valve1.yaml --episodes 12 --set env.valve=valve1_vehicle "
                 "--set env.observe_supply=true --set eval.every=12 --set eval.episodes=2 --out " +
                 dir.string() + " --quiet");
  ASSERT_EQ(o.code, 0) << o.text;
  const auto logged = YAML::LoadFile((dir / "config.yaml").string());
  ASSERT_TRUE(logged["env"]["observe_supply"].as<bool>());
  o = run("eval --policy " + dir.string() +
          " --valve valve1_vehicle --schedule random --episodes 2 --seed 1000 --json");
  ASSERT_EQ(o.code, 0) << o.text;
  const auto j = nlohmann::json::parse(o.text.substr(o.text.find('{')));
  EXPECT_EQ(j["mse"].get<double>(),
            valverl::read_column((dir / "run.h5").string(), "tables/eval/mse").back());
  // Without --env or --valve, the env the run was trained on (not valve1): the same score.
  o = run("eval --policy " + dir.string() + " --schedule random --episodes 2 --seed 1000 --json");
  ASSERT_EQ(o.code, 0) << o.text;
  const auto k = nlohmann::json::parse(o.text.substr(o.text.find('{')));
  EXPECT_EQ(k["valve"], "valve1_vehicle");
  EXPECT_EQ(k["mse"].get<double>(), j["mse"].get<double>());
  std::filesystem::remove_all(dir);
}

// A guide with memory (the pid's derivative filter) is appended to the observation in eval as in
// training: a pid-guided run's evaluation scores what its run's last one did, and the pid runs
// as a controller.
TEST(Cli, EvalAppendsAGuidesMemoryAsTrainingDid) {
  const auto dir = std::filesystem::temp_directory_path() / "valverl_test_cli_pid";
  std::filesystem::remove_all(dir);
  const std::string yaml = std::string(VALVERL_SOURCE_DIR) + "/experiments/pirl_pid_arx.yaml";
  Output o = run("train " + yaml + " --episodes 3 --set eval.every=3 --set eval.episodes=2 --out " +
                 dir.string() + " --quiet");
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("eval --policy " + dir.string() + " --schedule random --episodes 2 --seed 1000 --json");
  ASSERT_EQ(o.code, 0) << o.text;
  const auto j = nlohmann::json::parse(o.text.substr(o.text.find('{')));
  EXPECT_EQ(j["mse"].get<double>(),
            valverl::read_column((dir / "run.h5").string(), "tables/eval/mse").back());
  o = run("eval --env " + yaml + " --controller pid --schedule 5s --episodes 1 --json");
  EXPECT_EQ(o.code, 0) << o.text;
  std::filesystem::remove_all(dir);
}

// A run on the ARX model observes the valve's entries under their generic names (reference,
// previous_output, output, previous_control): the board computes the same observation.
TEST(Cli, ExportTakesARunOnTheArxModel) {
  const auto dir = std::filesystem::temp_directory_path() / "valverl_test_cli_export_arx";
  std::filesystem::remove_all(dir);
  Output o = run("train " + std::string(VALVERL_SOURCE_DIR) +
                 "/experiments/td3_arx_valve1.yaml --episodes 2 --set eval.episodes=1 --out " +
                 dir.string() + " --quiet");
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("export " + dir.string() + " --target avr --out " + (dir / "arx.model").string());
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_TRUE(std::filesystem::exists(dir / "arx.model")) << o.text;
  std::filesystem::remove_all(dir);
}

TEST(Cli, BadInputsExitNonZeroWithClearMessages) {
  Output o = run("eval --valve valve9 --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("valve 'valve9'"), std::string::npos) << o.text;
  o = run("eval --valve valve1 --schedule 3s --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(
      o.text.find("command line: key 'schedule': unknown schedule '3s' (registered: 2.5s, 5s, "),
      std::string::npos)
      << o.text;
  o = run("eval --valve valve1 --schedule steps:0.12s --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("key 'schedule.period_s': value 0.12s is not a whole number"),
            std::string::npos)
      << o.text;
  o = run("eval --valve valve1 --controller lqr --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("unknown guide 'lqr' (registered: "), std::string::npos) << o.text;
  o = run("eval --valve valve1 --output-noise 2 --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("key 'noise.output_std': value 2 is out of range [0, 1]"),
            std::string::npos)
      << o.text;
  o = run("eval --valve valve1 --episodes 0");
  EXPECT_EQ(o.code, 2);
  o = run("tune --a 1.2 --b1 -0.1 --b2 -0.1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("--a"), std::string::npos);

  const auto dir = std::filesystem::temp_directory_path();
  const auto bad = (dir / "valverl_bad_valve.yaml").string();
  std::ofstream(bad) << "name: bad\nplant:\n  viscous: -3\n";
  o = run("eval --valve " + bad + " --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find(bad + ": key 'plant.viscous': value -3 is out of range [0, 10]"),
            std::string::npos)
      << o.text;
  std::ofstream(bad) << "name: bad\nplant: [1, 2\n";
  o = run("eval --valve " + bad + " --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("malformed YAML"), std::string::npos) << o.text;
  const auto env = (dir / "valverl_bad_env.yaml").string();
  std::ofstream(env) << "env:\n  valve: valve1\n  sheduel: 5s\n";
  o = run("eval --env " + env + " --episodes 1");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find(env + ": key 'env.sheduel': unknown key"), std::string::npos) << o.text;
}

TEST(Cli, EvalJsonHasThePromisedKeysAndIsDeterministic) {
  const Output a = run("eval --valve valve2 --schedule 2.5s --episodes 2 --seed 9 --json");
  ASSERT_EQ(a.code, 0) << a.text;
  const auto j = nlohmann::json::parse(a.text);
  for (const char* k : {"mse", "l2", "mean_cost"}) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_GT(j["mse"].get<double>(), 0.0);
  EXPECT_EQ(run("eval --valve valve2 --schedule 2.5s --episodes 2 --seed 9 --json").text, a.text);
}

// Any registered schedule spec, not only the paper's three names.
TEST(Cli, EvalTakesAnyScheduleSpec) {
  const Output a = run("eval --valve valve1 --schedule steps:1.5s --episodes 1 --seed 3 --json");
  ASSERT_EQ(a.code, 0) << a.text;
  const auto j = nlohmann::json::parse(a.text);
  EXPECT_EQ(j["schedule"], "steps:1.5s");
  EXPECT_EQ(j["steps"], 400);
  const Output s =
      run("eval --valve valve1 --schedule sine:4s,low=0.3,high=0.7 --episodes 1 --json");
  ASSERT_EQ(s.code, 0) << s.text;
  // steps:5s is 5s, bit for bit.
  auto five = nlohmann::json::parse(
      run("eval --valve valve1 --schedule 5s --episodes 1 --seed 3 --json").text);
  auto steps = nlohmann::json::parse(
      run("eval --valve valve1 --schedule steps:5s --episodes 1 --seed 3 --json").text);
  EXPECT_EQ(steps["schedule"], "steps:5s");
  five.erase("schedule");
  steps.erase("schedule");
  EXPECT_EQ(five, steps);
}

TEST(Cli, IdentifyAndHysteresisJsonKeys) {
  Output o = run("identify --valve valve3 --json");
  ASSERT_EQ(o.code, 0) << o.text;
  auto j = nlohmann::json::parse(o.text);
  for (const char* k : {"a", "b1", "b2", "rmse"}) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_GT(j["a"].get<double>(), 0.5);
  o = run("hysteresis --valve valve2 --repeats 2 --json");
  ASSERT_EQ(o.code, 0) << o.text;
  j = nlohmann::json::parse(o.text);
  for (const char* k : {"closing_pwm", "max_gap", "up", "down"}) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["up"].size(), j["down"].size());
  o = run("hysteresis --valve valve3 --pwm-max 0.7");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("outside the valve's control range"), std::string::npos) << o.text;
}

TEST(Cli, TuneJson) {
  const Output o = run("tune --a 0.78 --b1 -0.18 --b2 -0.23 --json");
  ASSERT_EQ(o.code, 0) << o.text;
  const auto j = nlohmann::json::parse(o.text);
  EXPECT_LT(j["r0"].get<double>(), 0.0);
  EXPECT_NEAR(j["arx_rise_time_s"].get<double>(), 0.8, 0.051);
}

}  // namespace
