#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/action.h"
#include "core/run_log.h"
#include "tests/common/needs.h"

namespace valverl {
namespace {

std::string temp_path(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("valverl_test_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void write_episode(RunLog& log, int episode, int steps) {
  for (int t = 0; t < steps; ++t) {
    StepRecord s;
    s.t = t;
    s.time_s = 0.05 * t;
    s.reference = 0.5;
    s.angle = 0.5 + 0.01 * t;
    s.control = 0.1 * episode;
    s.cost = std::abs(s.angle - s.reference);
    s.plate_angle = NAN;
    log.record_step(episode, s);
  }
  log.end_episode({{"episode", double(episode)}, {"steps", double(steps)}});
}

TEST(RunLog, RoundTripsMetadataStepsAndTables) {
  const std::string path = temp_path("roundtrip.h5");
  {
    RunLog log = RunLog::create(path, {"env: {valve: valve1}\n", 42, "valverl eval --seed 42"});
    write_episode(log, 0, 10);
    write_episode(log, 1, 5);
    log.append_row("eval", {{"episode", 1}, {"mse", 0.25}});
  }
  EXPECT_EQ(read_attribute(path, "seed"), "42");
  EXPECT_EQ(read_attribute(path, "command"), "valverl eval --seed 42");
  EXPECT_FALSE(read_attribute(path, "valverl_version").empty());
  EXPECT_EQ(read_string_dataset(path, "config"), "env: {valve: valve1}\n");
  const auto ep = read_column(path, "steps/episode");
  ASSERT_EQ(ep.size(), 15u);
  EXPECT_EQ(ep[9], 0.0);
  EXPECT_EQ(ep[10], 1.0);
  EXPECT_DOUBLE_EQ(read_column(path, "steps/angle")[3], 0.53);
  EXPECT_TRUE(std::isnan(read_column(path, "steps/plate_angle")[0]));
  EXPECT_EQ(read_column(path, "tables/episodes/steps"), (std::vector<double>{10, 5}));
  EXPECT_EQ(read_column(path, "tables/eval/mse"), (std::vector<double>{0.25}));
}

TEST(RunLog, AppendsAfterReopenAndTruncatesForResume) {
  const std::string path = temp_path("append.h5");
  {
    RunLog log = RunLog::create(path, {"", 1, "test"});
    for (int e = 0; e < 3; ++e) write_episode(log, e, 4);
  }
  {
    RunLog log = RunLog::open_append(path);
    EXPECT_EQ(log.rows("episodes"), 3);
    log.truncate("episodes", 2);  // back to a checkpoint taken after episode 1
    EXPECT_EQ(log.rows("episodes"), 2);
    write_episode(log, 2, 6);
  }
  EXPECT_EQ(read_column(path, "tables/episodes/steps"), (std::vector<double>{4, 4, 6}));
  EXPECT_EQ(read_column(path, "steps/episode").size(), 14u);
}

TEST(RunLog, MismatchedColumnsAreRejected) {
  RunLog log = RunLog::create(temp_path("columns.h5"), {"", 0, "test"});
  log.append_row("t", {{"a", 1}, {"b", 2}});
  EXPECT_THROW(log.append_row("t", {{"a", 1}}), std::logic_error);
  EXPECT_THROW(log.append_row("t", {{"b", 1}, {"a", 2}}), std::logic_error);
}

TEST(RunLog, UnwritablePathIsAClearError) {
  try {
    RunLog::create("/nonexistent-dir/run.h5", {"", 0, "test"});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/run.h5"), std::string::npos);
  }
}

// A writer killed mid-episode leaves a readable file with every finished episode.
TEST(RunLog, SurvivesSigkillMidEpisode) {
  const std::string path = temp_path("killed.h5");
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(ready[0]);
    RunLog log = RunLog::create(path, {"killed: true\n", 7, "test"});
    for (int e = 0; e < 3; ++e) write_episode(log, e, 100);
    for (int t = 0;; ++t) {  // the episode in flight
      log.record_step(3, StepRecord{});
      if (t == 50) {
        const char c = 1;
        (void)!write(ready[1], &c, 1);
      }
      if (t > 1000000) usleep(1000);
    }
  }
  close(ready[1]);
  char c;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(read_column(path, "tables/episodes/episode"), (std::vector<double>{0, 1, 2}));
  EXPECT_EQ(read_column(path, "steps/t").size(), 300u);
  EXPECT_EQ(read_string_dataset(path, "config"), "killed: true\n");
  // And it is appendable again.
  RunLog again = RunLog::open_append(path);
  EXPECT_EQ(again.rows("episodes"), 3);
}

// The schema is what docs/run-format.md says, as h5py reads it.
TEST(RunLog, ReadableWithH5py) {
  VALVERL_NEEDS("/usr/bin/python3 -c 'import h5py'", "Debian's python3-h5py");
  const std::string path = temp_path("h5py.h5");
  {
    RunLog log = RunLog::create(path, {"a: 1\n", 3, "test"});
    write_episode(log, 0, 7);
  }
  const std::string script = temp_path("read.py");
  std::ofstream(script) << "import h5py, sys\n"
                           "f = h5py.File(sys.argv[1], 'r')\n"
                           "assert f.attrs['seed'] == '3', f.attrs['seed']\n"
                           "assert f['config'][()].decode() == 'a: 1\\n'\n"
                           "assert f['steps/angle'].shape == (7,)\n"
                           "assert list(f['tables/episodes/steps'][:]) == [7.0]\n";
  EXPECT_EQ(std::system(("/usr/bin/python3 " + script + " " + path).c_str()), 0);
}

TEST(RunLog, AMultiInputRunHasAControlColumnPerChannelAfterTheFirst) {
  const std::string path = temp_path("channels.h5");
  {
    RunMeta meta{"env: {}\n", 1, "test"};
    meta.more_controls = {"control.1", "bypass"};
    RunLog log = RunLog::create(path, meta);
    for (int t = 0; t < 3; ++t) {
      const Action u{0.1 * t, 0.2 * t, 0.3 * t};
      StepRecord s;
      s.t = t;
      s.control = u[0];
      s.controls = &u;
      log.record_step(0, s);
    }
    const Action two{0.1, 0.2};  // fewer channels than the run's: refused, nothing lost
    StepRecord bad;
    bad.controls = &two;
    EXPECT_THROW(log.record_step(0, bad), std::logic_error);
    log.end_episode({});
  }
  EXPECT_EQ(read_column(path, "steps/control"), (std::vector<double>{0.0, 0.1, 0.2}));
  EXPECT_EQ(read_column(path, "steps/control.1"), (std::vector<double>{0.0, 0.2, 0.4}));
  EXPECT_EQ(read_column(path, "steps/bypass"), (std::vector<double>{0.0, 0.3 * 1, 0.3 * 2}));
  {  // appending (resume) finds the columns again
    RunLog log = RunLog::open_append(path);
    const Action u{1.0, 2.0, 3.0};
    StepRecord s;
    s.controls = &u;
    log.record_step(1, s);
    log.end_episode({});
  }
  EXPECT_EQ(read_column(path, "steps/bypass").back(), 3.0);
  EXPECT_EQ(read_column(path, "steps/control.1").size(), 4u);
}

}  // namespace
}  // namespace valverl
