// valverl tune-hp: a bad search file is a named error before anything runs, and a real tiny
// study (Optuna, TPE, median pruner, an SQLite file) records its trials, each ending complete
// or pruned, and a second invocation on the same storage adds to the same study.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "tests/common/needs.h"
#include "tests/common/run_cli.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

fs::path scratch(const std::string& name) { return valverl::testing::scratch_dir("tune", name); }
using valverl::testing::write_file;

// A tiny TD3 run: 30-step episodes, 8-unit networks, an evaluation every 2 episodes.
const char* kExperiment =
    "name: tiny\nseed: 0\nepisodes: 6\ncheckpoint_every: 0\n"
    "env: {valve: valve1, episode_steps: 30}\n"
    "agent: {type: td3, hidden: [8, 8], batch_size: 16, learning_starts: 40, buffer_size: 1000}\n"
    "eval: {every: 2, episodes: 1, seed: 9}\n";

// A search file over kExperiment; each top-level line of `extra` replaces the default one.
std::string search(const std::string& params, const std::string& extra = "") {
  std::string text = extra;
  for (const std::string line : {"experiment: exp.yaml", "episodes: 6", "chunk: 2", "seeds: [0]",
                                 "pruner: {type: median, n_startup_trials: 1, n_warmup_steps: 0}",
                                 "sampler: {type: tpe, seed: 3, n_startup_trials: 1}"}) {
    const std::string key = line.substr(0, line.find(':') + 1);
    if (("\n" + extra).find("\n" + key) == std::string::npos) text += line + "\n";
  }
  return text + "params:\n" + params;
}

struct BadCase {
  const char* what;
  std::string text;
  std::vector<std::string> expected;  // substrings of the error
};

TEST(TuneHp, BadSearchFilesAreNamedErrorsWithNonZeroExit) {
  const fs::path d = scratch("bad");
  write_file(d / "exp.yaml", kExperiment);
  const std::string ok = "  agent.tau: {type: float, low: 0.001, high: 0.05, log: true}\n";
  const std::vector<BadCase> cases = {
      {"a key the agent does not have",
       search("  agent.no_such_key: {type: float, low: 0, high: 1}\n"),
       {"params.agent.no_such_key", "no_such_key", "unknown key"}},
      {"a bound outside the key's range",
       search("  agent.gamma: {type: float, low: 0.9, high: 1.5}\n"),
       {"params.agent.gamma", "1.5", "out of range"}},
      {"log with a non-positive low",
       search("  agent.tau: {type: float, low: 0, high: 0.1, log: true}\n"),
       {"params.agent.tau.low", "> 0"}},
      {"low above high",
       search("  agent.tau: {type: float, low: 0.1, high: 0.01}\n"),
       {"params.agent.tau", "must be below high"}},
      {"an unknown parameter type",
       search("  agent.tau: {type: gaussian}\n"),
       {"params.agent.tau.type", "float, int, categorical"}},
      {"a categorical without choices",
       search("  agent.batch_size: {type: categorical}\n"),
       {"params.agent.batch_size.choices"}},
      {"a searched evaluation key",
       search("  eval.every: {type: int, low: 1, high: 4}\n"),
       {"params.eval.every", "cannot be searched"}},
      {"a chunk that does not divide the budget",
       search(ok, "chunk: 4\n"),
       {"key 'chunk'", "must divide episodes"}},
      {"an unknown sampler",
       search(ok, "sampler: {type: cmaes}\n"),
       {"sampler.type", "tpe, random"}},
      {"an unknown metric",
       search(ok, "objective: {metric: reward}\n"),
       {"objective.metric", "mse, l2, mean_cost"}},
      {"an unknown top-level key", search(ok, "trails: 3\n"), {"trails", "unknown key"}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    const std::string file = write_file(d / "s.yaml", c.text);
    const auto o = valverl::testing::run_valverl("tune-hp " + file + " --trials 1 --out " +
                                                 (d / "out").string());
    EXPECT_NE(o.code, 0) << o.text;
    EXPECT_NE(o.text.find(file), std::string::npos) << o.text;
    for (const auto& e : c.expected) EXPECT_NE(o.text.find(e), std::string::npos) << o.text;
  }
  // Nothing ran: no study, no trial directory.
  EXPECT_FALSE(fs::exists(d / "out" / "study.db"));
  // The options are checked too.
  const std::string good = write_file(d / "good.yaml", search(ok));
  auto o = valverl::testing::run_valverl("tune-hp " + good + " --trials 0");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("--trials"), std::string::npos) << o.text;
  o = valverl::testing::run_valverl("tune-hp " + good + " --trials 1 --storage postgresql://x/y");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("--storage"), std::string::npos) << o.text;
  // And a good file passes the same checks.
  o = valverl::testing::run_valverl("tune-hp " + good + " --dry-run");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("\"agent.tau\""), std::string::npos) << o.text;
}

// The shipped search spaces pass the edge checks.
TEST(TuneHp, ShippedSearchSpacesAreValid) {
  int checked = 0;
  for (const auto& e : fs::directory_iterator(fs::path(VALVERL_SOURCE_DIR) / "experiments/tune")) {
    SCOPED_TRACE(e.path().string());
    const auto o = valverl::testing::run_valverl("tune-hp " + e.path().string() + " --dry-run");
    EXPECT_EQ(o.code, 0) << o.text;
    ++checked;
  }
  EXPECT_GT(checked, 0) << "no search file in experiments/tune";
}

// Counts the study's trials by state with Optuna itself, from the SQLite file.
std::string trial_states(const fs::path& db) {
  const std::string cmd =
      "/usr/bin/python3 -c \"import optuna, collections; optuna.logging.set_verbosity(30); "
      "s = optuna.load_study(study_name='tiny', storage='sqlite:///" +
      db.string() +
      "'); c = collections.Counter(t.state.name for t in s.trials); "
      "print(' '.join(f'{k}={c[k]}' for k in sorted(c)))\" 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string text;
  char buf[512];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) text.append(buf, n);
  pclose(p);
  return text;
}

TEST(TuneHp, TinyStudyRecordsCompleteOrPrunedTrialsInSqlite) {
  VALVERL_NEEDS("/usr/bin/python3 -c 'import optuna, h5py'",
                "Debian's python3-optuna or python3-h5py (tune-hp's driver)");
  const fs::path d = scratch("study");
  write_file(d / "exp.yaml", kExperiment);
  const std::string file =
      write_file(d / "tiny.yaml",
                 search("  agent.actor_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}\n"
                        "  agent.batch_size: {type: categorical, choices: [8, 16]}\n"
                        "  agent.learning_starts: {type: int, low: 30, high: 60, step: 10}\n",
                        "name: tiny\n"));
  const fs::path db = d / "study.db";
  const std::string common =
      " --storage sqlite:///" + db.string() + " --out " + (d / "out").string();
  auto o = valverl::testing::run_valverl("tune-hp " + file + " --trials 3" + common);
  ASSERT_EQ(o.code, 0) << o.text;
  ASSERT_TRUE(fs::exists(db));
  std::string states = trial_states(db);
  // Every trial ended complete or pruned (none failed or still running), at least one complete.
  EXPECT_NE(states.find("COMPLETE="), std::string::npos) << states;
  EXPECT_EQ(states.find("FAIL"), std::string::npos) << states << o.text;
  EXPECT_EQ(states.find("RUNNING"), std::string::npos) << states;
  int total = 0;
  for (const char* s : {"COMPLETE=", "PRUNED="}) {
    const auto at = states.find(s);
    if (at != std::string::npos) total += std::atoi(states.c_str() + at + std::strlen(s));
  }
  EXPECT_EQ(total, 3) << states;
  // Each trial's run is a real training run with its evaluation table.
  EXPECT_TRUE(fs::exists(d / "out" / "trial_0000" / "seed0" / "run.h5"));
  EXPECT_TRUE(fs::exists(d / "out" / "trials.csv"));
  EXPECT_TRUE(fs::exists(d / "out" / "best.json"));
  EXPECT_NE(o.text.find("best trial"), std::string::npos) << o.text;
  // A second worker on the same storage adds to the same study (as another machine would).
  o = valverl::testing::run_valverl("tune-hp " + file + " --trials 1" + common);
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("3 trials so far"), std::string::npos) << o.text;
  states = trial_states(db);
  total = 0;
  for (const char* s : {"COMPLETE=", "PRUNED="}) {
    const auto at = states.find(s);
    if (at != std::string::npos) total += std::atoi(states.c_str() + at + std::strlen(s));
  }
  EXPECT_EQ(total, 4) << states;
  fs::remove_all(d);
}

}  // namespace
}  // namespace valverl
