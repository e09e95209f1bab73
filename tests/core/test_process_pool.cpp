#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "core/process_pool.h"

namespace valverl {
namespace {

Job shell(const std::string& id, const std::string& script, const std::string& log = "") {
  return {id, {"/bin/sh", "-c", script}, log};
}

// Jobs a and c each wait for the other's marker: they pass only if two run at once. The wait
// is long (60 s) so that a loaded machine's slow start of c is no failure; a pool that ran
// one job at a time fails it for sure.
TEST(ProcessPool, RunsEveryJobAndIsolatesFailures) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("valverl_pool_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string d = dir.string();
  auto meet = [&](const std::string& me, const std::string& other) {
    return "touch " + d + "/" + me + "; for i in $(seq 1200); do [ -f " + d + "/" + other +
           " ] && exit 0; sleep 0.05; done; exit 1";
  };
  const auto results = run_jobs({shell("a", meet("A", "C")), shell("b", "exit 3"),
                                 shell("d", "kill -9 $$"), shell("c", meet("C", "A"))},
                                2);
  ASSERT_EQ(results.size(), 4u);
  EXPECT_EQ(results[0].exit_code, 0);
  EXPECT_EQ(results[1].exit_code, 3);
  EXPECT_EQ(results[2].exit_code, 128 + 9);
  EXPECT_EQ(results[3].exit_code, 0);
  EXPECT_EQ(results[1].id, "b");
}

TEST(ProcessPool, LogsOutputAndSetsOneThread) {
  const auto log = (std::filesystem::temp_directory_path() / "valverl_pool.log").string();
  std::filesystem::remove(log);
  const auto r = run_jobs({shell("x", "echo threads=$OMP_NUM_THREADS; echo err >&2", log)}, 1);
  EXPECT_EQ(r[0].exit_code, 0);
  std::ifstream in(log);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("threads=1"), std::string::npos);
  EXPECT_NE(text.find("err"), std::string::npos);
}

// w waits for s (it needs s's file); meanwhile the free worker takes x, which is after w in
// the list and passes only if it runs while s still does. s finishes only once x has run
// (x's marker), or after 60 s: then S exists before x runs and x fails. No timing decides
// the outcome but a start delay of more than a minute.
TEST(ProcessPool, AJobWaitsForItsAfterAndOthersGoOn) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("valverl_pool_after_" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string d = dir.string();
  Job w = shell("w", "[ -f " + d + "/S ]");
  w.after = "s";
  Job lone = shell("lone", "exit 0");
  lone.after = "not-in-this-call";  // no such job: it does not wait
  const auto r = run_jobs({shell("s", "for i in $(seq 6000); do [ -f " + d +
                                          "/X ] && break; sleep 0.01; done; touch " + d + "/S"),
                           w, shell("x", "[ ! -f " + d + "/S ] && touch " + d + "/X"), lone},
                          2);
  EXPECT_EQ(r[0].exit_code, 0);
  EXPECT_EQ(r[1].exit_code, 0) << "w started before s had finished";
  EXPECT_EQ(r[2].exit_code, 0) << "x waited behind w";
  EXPECT_EQ(r[3].exit_code, 0);
  std::filesystem::remove_all(dir);
}

TEST(ProcessPool, MissingProgramIs127) {
  const auto r = run_jobs({{"m", {"/nonexistent/valverl"}, ""}}, 1);
  EXPECT_EQ(r[0].exit_code, 127);
}

}  // namespace
}  // namespace valverl
