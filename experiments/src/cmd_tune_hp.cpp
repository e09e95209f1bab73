// valverl tune-hp: hyperparameter search over training runs with Optuna. The search file is
// checked and resolved by study/tune_search.h; this command writes the resolved search as JSON
// and execs the driver, tools/tune_hp.py on Debian's python3-optuna, on it.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/config.h"
#include "study/tune_search.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

int run_tune_hp(int argc, char** argv) {
  cxxopts::Options options(
      "valverl tune-hp",
      "Hyperparameter search over training runs with Optuna: TPE sampler, median pruner on the "
      "runs' eval table, SQLite storage (several machines may share one study)");
  options.positional_help("SEARCH.yaml");
  options.add_options()("search", "Search file (experiments/tune/*.yaml)",
                        cxxopts::value<std::string>())(
      "trials", "Trials this invocation adds to the study", cxxopts::value<int>())(
      "jobs", "Trials run at a time (each a single-threaded training process)",
      cxxopts::value<int>()->default_value("1"))(
      "storage", "Optuna storage (default: sqlite:///OUT/study.db)", cxxopts::value<std::string>())(
      "study-name", "Study name (default: the search's name)", cxxopts::value<std::string>())(
      "out", "Directory of the trials' runs (default: runs/tune/NAME)",
      cxxopts::value<std::string>())(
      "episodes", "Override the search's per-trial budget (a smoke or small study)",
      cxxopts::value<int>())("dry-run", "Check the search and print it; run nothing");
  options.parse_positional({"search"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("search")) throw ConfigError("missing SEARCH.yaml (see valverl tune-hp --help)");
  const std::string file = r["search"].as<std::string>();
  if (!r.count("trials") && !r.count("dry-run"))
    throw ConfigError("--trials N is required (the trials this invocation adds)");
  const int trials = r.count("trials") ? r["trials"].as<int>() : 0;
  const int jobs = r["jobs"].as<int>();
  if (r.count("trials") && !(trials >= 1 && trials <= 100000))
    throw ConfigError("--trials: value " + std::to_string(trials) + " is out of range [1, 100000]");
  if (!(jobs >= 1 && jobs <= 64))
    throw ConfigError("--jobs: value " + std::to_string(jobs) + " is out of range [1, 64]");

  TuneSearchRequest req;
  if (r.count("episodes")) req.episodes = r["episodes"].as<int>();
  if (r.count("out")) req.out = r["out"].as<std::string>();
  if (r.count("storage")) req.storage = r["storage"].as<std::string>();
  if (r.count("study-name")) req.study_name = r["study-name"].as<std::string>();
  req.trials = trials;
  req.jobs = jobs;
  req.valverl = fs::read_symlink("/proc/self/exe").string();
  const nlohmann::json resolved = resolve_tune_search(file, req);
  const std::string out = resolved["out"];
  if (r.count("dry-run")) {
    std::printf("%s\n", resolved.dump(2).c_str());
    return 0;
  }

  const std::string python = "/usr/bin/python3";
  const std::string driver = std::string(VALVERL_SOURCE_DIR) + "/tools/tune_hp.py";
  if (!fs::exists(python)) throw ConfigError("tune-hp needs Debian's " + python);
  if (!fs::exists(driver)) throw ConfigError("tune-hp: the driver " + driver + " is missing");
  fs::create_directories(out);
  const std::string resolved_path = out + "/search.json";
  write_json_file(resolved_path, resolved);
  std::fflush(stdout);
  std::vector<std::string> args = {python, driver, resolved_path};
  std::vector<char*> cargs;
  for (auto& a : args) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  execv(python.c_str(), cargs.data());
  std::perror("valverl tune-hp: execv /usr/bin/python3");
  return 1;
}

}  // namespace
// Registered by hand: VALVERL_COMMAND takes an identifier, and the name has a hyphen.
static const bool valverl_command_tune_hp [[maybe_unused]] =
    (commands()["tune-hp"] =
         Command{"Tune hyperparameters with Optuna (TPE, median pruning, SQLite study)",
                 run_tune_hp},
     true);
}  // namespace valverl
