// Recording on the bench and fitting, through the firmware in the loop: the real firmware in
// simavr drives a simulated valve the fit is not told (valve 1 with its friction, spring,
// latency, inertia and damping moved), `valverl board record` logs the paper's experiments
// over the serial link, and `valverl fit` recovers that valve from the logs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "envs/fitting.h"
#include "envs/valve_params.h"
#include "tests/common/moved_valve.h"
#include "tests/common/run_cli.h"
#include "tests/fil/emulator.h"

namespace valverl {
namespace {

using testing::run_valverl;
using testing_bench::Emulator;

// Valve 1 moved (tests/common/moved_valve.h), written as a valve file.
std::string write_moved_valve(const std::string& path) {
  const ValveParams v = testing::moved_valve(load_valve("valve1"));
  std::ofstream(path) << fitted_valve_yaml(v, "# valve 1 moved, for the fit's emulator test\n");
  return path;
}

// The emulator's plant has no latency of its own: the delay is the firmware's and the line's
// (6.9 ms, Fil.ArxIdentifiedOnTheEmulatedBench) plus this on the host-to-board bytes, so that
// the whole is the moved valve's latency_s (25.27 ms).
constexpr const char* kLinkDelayMs = "18.4";

std::string record(const std::string& valve, const std::string& experiment, const std::string& out,
                   int repeats, const std::string& seed) {
  Emulator emu({valve, 1.0, false, "", {"--seed", seed, "--link-delay-ms", kLinkDelayMs}});
  const auto r =
      run_valverl("board record --port " + emu.pty() + " --valve " + valve + " --experiment " +
                  experiment + " --repeats " + std::to_string(repeats) + " --out " + out);
  EXPECT_EQ(r.code, 0) << r.text;
  return out;
}

TEST(FilFit, BoardRecordLogsFitBackTheEmulatedValve) {
  REQUIRE_EMULATOR();
  const auto dir = testing::scratch_dir("filfit", "record");
  const std::string valve = write_moved_valve((dir / "moved.yaml").string());
  const std::string prbs = record(valve, "prbs", (dir / "prbs.h5").string(), 1, "3");
  const std::string stair = record(valve, "staircase", (dir / "stair.h5").string(), 2, "4");
  const std::string steps = record(valve, "steps", (dir / "steps.h5").string(), 1, "5");
  // More tracking runs, each a fresh emulator and so a fresh trial of the valve (its friction
  // level and winding temperature): one trial's RMSE spreads widely about its mean.
  std::string more_steps;
  for (const char* seed : {"6", "7", "8"})
    more_steps +=
        " --validate " +
        record(valve, "steps", (dir / ("steps" + std::string(seed) + ".h5")).string(), 1, seed);
  // The logs are the run-log format the simulator's commands write.
  const ValveLog p = read_valve_log(prbs), s = read_valve_log(stair), t = read_valve_log(steps);
  EXPECT_EQ(p.experiment, "prbs");
  EXPECT_EQ(s.experiment, "staircase");
  EXPECT_EQ(s.episodes.size(), 2u);
  EXPECT_EQ(t.experiment, "steps");

  const std::string fitted = (dir / "fitted.yaml").string();
  const auto r = run_valverl("fit " + prbs + " " + stair + " --validate " + steps + more_steps +
                             " --base valve1 --truth " + valve + " --out " + fitted +
                             " --starts 2 --noise-seeds 4 --no-plot --json");
  ASSERT_EQ(r.code, 0) << r.text;
  const auto j = nlohmann::json::parse(r.text.substr(r.text.find('{')));
  // The spring is what these logs pin down through the firmware (docs/fitting.md, "Through
  // the emulator"): within 15 % of the emulated valve's.
  int checked = 0;
  for (const auto& par : j["parameters"]) {
    const std::string name = par["name"];
    std::printf("[ measured ] %s: fitted %s, true %g\n", name.c_str(), par["value"].dump().c_str(),
                par["true"].get<double>());
    if (name != "spring_preload" && name != "spring_rise") continue;
    ASSERT_TRUE(par["identifiable"].get<bool>()) << par.dump();
    const double v = par["value"], tv = par["true"];
    EXPECT_NEAR(v, tv, 0.15 * std::abs(tv)) << par.dump();
    ++checked;
  }
  EXPECT_EQ(checked, 2);
  ASSERT_EQ(j["validation_logs"].size(), 4u);
  // The criterion, at most 1.5x the error floor, against the floor as these logs see
  // it: what the true valve itself scores on them (its noisy replays against each log). The
  // replay-against-replay floor is not that on a tracking run: the PI computed each PWM from
  // the log's own trial, and on these runs the true valve itself scores 0.8 to 3.1 times it
  // (docs/fitting.md, "Through the emulator"). Pooled over the four runs (sample-weighted mean
  // squares).
  double fit2 = 0.0, truth2 = 0.0, floor2 = 0.0, n = 0.0;
  for (const auto& val : j["validation_logs"]) {
    std::printf("[ measured ] validation on a tracking run: %s\n", val.dump().c_str());
    const double k = val["samples"].get<double>();
    fit2 += k * std::pow(val["rmse_realisation"].get<double>(), 2);
    truth2 += k * std::pow(val["rmse_realisation_true"].get<double>(), 2);
    floor2 += k * std::pow(val["floor_true"].get<double>(), 2);
    n += k;
  }
  const double fit_rmse = std::sqrt(fit2 / n), truth_rmse = std::sqrt(truth2 / n),
               floor_rmse = std::sqrt(floor2 / n);
  std::printf(
      "[ measured ] tracking runs pooled: fit %.4f, true valve %.4f (%.2fx), replay floor %.4f "
      "(fit %.2fx, true valve %.2fx)\n",
      fit_rmse, truth_rmse, fit_rmse / truth_rmse, floor_rmse, fit_rmse / floor_rmse,
      truth_rmse / floor_rmse);
  EXPECT_LE(fit_rmse, 1.5 * truth_rmse);
  // Every command takes the fitted file.
  const auto e = run_valverl("identify --valve " + fitted + " --json");
  EXPECT_EQ(e.code, 0) << e.text;
}

// The link lost in the middle of a recording (the board unplugged: the emulator killed, its pty
// closed) after the first of two PRBS trials: `board record` fails with a valve fault naming
// what it kept, the log asked for is not written, and the partial one is marked incomplete and
// holds only the trial that completed.
TEST(FilFit, ALinkLostMidRecordFailsAndLeavesNoLogTakenForAFullOne) {
  REQUIRE_EMULATOR();
  namespace fs = std::filesystem;
  const auto dir = testing::scratch_dir("filfit", "lost");
  const std::string valve = write_moved_valve((dir / "moved.yaml").string());
  const std::string out = (dir / "prbs.h5").string();
  Emulator emu({valve, 1.0, false, "", {"--seed", "6"}});
  const std::string cmd = std::string(VALVERL_BINARY_DIR) + "/experiments/valverl board record " +
                          "--port " + emu.pty() + " --valve " + valve +
                          " --experiment prbs --repeats 2 --out " + out + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string text;
  char line[1024];
  bool cut = false;
  while (std::fgets(line, sizeof line, p)) {
    text += line;
    if (!cut && std::string(line).rfind("PRBS 0:", 0) == 0) {
      emu.stop(true);  // SIGKILL: the pty closes under the host, as when a board is unplugged
      cut = true;
    }
  }
  const int status = pclose(p);
  ASSERT_TRUE(cut) << "the first trial never ended: " << text;
  ASSERT_TRUE(WIFEXITED(status)) << text;
  EXPECT_EQ(WEXITSTATUS(status), 3) << text;  // a valve fault (cli/command.cpp)
  EXPECT_NE(text.find("valve fault"), std::string::npos) << text;
  EXPECT_NE(text.find("stopped in episode 2 of 2; the 1 complete episode(s) are in " + out +
                      ".partial (marked incomplete), " + out + " was not written"),
            std::string::npos)
      << text;
  EXPECT_FALSE(fs::exists(out));
  const ValveLog partial = read_valve_log(out + ".partial");
  EXPECT_EQ(partial.experiment, "prbs");
  ASSERT_EQ(partial.episodes.size(), 1u);
  EXPECT_EQ(partial.episodes[0].pwm.size(), 1082u);  // the whole first trial, nothing of the second
  bool warned = false;
  for (const auto& w : partial.warnings)
    warned = warned || w.find("an incomplete recording (incomplete: 1 of 2 episode(s) recorded)") !=
                           std::string::npos;
  EXPECT_TRUE(warned) << (partial.warnings.empty() ? "no warning" : partial.warnings[0]);
}

}  // namespace
}  // namespace valverl
