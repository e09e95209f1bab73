#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include "core/config.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "study/guide_comparison.h"
#include "study/study_stats.h"
#include "study/sweep.h"
#include "tests/common/error_message.h"
#include "tests/common/needs.h"
#include "tests/common/run_cli.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

fs::path scratch(const std::string& name) { return valverl::testing::scratch_dir("sweep", name); }
using valverl::testing::write_file;

int run(const std::string& args, std::string* out = nullptr) {
  const auto o = valverl::testing::run_valverl(args);
  if (out) *out = o.text;
  return o.code;
}

// The ConfigError that expanding the sweep file gives ("no error" if none).
std::string expansion_error(const std::string& sweep, const fs::path& out) {
  return testing::error_message([&] { expand_sweep(load_sweep(sweep), sweep, out.string(), {}); },
                                "no error");
}

TEST(Sweep, ExpandsExperimentsGridAndSeedsWithStableIds) {
  const fs::path d = scratch("expand");
  write_file(d / "td3_valve1.yaml", "env: {valve: valve1}\nagent: {type: td3}\n");
  write_file(d / "pirl_valve3.yaml", "env: {valve: valve3}\nagent: {type: pirl}\n");
  const std::string sweep = write_file(
      d / "s.yaml",
      "name: t\nexperiments: [td3_valve1.yaml, pirl_valve3.yaml]\n"
      "grid: {agent.tau: [0.005, 0.01], env.noise.output_std: [0, 0.1]}\n"
      "seeds: [0, 1, 2]\n"
      "evaluations: [{name: a, schedule: 5s}, {name: b, schedule: 2.5s, control_noise: 0.2}]\n"
      "controllers: {types: [pi], valves: [valve1, valve2]}\n");
  const Manifest m =
      expand_sweep(load_sweep(sweep), sweep, (d / "out").string(), {{"episodes=3"}, 3});
  // 2 experiments x 4 grid points x 3 seeds training runs, each with 2 evaluations, plus
  // 2 controller groups x 2 evaluations.
  EXPECT_EQ(m.groups.size(), 2u * 4 * 3 + 2);
  EXPECT_EQ(m.jobs.size(), 24u * 3 + 4);
  EXPECT_EQ(m.jobs[0].id, "td3_valve1__agent.tau=0.005__env.noise.output_std=0__seed0");
  EXPECT_EQ(m.jobs[0].tags["valve"], "valve1");
  EXPECT_EQ(m.jobs[0].tags["agent"], "td3");
  EXPECT_EQ(m.jobs[1].id, m.jobs[0].id + "__a");
  EXPECT_EQ(m.jobs[1].after, m.jobs[0].id);
  // The training run gets the grid's and the sweep's overrides.
  const auto& a = m.jobs[0].args;
  EXPECT_NE(std::find(a.begin(), a.end(), "agent.tau=0.005"), a.end());
  EXPECT_NE(std::find(a.begin(), a.end(), "episodes=3"), a.end());
  // Same sweep, same ids: a rerun finds its own runs.
  const Manifest again =
      expand_sweep(load_sweep(sweep), sweep, (d / "out").string(), {{"episodes=3"}, 3});
  ASSERT_EQ(again.jobs.size(), m.jobs.size());
  for (std::size_t i = 0; i < m.jobs.size(); ++i) EXPECT_EQ(again.jobs[i].id, m.jobs[i].id);
  EXPECT_EQ(m.jobs.back().id, "pi_valve2__b");
}

TEST(Sweep, BadSweepsAreClearErrors) {
  const fs::path d = scratch("bad");
  const std::string s1 = write_file(d / "s1.yaml", "experiments: [missing.yaml]\n");
  EXPECT_THROW(expand_sweep(load_sweep(s1), s1, d.string(), {}), ConfigError);
  const std::string s2 =
      write_file(d / "s2.yaml", "controllers: {types: [pi], valves: [valve1]}\nseeds: [-1]\n");
  EXPECT_THROW(load_sweep(s2), ConfigError);
  const std::string s3 = write_file(
      d / "s3.yaml",
      "controllers: {types: [pi], valves: [valve1]}\nevaluations: [{name: x}, {name: x}]\n");
  EXPECT_THROW(expand_sweep(load_sweep(s3), s3, d.string(), {}), ConfigError);
  const std::string s4 =
      write_file(d / "s4.yaml", "controllers: {types: [pi], valves: [valve1]}\ngrdi: {}\n");
  EXPECT_THROW(load_sweep(s4), ConfigError);
  const std::string s5 =
      write_file(d / "s5.yaml",
                 "controllers: {types: [pi], valves: [valve1]}\nevaluations: [{name: "
                 "e, schedule: 'steps:0.07s'}]\n");
  try {
    expand_sweep(load_sweep(s5), s5, d.string(), {});
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'evaluations[0].schedule.period_s': value 0.07s"),
              std::string::npos)
        << e.what();
  }
}

// A run's row in the tables is its experiment's label (else the agent), with the grid's values
// other than the valve; two experiments whose runs would share a row are refused, not pooled.
TEST(Sweep, RunsAreLabelledByExperimentAndGridAndSharedRowsAreRefused) {
  const fs::path d = scratch("labels");
  write_file(d / "pirl_a.yaml", "env: {valve: valve1}\nagent: {type: pirl}\n");
  write_file(d / "pirl_b.yaml", "env: {valve: valve1}\nagent: {type: pirl}\n");
  const std::string shared = write_file(
      d / "shared.yaml", "name: s\nexperiments: [pirl_a.yaml, pirl_b.yaml]\nseeds: [0]\n");
  const std::string what = expansion_error(shared, d / "out");
  EXPECT_NE(what.find("pirl_a.yaml and "), std::string::npos) << what;
  EXPECT_NE(what.find("labelled 'pirl' on valve1 (seed 0)"), std::string::npos) << what;
  EXPECT_NE(what.find("`label:`"), std::string::npos) << what;
  // Another valve is another row: no clash.
  write_file(d / "pirl_c.yaml", "env: {valve: valve2}\nagent: {type: pirl}\n");
  const std::string valves = write_file(
      d / "valves.yaml", "name: v\nexperiments: [pirl_a.yaml, pirl_c.yaml]\nseeds: [0]\n");
  EXPECT_NO_THROW(expand_sweep(load_sweep(valves), valves, (d / "out").string(), {}));

  write_file(d / "pirl_b.yaml", "label: pirl_paper\nenv: {valve: valve1}\nagent: {type: pirl}\n");
  const Manifest m = expand_sweep(load_sweep(shared), shared, (d / "out").string(), {});
  ASSERT_EQ(m.jobs.size(), 2u);
  EXPECT_EQ(m.jobs[0].tags["label"], "pirl");
  EXPECT_EQ(m.jobs[1].tags["label"], "pirl_paper");
  EXPECT_EQ(m.jobs[1].tags["agent"], "pirl");

  // A grid over a hyperparameter: a row per value, and the run's config carries the label.
  const std::string grid = write_file(
      d / "grid.yaml",
      "name: g\nexperiments: [pirl_b.yaml]\ngrid: {agent.tau: [0.005, 0.01], env.valve: [valve1]}\n"
      "seeds: [0]\n");
  const Manifest g = expand_sweep(load_sweep(grid), grid, (d / "out").string(), {});
  ASSERT_EQ(g.jobs.size(), 2u);
  EXPECT_EQ(g.jobs[0].tags["label"], "pirl_paper[agent.tau=0.005]");
  EXPECT_EQ(g.jobs[1].tags["label"], "pirl_paper[agent.tau=0.01]");
  const auto& args = g.jobs[1].args;
  const auto set = std::find(args.begin(), args.end(), "label='pirl_paper[agent.tau=0.01]'");
  ASSERT_NE(set, args.end());
  YAML::Node root = load_yaml_file((d / "pirl_b.yaml").string());
  apply_overrides(root, {*set});
  const auto c = read_config<ExperimentConfig>(root, "pirl_b.yaml");
  EXPECT_EQ(run_label(experiment_label(c), c.name), "pirl_paper[agent.tau=0.01]");
}

std::string controller_sweep(const fs::path& d) {
  return write_file(d / "s.yaml",
                    "name: ctl\nevaluations: [{name: e, schedule: random, episodes: 2}]\n"
                    "controllers: {types: [pi], valves: [valve1, valve2, valve3]}\n");
}

// Each eval prints one summary line to its log: a job that ran twice would show two.
int runs_logged(const fs::path& log) {
  std::ifstream in(log);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += line.rfind("mse ", 0) == 0;
  return n;
}

TEST(Sweep, ResumeSkipsWhatIsDoneAndFailuresAreIsolated) {
  const fs::path d = scratch("resume");
  const std::string sweep = controller_sweep(d);
  std::string out;
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --jobs 2", &out), 0) << out;
  for (const char* v : {"valve1", "valve2", "valve3"})
    EXPECT_EQ(runs_logged(d / "o" / "logs" / ("pi_" + std::string(v) + "__e.log")), 1);
  // Lose one result (as if killed before it finished): only that one runs again.
  fs::remove(d / "o" / "evals" / "pi_valve2__e.json");
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --jobs 2", &out), 0) << out;
  EXPECT_NE(out.find("1 done now, 2 done earlier"), std::string::npos) << out;
  EXPECT_EQ(runs_logged(d / "o" / "logs" / "pi_valve1__e.log"), 1);
  EXPECT_EQ(runs_logged(d / "o" / "logs" / "pi_valve2__e.log"), 2);

  // A failing run is reported, the others still run, the exit code says so.
  const std::string bad =
      write_file(d / "bad.yaml",
                 "name: bad\nevaluations: [{name: e, schedule: random, episodes: 1}]\n"
                 "controllers: {types: [pi, nosuchcontroller], valves: [valve1]}\n");
  EXPECT_EQ(run("sweep " + bad + " --out " + (d / "b").string() + " --jobs 2", &out), 1);
  EXPECT_NE(out.find("FAILED nosuchcontroller_valve1__e"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(d / "b" / "evals" / "pi_valve1__e.json"));
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The oracle reads the plant's true state: its evaluation under output noise replays the
// noise-free one's controls (none planned), the one under control noise plans from its
// first differing input; every result equals that of a plain `eval` without a trace.
TEST(Sweep, OracleEvaluationsReplayTheControlsOfTheFirstAndEqualPlainOnes) {
  const fs::path d = scratch("oracle_trace");
  const std::string sweep = write_file(
      d / "s.yaml",
      "name: trace\nevaluations: [{name: a, schedule: 5s, episodes: 1, steps: 30, seed: 7},\n"
      "  {name: b, schedule: 5s, episodes: 1, steps: 30, seed: 7, output_noise: 0.2},\n"
      "  {name: c, schedule: 5s, episodes: 1, steps: 30, seed: 7, control_noise: 0.1}]\n"
      "controllers: {types: [oracle], valves: [valve1]}\n");
  std::string out;
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --jobs 2", &out), 0) << out;
  const std::string manifest = read_text(d / "o" / "manifest.json");
  EXPECT_NE(manifest.find("\"wait_for\": \"oracle_valve1__a\""), std::string::npos) << manifest;
  EXPECT_NE(read_text(d / "o" / "logs" / "oracle_valve1__b.log").find("replayed all 30 steps"),
            std::string::npos);
  EXPECT_NE(read_text(d / "o" / "logs" / "oracle_valve1__c.log").find("planning from there"),
            std::string::npos);
  const char* noise[] = {"--output-noise 0 --control-noise 0",
                         "--output-noise 0.2 --control-noise 0",
                         "--output-noise 0 --control-noise 0.1"};
  for (int i = 0; i < 3; ++i) {
    const std::string name(1, static_cast<char>('a' + i));
    const fs::path plain = d / ("plain_" + name + ".json");
    ASSERT_EQ(run("eval --controller oracle --valve valve1 --schedule 5s --episodes 1 --steps 30 "
                  "--seed 7 " +
                      std::string(noise[i]) + " --json-out " + plain.string(),
                  &out),
              0)
        << out;
    EXPECT_EQ(read_text(plain), read_text(d / "o" / "evals" / ("oracle_valve1__" + name + ".json")))
        << name;
  }
}

// Processes whose command line names `dir`: the sweep's workers, if any outlived it.
int processes_naming(const std::string& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string pid = e.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos || pid == std::to_string(getpid()))
      continue;
    std::ifstream in(e.path() / "cmdline");
    std::string cmd((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    n += cmd.find(dir) != std::string::npos;
  }
  return n;
}

// A sweep of 3 short training runs (checkpoints every 5 episodes) and their evaluations,
// started in the background; returns its pid once a training run has a checkpoint.
struct BackgroundSweep {
  fs::path dir, out;
  std::string sweep;
  pid_t pid = -1;
};

BackgroundSweep start_training_sweep(const std::string& name) {
  BackgroundSweep b;
  b.dir = scratch(name);
  write_file(b.dir / "td3.yaml",
             "name: td3\nepisodes: 160\ncheckpoint_every: 5\n"
             "env: {valve: valve1, schedule: random, episode_steps: 100, initial: random}\n"
             "agent: {type: td3, learning_starts: 200, batch_size: 32, buffer_size: 5000}\n"
             "eval: {every: 40, episodes: 1, seed: 1000, schedule: random}\n");
  b.sweep = write_file(b.dir / "s.yaml",
                       "name: killed\nexperiments: [td3.yaml]\nseeds: [0, 1, 2]\n"
                       "evaluations: [{name: e, schedule: 5s, episodes: 1}]\n");
  b.out = b.dir / "o";
  const std::string exe = std::string(VALVERL_BINARY_DIR) + "/experiments/valverl";
  b.pid = fork();
  if (b.pid == 0) {
    const int fd = open((b.dir / "first.log").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    execl(exe.c_str(), exe.c_str(), "sweep", b.sweep.c_str(), "--out", b.out.c_str(), "--jobs", "2",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  auto has_checkpoint = [&] {
    if (!fs::exists(b.out / "runs")) return false;
    for (const auto& run : fs::directory_iterator(b.out / "runs"))
      if (fs::exists(run.path() / "trainer_state.yaml")) return true;
    return false;
  };
  for (int i = 0; i < 6000 && !has_checkpoint(); ++i) usleep(5000);
  if (!has_checkpoint()) {
    kill(b.pid, SIGKILL);
    waitpid(b.pid, nullptr, 0);
    b.pid = -1;
  }
  return b;
}

// Training runs stopped after a checkpoint and before their end.
int interrupted_runs(const fs::path& out) {
  int n = 0;
  for (const auto& run : fs::directory_iterator(out / "runs"))
    n += fs::exists(run.path() / "trainer_state.yaml") && !fs::exists(run.path() / "DONE");
  return n;
}

// batch_seeds: a variant's seeds train in one `train --seeds --batched` process, each into
// its own run directory with its own done file, and equal the runs of an unbatched sweep.
TEST(Sweep, BatchSeedsTrainsTheSeedsInOneProcessAndEqualsTheUnbatchedSweep) {
  const fs::path d = scratch("batch_seeds");
  write_file(d / "td3.yaml",
             "name: td3\nenv: {valve: valve1, episode_steps: 50}\n"
             "agent: {type: td3, hidden: [16, 16], learning_starts: 100, batch_size: 32, "
             "buffer_size: 5000}\neval: {every: 2, episodes: 1, seed: 7}\n");
  const std::string body =
      "experiments: [td3.yaml]\nseeds: [0, 1, 2]\n"
      "evaluations: [{name: e, schedule: 5s, episodes: 1}]\n";
  const std::string batched = write_file(d / "b.yaml", "name: b\nbatch_seeds: true\n" + body);
  const std::string plain = write_file(d / "p.yaml", "name: p\n" + body);
  std::string text;
  ASSERT_EQ(run("sweep " + batched + " --out " + (d / "b").string() + " --episodes 4", &text), 0)
      << text;
  EXPECT_NE(text.find("6 done now"), std::string::npos) << text;  // 3 runs, 3 evaluations
  std::ifstream log(d / "b" / "logs" / "td3__seeds.log");
  const std::string t((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(t.find("3 seeds in lockstep"), std::string::npos) << t;
  ASSERT_EQ(run("sweep " + plain + " --out " + (d / "p").string() + " --episodes 4", &text), 0)
      << text;
  for (int seed = 0; seed < 3; ++seed) {
    const std::string id = "td3__seed" + std::to_string(seed);
    EXPECT_TRUE(fs::exists(d / "b" / "runs" / id / "DONE"));
    EXPECT_TRUE(fs::exists(d / "b" / "evals" / (id + "__e.json")));
    EXPECT_EQ(read_column((d / "b" / "runs" / id / "run.h5").string(), "tables/eval/mse"),
              read_column((d / "p" / "runs" / id / "run.h5").string(), "tables/eval/mse"))
        << id;
  }
}

// Longest-processing-time order: the pool starts the run with the most work first, so that
// the short ones fill the workers at the end. The costs follow the budget and the learner
// (SAC's update does more products than TD3's), and with one worker the longest run is the
// first to finish although the manifest lists it last.
TEST(Sweep, TrainingRunsStartLongestFirst) {
  const fs::path d = scratch("longest_first");
  const std::string agent =
      "{type: td3, hidden: [16, 16], learning_starts: 50, batch_size: 16, buffer_size: 5000}";
  write_file(d / "short.yaml",
             "name: short\nepisodes: 3\nenv: {valve: valve1, episode_steps: "
             "50}\nagent: " +
                 agent + "\neval: {every: 3, episodes: 1}\n");
  write_file(d / "long.yaml",
             "name: long\nlabel: td3_long\nepisodes: 12\nenv: {valve: valve1, episode_steps: "
             "50}\nagent: " +
                 agent + "\neval: {every: 12, episodes: 1}\n");
  write_file(d / "sac.yaml",
             "name: sac\nepisodes: 3\nenv: {valve: valve1, episode_steps: 50}\n"
             "agent: {type: sac, hidden: [16, 16], learning_starts: 50, "
             "batch_size: 16, buffer_size: 5000}\neval: {every: 3, episodes: 1}\n");
  const std::string sweep = write_file(
      d / "s.yaml", "name: s\nexperiments: [short.yaml, sac.yaml, long.yaml]\nseeds: [0]\n");
  const Manifest m = expand_sweep(load_sweep(sweep), sweep, (d / "o").string(), {});
  std::map<std::string, double> cost;
  for (const SweepJob& j : m.jobs)
    if (j.kind == "train") cost[j.group] = j.cost;
  ASSERT_EQ(cost.size(), 3u);
  EXPECT_GT(cost["long__seed0"], 3 * cost["short__seed0"]);
  EXPECT_GT(cost["sac__seed0"], cost["short__seed0"]);

  std::string out;
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --jobs 1", &out), 0) << out;
  auto done = [&](const char* id) { return fs::last_write_time(d / "o" / "runs" / id / "DONE"); };
  EXPECT_LT(done("long__seed0"), done("sac__seed0"));
  EXPECT_LT(done("sac__seed0"), done("short__seed0"));
}

// An agent that cannot batch is refused when the sweep is expanded, not by the batch's
// process after the sweep has started.
TEST(Sweep, BatchSeedsRefusesAnAgentThatDoesNotBatch) {
  const fs::path d = scratch("batch_refused");
  write_file(d / "sac.yaml", "name: sac\nenv: {valve: valve1}\nagent: {type: sac}\n");
  const std::string s = write_file(
      d / "s.yaml", "name: s\nbatch_seeds: true\nexperiments: [sac.yaml]\nseeds: [0, 1]\n");
  const std::string what = expansion_error(s, d / "out");
  EXPECT_NE(what.find(s + ": key 'batch_seeds': "), std::string::npos) << what;
  EXPECT_NE(what.find("agent 'sac' does not train on the fast TD3 networks"), std::string::npos)
      << what;
  write_file(d / "td3.yaml", "name: td3\nenv: {valve: valve1}\nagent: {type: td3}\n");
  const std::string ok = write_file(
      d / "ok.yaml", "name: ok\nbatch_seeds: true\nexperiments: [td3.yaml]\nseeds: [0, 1]\n");
  EXPECT_EQ(expand_sweep(load_sweep(ok), ok, (d / "out").string(), {}).jobs.size(), 2u);
}

TEST(Sweep, CtrlCStopsTheSweepWithoutFailuresAndTheSameCommandResumes) {
  BackgroundSweep b = start_training_sweep("interrupted");
  ASSERT_GT(b.pid, 0) << "no checkpoint within 30 s";
  kill(b.pid, SIGINT);
  int status = 0;
  waitpid(b.pid, &status, 0);
  std::ifstream in(b.dir / "first.log");
  const std::string first((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_TRUE(WIFEXITED(status)) << first;
  EXPECT_EQ(WEXITSTATUS(status), 130) << first;
  EXPECT_NE(first.find("the same command resumes"), std::string::npos) << first;
  EXPECT_EQ(first.find("FAILED"), std::string::npos) << first;
  EXPECT_GE(interrupted_runs(b.out), 1);
  // The evaluation phase did not start.
  EXPECT_TRUE(fs::is_empty(b.out / "evals")) << first;
  // Resumed one phase at a time: the training runs, then their evaluations, which count the
  // training runs as done earlier.
  std::string text;
  ASSERT_EQ(run("sweep " + b.sweep + " --out " + b.out.string() + " --jobs 2 --only train", &text),
            0)
      << text;
  EXPECT_TRUE(fs::is_empty(b.out / "evals")) << text;
  ASSERT_EQ(run("sweep " + b.sweep + " --out " + b.out.string() + " --jobs 2 --only eval", &text),
            0)
      << text;
  EXPECT_NE(text.find("3 done now, 3 done earlier, 0 failed"), std::string::npos) << text;
  int resumed = 0;
  for (int seed = 0; seed < 3; ++seed) {
    std::ifstream log(b.out / "logs" / ("td3__seed" + std::to_string(seed) + ".log"));
    const std::string t((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
    resumed += t.find("train: resuming") != std::string::npos;
    EXPECT_TRUE(fs::exists(b.out / "evals" / ("td3__seed" + std::to_string(seed) + "__e.json")));
  }
  EXPECT_GE(resumed, 1);
}

TEST(Sweep, KilledSweepResumesFromCheckpointsNoRunLostNoneDoneTwice) {
  BackgroundSweep b = start_training_sweep("killed");
  ASSERT_GT(b.pid, 0) << "no checkpoint within 30 s";
  const fs::path& out = b.out;
  const std::string& sweep = b.sweep;
  // Kill the sweep itself, hard.
  kill(b.pid, SIGKILL);
  int status = 0;
  waitpid(b.pid, &status, 0);
  // Its workers die with it (they would otherwise race a restarted sweep on the same runs).
  // A worker that outlived it would still run after 5 s or have finished its run (its
  // policy.pt): either fails, however slow the machine is to deliver the signal.
  for (int i = 0; i < 500 && processes_naming(out.string()) > 0; ++i) usleep(10000);
  EXPECT_EQ(processes_naming(out.string()), 0) << "workers outlived the killed sweep";
  for (const auto& run : fs::directory_iterator(out / "runs"))
    EXPECT_FALSE(fs::exists(run.path() / "policy.pt")) << run.path() << " trained on";
  const int interrupted = interrupted_runs(out);
  ASSERT_GE(interrupted, 1);

  std::string text;
  ASSERT_EQ(run("sweep " + sweep + " --out " + out.string() + " --jobs 2", &text), 0) << text;
  const std::regex counts(R"((\d+) done now, (\d+) done earlier, 0 failed, 0 skipped)");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(text, m, counts)) << text;
  EXPECT_EQ(std::stoi(m[1]) + std::stoi(m[2]), 6) << text;
  int resumed = 0;
  for (int seed = 0; seed < 3; ++seed) {
    const std::string id = "td3__seed" + std::to_string(seed);
    const fs::path run_dir = out / "runs" / id;
    EXPECT_TRUE(fs::exists(run_dir / "policy.pt")) << id;
    std::ifstream in(out / "logs" / (id + ".log"));
    const std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    resumed += log.find("train: resuming") != std::string::npos;
    // Every episode and every evaluation is in the log once: nothing lost, nothing twice.
    std::vector<double> episodes =
        read_column((run_dir / "run.h5").string(), "tables/train/episode");
    ASSERT_EQ(episodes.size(), 160u) << id;
    for (int k = 0; k < 160; ++k) EXPECT_EQ(episodes[k], k + 1) << id;  // episodes completed
    EXPECT_EQ(read_column((run_dir / "run.h5").string(), "tables/eval/episode"),
              (std::vector<double>{0, 40, 80, 120, 160}))
        << id;
    EXPECT_EQ(runs_logged(out / "logs" / (id + "__e.log")), 1) << id;
  }
  EXPECT_GE(resumed, interrupted);
}

TEST(Sweep, MpiRanksRunEveryJobExactlyOnce) {
  VALVERL_NEEDS("command -v mpirun", "mpirun (Debian's openmpi-bin)");
  const fs::path d = scratch("mpi");
  const std::string sweep = controller_sweep(d);
  const auto o = valverl::testing::run_valverl("sweep " + sweep + " --out " + (d / "o").string(),
                                               "mpirun --allow-run-as-root --oversubscribe -n 2");
  const std::string& text = o.text;
  ASSERT_EQ(o.code, 0) << text;
  EXPECT_NE(text.find("[sweep rank 0]"), std::string::npos) << text;
  EXPECT_NE(text.find("[sweep rank 1]"), std::string::npos) << text;
  for (const char* v : {"valve1", "valve2", "valve3"}) {
    EXPECT_TRUE(fs::exists(d / "o" / "evals" / ("pi_" + std::string(v) + "__e.json")));
    EXPECT_EQ(runs_logged(d / "o" / "logs" / ("pi_" + std::string(v) + "__e.log")), 1) << v;
  }
}

TEST(Sweep, SlurmScriptHasOneTaskPerGroup) {
  const fs::path d = scratch("slurm");
  const std::string sweep = controller_sweep(d);
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --emit-slurm " +
                (d / "job.sh").string()),
            0);
  std::ifstream in(d / "job.sh");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("#SBATCH --array=0-2"), std::string::npos) << text;
  EXPECT_NE(text.find("--task $SLURM_ARRAY_TASK_ID"), std::string::npos) << text;
  // And a task runs its group alone.
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --task 1"), 0);
  EXPECT_TRUE(fs::exists(d / "o" / "evals" / "pi_valve2__e.json"));
  EXPECT_FALSE(fs::exists(d / "o" / "evals" / "pi_valve1__e.json"));
}

}  // namespace
}  // namespace valverl

namespace valverl {
namespace {

// `valverl stats` measures a run against its valve's PI: the valve file's own `pi:` preset
// where it has one (the vehicle valves), not the paper's gains.
TEST(Stats, EpisodesToThePiUseTheValvesOwnPi) {
  const fs::path d = scratch("own_pi");
  write_file(d / "t.yaml",
             "name: t\nepisodes: 2\nenv: {valve: valve1_vehicle}\n"
             "agent: {type: td3, hidden: [8, 8], batch_size: 16, learning_starts: 50}\n"
             "eval: {every: 1, episodes: 2, seed: 1000}\n");
  const std::string sweep =
      write_file(d / "s.yaml", "name: s\nexperiments: [t.yaml]\nseeds: [0]\n");
  std::string out;
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --jobs 1", &out), 0) << out;
  StatsOptions o;
  o.reference_controllers = false;
  const nlohmann::json s = sweep_statistics((d / "o").string(), o);
  ASSERT_EQ(s["sample_efficiency"].size(), 1u) << s.dump();
  const double pi_mse = s["sample_efficiency"][0]["pi_mse"];
  auto eval = [&](const std::string& gains, const char* name) {
    const fs::path f = d / name;
    EXPECT_EQ(run("eval --valve valve1_vehicle --episodes 2 --seed 1000 " + gains + " --json-out " +
                      f.string(),
                  &out),
              0)
        << out;
    std::ifstream in(f);
    return nlohmann::json::parse(in)["mse"].get<double>();
  };
  EXPECT_EQ(pi_mse, eval("", "own.json"));                        // gains: preset, the valve's own
  EXPECT_NE(pi_mse, eval("--r0=-2.28 --r1=1.83", "paper.json"));  // valve 1's published gains
}

TEST(Report, WritesMarkdownTablesAndFiguresOfATinySweep) {
  VALVERL_NEEDS("/usr/bin/python3 -c 'import h5py, matplotlib'",
                "Debian's python3-h5py or python3-matplotlib (the report's figures)");
  const fs::path d = scratch("report");
  const std::string sweep =
      write_file(d / "s.yaml",
                 "name: tiny\nevaluations: [{name: track5s, schedule: 5s, episodes: 1},\n"
                 "  {name: output_noise_0.2, schedule: 5s, episodes: 1, output_noise: 0.2}]\n"
                 "controllers: {types: [pi, oracle], valves: [valve3]}\n");
  std::string out;
  ASSERT_EQ(run("sweep " + sweep + " --out " + (d / "o").string() + " --jobs 2", &out), 0) << out;
  const fs::path readme = d / "README.md";
  write_file(readme, "# x\n<!-- results:begin -->\nold\n<!-- results:end -->\ntail\n");
  ASSERT_EQ(run("report " + (d / "o").string() + " --readme " + readme.string(), &out), 0) << out;
  std::ifstream in(d / "o" / "report" / "report.md");
  const std::string md((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(md.find("| PI |"), std::string::npos) << md;
  EXPECT_NE(md.find("| oracle (MPC) |"), std::string::npos) << md;
  EXPECT_NE(md.find("× oracle |"), std::string::npos)
      << md;  // every agent's distance to the oracle
  EXPECT_NE(md.find("## Machine and versions"), std::string::npos);
  EXPECT_NE(md.find("valverl sweep"), std::string::npos);
  for (const char* f :
       {"fig2_hysteresis.png", "fig3_robustness.png", "fig4_tracking.png", "stats.json"})
    EXPECT_TRUE(fs::exists(d / "o" / "report" / f)) << f;
  std::ifstream r(readme);
  const std::string text((std::istreambuf_iterator<char>(r)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find("old"), std::string::npos) << text;
  EXPECT_NE(text.find("Evaluation `track5s` (schedule `5s`"), std::string::npos) << text;
  EXPECT_NE(text.find("tail"), std::string::npos);
}

}  // namespace
}  // namespace valverl
